"""Error control (rotortfe.adaptive): true error <= tol on problems generated here.

The problems are fresh random stable periodic systems (seeds never used while
developing the estimator); the "true" error is measured against the
independent references of rotortfe.reference.
"""

import warnings

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.adaptive import NS_RANGE, AdaptiveFloquetResult, AdaptivePeriodicResult
from rotortfe.errors import InputError, InputTypeError
from rotortfe.models.synthetic import random_system
from rotortfe.reference import fourier_periodic, transition_matrix_ivp

# random systems (seeds) and the paper's models at parameters not used while developing
SEEDS = (*range(8101, 8111), "flapping-0.3-6", "blade_chain-2-0.3")
TOLS = (1e-4, 1e-7, 1e-9, 1e-11)
# the grid the cost is compared against: every fixed (NT, NS) a user could pick, cheapest first
GRID = sorted(
    ((nt, ns) for nt in range(1, 65) for ns in range(NS_RANGE[0], NS_RANGE[1] + 1)), key=lambda c: c[0] * c[1]
)
COST_FACTOR = 2.0  # issue 5
# measured cost / cheapest of the cases that miss the 2x target (the search is not
# guaranteed to: see "Measured cost" in rotortfe.adaptive); strict, so a change shows
OVER_BUDGET = {}


def case(seed, tol, kind):
    ratio = OVER_BUDGET.get((kind, seed, tol))
    if ratio is None:
        return pytest.param(seed, tol)
    return pytest.param(seed, tol, marks=pytest.mark.xfail(strict=True, reason=f"cost ratio {ratio}"))


def periodic_error(result, ref):
    return rt.reference.periodic_error(result, ref)


def exponent_error(result, eta):
    return rt.reference.exponent_error(result.exponents, eta)


PROBLEMS = {}


def make_system(key):
    if isinstance(key, int):
        return random_system(key)
    if key.startswith("flapping"):
        _, mu, gamma = key.split("-")
        return rt.models.flapping(mu=float(mu), gamma=float(gamma))
    _, nd, mu = key.split("-")
    return rt.models.blade_chain(nd=int(nd), mu=float(mu))


def problem(seed):
    if seed not in PROBLEMS:
        system = make_system(seed)
        Phi = transition_matrix_ivp(system)
        eta = np.sort_complex(np.log(np.linalg.eigvals(Phi).astype(complex)) / system.period)
        PROBLEMS[seed] = (system, fourier_periodic(system), eta, {}, {})
    return PROBLEMS[seed]


def cheapest(error, cache, tol, nd):
    """Unknowns of the cheapest fixed (NT, NS) of GRID whose true error meets tol."""
    for nt, ns in GRID:
        if (nt, ns) not in cache:
            with warnings.catch_warnings():  # the scan starts from meshes that are known to be too coarse
                warnings.simplefilter("ignore", rt.errors.AccuracyWarning)
                cache[(nt, ns)] = error(nt, ns)
        if cache[(nt, ns)] <= tol:
            return nt * ns * nd
    return None


@pytest.mark.parametrize(("seed", "tol"), [case(s, t, "periodic") for s in SEEDS for t in TOLS])
def test_periodic_meets_tol(seed, tol):
    system, ref, _, cache, _ = problem(seed)
    r = rt.periodic(system, tol=tol)
    assert isinstance(r, AdaptivePeriodicResult) and isinstance(r, rt.PeriodicResult)
    true = periodic_error(r, ref)
    assert true <= tol, (true, r.error_estimate, r.trials)
    # the estimate is an estimate, not a wild bound; it ignores roundoff (~1e-12 at NS > 20)
    assert true <= max(r.error_estimate, 1e-12) * 10
    assert r.cost == sum(nt * ns * system.nd for nt, ns, _ in r.trials)
    assert (r.nt, r.ns) == r.trials[-1][:2]
    best = cheapest(lambda nt, ns: periodic_error(rt.periodic(system, nt, ns), ref), cache, tol, system.nd)
    assert best is not None and r.cost <= COST_FACTOR * best, (r.cost / best, r.trials)


