"""Tests of rotortfe.reference: the solve_ivp and Fourier-collocation references.

Each reference is checked against closed forms (expm, forced oscillator,
a manufactured periodic solution with periodic coefficients, hover exponents)
and against the other one on Eq. (49).
"""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings, strategies as st

from rotortfe import LinearSystem
from rotortfe.errors import ConvergenceError, InputError, InputTypeError, NoUniquePeriodicSolution
from rotortfe.models import flapping
from rotortfe.reference import (
    exact_hover_exponents,
    floquet_ivp,
    fourier_periodic,
    periodic_ivp,
    transition_matrix_ivp,
)

PAPER_DET = 0.754002004861831665  # det(I - Phi(2 pi, 0)) printed in the paper for Eq. (49)
PSI = np.linspace(0.0, 2 * np.pi, 301)


# ---- test problems with exact solutions ------------------------------------------------------


def oscillator(c, k, period=2 * np.pi):
    """q'' + c q' + k q = cos(w psi), w = 2 pi / T; exact q = Re(exp(i w psi) / (k - w^2 + i c w))."""
    w = 2 * np.pi / period
    system = LinearSystem(1.0, c, k, lambda psi: np.cos(w * psi)[:, None], period=period)
    amp = 1.0 / (k - w**2 + 1j * c * w)

    def q(psi):
        return np.real(amp * np.exp(1j * w * psi))[:, None]

    def qdot(psi):
        return np.real(1j * w * amp * np.exp(1j * w * psi))[:, None]

    return system, q, qdot


MAN_M = np.array([[1.0, 0.2], [0.2, 2.0]])


def _man_c(psi):
    s, c = np.sin(psi), np.cos(psi)
    return np.stack([np.stack([0.5 + 0.2 * s, 0.1 + 0 * s], -1), np.stack([-0.1 * c, 0.4 + 0 * s], -1)], -2)


def _man_k(psi):
    s, c = np.sin(psi), np.cos(psi)
    one = np.ones_like(psi)
    return np.stack(
        [np.stack([2.0 + 0.3 * c, 0.2 * s], -1), np.stack([0.1 * one, 1.5 + 0.2 * np.sin(2 * psi)], -1)], -2
    )


def _man_q(psi):
    return np.stack([np.exp(0.5 * np.sin(psi)), np.cos(2 * psi) + 0.3 * np.sin(psi)], -1)


def _man_qdot(psi):
    return np.stack(
        [0.5 * np.cos(psi) * np.exp(0.5 * np.sin(psi)), -2 * np.sin(2 * psi) + 0.3 * np.cos(psi)], -1
    )


def _man_qddot(psi):
    return np.stack(
        [
            (-0.5 * np.sin(psi) + 0.25 * np.cos(psi) ** 2) * np.exp(0.5 * np.sin(psi)),
            -4 * np.cos(2 * psi) - 0.3 * np.sin(psi),
        ],
        -1,
    )


def _man_f(psi):
    return (
        _man_qddot(psi) @ MAN_M.T
        + np.einsum("nab,nb->na", _man_c(psi), _man_qdot(psi))
        + np.einsum("nab,nb->na", _man_k(psi), _man_q(psi))
    )


# 2-DOF, periodic C and K, non-diagonal M, exact periodic solution known (manufactured)
MANUFACTURED = LinearSystem(MAN_M, _man_c, _man_k, _man_f)


def rel_err(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ---- transition matrix --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "m, c, k, period",
    [
        (1.0, 0.3, 2.0, 2 * np.pi),
        (np.diag([1.0, 2.0]), np.array([[0.2, 0.1], [-0.1, 0.3]]), np.array([[3.0, -1.0], [-1.0, 2.0]]), 3.0),
    ],
)
def test_transition_matrix_equals_expm_for_constant_systems(m, c, k, period):
    system = LinearSystem(m, c, k, period=period)
    phi = transition_matrix_ivp(system)
    exact = scipy.linalg.expm(system.state_matrix(np.zeros(1))[0] * period)
    assert phi.shape == (2 * system.nd, 2 * system.nd)
    assert rel_err(phi, exact) < 1e-11


