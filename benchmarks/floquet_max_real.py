"""floquet(tol=..., bound='max_real'): true error of the stability margin, the numbers of ``rotortfe.adaptive``.

For every problem and tol = 1e-4 ... 1e-11 it runs ``floquet(system, tol=tol, bound='max_real')`` and
measures |max Re eta_h - max Re eta| (with ``--bound all``: max_k |eta_h,k - eta_k|, what that bound
bounds) against solve_ivp DOP853 (rtol 1e-13); it prints the cases above
tol, the refusals, the worst true error / tol and the total unknowns of all trials.

    python benchmarks/floquet_max_real.py                 # the six sets of error_control.py (about 3 minutes)
    python benchmarks/floquet_max_real.py --seeds 300:340 # fresh "broad" systems (broad_system(seed))
    python benchmarks/floquet_max_real.py --bound all     # the same measure with the default bound

Exit status 1 if a returned case is above tol.
"""

import argparse
import sys
import time
import warnings

import numpy as np

import rotortfe as rt
from rotortfe.reference import exponent_error, transition_matrix_ivp

import error_control as ec


def problems(args):
    if args.seeds:
        lo, hi = map(int, args.seeds.split(":"))
        return [ec.broad_system(k) for k in range(lo, hi)]
    return [p for name in ec.SETS + ec.OTHER_SETS for p in ec.problem_set(name)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", help="lo:hi, broad_system seeds instead of the six sets")
    ap.add_argument("--bound", default="max_real", choices=rt.adaptive.FLOQUET_BOUNDS)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    n = refused = 0
    ratios, cost, above = [], 0, []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rt.errors.AccuracyWarning)
        for label, system in problems(args):
            eta = np.log(np.linalg.eigvals(transition_matrix_ivp(system)).astype(complex)) / system.period
            for tol in ec.TOLS:
                n += 1
                try:
                    r = rt.floquet(system, tol=tol, bound=args.bound)
                except rt.errors.RotorTFEError:
                    refused += 1
                    continue
                err = abs(r.max_real - eta.real.max()) if args.bound == "max_real" else exponent_error(r.exponents, eta)
                ratios.append(err / tol)
                cost += r.cost
                if err > tol:
                    above.append(f"  above tol: {label}, tol {tol:.0e}: {err:.2e}, trials {[t[:2] for t in r.trials]}")
    print("\n".join(above))
    print(f"bound={args.bound}: {n} cases, {refused} refused, {len(above)} of {len(ratios)} returned above tol, "
          f"true / tol median {np.median(ratios):.1e} worst {np.max(ratios):.2f}, {cost} unknowns in all trials")
    print(f"[{time.perf_counter() - t0:.0f} s]", file=sys.stderr)
    return 1 if above else 0


if __name__ == "__main__":
    sys.exit(main())