@pytest.mark.parametrize(("seed", "tol"), [case(s, t, "floquet") for s in SEEDS for t in TOLS])
def test_floquet_meets_tol(seed, tol):
    system, _, eta, _, cache = problem(seed)
    r = rt.floquet(system, tol=tol)
    assert isinstance(r, AdaptiveFloquetResult) and isinstance(r, rt.FloquetResult)
    true = exponent_error(r, eta)
    assert true <= tol, (true, r.error_estimate, r.trials)
    best = cheapest(lambda nt, ns: exponent_error(rt.floquet(system, nt, ns), eta), cache, tol, system.nd)
    assert best is not None and r.cost <= COST_FACTOR * best, (r.cost / best, r.trials)


def test_estimate_tracks_refinement():
    system = random_system(7310)
    coarse = rt.periodic(system, tol=1e-5)
    fine = rt.periodic(system, tol=1e-10)
    assert fine.error_estimate < coarse.error_estimate
    assert fine.cost > coarse.cost


def test_arguments():
    system = random_system(7311)
    with pytest.raises(InputError, match="tol"):
        rt.periodic(system, tol=0.0)
    with pytest.raises(InputError, match="tol"):
        rt.floquet(system, tol=1e-15)
    with pytest.raises(InputError, match="either"):
        rt.periodic(system, 4, 6, tol=1e-6)
    with pytest.raises(InputTypeError, match="LinearSystem"):
        rt.adaptive.periodic_adaptive("not a system", 1e-6)


@pytest.mark.filterwarnings("ignore::rotortfe.errors.AccuracyWarning")  # the trials' own, expected here
@pytest.mark.parametrize("c, tol", [(5.0, 1e-10), (6.0, 1e-6), (8.0, 1e-8)])
def test_floquet_refuses_a_tol_below_the_roundoff_of_widely_spread_multipliers(c, tol):
    """q'' + c q' + q = 0: the decaying multiplier is 1e-13 .. 1e-19 of the other, so eig
    resolves it only to eps |Phi|; the exponent came out 3.7e-6 .. 1.25 off with an estimate of
    ~1e-13 before the floor counted that."""
    with pytest.raises(rt.errors.ConvergenceError, match="span too many orders"):
        rt.floquet(rt.LinearSystem(1.0, c, 1.0), tol=tol)


@pytest.mark.filterwarnings("ignore::rotortfe.errors.AccuracyWarning")  # the unresolved modes' own
@pytest.mark.parametrize("c, tol", [(5.0, 1e-10), (6.0, 1e-6), (8.0, 1e-8)])
def test_floquet_bound_max_real_meets_tol_where_every_exponent_cannot(c, tol):
    """The same systems: the stability margin alone is well conditioned, and bound='max_real'
    bounds it (measured 1.4e-16 ... 5.3e-16 off, estimates 8.7e-14 ... 1.7e-13)."""
    system = rt.LinearSystem(1.0, c, 1.0)
    with pytest.raises(rt.errors.ConvergenceError, match="bound='max_real' bounds the largest real part"):
        rt.floquet(system, tol=tol)
    r = rt.floquet(system, tol=tol, bound="max_real")
    assert isinstance(r, AdaptiveFloquetResult) and r.bound == "max_real"
    assert r.error_estimate <= tol
    assert abs(r.max_real - (-c / 2 + np.sqrt(c * c / 4 - 1))) <= tol


@pytest.mark.filterwarnings("ignore::rotortfe.errors.AccuracyWarning")
@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_floquet_bound_max_real_with_a_strongly_damped_dof(tol):
    # the overdamped DOF q'' + 300 q' + q has a mode exp(-299.997 psi): its multiplier underflows, its
    # exponent has no digit, and 'all' refuses any tol; its slow mode -1/300 (to 1e-7) holds the margin
    system = rt.LinearSystem(np.eye(2), np.diag([0.1, 300.0]), np.eye(2))
    with pytest.raises(rt.errors.ConvergenceError, match="roundoff"):
        rt.floquet(system, tol=tol)
    r = rt.floquet(system, tol=tol, bound="max_real")
    exact = (-300.0 + np.sqrt(300.0**2 - 4.0)) / 2.0  # measured 1.2e-15 off
    assert abs(r.max_real - exact) <= tol and r.error_estimate <= tol
    assert r.stable


