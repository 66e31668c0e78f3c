"""Error control of issue 5: true error and cost of ``periodic(tol=)`` / ``floquet(tol=)``.

For every problem of a set and tol = 1e-4, 1e-5, ..., 1e-11 this runs the
adaptive solve, measures its true error against the independent references
(Fourier collocation for the periodic response, solve_ivp DOP853 at rtol 1e-13
for the exponents), and compares its cost (total unknowns NS*ND*NT over all
trial solves) with the cheapest fixed (NT, NS), NT 1..64, NS 2..24, whose true
error meets tol.  It prints, per set and kind, the median and worst cost ratio,
the number of cases above 2x and the number of cases whose true error exceeds
tol.  This is the table of the ``rotortfe.adaptive`` docstring.

    python benchmarks/error_control.py                 # all five sets (about 2 minutes)
    python benchmarks/error_control.py --sets new -v   # one set, every case printed
    python benchmarks/error_control.py --quick         # smoke run: 3 problems, 2 tolerances

    python benchmarks/error_control.py --sets broad     # the broader family (about 1 minute)

The sets: "development", "fresh" and "hold-out" were used to tune the
estimators and the search; "final" was evaluated once per estimator; "new" was
made after both estimators were chosen.  "broad" (not in the default run) is a
wider family made on 2026-12-18, after everything else was fixed
(:func:`broad_system`: periods other than 2 pi, modes ringing up to 10 times a
period, damping ratios 0.01 to 0.5, coefficients with up to 4 harmonics and
forcing with up to 5); no parameter was changed after it.  There a search may
refuse a tol as below the roundoff floor of the exponents: such cases are
counted apart ("refused"), and only a returned result above tol is a failure
(exit status 1).
"""

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import rotortfe as rt
from rotortfe.adaptive import NS_RANGE
from rotortfe.models.synthetic import random_system
from rotortfe.reference import exponent_error, fourier_periodic, periodic_error, transition_matrix_ivp

TOLS = tuple(10.0**-k for k in range(4, 12))
GRID = sorted(((nt, ns) for nt in range(1, 65) for ns in range(NS_RANGE[0], NS_RANGE[1] + 1)),
              key=lambda c: (c[0] * c[1], c[1]))


def problem_set(name):
    """(label, LinearSystem) pairs of one set."""
    flap = rt.models.flapping
    chain = rt.models.blade_chain
    if name == "development":
        return ([(f"random {s}", random_system(s)) for s in (11, 12, 13, 14, 15, 16)]
                + [("Eq. 49", flap()), ("Eq. 49 mu=0.4 gamma=8", flap(mu=0.4, gamma=8.0)), ("chain nd=2", chain(nd=2))])
    if name == "fresh":
        return ([(f"random {s}", random_system(s)) for s in range(501, 509)]
                + [("Eq. 49 mu=0.3 gamma=3", flap(mu=0.3, gamma=3.0)), ("Eq. 49 mu=0.5 gamma=10", flap(mu=0.5, gamma=10.0)),
                   ("chain nd=3 mu=0.35", chain(nd=3, mu=0.35))])
    if name == "hold-out":
        return ([(f"random {s}", random_system(s)) for s in range(9001, 9021)]
                + [(f"Eq. 49 mu={m} gamma={g}", flap(mu=m, gamma=g)) for m, g in ((0.1, 4.0), (0.25, 6.0), (0.45, 12.0), (0.6, 2.0))]
                + [("chain nd=4 mu=0.25", chain(nd=4, mu=0.25)), ("chain nd=5 mu=0.15 c=0.3", chain(nd=5, mu=0.15, coupling=0.3))])
    if name == "final":
        return ([(f"random {s}", random_system(s)) for s in range(9101, 9131)]
                + [(f"Eq. 49 mu={m} gamma={g}", flap(mu=m, gamma=g)) for m, g in ((0.15, 7.0), (0.35, 4.5), (0.55, 9.0))]
                + [("chain nd=3 mu=0.1 c=0.1", chain(nd=3, mu=0.1, coupling=0.1))])
    if name == "new":
        return ([(f"random {s}", random_system(s)) for s in range(9401, 9431)]
                + [(f"Eq. 49 mu={m} gamma={g}", flap(mu=m, gamma=g)) for m, g in ((0.05, 3.0), (0.2, 10.0), (0.4, 5.5), (0.5, 8.0))]
                + [("chain nd=2 mu=0.45", chain(nd=2, mu=0.45)), ("chain nd=4 mu=0.05 c=0.2", chain(nd=4, mu=0.05, coupling=0.2))])
    if name == "broad":
        return [broad_system(s) for s in BROAD_SEEDS]
    raise SystemExit(f"unknown set {name!r}")


