"""The measurements behind the accuracy checks of fixed meshes (their docstrings quote these numbers).

1. ``rotortfe.periodic.check_data_resolution``: for 7 systems and 17 meshes, the error of the
   periodic response, max|q_h - q| / max|q| over the period (reference: the same system on (64, 16)),
   split by whether pi k / NT is above DATA_RESOLUTION (NS - 1), k the data's highest harmonic.
2. ``rotortfe.floquet.DAMPED_RESOLUTION``: the computed exponent of the fast-decaying mode of
   M = I, C = diag(0.1, 300), K = I (exact -300, multiplier below roundoff) against h |Re lambda| / NS.
3. What the checks cost on a system's first solve (they are kept with the system): the data harmonics
   (periodic) and the eigenvalue bound (floquet, march) of Eq. 49, medians of repeated calls.
4. With ``--nonlinear``, ``rotortfe.nonlinear.RESOLUTION_WARN``: for 9 NonlinearSystems (the flap-lag
   blade at six (mu, nu_zeta), trimmed; two Duffing oscillators; a pendulum) and 42 meshes each (NT 1 ...
   8, NS 2 ... 10), the true error max|q_h - q| / max|q| over 400 azimuths (reference: the same system on
   (32, 14)) against :func:`rotortfe.nonlinear.resolution_estimate`.  Each solve starts from the
   reference (the default start does not converge on some of the coarsest meshes), and meshes whose
   Newton iteration fails are skipped.  Also the estimate's cost against the solve's, and the same
   check of nonlinear marches (two systems, 1 and 10 revolutions, 7 meshes, against solve_ivp), and of
   six held-out systems made after the thresholds were chosen (failing only for a solution more than
   10 % off without a warning: the near-resonance part warns, as for a LinearSystem, where the
   response is that sensitive, which a quadratic damping's is while its error is still small).

    python benchmarks/mesh_checks.py               # 1-3 (about 2 s)
    python benchmarks/mesh_checks.py --quick       # 2 systems, 6 meshes; the damped table for NS = 8
    python benchmarks/mesh_checks.py --nonlinear   # 4 only (about 15 s); with --quick 3 systems

Returns 1 when a case contradicts the threshold it backs (an error above 0.2 below the data
threshold away from resonance; a spurious decaying exponent below DAMPED_RESOLUTION; a nonlinear
solution more than 10 % off estimated below RESOLUTION_WARN, or one within RESOLUTION_WARN / 3
estimated above it).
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


def nonlinear_systems(quick):
    from rotortfe.models.trim import trim

    N = rt.NonlinearSystem
    cases = [(0.3, 1.4)] if quick else [(mu, nu) for mu in (0.1, 0.3, 0.4) for nu in (0.7, 1.4)]
    out = {f"flap-lag mu {mu:g} nu_zeta {nu:g}": trim(mu, nu_zeta=nu).system for mu, nu in cases}
    out["Duffing"] = N(np.eye(1), lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.4 * np.cos(p)[:, None])
    if not quick:
        out["stiff Duffing"] = N(np.eye(1), lambda q, v, p: 0.05 * v + 9 * q + 2 * q**3 - np.cos(p)[:, None])
    out["pendulum"] = N(np.eye(1), lambda q, v, p: 0.2 * v + np.sin(q) - 0.5 * np.cos(p)[:, None])
    return out


def held_out_systems():
    """Six NonlinearSystems made after RESOLUTION_WARN and RESONANCE_BAND were chosen (other periods, a
    self-excited oscillator, 2 DOFs, parametric excitation, a nearly non-smooth damping)."""
    N = rt.NonlinearSystem

    def two_dof(q, v, p):
        out = np.empty_like(q)
        out[:, 0] = 0.1 * v[:, 0] + 2 * q[:, 0] - 0.5 * q[:, 1] + 0.3 * q[:, 0] ** 3 - np.cos(p)
        out[:, 1] = 0.05 * v[:, 1] + 5 * q[:, 1] - 0.5 * q[:, 0] + 0.2 * np.sin(2 * p)
        return out

    return {
        "forced van der Pol": N(np.eye(1), lambda q, v, p: -0.5 * (1 - q**2) * v + q - 2.0 * np.cos(1.3 * p)[:, None],
                                period=2 * np.pi / 1.3),
        "softening Duffing": N(np.eye(1), lambda q, v, p: 0.15 * v + q - 0.1 * q**3 - 0.3 * np.cos(0.8 * p)[:, None],
                               period=2 * np.pi / 0.8),
        "2-DOF coupled": N(np.eye(2), two_dof),
        "parametric pendulum": N(np.eye(1), lambda q, v, p: 0.1 * v + (1 + 0.3 * np.cos(2 * p))[:, None] * np.sin(q)
                                 - 0.4 * np.sin(p)[:, None]),
        "quadratic damping": N(np.eye(1), lambda q, v, p: 0.05 * v * np.sqrt(v**2 + 1e-4) + 4 * q - np.cos(p)[:, None]),
        "T = 1 Duffing": N(np.eye(1), lambda q, v, p: 2 * v + 40 * q + 20 * q**3 - 30 * np.cos(2 * np.pi * p)[:, None],
                           period=1.0),
    }


def _periodic_cases(systems, meshes, ref_mesh, warned):
    """Every system on every mesh, from the reference (``ref_mesh``) as the start: rows (name, NT, NS, true
    error over 400 azimuths, local estimate, warned), the meshes whose Newton iteration failed, and the
    seconds of the solves and of their checks."""
    from rotortfe.nonlinear import periodic_nonlinear, resolution_estimate

    rows, failed, solve_time, check_time = [], 0, 0.0, 0.0
    for name, s in systems.items():
        ref = periodic_nonlinear(s, *ref_mesh)
        grid = np.linspace(0.0, s.period, 400, endpoint=False)
        q_ref = ref.q(grid)
        for nt, ns in meshes:
            try:
                t0 = timeit.default_timer()
                r = periodic_nonlinear(s, nt, ns, x0=ref)
                t1 = timeit.default_timer()
            except rt.errors.NumericalError:
                failed += 1
                continue
            warning = warned(s, r)
            check_time += timeit.default_timer() - t1
            solve_time += t1 - t0
            error = float(np.abs(r.q(grid) - q_ref).max() / np.abs(q_ref).max())
            rows.append((name, nt, ns, error, resolution_estimate(s, r), warning))
    return rows, failed, solve_time, check_time


def held_out_study(warned):
    """The check on held_out_systems: NT 1 ... 12, NS 3 ... 10, against (48, 14), from the reference."""
    meshes = [(nt, ns) for nt in (1, 2, 3, 4, 6, 8, 12) for ns in (3, 4, 5, 6, 8, 10)]
    rows, _, _, _ = _periodic_cases(held_out_systems(), meshes, (48, 14), warned)
    groups = [(label, [r for r in rows if lo < r[3] <= hi]) for label, lo, hi in
              (("more than 10 % off", 0.1, np.inf), ("3 ... 10 % off", 0.03, 0.1), ("within 3.3e-3", -1.0, 1e-2 / 3))]
    print(f"held-out nonlinear systems ({len(rows)} solves of 6 systems made after the thresholds): "
          + "; ".join(f"{label} {len(g)}, {sum(r[5] for r in g)} warned" for label, g in groups))
    for name, nt, ns, error, _, warning in rows:
        if (error > 0.03 and not warning) or (error <= 1e-2 / 3 and warning):
            print(f"    {'warned' if warning else 'not warned'}: {name} on ({nt}, {ns}), error {error:.2e}")
    return any(r[3] > 0.1 and not r[5] for r in rows)


def nonlinear_study(quick):
    from rotortfe.nonlinear import RESOLUTION_WARN, check_resolution, periodic_nonlinear

    def warned(s, r):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", rt.errors.AccuracyWarning)
            check_resolution(s, r)
        return bool(caught)

    meshes = [(nt, ns) for nt in (1, 2, 3, 4, 6, 8) for ns in (2, 3, 4, 5, 6, 8, 10)]
    if quick:
        meshes = meshes[::3]
    systems = nonlinear_systems(quick)
    cases, failed, solve_time, estimate_time = _periodic_cases(systems, meshes, (32, 14), warned)
    print(f"nonlinear periodic solutions, error max|q_h - q| / max|q| and check_resolution ({len(cases)} solves, "
          f"{failed} meshes whose Newton iteration failed skipped), RESOLUTION_WARN = {RESOLUTION_WARN:g}:")
    for label, lo, hi in (("more than 10 % off", 0.1, np.inf), ("3 ... 10 % off", 0.03, 0.1),
                          ("1e-2 ... 3e-2 off", 1e-2, 0.03), ("within 1e-2", -1.0, 1e-2)):
        group = [c for c in cases if lo < c[3] <= hi]
        print(f"  {label:<20} {len(group):3d} solves, {sum(c[5] for c in group):3d} warned")
    missed = [c for c in cases if c[3] > 0.1 and not c[5]]
    false = [c for c in cases if c[3] <= RESOLUTION_WARN / 3 and c[5]]
    print(f"  more than 10 % off and not warned: {len(missed)}; within {RESOLUTION_WARN / 3:.1e} and warned: "
          f"{len(false)}")
    for name, nt, ns, error, estimate, warning in sorted(cases, key=lambda c: -c[3]):
        if (error > 0.03 and not warning) or (error <= RESOLUTION_WARN / 3 and warning):
            print(f"    {'warned' if warning else 'not warned'}: {name} on ({nt}, {ns}), error {error:.2e}, "
                  f"local estimate {estimate:.2e}")
    ratio = np.array([c[4] / c[3] for c in cases if c[3] > 1e-12])
    print(f"  local estimate / error: median {np.median(ratio):.2f}, 5-95 % {np.percentile(ratio, 5):.2f} ... "
          f"{np.percentile(ratio, 95):.2f}")
    print(f"  cost: the checks took {100 * estimate_time / solve_time:.0f} % of the solves' time (from the "
          "reference as the start)")
    bad = bool(missed or false) | march_study(warned)
    if not quick:
        bad |= held_out_study(warned)
    for name in ("flap-lag mu 0.3 nu_zeta 1.4", "Duffing"):  # (in the quick set too)
        s = systems[name]
        for nt, ns in ((8, 8), (16, 8), (64, 12)):
            r = periodic_nonlinear(s, nt, ns)
            solve = np.median(timeit.repeat(lambda: periodic_nonlinear(s, nt, ns), number=1, repeat=5))
            check = np.median(timeit.repeat(lambda: warned(s, r), number=1, repeat=5))
            print(f"  cost of the check, {name} on ({nt}, {ns}) from the default start: {1e3 * check:.1f} ms, "
                  f"{100 * check / solve:.0f} % of the solve's {1e3 * solve:.1f} ms")
    return bad


def march_study(warned):
    """The march's check: a Duffing oscillator and a pendulum marched 1 and 10 revolutions from a start off
    their periodic orbit, against solve_ivp (DOP853, rtol 1e-12)."""
    from scipy.integrate import solve_ivp

    from rotortfe.nonlinear import march_nonlinear, resolution_estimate

    cases = {"Duffing": (lambda q, v: 0.1 * v + q + 0.5 * q**3, 0.4, 0.5),
             "pendulum": (lambda q, v: 0.2 * v + np.sin(q), 0.5, 1.0)}
    rows = []
    for name, (restoring, force, q0) in cases.items():
        s = rt.NonlinearSystem(np.eye(1), lambda q, v, p, f=restoring, a=force: f(q, v) - a * np.cos(p)[:, None])
        for revolutions in (1, 10):
            span = 2 * np.pi * revolutions
            ref = solve_ivp(lambda t, y, f=restoring, a=force: [y[1], a * np.cos(t) - f(y[0], y[1])], (0.0, span),
                            [q0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
            psi = np.linspace(0.0, span, 500)
            q_ref = ref.sol(psi)[0]
            for nt, ns in ((1, 3), (1, 5), (2, 4), (2, 6), (4, 4), (4, 6), (8, 8)):
                r = march_nonlinear(s, [q0], [0.0], nt, ns, revolutions=revolutions)
                error = float(np.abs(r.q_at(psi)[:, 0] - q_ref).max() / np.abs(q_ref).max())
                rows.append((name, revolutions, nt, ns, error, resolution_estimate(s, r), warned(s, r)))
    ratio = np.array([row[5] / row[4] for row in rows])
    within = np.array([row[5] / row[4] for row in rows if row[4] <= 1e-2])
    missed = [row for row in rows if row[4] > 0.1 and not row[6]]
    false = [row for row in rows if row[4] <= 1e-2 / 3 and row[6]]
    s = rt.NonlinearSystem(np.eye(1), lambda q, v, p: cases["Duffing"][0](q, v) - 0.4 * np.cos(p)[:, None])
    r = march_nonlinear(s, [0.5], [0.0], 8, 8, revolutions=10)
    march = np.median(timeit.repeat(lambda: march_nonlinear(s, [0.5], [0.0], 8, 8, revolutions=10), number=1, repeat=3))
    check = np.median(timeit.repeat(lambda: warned(s, r), number=1, repeat=5))
    print(f"  cost of the march's check, Duffing on (8, 8), 10 revolutions: {1e3 * check:.1f} ms, "
          f"{100 * check / march:.1f} % of the march's {1e3 * march:.0f} ms")
    print(f"nonlinear marches ({len(rows)}: 2 systems x 1 and 10 revolutions x 7 meshes (1, 3) ... (8, 8)): estimate / "
          f"error {ratio.min():.3g} ... {ratio.max():.3g}, {within.min():.2f} ... {within.max():.2f} on the "
          f"{within.size} within 1e-2; {sum(row[4] > 0.1 for row in rows)} more than 10 % off, {len(missed)} of them "
          f"not warned; within 3.3e-03 and warned: {len(false)}")
    return bool(missed or false)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 systems, 6 meshes; the damped table for NS = 8")
    ap.add_argument("--nonlinear", action="store_true", help="the nonlinear resolution check only (item 4)")
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rt.errors.AccuracyWarning)  # (the coarse meshes are the point)
        if args.nonlinear:
            return 1 if nonlinear_study(args.quick) else 0
        bad = data_study(args.quick) | damped_study(args.quick)
    first_solve_cost()
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