@pytest.mark.parametrize("seed", [9401, 9408, 9421])
def test_floquet_bound_max_real_on_periodic_coefficients(seed):
    # random systems with periodic C and K (conjugate pairs: both members are candidates)
    system = random_system(seed)
    lam = np.linalg.eigvals(transition_matrix_ivp(system))
    exact = np.max(np.log(np.abs(lam))) / system.period
    for tol in (1e-5, 1e-9):
        r = rt.floquet(system, tol=tol, bound="max_real")
        assert abs(r.max_real - exact) <= tol, (tol, r.trials)
        assert r.bound == "max_real" and rt.floquet(system, tol=tol).bound == "all"


def test_margin_candidates():
    from rotortfe.adaptive import _margin_candidates

    eta = np.array([-0.1 + 1j, -0.1 - 1j, -0.3, -5.0, -np.inf])
    err = np.array([1e-6, 1e-6, 0.05, 1e3, np.inf])
    # -0.3 + 0.05 < -0.1 - 1e-6: out; -5 could reach ln(1 + 2 pi 1e3) / 2 pi - 5 = -3.6: out; -inf never
    assert _margin_candidates(eta, err, 2 * np.pi).tolist() == [True, True, False, False, False]
    err[2] = 0.5  # -0.3 + ln(1 + 2 pi 0.5) / 2 pi = -0.074 reaches above -0.1: in
    assert _margin_candidates(eta, err, 2 * np.pi).tolist() == [True, True, True, False, False]
    assert _margin_candidates(np.array([-np.inf, -np.inf]), np.zeros(2), 1.0).tolist() == [True, True]
    # an undetermined (NaN) error counts as unbounded: a candidate, and the bound of the top stays finite
    err[2] = np.nan
    assert _margin_candidates(eta, err, 2 * np.pi).tolist() == [True, True, True, False, False]
    err[:2] = np.nan  # (it selected nothing, and the estimate's max over the selection raised)
    assert _margin_candidates(eta, err, 2 * np.pi).tolist() == [True, True, True, True, False]


def test_floquet_bound_arguments():
    system = random_system(7311)
    with pytest.raises(InputError, match=r"`bound` must be one of 'all', 'max_real'; got 'max'"):
        rt.floquet(system, tol=1e-6, bound="max")
    with pytest.raises(InputTypeError, match="`bound` must be one of"):
        rt.floquet(system, tol=1e-6, bound=1)
    with pytest.raises(InputTypeError, match="only go with `tol`"):
        rt.floquet(system, 4, 8, bound="max_real")
    with pytest.raises(InputTypeError, match="bound"):
        rt.periodic(system, tol=1e-6, bound="max_real")  # (the periodic response has no exponents)


def test_floquet_meets_tol_with_moderately_spread_multipliers():
    c = 2.5  # multipliers 0.53 and 2.6e-5
    r = rt.floquet(rt.LinearSystem(1.0, c, 1.0), tol=1e-11)
    exact = np.array([-c / 2 + np.sqrt(c * c / 4 - 1), -c / 2 - np.sqrt(c * c / 4 - 1)])
    assert np.abs(r.exponents.real - exact).max() <= 1e-11


def test_floquet_refuses_a_tol_below_the_roundoff_of_a_double_multiplier():
    # critical damping: a double, defective multiplier e^(-2 pi); its exponents carry ~1e-7 of roundoff
    system = rt.LinearSystem(np.eye(1), 2.0, 1.0)
    r = rt.floquet(system, tol=1e-4)
    assert np.max(np.abs(r.exponents + 1.0)) <= 1e-4
    with pytest.raises(rt.errors.ConvergenceError, match="roundoff"):
        rt.floquet(system, tol=1e-8)


def test_floquet_does_not_refuse_on_a_coarse_pilots_conditioning():
    # blade_chain(50): at the pilot (1, 5) the eigenvectors look ill-conditioned (roundoff floor
    # 1.8e-11, x4 above tol); resolved they are not (floor 5.5e-14), and tol is met
    system = rt.models.blade_chain(nd=50, mu=0.3)
    r = rt.floquet(system, tol=5e-11)
    eta = np.log(np.linalg.eigvals(transition_matrix_ivp(system)).astype(complex)) / system.period
    assert rt.reference.exponent_error(r.exponents, eta) <= 5e-11


