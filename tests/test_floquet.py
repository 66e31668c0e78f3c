"""Floquet transition matrix, exponents and the stability boundary."""

import importlib
import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st

import rotortfe as rt
from rotortfe.errors import AccuracyWarning, InputError, InputTypeError

from test_marching import random_constant_system


@settings(max_examples=25, deadline=None)
@given(nd=st.integers(1, 4), seed=st.integers(0, 2**31 - 1))
def test_transition_matrix_equals_expm(nd, seed):
    s = random_constant_system(np.random.default_rng(seed), nd)
    f = rt.floquet(s, 16, 10)
    exact = sla.expm(s.state_matrix([0.0])[0] * s.period)
    np.testing.assert_allclose(f.transition_matrix, exact, atol=1e-9 * max(1.0, np.abs(exact).max()))
    assert f.exponents.shape == (2 * nd,) and f.eigenvectors.shape == (2 * nd, 2 * nd)
    assert np.all(np.diff(f.exponents.real) <= 1e-12)  # sorted by descending real part
    np.testing.assert_allclose(f.transition_matrix @ f.eigenvectors, f.eigenvectors * f.multipliers, atol=1e-8 * max(1, np.abs(exact).max()))


@pytest.mark.parametrize("gamma", [5.0, 11.2])
def test_hover_exponents_analytic(gamma):
    f = rt.floquet(rt.models.flapping(gamma=gamma, mu=0.0), 8, 14)
    exact = np.array([-gamma / 16 - 1j * np.sqrt(1 - (gamma / 16) ** 2), -gamma / 16 + 1j * np.sqrt(1 - (gamma / 16) ** 2)])
    np.testing.assert_allclose(f.exponents.real, exact.real, atol=1e-10)
    # imaginary parts only modulo 2 pi / T = 1 (principal log)
    for eta in f.exponents:
        d = np.min(np.abs(((eta.imag - exact.imag) + 0.5) % 1.0 - 0.5))
        assert d < 1e-10


def test_stability_limit_gamma_11_2_against_ivp():
    make = lambda mu: rt.models.flapping(gamma=11.2, mu=mu)  # noqa: E731
    b = rt.stability_boundary(make, (1.0, 2.0), nt=8, ns=12)
    from scipy.optimize import brentq

    ref = brentq(lambda mu: rt.reference.floquet_ivp(make(mu)).exponents.real.max(), 1.3, 1.5, xtol=1e-10)
    assert abs(b.value - ref) < 1e-6
    assert 1.39 < b.value < 1.42  # paper: about 1.41
    assert b.max_real_at_bracket[0] < 0 < b.max_real_at_bracket[1]
    assert float(b) == b.value


def test_stability_boundary_needs_sign_change():
    with pytest.raises(InputError, match="does not change sign"):
        rt.stability_boundary(lambda mu: rt.models.flapping(gamma=11.2, mu=mu), (0.0, 1.0), nt=4, ns=8)
    with pytest.raises(InputError, match="a < b"):
        rt.stability_boundary(lambda mu: rt.models.flapping(mu=mu), (1.0, 0.5), nt=4, ns=8)


def test_floquet_ignores_forcing_and_checks_type():
    a = rt.floquet(rt.models.flapping(), 4, 8)
    b = rt.floquet(rt.models.flapping().homogeneous(), 4, 8)
    np.testing.assert_array_equal(a.transition_matrix, b.transition_matrix)
    with pytest.raises(InputTypeError, match="LinearSystem"):
        rt.floquet(object(), 4, 8)


def test_floquet_against_ivp_eq49():
    s = rt.models.flapping(mu=0.4)
    f = rt.floquet(s, 8, 12)
    ref = rt.reference.transition_matrix_ivp(s)
    np.testing.assert_allclose(f.transition_matrix, ref, atol=1e-11)


