"""Newton's iteration from the paper's linearized guess on forced oscillators no test was tuned on.

Four oscillators (hardening Duffing, pendulum, van der Pol, softening spring) at five forcing
amplitudes each, on the meshes (8, 12) and (16, 10): 40 periodic solves by
``rotortfe.periodic(system, nt, ns)`` from its default start, each checked against
``rotortfe.reference_nonlinear.periodic_shooting`` started from the TFE solution.  Prints
how many converge and how many disagree with shooting (max |q_TFE - q_shooting| above 1e-6
relative).  This backs the count in the docstring of ``rotortfe.nonlinear._newton``.

    python benchmarks/nonlinear_starts.py            # all 40 (about 10 s)
    python benchmarks/nonlinear_starts.py --quick    # the first 8
"""

import argparse
import sys

import numpy as np

import rotortfe as rt
from rotortfe import reference_nonlinear as rn

MESHES = ((8, 12), (16, 10))
AMPLITUDES = (0.5, 1.0, 2.0, 4.0, 8.0)


def problems():
    """(label, NonlinearSystem) of the study, in a fixed order."""
    out = []
    for F in AMPLITUDES:
        out.append((f"duffing F={F}", rt.NonlinearSystem(
            1.0, lambda q, qd, p, F=F: 0.1 * qd + q + 0.5 * q**3 - F * np.cos(1.2 * p)[:, None], period=2 * np.pi / 1.2)))
        out.append((f"pendulum F={F}", rt.NonlinearSystem(
            1.0, lambda q, qd, p, F=F: 0.3 * qd + np.sin(q) - F * np.cos(0.8 * p)[:, None], period=2 * np.pi / 0.8)))
        out.append((f"van der Pol F={F}", rt.NonlinearSystem(
            1.0, lambda q, qd, p, F=F: -0.5 * (1 - q**2) * qd + q - F * np.cos(1.5 * p)[:, None], period=2 * np.pi / 1.5)))
        out.append((f"softening F={F}", rt.NonlinearSystem(
            1.0, lambda q, qd, p, F=F: 0.2 * qd + q - 0.1 * q**3 - 0.3 * F * np.cos(0.9 * p)[:, None], period=2 * np.pi / 0.9)))
    return out


def run(limit=None, verbose=False):
    """(converged, disagreeing, total) over the study (the first ``limit`` solves if given)."""
    cases = [(label, s, mesh) for label, s in problems() for mesh in MESHES][:limit]
    converged = disagree = 0
    for label, s, (nt, ns) in cases:
        try:
            r = rt.periodic(s, nt, ns)
        except rt.errors.RotorTFEError as exc:
            if verbose:
                print(f"  {label:<22} ({nt}, {ns}) {type(exc).__name__}: {str(exc)[:80]}")
            continue
        converged += 1
        ref = rn.periodic_shooting(s, guess=np.concatenate([r.q0, r.qdot0]))
        psi = np.linspace(0.0, s.period, 50)
        err = np.abs(r.q(psi) - ref.q(psi)).max() / max(1.0, np.abs(ref.q(psi)).max())
        disagree += not err < 1e-6
        if verbose:
            print(f"  {label:<22} ({nt}, {ns}) Newton iterations {r.iterations:3d}  vs shooting {err:.1e}")
    return converged, disagree, len(cases)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the first 8 solves")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    converged, disagree, total = run(8 if args.quick else None, args.verbose)
    print(f"converged {converged} of {total}; disagree with shooting (> 1e-6): {disagree}")
    return 0 if converged == total and disagree == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