def test_nt_multiple_puts_a_known_kink_on_an_element_end():
    # K has a kink at psi = pi: inside a single element the estimate is fooled -- (1, 23) had
    # estimate 5e-5 for tol 1e-4 and a true error of 8e-3; the data check (a finer Gauss rule
    # changed the response by 8e-3) now rejects it.  With nt_multiple=2 every mesh has an
    # element end there and tol is met
    system = rt.LinearSystem(np.eye(1), 0.2, lambda p: (1.5 + 0.5 * np.abs(np.sin(p)))[:, None, None],
                             lambda p: np.cos(p)[:, None])
    ref = rt.periodic(system, 64, 16)  # element ends at the kink: converged to ~1e-13
    unaligned = rt.periodic(system, tol=1e-4)
    assert rt.reference.periodic_error(unaligned, ref) <= 1e-4
    assert any(t[:2] == (1, 23) and t[2] > 1e-4 for t in unaligned.trials)  # the check's verdict
    for tol in (1e-4, 1e-8):
        r = rt.periodic(system, tol=tol, nt_multiple=2)
        assert r.nt % 2 == 0 and all(t[0] % 2 == 0 for t in r.trials)
        assert rt.reference.periodic_error(r, ref) <= tol
        f = rt.floquet(system, tol=tol, nt_multiple=2)
        assert f.nt % 2 == 0


def test_nt_multiple_arguments():
    system = random_system(7312)
    with pytest.raises(InputError, match="nt_multiple"):
        rt.periodic(system, tol=1e-6, nt_multiple=0)
    with pytest.raises(InputError, match="nt_max"):
        rt.floquet(system, tol=1e-6, nt_multiple=8, nt_max=4)
    with pytest.raises(InputTypeError, match="only go with `tol`"):
        rt.floquet(system, 4, 6, nt_multiple=2)
    with pytest.raises(InputTypeError, match=r"\['nt_max'\] only go with `tol`"):
        rt.periodic(system, 4, 6, nt_max=10)  # (said "unexpected keyword argument(s) for a LinearSystem")


def _forced_at_resonance(c, w):
    return rt.LinearSystem(1.0, c, w * w, lambda p: np.cos(w * p)[:, None])


@pytest.mark.parametrize("c, w, tol", [(1e-9, 1.0, 1e-8), (1e-6, 1.0, 1e-10), (1e-4, 2.0, 1e-10)])
def test_periodic_refuses_a_tol_below_the_roundoff_amplified_near_resonance(c, w, tol):
    """These returned true errors above tol (1.7e-6 for tol = 1e-8 at c = 1e-9) with estimates below
    1e-15: the local estimate does not see roundoff amplified by 1 / rcond."""
    with pytest.raises(rt.errors.ConvergenceError, match="limited by roundoff") as info:
        rt.periodic(_forced_at_resonance(c, w), tol=tol)
    assert info.value.residual > tol


@pytest.mark.parametrize("c, w", [(1e-9, 1.0), (1e-6, 1.0), (1e-4, 2.0), (1e-3, 1.0), (1e-2, 3.0)])
@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_periodic_near_resonance_meets_tol_or_says_why(c, w, tol):
    system = _forced_at_resonance(c, w)
    try:
        r = rt.periodic(system, tol=tol)
    except rt.errors.ConvergenceError as exc:
        assert "limited by roundoff" in str(exc) and exc.residual > tol
        return
    ref = fourier_periodic(system)
    assert rt.reference.periodic_error(r, ref) <= tol
    assert r.error_estimate >= rt.reference.periodic_error(r, ref) / 10


@pytest.mark.parametrize("w, tol", [(1.0, 1e-2), (2.0, 1e-4), (3.0, 1e-2), (5.0, 1e-4)])
def test_periodic_tol_at_an_undamped_resonance_raises(w, tol):
    """No periodic solution: c = 1 and 3 at tol = 1e-2 and 5 at 1e-4 were returned (q0 = -3e4,
    -1.5e8, -3.8e6) with estimates meeting tol."""
    with pytest.raises(rt.errors.NoUniquePeriodicSolution):
        rt.periodic(_forced_at_resonance(0.0, w), tol=tol)