SETS = ("development", "fresh", "hold-out", "final", "new")
#: sets run only when asked for (``--sets broad``)
OTHER_SETS = ("broad",)
#: the seeds of the "broad" set
BROAD_SEEDS = range(110, 140)


class _Harmonics:
    """const + sum_k cos(k 2 pi psi / T + phase_k) A_k: a coefficient of :func:`broad_system`."""

    def __init__(self, const, parts, period):
        self.const, self.parts, self.w = const, parts, 2 * np.pi / period

    def __call__(self, psi):
        psi = np.asarray(psi, dtype=float)
        out = np.broadcast_to(self.const, psi.shape + self.const.shape).copy()
        for k, phase, A in self.parts:
            out += np.cos(k * self.w * psi + phase)[(...,) + (None,) * A.ndim] * A
        return out


def broad_system(seed):
    """(label, LinearSystem) of the "broad" set: a random 1-4 DOF system of a wider family than random_system.

    T in {1, pi, 2 pi, 20}; undamped natural frequencies 10^U(-0.5, 1) cycles per period; one damping
    ratio 10^U(-2, -0.3) for every mode (M = I + 0.2 A A^T, modes mixed by a random rotation);
    stiffness and damping vary with 1 to 4 harmonics (k-th of amplitude 0.15 / k of the largest
    constant entry scale), forcing with 1 to 5 (amplitude 0.7^k).  Parametric resonance can make a
    system unstable; the periodic response is defined all the same.
    """
    rng = np.random.default_rng(seed)
    nd = int(rng.integers(1, 5))
    T = float(rng.choice([2 * np.pi, np.pi, 1.0, 20.0]))
    cycles = 10 ** rng.uniform(-0.5, 1.0, nd)
    omega = 2 * np.pi * cycles / T
    Q, _ = np.linalg.qr(rng.standard_normal((nd, nd)))
    a = rng.standard_normal((nd, nd))
    M = np.eye(nd) + 0.2 * a @ a.T
    L = np.linalg.cholesky(M)
    K0 = L @ Q @ np.diag(omega**2) @ Q.T @ L.T
    zeta = 10 ** rng.uniform(-2, -0.3)
    C0 = L @ Q @ np.diag(2 * zeta * omega) @ Q.T @ L.T
    harmonics = int(rng.integers(1, 5))
    k_parts = [(k, rng.uniform(0, 2 * np.pi), 0.15 * np.max(omega**2) * rng.standard_normal((nd, nd)) / k)
               for k in range(1, harmonics + 1)]
    c_parts = [(k, rng.uniform(0, 2 * np.pi), 0.15 * np.max(2 * zeta * omega) * rng.standard_normal((nd, nd)) / k)
               for k in range(1, harmonics + 1)]
    forcing = int(rng.integers(1, 6))
    f_parts = [(k, rng.uniform(0, 2 * np.pi), rng.standard_normal(nd) * 0.7**k) for k in range(1, forcing + 1)]
    system = rt.LinearSystem(M, _Harmonics(C0, c_parts, T), _Harmonics(K0, k_parts, T),
                             _Harmonics(rng.standard_normal(nd), f_parts, T), period=T)
    label = f"broad {seed} nd={nd} T={T:.3g} cyc={cycles.max():.2g} zeta={zeta:.2g}"
    return label, system


def periodic_reference(system):
    """fourier_periodic at its default tol 1e-14, else 1e-13 (some "broad" systems settle at 1.3e-14)."""
    try:
        return fourier_periodic(system)
    except rt.errors.ConvergenceError:
        return fourier_periodic(system, tol=1e-13)


def cheapest(error, cache, tol, nd):
    """Unknowns of the cheapest fixed (NT, NS) of GRID whose true error meets tol (None if none)."""
    for nt, ns in GRID:
        if (nt, ns) not in cache:
            try:
                with warnings.catch_warnings():  # the scan starts from meshes that are known to be too coarse
                    warnings.simplefilter("ignore", rt.errors.AccuracyWarning)
                    cache[(nt, ns)] = error(nt, ns)
            except rt.errors.RotorTFEError:
                cache[(nt, ns)] = np.inf
        if cache[(nt, ns)] <= tol:
            return nt * ns * nd
    return None


