"""Shooting and Fourier-collocation references for nonlinear periodic solutions."""

import numpy as np
import pytest
from scipy.linalg import expm

import rotortfe
from rotortfe import reference_nonlinear as rn
from rotortfe.errors import ConvergenceError, InputTypeError

# A forced Duffing pair with a known periodic solution q*(psi) (manufactured forcing).
C = np.array([[0.3, 0.1], [0.0, 0.2]])
K = np.array([[2.0, 0.5], [-0.4, 1.5]])
EPS = 0.7


def q_star(psi):
    return np.stack([0.3 * np.cos(psi) + 0.1, 0.2 * np.sin(2 * psi) - 0.05 * np.cos(psi)], axis=1)


def qd_star(psi):
    return np.stack([-0.3 * np.sin(psi), 0.4 * np.cos(2 * psi) + 0.05 * np.sin(psi)], axis=1)


def qdd_star(psi):
    return np.stack([-0.3 * np.cos(psi), -0.8 * np.sin(2 * psi) + 0.05 * np.cos(psi)], axis=1)


def g_duffing(q, v, psi):
    f = qdd_star(psi) + qd_star(psi) @ C.T + q_star(psi) @ K.T + EPS * q_star(psi) ** 3
    return v @ C.T + q @ K.T + EPS * q**3 - f


DUFFING = rotortfe.NonlinearSystem(np.eye(2), g_duffing)


def test_shooting_recovers_manufactured_solution():
    res = rn.periodic_shooting(DUFFING)
    psi = np.linspace(0, 2 * np.pi, 41)
    err = np.max(np.abs(res.q(psi) - q_star(psi))) / np.max(np.abs(q_star(psi)))
    assert err < 1e-9, f"relative error {err:.2e}"
    assert np.max(np.abs(res.qdot(psi) - qd_star(psi))) < 1e-9
    # Newton on the flow map converges quadratically: the last defect is tiny
    assert res.residual_history[-1] < 1e-10
    assert len(res.residual_history) <= 8


def test_fourier_recovers_manufactured_solution_and_agrees_with_shooting():
    res = rn.periodic_fourier(DUFFING, 31)
    psi = np.linspace(0, 2 * np.pi, 41)
    assert np.max(np.abs(res.q(psi) - q_star(psi))) < 1e-12
    assert np.max(np.abs(res.qdot(psi) - qd_star(psi))) < 1e-11


def test_transition_matrix_of_a_linear_constant_system_is_expm():
    sys_lin = rotortfe.NonlinearSystem(np.eye(2), lambda q, v, psi: v @ C.T + q @ K.T)
    phi = rn.transition_matrix_shooting(sys_lin, np.zeros(4))
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]])
    assert np.max(np.abs(phi - expm(2 * np.pi * a))) < 1e-10
    res = rn.periodic_shooting(sys_lin)
    s = np.linalg.eigvals(a)
    assert np.allclose(np.sort_complex(res.multipliers), np.sort_complex(np.exp(2 * np.pi * s)), atol=1e-10)
    # exponents sorted by descending real part
    assert np.all(np.diff(res.exponents.real) <= 1e-14)


def test_shooting_nonconvergence_raises_with_residual():
    with pytest.raises(ConvergenceError, match="did not converge") as exc:
        rn.periodic_shooting(DUFFING, guess=[2.0, -2.0, 1.0, 1.0], max_iter=1)
    assert exc.value.residual > 0


def test_rejects_a_linear_system():
    with pytest.raises(InputTypeError, match="system"):
        rn.periodic_shooting(rotortfe.LinearSystem(1.0, 0.1, 1.0))


def test_floquet_exponents_checks_its_input():
    from rotortfe.errors import InputError, InputTypeError
    from rotortfe.reference_nonlinear import floquet_exponents

    lam, eta, vec = floquet_exponents(np.diag([0.5, 2.0]), 2 * np.pi)
    np.testing.assert_allclose(np.sort(eta.real), np.log([0.5, 2.0]) / (2 * np.pi))
    with pytest.raises(InputTypeError, match="`transition_matrix` must be array_like of numbers"):
        floquet_exponents("x", 1.0)  # was numpy's TypeError from isfinite
    with pytest.raises(InputError, match="must be square"):
        floquet_exponents(np.ones((2, 3)), 1.0)
    with pytest.raises(InputError, match="`period` must be > 0"):
        floquet_exponents(np.eye(2), 0.0)


def test_shooting_checks_its_tolerances_and_takes_a_solution_as_guess():
    import rotortfe as rt

    s = rt.NonlinearSystem(1.0, lambda q, v, p: q + 0.2 * v + 0.3 * q**3 - np.cos(p)[:, None])
    for name, value in (("tol", -1.0), ("tol", "a"), ("atol", -1.0)):
        with pytest.raises((rt.errors.InputError, rt.errors.InputTypeError), match=f"`{name}`"):
            rn.periodic_shooting(s, **{name: value})
    fe = rt.periodic(s, 8, 10)
    ref = rn.periodic_shooting(s, guess=fe)  # (periodic() took a shooting result as x0, not the reverse)
    assert abs(ref.x0[0] - fe.q0[0]) < 1e-8


def test_shooting_converges_from_rest_where_the_capped_step_diverged():
    # (the step was only capped at 10: a forced Duffing oscillator diverged to |x(T) - x(0)| = 82 in
    # 25 iterations from the default guess; the backtracking now acts on that defect)
    import rotortfe as rt
    from rotortfe.reference_nonlinear import periodic_shooting

    duffing = rt.NonlinearSystem(np.eye(1), lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.4 * np.cos(p)[:, None])
    shot = periodic_shooting(duffing)
    tfe = rt.periodic(duffing, 16, 12)
    np.testing.assert_allclose(shot.x0, np.r_[tfe.q0, tfe.qdot0], atol=1e-9)
    assert list(shot.residual_history) == sorted(shot.residual_history, reverse=True)  # the defect only falls


def test_fourier_collocation_takes_a_solution_as_its_guess():
    # (a PeriodicResult was refused as "dtype object"; periodic_shooting and periodic(x0=) take one)
    import rotortfe as rt
    from rotortfe.reference_nonlinear import periodic_fourier

    duffing = rt.NonlinearSystem(np.eye(1), lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.4 * np.cos(p)[:, None])
    tfe = rt.periodic(duffing, 16, 12)
    fourier = periodic_fourier(duffing, guess=tfe)
    assert abs(fourier.q(0.0)[0, 0] - tfe.q0[0]) < 1e-9
    w = 1.2
    fast = rt.NonlinearSystem(np.eye(1), lambda q, v, p: 0.1 * v + q - 0.4 * np.cos(w * p)[:, None], period=2 * np.pi / w)
    with pytest.raises(rt.errors.InputError, match="`guess` has period"):
        periodic_fourier(fast, guess=tfe)