def test_the_trial_cap_is_reported_as_such(monkeypatch):
    """The message said "no discretization with NS in (2, 24) and NT <= 4096 met tol" after the trial cap."""
    from rotortfe import adaptive

    monkeypatch.setattr(adaptive, "_MAX_TRIALS", 1)
    with pytest.raises(rt.errors.ConvergenceError, match=r"stopped after 1 trials without meeting tol = 1.0e-10; trials"):
        rt.floquet(rt.models.flapping(), tol=1e-10)
    monkeypatch.setattr(adaptive, "_MAX_TRIALS", 12)
    with pytest.raises(rt.errors.ConvergenceError, match=r"no untried discretization with NS in \[4, 24\] and NT <= 1 "):
        rt.periodic(rt.models.flapping(), tol=1e-11, nt_max=1)


def _ringing(seed, nd, gyro=2.0):
    """A gyroscopic, lightly damped ND-DOF system with parametric stiffness: modes ringing at ~6-7/rev."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((nd, nd))
    M = A @ A.T / nd + np.eye(nd)
    B = rng.standard_normal((nd, nd))
    K0 = B @ B.T / nd + np.diag(np.linspace(1, 4, nd))
    S = rng.standard_normal((nd, nd))
    C = gyro * (S - S.T) + 0.05 * M
    K1, K2 = 0.3 * rng.standard_normal((2, nd, nd))
    f0, f1 = rng.standard_normal((2, nd))
    return rt.LinearSystem(M, C, lambda p: K0 + np.cos(p)[:, None, None] * K1 + np.sin(2 * p)[:, None, None] * K2,
                           lambda p: np.outer(np.cos(p), f0) + np.outer(np.sin(p), f1))


@pytest.mark.parametrize("seed, nd", [(202, 6), (6, 6), (3, 10)])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_periodic_meets_tol_where_a_single_element_would_not_resolve_the_ringing_modes(seed, nd, tol):
    """One element spanning ~6 cycles of the fastest mode is pre-asymptotic: the bubble estimate
    said 8e-5 at (1, 22) for seed 202 while the true error was 2e-3 (tol 1e-4).  A trial is now
    accepted only if NS - 1 >= pi (cycles per element) + 5."""
    from rotortfe import adaptive
    from rotortfe.reference import periodic_error as true_error

    s = _ringing(seed, nd)
    r = rt.periodic(s, tol=tol)
    ref = fourier_periodic(s, 96)
    assert true_error(r, ref) <= tol, (r.trials, true_error(r, ref))
    cycles = adaptive._oscillation_cycles(s)
    assert cycles > 5  # the case this is about
    assert r.ns - 1 >= np.pi * cycles / r.nt + adaptive.PERIODIC_SEARCH["resolve"]


@pytest.mark.parametrize("eps", [1e-6, 1e-8])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_periodic_meets_tol_on_the_end_velocities_of_a_light_dof(eps, tol):
    """q' = M^-1 P amplifies the end-momentum error of a light DOF: M = diag(1, 1e-8) returned a q' error
    of 0.78 (relative) for tol = 1e-4 with estimate 2e-8; the end-velocity estimate now catches it."""
    from rotortfe.reference import periodic_error as true_error

    s = rt.LinearSystem(np.diag([1.0, eps]), [[0.1, 0.5], [-0.5, 0.1]], [[3.0, 0.5], [0.5, 2.0]],
                        lambda p: np.stack([np.cos(p), np.sin(p)], 1))
    r = rt.periodic(s, tol=tol)
    assert true_error(r, fourier_periodic(s, 64)) <= tol, r.trials


@pytest.mark.parametrize("k", [1e4, 1e6])
def test_a_stiff_spring_the_forcing_does_not_excite_is_not_resolved_for_nothing(k):
    """Constant coefficients: the response holds the forcing's harmonics alone.  The resolution test of
    the ringing modes would have taken (18, 24) and (175, 24) (costs 439 and 4207) where (2, 18) and (2, 21)
    meet tol."""
    from rotortfe.reference import periodic_error as true_error

    s = rt.LinearSystem(1.0, 0.1, k, lambda p: np.cos(p)[:, None])
    r = rt.periodic(s, tol=1e-8)
    assert true_error(r, fourier_periodic(s, 16)) <= 1e-8
    assert r.cost <= 100, r.trials


@pytest.mark.parametrize("solve", [rt.periodic, rt.floquet])
def test_unknown_options_with_tol_are_named(solve):
    # Python's TypeError named the internal periodic_adaptive / floquet_adaptive
    with pytest.raises(rt.errors.InputTypeError, match=r"unexpected keyword argument\(s\) \['foo'\] with `tol`"):
        solve(rt.models.flapping(), tol=1e-6, foo=1)


# --------------------------------------------------------------------------- data the Gauss rule aliases


def _soft_forced(k, c, n, period=2 * np.pi):
    """q'' + c q' + k q = cos(2 pi n psi / T) and its exact periodic response q(psi)."""
    w = 2 * np.pi * n / period
    system = rt.LinearSystem(1.0, c, k, lambda p: np.cos(w * p)[:, None], period=period)
    H = 1.0 / (k - w * w + 1j * c * w)
    return system, lambda psi: (H * np.exp(1j * w * psi)).real, abs(H)