def test_closed_form_rcond_of_one_dof_matches_lapack_and_sees_resonance():
    from rotortfe.floquet import _rcond_2x2

    def lapack(P):
        lam = np.linalg.eigvals(P)
        return float(np.min(np.abs(1.0 - lam) / np.maximum(1.0, np.abs(lam))))

    rng = np.random.default_rng(5)
    for _ in range(2000):
        P = rng.standard_normal((2, 2)) * rng.choice([1e-3, 1.0, 1e3])
        assert _rcond_2x2(P) == pytest.approx(lapack(P), rel=1e-9)
    # resonance: a double multiplier 1 (undamped, Phi = I up to roundoff), a Jordan block, one multiplier 1
    assert _rcond_2x2(np.eye(2) + 1e-15 * rng.standard_normal((2, 2))) < 1e-14
    assert _rcond_2x2(np.array([[1.0, 1.0], [0.0, 1.0]])) == 0.0
    assert _rcond_2x2(np.array([[1.0 + 1e-12, 0.0], [0.0, 0.5]])) == pytest.approx(1e-12, rel=1e-3)


def test_stability_boundary_checks_its_tolerances_before_solving():
    make = lambda mu: rt.models.flapping(gamma=11.2, mu=mu)  # noqa: E731
    for kwargs, match in ((dict(xtol=-1.0), "`xtol` must be > 0"), (dict(xtol=float("nan")), "`xtol` must be finite"),
                          (dict(rtol=1e-17), "`rtol` must be >="), (dict(maxiter=0), "`maxiter` must be >= 1")):
        with pytest.raises(InputError, match=match):
            rt.stability_boundary(make, (1.0, 2.0), nt=4, ns=6, **kwargs)


def test_multipliers_below_roundoff_warn_and_a_zero_one_gives_minus_infinity():
    """q'' + 20 q' + q = 0: the decaying multiplier e^(-125) is far below eps |Phi|; its
    exponent is not determined, the stable one (-0.05) is."""
    with pytest.warns(rt.errors.AccuracyWarning, match="at roundoff level"):
        r = rt.floquet(rt.LinearSystem(1.0, 20.0, 1.0), nt=8, ns=12)
    assert r.exponents[0].real == pytest.approx(-10 + np.sqrt(99), rel=1e-10)
    from rotortfe.floquet import exponents_from_multipliers

    eta = exponents_from_multipliers([0.0, np.exp(-2 * np.pi)], 2 * np.pi)
    assert eta[0] == -np.inf and eta[1] == pytest.approx(-1.0)


def test_well_separated_multipliers_do_not_warn():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rt.floquet(rt.models.flapping(gamma=11.2, mu=1.0), nt=8, ns=12)
        rt.floquet(rt.LinearSystem(1.0, 2.5, 1.0), nt=8, ns=12)


@pytest.mark.parametrize("period", [1e-20, 1e-3, 1e3, 1e20])
def test_the_roundoff_warning_does_not_depend_on_the_time_unit(period):
    """q'' + 0.1 w q' + w^2 q = w^2, w = 2 pi / T: the same multipliers 0.73 for every T, though
    Phi's entries of q' against q scale like 1/T (unbalanced, T = 1e-20 and 1e20 warned)."""
    import warnings

    w = 2 * np.pi / period
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = rt.floquet(rt.LinearSystem(1.0, 0.1 * w, w * w, w * w, period=period), nt=4, ns=8)
    ref = rt.floquet(rt.LinearSystem(1.0, 0.1, 1.0, 1.0), nt=4, ns=8)
    np.testing.assert_allclose(np.sort_complex(r.multipliers), np.sort_complex(ref.multipliers), rtol=1e-9)
    # the time-scaled strongly damped system still warns, as q'' + 20 q' + q = 0 does
    with pytest.warns(rt.errors.AccuracyWarning, match="at roundoff level"):
        rt.floquet(rt.LinearSystem(1.0, 20.0 * w, w * w, period=period), nt=8, ns=12)


