"""The measurements behind the accuracy checks of fixed meshes (their docstrings quote these numbers).

1. ``rotortfe.periodic.check_data_resolution``: for 7 systems and 17 meshes, the error of the
   periodic response, max|q_h - q| / max|q| over the period (reference: the same system on (64, 16)),
   split by whether pi k / NT is above DATA_RESOLUTION (NS - 1), k the data's highest harmonic.
2. ``rotortfe.floquet.DAMPED_RESOLUTION``: the computed exponent of the fast-decaying mode of
   M = I, C = diag(0.1, 300), K = I (exact -300, multiplier below roundoff) against h |Re lambda| / NS.
3. What the checks cost on a system's first solve (they are kept with the system): the data harmonics
   (periodic) and the eigenvalue bound (floquet, march) of Eq. 49, medians of repeated calls.

    python benchmarks/mesh_checks.py           # both (about 2 s)
    python benchmarks/mesh_checks.py --quick   # 2 systems, 6 meshes; the damped table for NS = 8

Returns 1 when a case contradicts the threshold it backs (an error above 0.2 below the data
threshold away from resonance; a spurious decaying exponent below DAMPED_RESOLUTION).
"""

import argparse
import sys
import timeit
import warnings

import numpy as np

import rotortfe as rt
from rotortfe.adaptive import data_harmonics
from rotortfe.floquet import DAMPED_RESOLUTION, eigenvalue_bound
from rotortfe.periodic import DATA_RESOLUTION, DATA_WARN_LEVEL, _smooth_data_harmonics

L = rt.LinearSystem
MESHES = [(1, 2), (2, 2), (2, 4), (4, 2), (4, 4), (1, 6), (2, 6), (1, 8), (2, 8), (4, 8), (1, 12), (8, 4), (8, 2),
          (4, 6), (2, 12), (8, 8), (1, 16)]
RESONANT = "cos 5 psi at resonance, zeta 1e-4"


def systems(quick):
    out = {"Eq. 49": rt.models.flapping(), "cos 8 psi": L(1.0, 0.1, 1.0, lambda p: np.cos(8 * p)[:, None])}
    if not quick:
        out.update({
            "Eq. 49 mu 0.4 gamma 8": rt.models.flapping(mu=0.4, gamma=8.0),
            RESONANT: L(1.0, 0.001, 25.0, lambda p: np.cos(5 * p)[:, None]),
            "blade_chain(3)": rt.models.blade_chain(3),
            "K at 3 /rev": L(1.0, 0.3, lambda p: (2 + 0.5 * np.cos(3 * p)).reshape(-1, 1, 1),
                             lambda p: np.cos(p)[:, None]),
            "soft, cos 3 psi": L(1.0, 0.05, 0.5, lambda p: np.cos(3 * p)[:, None]),
        })
    return out


def data_study(quick):
    meshes = MESHES[::3] if quick else MESHES
    grid = np.linspace(0.0, 2 * np.pi, 400)
    groups = {"above": [], "below": [], "below, resonant": []}
    for name, s in systems(quick).items():
        k = data_harmonics(s, level=DATA_WARN_LEVEL, samples=64)
        ref = rt.periodic(s, 64, 16).q(grid)
        for nt, ns in meshes:
            error = float(np.abs(rt.periodic(s, nt, ns).q(grid) - ref).max() / np.abs(ref).max())
            above = np.pi * k / nt > DATA_RESOLUTION * (ns - 1)
            groups["above" if above else "below, resonant" if name == RESONANT else "below"].append(error)
    print(f"periodic error max|q_h - q| / max|q| ({len(meshes)} meshes each), by pi k / NT against "
          f"{DATA_RESOLUTION:g} (NS - 1):")
    for group, errors in groups.items():
        if errors:
            e = np.array(errors)
            print(f"  {group:<16} {e.size:3d} cases: {e.min():.1e} ... {e.max():.1e}, median {np.median(e):.1e}")
    return bool(groups["below"]) and max(groups["below"]) > 0.2


def damped_study(quick):
    s = L(np.eye(2), np.diag([0.1, 300.0]), np.eye(2))
    print("fast-decaying mode of M = I, C = diag(0.1, 300), K = I (exact exponent -300):")
    print("   NS   NT  h|Re lambda|/NS  exponent   state")
    bad = False
    for ns in ((8,) if quick else (4, 8, 16)):
        for nt in (4, 8, 16, 32, 64, 128):
            r = rt.floquet(s, nt, ns)
            ratio = 2 * np.pi / nt * 300 / ns
            lam = np.abs(r.multipliers).min()
            spurious = lam > 1e-15 * np.abs(r.transition_matrix).max()  # above roundoff: not the exact ~0
            print(f"  {ns:3d} {nt:4d}  {ratio:15.1f}  {np.sort(r.exponents.real)[0]:9.3f}   "
                  f"{'spurious' if spurious else 'roundoff level'}")
            bad |= spurious and ratio <= DAMPED_RESOLUTION
    return bad


def first_solve_cost():
    s = rt.models.flapping()
    for name, f in (("data harmonics (periodic)", lambda: _smooth_data_harmonics(s)),
                    ("eigenvalue bound (floquet, march)", lambda: eigenvalue_bound(s))):
        t = np.median([timeit.timeit(f, number=200) / 200 for _ in range(5)])
        print(f"first-solve cost of the {name}, Eq. 49: {t * 1e3:.3f} ms")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 systems, 6 meshes; the damped table for NS = 8")
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rt.errors.AccuracyWarning)  # (the coarse meshes are the point)
        bad = data_study(args.quick) | damped_study(args.quick)
    first_solve_cost()
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