def test_data_error_tells_resolved_from_aliased_data():
    assert rt.adaptive.data_error(rt.models.flapping(), 1, 16) < 1e-13
    system, _, _ = _soft_forced(1e-3, 0.01, 7)
    assert rt.adaptive.data_error(system, 1, 7) > 0.1  # cos 7 psi on 7 Gauss points


@pytest.mark.parametrize("k, c, n, period", [(1e-3, 0.01, 7, 2 * np.pi), (1e-4, 0.1, 5, 1.0), (1.0, 0.1, 9, 2 * np.pi)])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_periodic_tol_is_met_when_one_element_aliases_the_forcing(k, c, n, period, tol):
    # (1, 7) aliased cos 7 psi into a mean force, and a soft spring turned it into q0 = 413 where
    # the response is -0.0204: true error 2e4 for tol 1e-4, with an estimate of 6e-5
    system, exact, amplitude = _soft_forced(k, c, n, period)
    r = rt.periodic(system, tol=tol)
    assert np.abs(r.q_nodes[:, 0] - exact(r.psi_nodes)).max() / amplitude <= tol


def test_periodic_tol_refuses_what_roundoff_alone_exceeds():
    # K = 1e-4 against a forcing at 12 /unit of psi: mean-load errors are amplified ~6e7, so the
    # roundoff of the load integrals alone is ~6e-8 (the search ended at 1.3e-7 for tol 1e-8)
    system, exact, amplitude = _soft_forced(1e-4, 0.1, 12, 1.0)
    with pytest.raises(rt.errors.ConvergenceError, match="roundoff"):
        rt.periodic(system, tol=1e-8)
    r = rt.periodic(system, tol=1e-6)
    assert np.abs(r.q_nodes[:, 0] - exact(r.psi_nodes)).max() / amplitude <= 1e-6


@pytest.mark.parametrize("k1", [5e-5, 3e-4])
@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_floquet_tol_is_met_when_one_element_aliases_the_stiffness(k1, tol):
    # K = 1e-4 + k1 cos(10 pi psi), T = 1: (1, 4) aliased the mean stiffness; k1 = 3e-4 was called
    # unstable (max Re eta +7.4e-4) where the exact max Re eta is -1.01e-3
    system = rt.LinearSystem(1.0, 0.1, lambda p: (1e-4 + k1 * np.cos(10 * np.pi * p))[:, None, None], period=1.0)
    eta = np.log(np.linalg.eigvals(transition_matrix_ivp(system)).astype(complex)) / system.period
    r = rt.floquet(system, tol=tol)
    assert rt.reference.exponent_error(r.exponents, eta) <= tol
    assert r.stable


@pytest.mark.parametrize("delta", [0.0, 3e-8, 1e-5])
@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_a_small_mean_stiffness_is_not_taken_for_a_huge_amplification(tol, delta):
    # K = delta + cos psi: the data check's amplification used Kbar^-1 ~ 1 / delta and refused tol
    # 1e-8 ("limited by roundoff to about 81" at delta = 0, 1.2e-7 at 3e-8), where (2, 20) meets 1.2e-11
    s = rt.LinearSystem(1.0, 0.1, lambda p: (delta + np.cos(p))[:, None, None], lambda p: np.cos(2 * p)[:, None])
    assert rt.reference.periodic_error(rt.periodic(s, tol=tol), fourier_periodic(s, 64)) <= tol
    eta = np.log(np.linalg.eigvals(transition_matrix_ivp(s)).astype(complex)) / s.period
    assert rt.reference.exponent_error(rt.floquet(s, tol=tol).exponents, eta) <= tol


