"""Newton's iteration from the paper's linearized guess on forced oscillators no test was tuned on.

Four oscillators (hardening Duffing, pendulum, van der Pol, softening spring) at five forcing
amplitudes each, on the meshes (8, 12) and (16, 10): 40 periodic solves by
``rotortfe.periodic(system, nt, ns)`` from its default start, each checked against
``rotortfe.reference_nonlinear.periodic_shooting`` started from the TFE solution.  Prints
how many converge and how many disagree with shooting (max |q_TFE - q_shooting| above 1e-6
relative).  This backs the count in the docstring of ``rotortfe.nonlinear._newton``.

A second line does the same for a fifth oscillator, added with the continuation start of
``rotortfe.nonlinear._continued`` (and one of its cases, F = 2, was used while writing it):
a hardening Duffing oscillator with negative damping forced at its linear resonance,
q'' - 0.1 q' + q + 0.5 q^3 = F cos psi, whose periodic orbits are unstable, so no march
settles onto them.  Before the continuation 4 of its 10 solves converged (the others stalled:
"the Jacobian is singular or wrong there"); it prints the start each solve converged from.

    python benchmarks/nonlinear_starts.py            # all 40 + 10 (about 30 s)
    python benchmarks/nonlinear_starts.py --quick    # the first 8 + 4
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


def unstable_orbits():
    """(label, NonlinearSystem): the anti-damped Duffing oscillator of the second line, in a fixed order."""
    return [(f"anti-damped F={F}", rt.NonlinearSystem(
        1.0, lambda q, qd, p, F=F: -0.1 * qd + q + 0.5 * q**3 - F * np.cos(p)[:, None])) for F in AMPLITUDES]


def run(limit=None, verbose=False, study=problems, starts=None):
    """(converged, disagreeing, total) over the study (the first ``limit`` solves if given).

    ``starts``: optional dict, counts of the results' ``start`` (where each iteration began).
    """
    cases = [(label, s, mesh) for label, s in study() for mesh in MESHES][:limit]
    converged = disagree = 0
    for label, s, (nt, ns) in cases:
        try:
            r = rt.periodic(s, nt, ns)
        except rt.errors.RotorTFEError as exc:
            if verbose:
                print(f"  {label:<22} ({nt}, {ns}) {type(exc).__name__}: {str(exc)[:80]}")
            continue
        converged += 1
        if starts is not None:
            starts[r.start] = starts.get(r.start, 0) + 1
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
    starts = {}
    converged2, disagree2, total2 = run(4 if args.quick else None, args.verbose, unstable_orbits, starts)
    print(f"unstable orbits: converged {converged2} of {total2}; disagree with shooting (> 1e-6): {disagree2}; "
          f"starts {dict(sorted(starts.items()))}")
    ok = converged == total and disagree == 0 and converged2 == total2 and disagree2 == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