@settings(max_examples=8, deadline=None)
@given(
    nd=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
)
def test_transition_matrix_equals_expm_random_constant_systems(nd, seed):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.3, 0.3, (nd, nd))
    m = np.eye(nd) + a @ a.T
    c = rng.uniform(-0.5, 1.0, (nd, nd))
    k = rng.uniform(-1.0, 2.0, (nd, nd))
    system = LinearSystem(m, c, k)
    phi = transition_matrix_ivp(system)
    exact = scipy.linalg.expm(system.state_matrix(np.zeros(1))[0] * 2 * np.pi)
    assert rel_err(phi, exact) < 1e-10


@pytest.mark.parametrize("gamma", [5.0, 11.2, 20.0])
def test_hover_exponents_are_analytic(gamma):
    """In hover (mu = 0) Eq. (49) has constant coefficients: eta = -g/16 +/- i sqrt(1 - (g/16)^2).

    Real parts must agree exactly (to 1e-10), imaginary parts modulo 2 pi / T = 1 (the principal
    log of the multiplier only knows Im eta modulo 1).  gamma = 20 is overdamped (real eta).
    """
    result = floquet_ivp(flapping(gamma=gamma, mu=0.0))
    exact = exact_hover_exponents(gamma)
    eta = result.exponents
    assert eta.shape == (2,)
    np.testing.assert_allclose(eta.real, exact.real, rtol=0, atol=1e-10)
    # compare imaginary parts as a set, modulo 1
    d = np.abs((np.sort(eta.imag)[:, None] - np.sort(exact.imag)[None, :] + 0.5) % 1.0 - 0.5)
    assert np.all(d.min(axis=1) < 1e-10), (eta, exact)
    # the multipliers are exactly exp(eta T) of the analytic exponents
    np.testing.assert_allclose(
        np.sort_complex(result.multipliers), np.sort_complex(np.exp(2 * np.pi * exact)), rtol=0, atol=1e-11
    )


def test_floquet_ivp_sorted_by_descending_real_part():
    result = floquet_ivp(flapping(gamma=11.2, mu=1.6))
    re = result.exponents.real
    assert np.all(np.diff(re) <= 0)
    phi = result.transition_matrix
    for lam, vec in zip(result.multipliers, result.eigenvectors.T):
        np.testing.assert_allclose(phi @ vec, lam * vec, atol=1e-12)


def test_exact_hover_exponents_formula():
    eta = exact_hover_exponents(8.0)
    np.testing.assert_allclose(eta, [-0.5 - 1j * np.sqrt(0.75), -0.5 + 1j * np.sqrt(0.75)], atol=1e-15)


# ---- periodic solutions: closed forms -----------------------------------------------------------


@pytest.mark.parametrize("period", [2 * np.pi, 3.0])
@pytest.mark.parametrize("n_harmonics", [None, 3])
def test_fourier_forced_oscillator_exact(period, n_harmonics):
    system, q, qdot = oscillator(0.3, 2.0, period)
    result = fourier_periodic(system, n_harmonics=n_harmonics)
    psi = np.linspace(0, period, 97)
    assert result.q(psi).shape == (psi.size, 1)
    assert rel_err(result.q(psi), q(psi)) < 1e-13
    assert rel_err(result.qdot(psi), qdot(psi)) < 1e-13
    np.testing.assert_allclose(result.q0, q(np.zeros(1))[0], rtol=0, atol=1e-14)


def test_fourier_manufactured_periodic_coefficients():
    result = fourier_periodic(MANUFACTURED)
    assert result.q(PSI).shape == (PSI.size, 2)
    assert result.coefficients.shape == (result.n_harmonics + 1, 2)
    assert result.error_estimate < 1e-14
    assert rel_err(result.q(PSI), _man_q(PSI)) < 1e-13
    assert rel_err(result.qdot(PSI), _man_qdot(PSI)) < 1e-13


def test_ivp_manufactured_periodic_coefficients():
    result = periodic_ivp(MANUFACTURED)
    np.testing.assert_allclose(result.q0, _man_q(np.zeros(1))[0], rtol=1e-12)
    np.testing.assert_allclose(result.qdot0, _man_qdot(np.zeros(1))[0], rtol=0, atol=1e-12)
    assert rel_err(result.q(PSI), _man_q(PSI)) < 1e-11
    assert rel_err(result.qdot(PSI), _man_qdot(PSI)) < 1e-11
    assert result.periodicity_residual < 1e-12


# ---- Eq. (49) -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def eq49():
    system = flapping()
    return system, periodic_ivp(system), fourier_periodic(system)