def test_a_narrow_pulse_both_gauss_rules_miss_is_seen_by_its_harmonics():
    # K = 2 + 20 exp(-((psi - 2) / 0.03)^2): both the trial's 13 points and the check's 2 NQ + 8 fell
    # between the pulse's; periodic(tol=1e-4) returned (1, 13), 0.15 off, and floquet(tol=1e-4)
    # gave up after 12 trials.  The finer rule now follows the data's harmonics (~330 here)
    pulse = lambda p: np.exp(-((np.mod(p, 2 * np.pi) - 2.0) / 0.03) ** 2)  # noqa: E731
    s = rt.LinearSystem(1.0, 0.1, lambda p: (2.0 + 20.0 * pulse(p))[:, None, None], lambda p: np.cos(p)[:, None])
    assert 200 < rt.adaptive.data_harmonics(s) < 600
    ref = rt.periodic(s, 256, 16)  # 4 elements per pulse width
    r = rt.periodic(s, tol=1e-4)
    assert rt.reference.periodic_error(r, ref) <= 1e-4
    f = rt.floquet(s, tol=1e-4)
    assert rt.reference.exponent_error(f.exponents, rt.floquet(s, 256, 16).exponents) <= 1e-4


def _near_resonance_beside_a_growing_mode(ca):
    """Mode a: q'' + ca q' + q (growing for ca < 0); mode b: q'' + 1e-3 q' + 4 q forced at 2/rev
    (rcond 3e-3; q_b' (0) = 1000 exactly); rotated so that both DOFs mix them."""
    c, s = np.cos(0.6), np.sin(0.6)
    Q = np.array([[c, -s], [s, c]])
    return rt.LinearSystem(np.eye(2), Q @ np.diag([ca, 1e-3]) @ Q.T, Q @ np.diag([1.0, 4.0]) @ Q.T,
                           lambda p: Q[:, 1][None, :] * np.cos(2 * p)[:, None]), Q


def test_a_growing_mode_far_from_1_does_not_set_the_resonance_floor():
    # the amplified multiplier roundoff counted every mode, and eps ||Phi||: mode a (a defective pair
    # growing 535x a period at ca = -2) claimed a floor of 2.6e-6 and tol = 1e-8 was refused, where
    # fixed meshes are right to 3e-11; at ca = -6 every fixed mesh warned of an unresolved resonance
    # (ratio 48 - 400) for responses right to 2e-12 .. 2e-11
    from rotortfe.errors import ConvergenceError

    s, Q = _near_resonance_beside_a_growing_mode(-2.0)
    r = rt.periodic(s, tol=1e-8)
    assert abs((Q.T @ r.qdot0)[1] - 1000.0) / 1000.0 <= 1e-8
    s, Q = _near_resonance_beside_a_growing_mode(-6.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rt.errors.AccuracyWarning)
        r = rt.periodic(s, 32, 12)
    assert abs((Q.T @ r.qdot0)[1] - 1000.0) / 1000.0 < 1e-11
    # where Phi_h cannot carry the multiplier near 1, error control says so instead of "no discretization"
    with pytest.raises(ConvergenceError, match="cannot be estimated"):
        rt.periodic(s, tol=1e-8)


def test_a_search_ended_by_the_data_check_says_why():
    """An outside review: a forcing jump at psi = 2 (inside any uniform element) ended in 'no untried
    discretization ... predicted to meet tol', with the trial that had met tol by its estimate listed
    twice and nothing said of the quadrature check that refused it."""
    s = rt.LinearSystem(1.0, 0.2, 1.0, lambda p: np.where(np.mod(p, 2 * np.pi) < 2.0, 1.0, -1.0)[:, None])
    with pytest.raises(rt.errors.ConvergenceError, match=r"The trial \(NT, NS\) = \(\d+, \d+\) met tol by its estimate "
                                                         r".*finer Gauss rule it changed by .*kink or jump inside the "
                                                         r"elements.*nt_multiple=m"):
        rt.periodic(s, tol=1e-4)
