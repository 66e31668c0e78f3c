"""LinearSystem / NonlinearSystem construction and input checks."""

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.errors import InputError, InputTypeError, RotorTFEError


def test_constant_and_callable_coefficients_evaluate_with_shapes():
    s = rt.LinearSystem(np.eye(2), np.zeros((2, 2)), lambda p: np.stack([np.eye(2) * (1 + np.cos(x)) for x in p]), [1.0, 0.0])
    psi = np.linspace(0, 1, 5)
    assert s.nd == 2
    assert s.damping(psi).shape == (5, 2, 2)
    assert s.stiffness(psi).shape == (5, 2, 2)
    assert s.forcing(psi).shape == (5, 2)
    np.testing.assert_allclose(s.stiffness(psi)[:, 0, 0], 1 + np.cos(psi))
    assert not s.is_constant


def test_scalars_give_one_dof():
    s = rt.LinearSystem(2.0, 0.1, 3.0, 1.0)
    assert s.nd == 1 and s.M.shape == (1, 1)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(M=[[1.0, 0.0], [0.0, 0.0]], C=np.zeros((2, 2)), K=np.eye(2)), InputError, "`M` must be invertible"),
        (dict(M=[[np.nan]], C=[[0.0]], K=[[1.0]]), InputError, "`M` must be finite"),
        (dict(M=[1.0, 2.0], C=[[0.0]], K=[[1.0]]), InputError, "`M` must be a square"),
        (dict(M=[[1.0]], C=np.zeros((2, 2)), K=[[1.0]]), InputError, "`C` must have shape"),
        (dict(M=[[1.0]], C=[[0.0]], K=[[np.inf]]), InputError, "`K` must be finite"),
        (dict(M=[[1.0]], C=[[0.0]], K=[[1.0]], F=[1.0, 2.0]), InputError, "`F` must have shape"),
        (dict(M=[[1.0]], C=[[0.0]], K=[[1.0]], period=0.0), InputError, "`period` must be > 0"),
        (dict(M=[[1.0]], C=[[0.0]], K=[[1.0]], period=-1.0), InputError, "`period`"),
        (dict(M=[["a"]], C=[[0.0]], K=[[1.0]]), InputTypeError, "`M`"),
    ],
)
def test_bad_system_input(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        rt.LinearSystem(**kwargs)


def test_bad_callables_are_caught_at_evaluation_with_the_name():
    s = rt.LinearSystem([[1.0]], lambda p: np.zeros((len(p), 2, 2)), [[1.0]])
    with pytest.raises(InputError, match=r"`C`\(psi\) must return shape"):
        rt.periodic(s, 2, 4)
    s = rt.LinearSystem([[1.0]], [[0.1]], [[1.0]], lambda p: np.full((len(p), 1), np.nan))
    with pytest.raises(InputError, match=r"`F`\(psi\) returned non-finite"):
        rt.periodic(s, 2, 4)


def test_all_errors_share_one_base():
    for name in ("InputError", "InputTypeError", "NoUniquePeriodicSolution", "ConvergenceError", "SingularMatrixError"):
        assert issubclass(getattr(rt.errors, name), RotorTFEError)


def test_state_matrix():
    s = rt.LinearSystem([[2.0]], [[0.4]], [[8.0]])
    A = s.state_matrix([0.0])[0]
    np.testing.assert_allclose(A, [[0, 1], [-4.0, -0.2]])


def test_nonlinear_system_jacobian_methods():
    g = lambda q, v, p: q**3 + 0.1 * v  # noqa: E731 - complex-step safe
    s = rt.NonlinearSystem([[1.0]], g)
    assert s.jacobian_method == "complex-step"
    jq, jv = s.jacobians(np.array([[2.0]]), np.array([[0.0]]), np.array([0.0]))
    np.testing.assert_allclose(jq[0, 0, 0], 12.0, rtol=1e-14)
    np.testing.assert_allclose(jv[0, 0, 0], 0.1, rtol=1e-14)
    s2 = rt.NonlinearSystem([[1.0]], lambda q, v, p: np.abs(q) ** 3 + 0.1 * np.real(v))
    assert s2.jacobian_method == "finite-difference"
    jq, _ = s2.jacobians(np.array([[2.0]]), np.array([[0.0]]), np.array([0.0]))
    np.testing.assert_allclose(jq[0, 0, 0], 12.0, rtol=1e-8)
    with pytest.raises(InputTypeError, match="`g` must be a callable"):
        rt.NonlinearSystem([[1.0]], 3.0)


def test_fused_residual_and_jacobian_is_checked_and_used():
    g = lambda q, v, p: q**3 + 0.1 * v  # noqa: E731
    jac = lambda q, v, p: (3 * q[:, :, None] ** 2, np.full((q.shape[0], 1, 1), 0.1))  # noqa: E731
    both = lambda q, v, p: (g(q, v, p), *jac(q, v, p))  # noqa: E731
    s = rt.NonlinearSystem([[1.0]], g, jac, g_and_jacobian=both)
    q, v, p = np.array([[2.0], [1.0]]), np.array([[0.0], [1.0]]), np.array([0.0, 1.0])
    got = s.residual_and_jacobians(q, v, p)
    want = (s.residual(q, v, p), *s.jacobians(q, v, p))
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
    plain = rt.NonlinearSystem([[1.0]], g, jac)  # no fused callable: residual, then jacobians
    for a, b in zip(plain.residual_and_jacobians(q, v, p), want):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputTypeError, match="`g_and_jacobian` must be None or a callable"):
        rt.NonlinearSystem([[1.0]], g, jac, g_and_jacobian=1.0)
    with pytest.raises(InputError, match="`g_and_jacobian` needs `jacobian`"):
        rt.NonlinearSystem([[1.0]], g, g_and_jacobian=both)
    bad = rt.NonlinearSystem([[1.0]], g, jac, g_and_jacobian=lambda q, v, p: (np.zeros(3), *jac(q, v, p)))
    with pytest.raises(InputError, match=r"`g_and_jacobian` must return g of shape \(2, 1\)"):
        bad.residual_and_jacobians(q, v, p)
    nan = rt.NonlinearSystem([[1.0]], g, jac, g_and_jacobian=lambda q, v, p: (np.full((2, 1), np.nan), *jac(q, v, p)))
    with pytest.raises(InputError, match="non-finite"):
        nan.residual_and_jacobians(q, v, p)