def test_eq49_ivp_and_fourier_agree(eq49):
    """Two unrelated methods on the paper's problem: measured agreement ~2e-13 (IVP dense output)."""
    _, ivp, fourier = eq49
    scale_q = np.max(np.abs(fourier.q(PSI)))
    scale_v = np.max(np.abs(fourier.qdot(PSI)))
    assert abs(ivp.q0[0] - fourier.q0[0]) / scale_q < 1e-12
    assert abs(ivp.qdot0[0] - fourier.qdot0[0]) / scale_v < 1e-12
    assert rel_err(ivp.q(PSI), fourier.q(PSI)) < 1e-11
    assert rel_err(ivp.qdot(PSI), fourier.qdot(PSI)) < 1e-11


def test_eq49_fourier_converges_spectrally(eq49):
    """Error at the 2 pi state against the automatic (converged) solution drops >= 100x per +2 harmonics."""
    system, _, fourier = eq49
    exact = np.r_[fourier.q0, fourier.qdot0]
    errs = []
    for h in (2, 4, 6, 8):
        r = fourier_periodic(system, n_harmonics=h)
        errs.append(np.max(np.abs(np.r_[r.q0, r.qdot0] - exact)))
    assert all(b < a / 100 for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 5e-12 * np.max(np.abs(fourier.q(PSI)))  # measured 3e-13 absolute at H = 8


def test_eq49_det_I_minus_Phi_against_paper(eq49, capsys):
    """det(I - Phi(2 pi, 0)) of Eq. (49): ours 0.7539994430094857, paper 0.754002004861831665.

    Ours is converged: it changes by ~2e-15 between rtol = 1e-12 and 1e-13, and the same
    integrator reproduces expm and the hover exponents to ~1e-12.  The two values agree to
    5 significant digits only (relative difference 3.4e-6; digits "0.7540" when rounded).
    That difference is far above both our integration error and the 1e-13 the paper claims
    for its Runge-Kutta-Verner reference, so it is not integrator accuracy; besides, the 18
    printed digits exceed double precision (~16), so the last two or three could never
    agree.  One reading that reproduces the paper's value to 2e-8 is an integration over 360
    steps of a truncated degree, 0.017453 rad (period 6.28308 instead of 2 pi); we cannot
    confirm it.  The assertion therefore pins the agreement actually found, 5 digits.
    """
    system, ivp, _ = eq49
    det = ivp.det_I_minus_Phi
    det_12 = periodic_ivp(system, rtol=1e-12).det_I_minus_Phi
    det_phi = np.linalg.det(np.eye(2) - transition_matrix_ivp(system))
    rel = abs(det - PAPER_DET) / PAPER_DET
    with capsys.disabled():
        print(f"\n  det(I - Phi): ours {det:.16f}, paper {PAPER_DET:.18f}, relative difference {rel:.2e}")
    assert abs(det - det_12) < 1e-13
    assert abs(det - det_phi) < 1e-13
    assert rel < 5e-6


def test_eq49_periodic_result_is_periodic(eq49):
    _, ivp, fourier = eq49
    assert ivp.periodicity_residual < 1e-13
    for r in (ivp, fourier):
        np.testing.assert_allclose(r.q(PSI + 2 * np.pi), r.q(PSI), rtol=0, atol=1e-13)
        np.testing.assert_allclose(r.q(np.array([2 * np.pi]))[0], r.q0, rtol=0, atol=1e-13)
    assert ivp.q(PSI).shape == (PSI.size, 1) and ivp.qdot(PSI).shape == (PSI.size, 1)


# ---- failures -----------------------------------------------------------------------------------


def test_undamped_resonance_has_no_unique_periodic_solution():
    system = LinearSystem(1.0, 0.0, 1.0, lambda psi: np.cos(psi)[:, None])
    with pytest.raises(NoUniquePeriodicSolution):
        periodic_ivp(system)
    with pytest.raises(NoUniquePeriodicSolution):
        fourier_periodic(system)


def test_fourier_non_smooth_forcing_does_not_converge():
    system = LinearSystem(1.0, 0.5, 2.0, lambda psi: np.sign(np.sin(psi))[:, None])
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        fourier_periodic(system)
    assert info.value.residual > 1e-14


@pytest.mark.parametrize("func", [transition_matrix_ivp, periodic_ivp, floquet_ivp, fourier_periodic])
def test_system_must_be_linear_system(func):
    with pytest.raises(InputTypeError, match="`system`"):
        func("not a system")


@pytest.mark.parametrize("func", [transition_matrix_ivp, periodic_ivp, floquet_ivp])
@pytest.mark.parametrize(
    "name, value", [("rtol", 0.0), ("rtol", 1.0), ("rtol", -1e-3), ("rtol", np.nan), ("atol", 0.0)]
)
def test_bad_tolerances(func, name, value):
    with pytest.raises(InputError, match=f"`{name}`"):
        func(flapping(), **{name: value})


@pytest.mark.parametrize(
    "kwargs, error, name",
    [
        (dict(n_harmonics=0), InputError, "n_harmonics"),
        (dict(n_harmonics=4.0), InputTypeError, "n_harmonics"),
        (dict(tol=0.0), InputError, "tol"),
        (dict(tol=2.0), InputError, "tol"),
    ],
)
def test_fourier_bad_arguments(kwargs, error, name):
    with pytest.raises(error, match=f"`{name}`"):
        fourier_periodic(flapping(), **kwargs)


@pytest.mark.parametrize("gamma", [16.01, 20.0, 1e6, 1e10, 1e300, 1.7e308])
def test_exact_hover_exponents_keep_their_digits_for_large_lock_numbers(gamma):
    # -a + sqrt(a^2 - 1) cancelled: gamma = 1e8 gave -8.009e-8 for -8.000e-8, 1e10 gave 0 ("marginally
    # stable"), and 1e300 overflowed to inf + nan j
    import warnings
    from fractions import Fraction

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        eta = exact_hover_exponents(gamma)
    a = Fraction(gamma) / 16
    # the roots of x^2 + 2 a x + 1: their product is 1 and their sum -2 a (exact rationals)
    assert np.all(eta.imag == 0) and eta.real[0] > eta.real[1]
    assert abs(float(Fraction(eta.real[0]) * Fraction(eta.real[1]) - 1)) < 4e-16
    assert abs(float((Fraction(eta.real[0]) + Fraction(eta.real[1])) / (-2 * a) - 1)) < 4e-16


def test_exact_hover_exponents_rejects_bad_gamma():
    with pytest.raises(InputError, match="`gamma`"):
        exact_hover_exponents(-1.0)


def test_error_measures_are_zero_on_the_reference_and_see_a_perturbation(eq49):
    import rotortfe as rt

    system, _, ref = eq49
    e = rt.reference.periodic_error(rt.periodic(system, 4, 10), ref)
    assert 0.0 < e < 1e-6
    assert rt.reference.periodic_error(rt.periodic(system, 4, 6), ref) > 10 * e  # a coarser mesh shows
    eta = rt.floquet(system, 4, 10).exponents
    assert rt.reference.exponent_error(eta, eta[::-1]) == 0.0  # order does not matter
    assert rt.reference.exponent_error(eta + 1e-7, eta) == pytest.approx(1e-7, rel=1e-6)


def test_exponent_error_pairs_repeated_exponents_by_distance():
    # two identical uncoupled oscillators: each exponent is double, and the members of a
    # conjugate pair have real parts equal only to roundoff (sorting by real part swapped them)
    import rotortfe as rt

    system = LinearSystem(np.eye(2), 0.1 * np.eye(2), 2 * np.eye(2))
    eta = rt.floquet(system, nt=8, ns=12).exponents
    assert rt.reference.exponent_error(eta, floquet_ivp(system).exponents) < 1e-11
    # the smallest max distance over pairings, whatever the order
    a = np.array([0.0, 1.0, 1j])
    assert rt.reference.exponent_error(a, a[[2, 0, 1]] + 1e-3) == pytest.approx(1e-3)
    assert rt.reference.exponent_error([0.0, 1.0], [0.6, 1.6]) == pytest.approx(0.6)


@pytest.mark.parametrize(
    "a, b, name",
    [
        ([1.0, 2.0], [1.0], "reference_exponents"),
        ([[1.0, 2.0]], [1.0, 2.0], "exponents"),
        ([1.0, np.nan], [1.0, 2.0], "exponents"),
        ([], [], "exponents"),
    ],
)
def test_exponent_error_bad_arguments(a, b, name):
    import rotortfe as rt

    with pytest.raises(InputError, match=f"`{name}`"):
        rt.reference.exponent_error(a, b)


def test_fourier_converges_for_a_constant_response():
    # constant coefficients and forcing: q = K^-1 F, q' = 0 (roundoff); the q' change is measured
    # against (2 pi / T) max|q| then, not against max|q'| ~ 1e-17 (which never converged)
    K = np.array([[2.0, -0.5], [-0.5, 1.0]])
    F = np.array([1.0, 0.0])
    system = LinearSystem(np.eye(2), np.diag([0.1, 0.3]), K, F)
    ref = fourier_periodic(system)
    psi = np.linspace(0.0, 2 * np.pi, 7)
    np.testing.assert_allclose(ref.q(psi), np.broadcast_to(np.linalg.solve(K, F), (7, 2)), atol=1e-14)

    import rotortfe as rt

    r = rt.periodic(system, tol=1e-10)
    assert rt.reference.periodic_error(r, ref) <= 1e-10


def test_exact_hover_exponents_compare_with_floquet_as_documented():
    from rotortfe import floquet
    from rotortfe.floquet import exponents_from_multipliers
    from rotortfe.reference import exponent_error

    exact = exact_hover_exponents(5.0)
    principal = exponents_from_multipliers(np.exp(2 * np.pi * exact), 2 * np.pi)
    eta = floquet(flapping(gamma=5.0, mu=0.0), 8, 12).exponents
    assert exponent_error(eta, principal) < 1e-12


def test_periodic_ivp_refuses_a_growth_that_buries_the_other_modes():
    # q'' + 0.05 q' - 49 q = 1 (growth 1e19 per period): single shooting returned q0 = -0.00255
    # where it is -1/49, without a word
    from rotortfe.errors import NumericalError

    with pytest.raises(NumericalError, match=r"grow by 1\.\de\+19 over one period"):
        periodic_ivp(LinearSystem(1.0, 0.05, -49.0, F=1.0))
    # a moderate growth (2.9e5) is still resolved
    r = periodic_ivp(LinearSystem(1.0, 0.05, -4.0, F=1.0))
    assert r.q0[0] == pytest.approx(-0.25, rel=1e-9)


def test_periodic_error_refuses_results_of_different_systems_and_non_results():
    import rotortfe as rt
    from rotortfe.reference import fourier_periodic, periodic_error

    # a 1-DOF result against a 2-DOF reference broadcast to an "error" of 1.11; an int raised AttributeError
    r = rt.periodic(rt.models.flapping(), 4, 6)
    with pytest.raises(rt.errors.InputError, match=r"same system: .* \(20, 1\) against the reference's \(20, 2\)"):
        periodic_error(r, fourier_periodic(rt.models.blade_chain(2)))
    with pytest.raises(rt.errors.InputError, match="same period"):
        periodic_error(r, fourier_periodic(rt.LinearSystem(1.0, 0.1, 1.0, lambda p: np.cos(2 * p)[:, None], period=np.pi)))
    with pytest.raises(rt.errors.InputTypeError, match="`result` must be a periodic result"):
        periodic_error(3, 4)


def test_the_ivp_references_refuse_rtol_below_dop853s_floor_and_evaluate_like_the_other_results():
    # rtol = 1e-20 passed scipy's "rtol too small" UserWarning on; the IVP result raised raw numpy
    # errors for [] ("need at least one array"), [1j] and ['a'] where the other results do not
    import rotortfe as rt
    from rotortfe.reference import periodic_ivp, transition_matrix_ivp
    from rotortfe.reference_nonlinear import periodic_shooting

    b = rt.models.flapping()
    for call in (lambda: periodic_ivp(b, rtol=1e-20), lambda: transition_matrix_ivp(b, rtol=1e-15),
                 lambda: periodic_shooting(rt.NonlinearSystem(1.0, lambda q, v, p: q + 0.1 * v), rtol=1e-16)):
        with pytest.raises(InputError, match="`rtol` must be >= 2.2"):
            call()
    r = periodic_ivp(b)
    assert r.q([]).shape == (0, 1) and r.qdot([]).shape == (0, 1)
    assert rt.periodic(b, 4, 6).q([]).shape == (0, 1)
    for bad, exc in (([1j], InputTypeError), (["a"], InputTypeError), ([np.nan], InputError)):
        with pytest.raises(exc, match="`psi`"):
            r.q(bad)