def run_set(name, tols, limit=None, verbose=False):
    cases = []
    for label, system in problem_set(name)[:limit]:
        ref = periodic_reference(system)
        Phi = transition_matrix_ivp(system)
        eta = np.log(np.linalg.eigvals(Phi).astype(complex)) / system.period
        caches = {"periodic": {}, "floquet": {}}
        errors = {
            "periodic": lambda r: periodic_error(r, ref),
            "floquet": lambda r: exponent_error(r.exponents, eta),
        }
        fixed = {
            "periodic": lambda nt, ns: periodic_error(rt.periodic(system, nt, ns), ref),
            "floquet": lambda nt, ns: exponent_error(rt.floquet(system, nt, ns).exponents, eta),
        }
        for tol in tols:
            for kind in ("periodic", "floquet"):
                solve = rt.periodic if kind == "periodic" else rt.floquet
                try:
                    r = solve(system, tol=tol)
                    true, cost, trials = errors[kind](r), r.cost, [t[:2] for t in r.trials]
                    refused = False
                except rt.errors.RotorTFEError as exc:
                    true, cost, trials = np.inf, np.inf, f"{type(exc).__name__}: {exc}"[:100]
                    refused = True
                best = cheapest(fixed[kind], caches[kind], tol, system.nd)
                ratio = cost / best if best else np.inf
                case = {"set": name, "problem": label, "kind": kind, "tol": tol, "true_error": true,
                        "cost": cost, "cheapest": best, "ratio": ratio, "trials": trials, "refused": refused}
                cases.append(case)
                if verbose or true > tol or ratio > 2:
                    flag = ("  REFUSED" if refused else "  TRUE > TOL" if true > tol else "") + (
                        "  COST > 2x" if ratio > 2 else "")
                    print(f"  {label:<26} {kind:<8} tol {tol:.0e}  true {true:.1e}  cost/cheapest {ratio:.2f}  "
                          f"trials {trials}{flag}", flush=True)
    return cases


def summary(cases):
    """The table of the module docstring.

    median, worst and "> 2x" are over the cases with a fixed (NT, NS) of the grid meeting tol
    (every case of the default sets); "refused": a ConvergenceError (e.g. tol below the roundoff
    floor of the exponents), of which "(n fixed)" had such a fixed mesh (they count in "> 2x");
    "true > tol": returned results only.
    """
    lines = [f"{'set':<12} {'kind':<9} {'cases':>5} {'median':>7} {'worst':>7} {'> 2x':>5} {'true > tol':>10} "
             f"{'refused':>7}"]
    for name in dict.fromkeys(c["set"] for c in cases):
        for kind in ("periodic", "floquet"):
            sel = [c for c in cases if c["set"] == name and c["kind"] == kind]
            ratios = np.array([c["ratio"] for c in sel if c["cheapest"] is not None])
            over = int(np.sum(ratios > 2))
            bad = sum(c["true_error"] > c["tol"] and not c.get("refused", False) for c in sel)
            refused = [c for c in sel if c.get("refused", False)]
            fixed = sum(c["cheapest"] is not None for c in refused)
            lines.append(f"{name:<12} {kind:<9} {len(sel):>5} {np.median(ratios):>7.2f} {np.max(ratios):>7.2f} "
                         f"{over:>5} {bad:>10} {len(refused):>7}" + (f" ({fixed} fixed)" if refused else ""))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", default=",".join(SETS),
                    help=f"comma-separated, from {', '.join(SETS + OTHER_SETS)} (default: {', '.join(SETS)})")
    ap.add_argument("--quick", action="store_true", help="3 problems of the development set, tol 1e-4 and 1e-8")
    ap.add_argument("--json", help="write every case to this file")
    ap.add_argument("-v", "--verbose", action="store_true", help="print every case (default: only > 2x or true > tol)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.quick:
        cases = run_set("development", (1e-4, 1e-8), limit=3, verbose=args.verbose)
    else:
        cases = []
        for name in args.sets.split(","):
            print(f"[{name}]", flush=True)
            cases += run_set(name, TOLS, verbose=args.verbose)
    print(summary(cases))
    print(f"[{time.perf_counter() - t0:.0f} s]", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(cases, indent=1, default=float))
    return 0 if all(c["true_error"] <= c["tol"] or c["refused"] for c in cases) else 1


if __name__ == "__main__":
    sys.exit(main())