def test_stability_boundary_is_silent_about_unresolved_decaying_modes():
    """q'' + 20 q' + k q = 0: the decaying multiplier (about e^-125) is at roundoff level, the
    largest exponent -10 + sqrt(100 - k) is not, and crosses zero at k = 0."""
    import warnings

    make = lambda k: rt.LinearSystem(1.0, 20.0, k)  # noqa: E731
    with pytest.warns(rt.errors.AccuracyWarning):
        rt.floquet(make(0.5), nt=8, ns=12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = rt.stability_boundary(make, (-1.0, 1.0), nt=8, ns=12)
    assert abs(b.value) < 1e-10


def test_an_overflowing_transition_matrix_raises_a_numerical_error():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's own overflow warnings on the way
        with pytest.raises(rt.errors.NumericalError, match="not finite"):
            rt.floquet(rt.models.flapping(mu=1e3), tol=1e-6)


def test_studies_are_reachable_from_the_package():
    assert rt.studies.convergence.__name__ == "rotortfe.studies.convergence"


def test_max_real_exponent_is_floquets_largest_real_part():
    from rotortfe.floquet import max_real_exponent

    system = rt.models.flapping(gamma=11.2, mu=1.5)
    assert max_real_exponent(system, 8, 12) == rt.floquet(system, 8, 12).max_real


def _mathieu(delta, eps=0.1):
    """q'' + (delta + eps cos psi) q = 0: undamped, marginally stable outside its tongues."""
    return rt.LinearSystem(1.0, 0.0, lambda p: (delta + eps * np.cos(p))[:, None, None])


@pytest.mark.parametrize(
    "bracket, exact",
    [((0.1, 0.24), ("b", 1)), ((0.26, 0.4), ("a", 1)), ((0.9, 1.0015), ("b", 2))],
)
def test_stability_boundary_of_an_undamped_system(bracket, exact):
    """On the stable side of the Mathieu tongues max Re eta is zero up to roundoff of either
    sign; Brent's method on it returned a sign change of that noise (0.30031 for the upper
    boundary of the first tongue, 0.29872 exact).  Exact: the Mathieu characteristic values
    (scipy.special), a = 4 delta, q = 2 eps in y'' + (a - 2q cos 2t) y = 0."""
    from scipy.special import mathieu_a, mathieu_b

    kind, order = exact
    value = (mathieu_a if kind == "a" else mathieu_b)(order, 0.2) / 4
    b = rt.stability_boundary(_mathieu, bracket, nt=8, ns=12)
    assert b.value == pytest.approx(value, abs=1e-10)


def test_stability_boundary_names_a_marginally_stable_bracket():
    with pytest.raises(InputError, match="zero to roundoff .*marginally stable"):
        rt.stability_boundary(_mathieu, (0.1, 0.15), nt=8, ns=12)


@pytest.mark.parametrize("k", [1.0, 2.0])
def test_an_undamped_system_is_not_asymptotically_stable_on_any_mesh(k):
    """max Re eta is zero up to noise of either sign: `stable` flipped from mesh to mesh."""
    s = rt.LinearSystem(1.0, 0.0, k)
    assert [rt.floquet(s, *m).stable for m in ((2, 8), (4, 10), (8, 12))] == [False] * 3
    assert rt.floquet(rt.LinearSystem(1.0, 1e-3, k), 8, 12).stable  # resolved decay 5e-4


@pytest.mark.parametrize("c", [10.0, 20.0, 50.0])
def test_a_multiplier_swamped_by_roundoff_is_still_inside_the_unit_circle(c):
    """q'' + c q' + q = 0: the fast multiplier (e.g. 8.7e-19 for c = 10) is below eps ||Phi||, its
    exponent undetermined (floor ~45 1/rad), but the system is stable on every mesh."""
    s = rt.LinearSystem(1.0, c, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)  # the fast exponent's digits, not the stability
        results = [rt.floquet(s, *m) for m in ((4, 8), (8, 12), (16, 12))]
    assert [r.stable for r in results] == [True] * 3
    two = rt.LinearSystem(np.eye(2), [[c, 1.0], [-1.0, 0.5]], [[1.0, 0.2], [0.2, 2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        assert rt.floquet(two, 8, 12).stable


def test_floquet_tol_warns_only_about_the_returned_mesh():
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        f = rt.floquet(rt.LinearSystem(1.0, 0.1, 1e6), tol=1e-6)  # six coarse trials warned before
    assert not [w for w in caught if issubclass(w.category, rt.errors.AccuracyWarning)]
    assert abs(f.max_real + 0.05) < 1e-6


def _light_damped_dof():
    """M = diag(1, 1e-6): the light DOF decays at ~1e5 per rad; exact multipliers at most 0.711."""
    return rt.LinearSystem(np.diag([1.0, 1e-6]), [[0.1, 0.5], [-0.5, 0.1]], [[3.0, 0.5], [0.5, 2.0]])


def test_an_instability_on_a_mesh_that_does_not_resolve_a_stiff_decaying_mode_warns():
    """The time elements are not A-stable for such modes: 16 elements gave max |Lambda| = 186."""
    s = _light_damped_dof()
    with pytest.warns(AccuracyWarning, match=r"does not resolve a strongly damped mode .*spurious instability"
                                              r".*nt >= \d+ resolves the mode"):  # the README's claim
        coarse = rt.floquet(s, 16, 12)
    assert not coarse.stable  # the spurious instability the warning is about
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        fine = rt.floquet(s, 128, 12)  # right (max Re eta -0.0543): stable, so nothing to check
        unstable = rt.floquet(rt.models.flapping(gamma=11.2, mu=1.6), 8, 12)  # a resolved instability
    assert fine.stable and fine.max_real == pytest.approx(-0.05432, abs=1e-5)
    assert not unstable.stable
    assert not [w for w in caught if "strongly damped mode" in str(w.message)]


def _fast_mathieu():
    """q'' + 0.01 q' + (400 + 6 cos 2 psi) q = 0, T = pi: a stable oscillation at 20 per rad."""
    return rt.LinearSystem(1.0, 0.01, lambda p: (400 + 6 * np.cos(2 * p)).reshape(-1, 1, 1), period=np.pi)


def test_a_stable_result_whose_elements_cannot_follow_the_oscillation_warns():
    """An outside review's case: (4, 8) gave Re eta -3.0e-3 and Im eta +-0.819 for -5.0e-3 and +-2.8e-4,
    stable and silent (only unstable results were checked)."""
    s = _fast_mathieu()
    exact = rt.reference.floquet_ivp(s).exponents
    with pytest.warns(AccuracyWarning, match=r"does not resolve the fastest oscillation \(omega = 20.1 per rad.*"
                                              r"nt >= 6 at this ns"):
        coarse = rt.floquet(s, 4, 8)
    assert coarse.stable and np.abs(coarse.exponents.imag).max() > 100 * np.abs(exact.imag).max()  # what it warns of
    with pytest.warns(AccuracyWarning, match="fastest oscillation"):
        rt.march(s, [1.0], [0.0], 4, 8)  # the same elements, the same defect
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fine = rt.floquet(s, 8, 12)  # omega h / (2 (NS - 1)) = 0.36
        rt.march(s, [1.0], [0.0], 8, 12)
        rt.floquet(rt.models.flapping(), 1, 21)  # row 2 of the benchmarks
    np.testing.assert_allclose(np.sort_complex(fine.exponents), np.sort_complex(exact), atol=3e-8)


def test_a_stable_result_whose_mesh_cannot_resolve_a_fast_decaying_mode_warns():
    """An outside review: M = I, C = diag(0.1, 300), K = I on (4, 8) returned the exponent -0.151 for -300,
    stable and silent; on a mesh that resolves the mode its multiplier is at roundoff level, as solve_ivp's."""
    s = rt.LinearSystem(np.eye(2), np.diag([0.1, 300.0]), np.eye(2))
    with pytest.warns(AccuracyWarning, match=r"does not resolve the exponent of a fast-decaying mode \(decay rate 300 "
                                              r"per rad.*nt >= 20 at this ns"):
        coarse = rt.floquet(s, 4, 8)
    assert coarse.stable and -1.0 < np.sort(coarse.exponents.real)[0]  # the spurious exponent it warns of
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        fine = rt.floquet(s, 32, 8)
    assert [w for w in caught if "roundoff level" in str(w.message)]  # the resolved mode: below roundoff
    assert not [w for w in caught if "fast-decaying" in str(w.message)]
    np.testing.assert_allclose(np.sort(fine.exponents.real)[1:], np.sort(coarse.exponents.real)[1:], atol=1e-9)


def test_the_oscillation_bound_is_computed_once_per_system(monkeypatch):
    floquet_module = importlib.import_module("rotortfe.floquet")
    calls = []
    real = floquet_module.eigenvalue_bound
    monkeypatch.setattr(floquet_module, "eigenvalue_bound", lambda *a: calls.append(a) or real(*a))
    s = rt.models.flapping()
    for nt in (2, 4, 8):
        rt.floquet(s, nt, 10)
    assert len(calls) == 1
    rt.floquet(rt.models.flapping(), 4, 10)  # another system: its own bound
    assert len(calls) == 2


def test_multipliers_and_eigenvectors_are_complex_even_when_all_are_real():
    # an overdamped oscillator: both multipliers real (eig then returns float64)
    r = rt.floquet(rt.LinearSystem(1.0, 5.0, 1.0), 8, 10)
    assert np.all(np.imag(r.multipliers) == 0)
    assert r.multipliers.dtype == complex and r.eigenvectors.dtype == complex and r.exponents.dtype == complex
    assert rt.reference.floquet_ivp(rt.LinearSystem(1.0, 5.0, 1.0)).multipliers.dtype == complex


def test_stability_boundary_that_runs_out_of_iterations_raises_convergence_error():
    # scipy's bare RuntimeError ("Failed to converge after 2 iterations") came through
    with pytest.raises(rt.errors.ConvergenceError, match="maxiter = 2"):
        rt.stability_boundary(lambda mu: rt.models.flapping(gamma=11.2, mu=mu), (1.0, 2.0), nt=8, ns=12, maxiter=2)


@pytest.mark.filterwarnings("ignore:.*roundoff level")  # (k = 1e4: its decaying multiplier, as expected)
@pytest.mark.parametrize("k, nt, ns", [(100.0, 2, 8), (400.0, 4, 8), (1e4, 16, 12)])
def test_an_unresolved_oscillation_that_looks_unstable_is_reported(k, nt, ns):
    # q'' + 0.01 q' + k q = 0 (Re eta = -0.005) came out unstable with no warning (+0.35, +0.70, +2.6)
    s = rt.LinearSystem(1.0, 0.01, k)
    with pytest.warns(rt.errors.AccuracyWarning, match="does not resolve the fastest oscillation"):
        r = rt.floquet(s, nt, ns)
    assert r.max_real > 0.0  # (the spurious instability the warning is about)
    with pytest.warns(rt.errors.AccuracyWarning, match="does not resolve the fastest oscillation"):
        rt.march(s, [1.0], [0.0], nt, ns)


def test_a_resolved_instability_is_not_reported():
    # the Mathieu equation q'' + (1 - 0.4 cos 2 psi) q = 0 (period pi) in its first tongue: truly unstable
    s = rt.LinearSystem(1.0, 0.0, lambda p: (1.0 - 0.4 * np.cos(2 * p))[:, None, None], period=np.pi)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rt.errors.AccuracyWarning)
        r = rt.floquet(s, 4, 10)
    assert r.max_real > 0.05


def test_a_growth_rate_the_elements_cannot_follow_warns():
    # q'' - 11 q' + q = 0 grows at 10.908 per rad; on (4, 8) (Re lambda h / (2 (NS - 1)) = 1.2) an element
    # cannot follow it: floquet gave max Re eta = 3.95 and march a growth of 5e8 for 4.9e27, silently
    s = rt.LinearSystem(1.0, -11.0, 1.0)
    exact = max(np.roots([1.0, -11.0, 1.0]).real)
    with pytest.warns(AccuracyWarning, match="does not resolve the fastest growing mode"):
        f = rt.floquet(s, 4, 8)
    assert f.max_real < 0.5 * exact  # (what the warning is about)
    with pytest.warns(AccuracyWarning, match="does not resolve the fastest growing mode"):
        rt.march(s, [1.0], [0.0], 4, 8)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        f = rt.floquet(s, 32, 12)  # resolved (0.1): no such warning, and the rate is right
    assert not [w for w in caught if "growing mode" in str(w.message)]  # (the other multiplier is 0: warned)
    assert f.max_real == pytest.approx(exact, rel=1e-10)


def test_the_roundoff_floor_of_a_huge_transition_matrix_is_finite():
    # q'' - 60 q' + q on (128, 12): Phi ~ 5e163, whose squared Frobenius norm overflowed, so every
    # exponent's floor was inf and stability_boundary refused the bracket (-60, 1) as "zero to roundoff"
    from rotortfe.floquet import exponent_roundoff

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)  # (the other multiplier is 0)
        f = rt.floquet(rt.LinearSystem(1.0, -60.0, 1.0), 128, 12)
        floor = exponent_roundoff(f)
        assert floor[np.argmax(f.exponents.real)] < 1e-12
        b = rt.stability_boundary(lambda c: rt.LinearSystem(1.0, c, 1.0), (-60.0, 1.0), nt=128, ns=12)
    assert abs(b.value) < 1e-10


def test_a_boundary_found_on_a_mesh_that_does_not_resolve_the_growth_warns_once():
    # one element of NS = 3: the boundary comes out 0.885 for 1.404, and the AccuracyWarnings of the
    # Floquet analyses that would have said so were silenced with the roundoff-level one
    from rotortfe.errors import AccuracyWarning
    from rotortfe.studies.stability import critical_mu

    family = lambda mu: rt.models.flapping(gamma=11.2, mu=mu)  # noqa: E731
    with pytest.warns(AccuracyWarning, match=r"may be an artefact of the mesh \(NT, NS\) = \(1, 3\)") as caught:
        coarse = rt.stability_boundary(family, (0.5, 2.0), nt=1, ns=3)
    assert abs(coarse.value - 1.404) > 0.3 and len(caught) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a resolving mesh: not a word
        assert abs(rt.stability_boundary(family, (1.0, 2.0), nt=8, ns=12).value - 1.4041191719816) < 1e-9
    with pytest.warns(AccuracyWarning) as caught:
        critical_mu(nt=1, ns=3)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and "critical_mu on the mesh (NT, NS) = (1, 3): mu_critical = 0.8845" in messages[0]
    # an analysis far from the root (a bracket end deep in the unstable range, growth 18.6 / rad at mu = 10)
    # does not decide it: the boundary on (8, 12) is exact to 1e-15 and was called "an artefact"
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        assert abs(rt.stability_boundary(family, (1.0, 10.0), nt=8, ns=12).value - 1.4041191719816) < 1e-9
        assert critical_mu() is not None


@pytest.mark.parametrize("seed", range(6))
def test_the_eigenvalue_bound_is_the_norm_bound_of_the_state_matrix(seed):
    """eigenvalue_bound forms max sqrt(||A||_1 ||A||_inf) from M^-1 C and M^-1 K without A."""
    from rotortfe.floquet import eigenvalue_bound
    from rotortfe.models.synthetic import random_system

    s = random_system(100 + seed) if seed < 5 else rt.models.blade_chain(7)
    psi = np.linspace(0.0, s.period, 8, endpoint=False)
    a = np.abs(s.state_matrix(psi))
    expected = float(np.sqrt(a.sum(axis=1).max(axis=1) * a.sum(axis=2).max(axis=1)).max())
    assert eigenvalue_bound(s) == pytest.approx(expected, rel=1e-13)
    assert eigenvalue_bound(s) >= np.abs(np.linalg.eigvals(s.state_matrix(psi))).max()
