"""Error control of nonlinear periodic solutions: true error and cost of ``periodic(NonlinearSystem, tol=)``.

For every problem and tol = 1e-4, 1e-7, 1e-9, 1e-11 this runs the adaptive solve
(:mod:`rotortfe.adaptive_nonlinear`), measures its true error against single
shooting with DOP853 (rtol 1e-13, started from a fine TFE solution and converged
to 1e-12), and compares its cost (NS*ND*NT unknowns over all trials and quadrature
checks) with the cheapest fixed (NT, NS), NT 1..64, NS 2..24, with the default
rule NQ = NS, whose true error meets tol, and counts the searches that ended with an
AccuracyWarning (a failed quadrature check on the way).  ``--unchecked`` also runs the search
without the quadrature check, to show what the check is for.

    python benchmarks/error_control_nonlinear.py               # all problems (a few minutes)
    python benchmarks/error_control_nonlinear.py --quick       # smoke run: 2 problems, 2 tolerances

The problems: "duffing soft" and the flap-lag blade at mu = 0.3 were looked at while
the estimator was written; the others were made afterwards, for this table.
"""

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import rotortfe as rt
from rotortfe import adaptive_nonlinear
from rotortfe.reference import periodic_error
from rotortfe.reference_nonlinear import periodic_shooting

sys.path.insert(0, str(Path(__file__).resolve().parent))
import error_control  # noqa: E402  (its cheapest-fixed-mesh scan and grid)

TOLS = (1e-4, 1e-7, 1e-9, 1e-11)


def _two_dof(q, qd, psi):
    return np.stack([0.2 * qd[:, 0] + 2 * q[:, 0] - q[:, 1] + 0.3 * q[:, 0] ** 3 - np.cos(psi),
                     0.3 * qd[:, 1] + 3 * q[:, 1] - q[:, 0] + 0.1 * q[:, 1] ** 2 * qd[:, 1] - 0.5 * np.sin(2 * psi)], axis=1)


def problems():
    """(label, NonlinearSystem) pairs."""
    nl = rt.NonlinearSystem
    flap_lag = rt.models.flap_lag
    return [
        ("duffing soft", nl(1.0, lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - 0.4 * np.cos(p)[:, None])),
        ("duffing light", nl(1.0, lambda q, qd, p: 0.02 * qd + q + 0.2 * q**3 - 0.1 * np.cos(p)[:, None])),
        ("duffing strong", nl(1.0, lambda q, qd, p: 0.2 * qd + 0.5 * q + 2.0 * q**3 - np.cos(2 * p)[:, None])),
        ("forced van der Pol", nl(1.0, lambda q, qd, p: 0.3 * (q**2 - 1) * qd + 2.0 * q - 1.5 * np.sin(p)[:, None])),
        ("pendulum", nl(1.0, lambda q, qd, p: 0.3 * qd + 2.0 * np.sin(q) - 0.8 * np.cos(p)[:, None])),
        ("2 DOF coupled", nl(np.array([[1.0, 0.1], [0.1, 2.0]]), _two_dof)),
        ("flap-lag mu=0.1", flap_lag(mu=0.1, inflow=0.04, theta0=0.15)),
        ("flap-lag mu=0.3", flap_lag(mu=0.3, inflow=0.05, theta0=0.2)),
        ("flap-lag mu=0.35", flap_lag(mu=0.35, inflow=0.05, theta0=0.25)),
        ("flap-lag mu=0.4 nu_z=0.7", flap_lag(mu=0.4, inflow=0.06, theta0=0.22, nu_zeta=0.7)),
    ]


def reference(system):
    fine = rt.periodic(system, 16, 24, nq=96, newton_tol=1e-13)
    return periodic_shooting(system, fine, rtol=1e-13, atol=1e-14, tol=1e-12)


def run(limit=None, tols=TOLS, unchecked=False):
    cases = []
    for label, system in problems()[:limit]:
        ref = reference(system)
        cache = {}
        for tol in tols:
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:  # (counted in the table, not printed)
                warnings.simplefilter("always", rt.errors.AccuracyWarning)
                r = rt.periodic(system, tol=tol)
            seconds = time.perf_counter() - t0
            warned = any(issubclass(w.category, rt.errors.AccuracyWarning) for w in caught)
            true = periodic_error(r, ref)
            best = error_control.cheapest(lambda nt, ns: periodic_error(rt.periodic(system, nt, ns), ref), cache, tol,
                                          system.nd)
            case = {"problem": label, "tol": tol, "true_error": true, "estimate": r.error_estimate, "cost": r.cost,
                    "cheapest": best, "ratio": r.cost / best if best else np.inf, "mesh": (r.nt, r.ns, r.nq),
                    "checks": len(r.quadrature_checks), "warned": warned, "seconds": seconds}
            if unchecked:
                original = adaptive_nonlinear._rule_resolves
                adaptive_nonlinear._rule_resolves = lambda *args: True
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", rt.errors.AccuracyWarning)
                        u = rt.periodic(system, tol=tol)
                finally:
                    adaptive_nonlinear._rule_resolves = original
                case["unchecked_true_error"] = periodic_error(u, ref)
            cases.append(case)
            flag = ("  TRUE > TOL" if true > tol else "") + ("  COST > 2x" if case["ratio"] > 2 else "")
            extra = (f"  unchecked: true {case['unchecked_true_error']:.1e}"
                     f"{' > tol' if case['unchecked_true_error'] > tol else ''}" if unchecked else "")
            print(f"  {label:<24} tol {tol:.0e}  true {true:.1e}  est {r.error_estimate:.1e}  (NT, NS, NQ) {case['mesh']}"
                  f"  checks {case['checks']}{' (warned)' if warned else ''}  cost/cheapest {case['ratio']:.2f}{flag}{extra}",
                  flush=True)
    return cases


def summary(cases):
    ratios = np.array([c["ratio"] for c in cases])
    over = int(np.sum(ratios > 2))
    bad = sum(c["true_error"] > c["tol"] for c in cases)
    text = (f"{len(cases)} cases: true error > tol in {bad}; cost / cheapest median {np.median(ratios):.2f}, "
            f"worst {ratios.max():.2f}, {over} above 2; AccuracyWarning in {sum(c['warned'] for c in cases)}")
    if cases and "unchecked_true_error" in cases[0]:
        text += f"; without the quadrature check true error > tol in {sum(c['unchecked_true_error'] > c['tol'] for c in cases)}"
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 problems, tol 1e-4 and 1e-9")
    ap.add_argument("--unchecked", action="store_true", help="also run without the quadrature check")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cases = run(limit=2, tols=(1e-4, 1e-9), unchecked=args.unchecked) if args.quick else run(unchecked=args.unchecked)
    print(summary(cases))
    print(f"[{time.perf_counter() - t0:.0f} s]", file=sys.stderr)
    return 0 if all(c["true_error"] <= c["tol"] for c in cases) else 1


if __name__ == "__main__":
    sys.exit(main())
