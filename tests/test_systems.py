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


def test_a_callable_returning_one_value_for_all_azimuths_is_refused():
    """An outside review: lambda p: [[2 + cos(p[0])]] was broadcast as a constant K = 3 (q0 0.333 for a
    periodic response), and F returning (ND,) for a 2-DOF system likewise."""
    s = rt.LinearSystem(1.0, 0.1, lambda p: np.array([[2 + np.cos(p[0])]]), 1.0)
    with pytest.raises(InputError, match=r"`K`\(psi\) returned one value of shape \(1, 1\) for \d+ azimuths psi; "
                                         r"it must return shape \(\d+, 1, 1\).*pass the array itself"):
        rt.periodic(s, 4, 8)
    s2 = rt.LinearSystem(np.eye(2), 0.1 * np.eye(2), np.eye(2), lambda p: np.array([1.0, np.sin(p[0])]))
    with pytest.raises(InputError, match=r"`F`\(psi\) returned one value of shape \(2,\)"):
        rt.periodic(s2, 4, 8)
    # for a single azimuth one value is the same numbers: accepted
    np.testing.assert_array_equal(s.stiffness([0.5]), [[[2 + np.cos(0.5)]]])


def test_the_azimuths_a_callable_gets_are_read_only():
    """C, K and F get the same psi: a K that scaled it in place (p *= 2) changed the psi F saw
    (q0 -0.495 for 0.990, without a word)."""

    def stiffness(p):
        p *= 2.0
        return np.ones((p.size, 1, 1))

    s = rt.LinearSystem(1.0, 0.1, stiffness, lambda p: np.cos(p)[:, None])
    with pytest.raises(InputTypeError, match=r"`K` must be a callable .*read-only.*\(psi is read-only: it is shared by "
                                             r"C, K and F; copy it to change it\)"):
        rt.periodic(s, 4, 8)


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


def _abs_duffing(jacobian=None):
    """q'' + 0.1 q' + q + 0.5 |q| q = cos(psi): real-valued but not complex-analytic in q."""
    g = lambda q, v, p: 0.1 * v + q + 0.5 * np.abs(q) * q - np.cos(p)[:, None]  # noqa: E731
    return rt.NonlinearSystem(1.0, g, jacobian)


def test_complex_step_falls_back_to_finite_differences_when_g_is_not_analytic():
    # |q| keeps the imaginary part real-valued: complex step would give 1 + 0.5|q| instead of 1 + |q|
    s = _abs_duffing()
    assert s.jacobian_method == "finite-difference"
    jq, jv = s.jacobians(np.array([[0.7], [-0.4]]), np.zeros((2, 1)), np.zeros(2))
    np.testing.assert_allclose(jq[:, 0, 0], [1.7, 1.4], rtol=1e-8)
    np.testing.assert_allclose(jv[:, 0, 0], 0.1, rtol=1e-8)
    sol = rt.periodic(s, nt=8, ns=10)  # Newton converges with the right Jacobian
    assert sol.solver == "newton" and sol.residual_history[-1] < 1e-12
    exact = _abs_duffing(lambda q, v, p: (1.0 + np.abs(q)[:, :, None], np.full((q.shape[0], 1, 1), 0.1)))
    ref = rt.periodic(exact, nt=8, ns=10)
    np.testing.assert_allclose(sol.q_nodes, ref.q_nodes, atol=1e-11)
    f, fref = (rt.floquet(rt.linearize(S, r), 8, 10) for S, r in ((s, sol), (exact, ref)))
    np.testing.assert_allclose(np.sort_complex(f.exponents), np.sort_complex(fref.exponents), atol=1e-8)


def test_complex_step_probe_catches_a_cast_to_float_and_keeps_analytic_g():
    # the linear terms propagate the imaginary part, the cast drops that of q**3
    cast = rt.NonlinearSystem(1.0, lambda q, v, p: np.asarray(q, dtype=float) ** 3 + q + 0.1 * v - np.cos(p)[:, None])
    assert cast.jacobian_method == "finite-difference"
    jq, _ = cast.jacobians(np.array([[2.0]]), np.zeros((1, 1)), np.zeros(1))
    np.testing.assert_allclose(jq[0, 0, 0], 13.0, rtol=1e-8)
    # 2 DOF, the non-analytic term in the equation of small scale only: checked per equation
    two = rt.NonlinearSystem(np.eye(2), lambda q, v, p: np.stack([1e6 * q[:, 0] + v[:, 0], np.abs(q[:, 1]) * q[:, 0] + v[:, 1]], 1))
    assert two.jacobian_method == "finite-difference"
    duffing = rt.NonlinearSystem(1.0, lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - np.cos(p)[:, None])
    assert duffing.jacobian_method == "complex-step"
    big_forcing = rt.NonlinearSystem(1.0, lambda q, v, p: 1e8 * np.cos(p)[:, None] + 1e-3 * q**3 + v)
    assert big_forcing.jacobian_method == "complex-step"  # FD roundoff of a large g is no disagreement
    assert rt.models.flap_lag(0.4, 0.04, 0.2, jacobian="complex-step").jacobian_method == "complex-step"
    assert rt.models.flap_lag(0.4, 0.04, 0.2, jacobian="complex-step", inertia="full").jacobian_method == "complex-step"


def _cubic(jacobian=None, g_and_jacobian=None):
    g = lambda q, v, p: q**3 + 0.1 * v - np.cos(p)[:, None]  # noqa: E731
    jac = jacobian or (lambda q, v, p: (3 * q[:, :, None] ** 2, np.full((q.shape[0], 1, 1), 0.1)))
    return rt.NonlinearSystem(1.0, g, jac, g_and_jacobian=g_and_jacobian)


@pytest.mark.parametrize(
    "jacobian, match",
    [
        (lambda q, v, p: (np.full((q.shape[0], 1, 1), np.nan), np.zeros((q.shape[0], 1, 1))),
         r"`jacobian` returned non-finite values \(NaN or inf\), first at psi = 0\.5"),
        (lambda q, v, p: np.ones((3, 3)), r"`jacobian` must return a pair \(dg_dq, dg_dqdot\) of arrays of shape \(3, 1, 1\), got ndarray of shape \(3, 3\)"),
        (lambda q, v, p: np.ones((q.shape[0], 1, 1)), r"must return a pair .* got ndarray of shape \(3, 1, 1\)"),
        (lambda q, v, p: None, r"must return a pair .* got NoneType"),
        (lambda q, v, p: (3 * q**2, np.full((q.shape[0], 1), 0.1)), r"`jacobian` must return dg_dq and dg_dqdot of shape \(3, 1, 1\) .* got \(3, 1\) and \(3, 1\)"),
    ],
)
def test_user_jacobian_output_is_checked(jacobian, match):
    s = _cubic(jacobian)
    q, v, p = np.array([[2.0], [1.0], [0.0]]), np.zeros((3, 1)), np.array([0.5, 1.0, 2.0])
    with pytest.raises(InputError, match=match):
        s.jacobians(q, v, p)
    with pytest.raises(InputError, match="`jacobian`"):  # and so in Newton, not as a resonance or a reshape error
        rt.periodic(s, 4, 6)


def test_fused_jacobian_output_is_checked():
    g = lambda q, v, p: q**3 + 0.1 * v - np.cos(p)[:, None]  # noqa: E731
    q, v, p = np.array([[2.0], [1.0]]), np.zeros((2, 1)), np.array([0.5, 1.0])
    pair = _cubic(g_and_jacobian=lambda q, v, p: (g(q, v, p), np.ones((2, 1, 1))))
    with pytest.raises(InputError, match=r"`g_and_jacobian` must return a triple .* got tuple of length 2"):
        pair.residual_and_jacobians(q, v, p)
    flat = _cubic(g_and_jacobian=lambda q, v, p: (g(q, v, p), np.ones((2, 1, 1)), np.ones((2, 1))))
    with pytest.raises(InputError, match=r"`g_and_jacobian` must return dg_dq and dg_dqdot of shape \(2, 1, 1\)"):
        flat.residual_and_jacobians(q, v, p)
    inf = _cubic(g_and_jacobian=lambda q, v, p: (g(q, v, p), np.ones((2, 1, 1)), np.full((2, 1, 1), np.inf)))
    with pytest.raises(InputError, match="`g_and_jacobian` returned non-finite"):
        inf.residual_and_jacobians(q, v, p)


def _forced(omega, period=2 * np.pi):
    return rt.LinearSystem(1.0, 0.1, 1.0, lambda p: np.cos(omega * p)[:, None], period=period)


def test_coefficients_of_another_period_are_refused_by_the_periodic_solvers():
    """A forcing cos(1.2 psi) left at the default period 2 pi was solved silently as if periodic."""
    s = _forced(1.2)
    for solve in (lambda: rt.periodic(s, 4, 8), lambda: rt.periodic(s, tol=1e-6), lambda: rt.assemble(s, 4, 8),
                  lambda: rt.reference.fourier_periodic(s), lambda: rt.reference.periodic_ivp(s)):
        with pytest.raises(InputError, match=r"`F` is not periodic with period T = 6.28319.*2 pi / omega"):
            solve()
    stiff = rt.LinearSystem(1.0, 0.1, lambda p: (1 + 0.3 * np.cos(1.2 * p))[:, None, None])
    with pytest.raises(InputError, match="`K` is not periodic"):
        rt.floquet(stiff, 4, 8)
    duffing = rt.NonlinearSystem(1.0, lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - np.cos(1.2 * p)[:, None])
    with pytest.raises(InputError, match="`g` is not periodic .* at q = q' = 0 "):
        rt.periodic(duffing, 8, 12)
    # the right period passes, and march needs no periodicity
    assert rt.periodic(_forced(1.2, period=2 * np.pi / 1.2), 4, 8).rcond > 0.1
    assert np.isfinite(rt.march(s, [0.0], [0.0], nt=4, ns=8).q_end).all()


def test_a_jump_at_psi_0_is_periodic_and_a_table_on_0_T_is_told_how_to_wrap():
    square = rt.LinearSystem(1.0, 0.5, 2.0, lambda p: np.sign(np.sin(p))[:, None])
    square.check_periodic()  # sign(sin 0) = 0, sign(sin 2 pi) = -1: compared at interior points only
    grid = np.linspace(0.0, 2 * np.pi, 65)
    table = rt.LinearSystem(1.0, 0.5, 2.0, lambda p: np.interp(p, grid, np.cos(grid))[:, None])
    with pytest.raises(InputError, match=r"evaluate it at psi % T"):
        rt.periodic(table, 4, 8)
    wrapped = rt.LinearSystem(1.0, 0.5, 2.0, lambda p: np.interp(p % (2 * np.pi), grid, np.cos(grid))[:, None])
    rt.periodic(wrapped, 4, 8)


def test_the_periodicity_check_runs_once_per_system():
    calls = []

    def forcing(p):
        calls.append(p.size)
        return np.cos(p)[:, None]

    s = rt.LinearSystem(1.0, 0.1, 1.0, forcing)
    rt.periodic(s, 4, 8)
    first = len(calls)
    rt.periodic(s, 4, 8)
    assert len(calls) == first + 1  # the second solve evaluates F for its elements only


def test_a_callable_that_fails_beyond_the_period_is_not_checked():
    table = np.cos(np.linspace(0.0, 2 * np.pi, 65))

    def forcing(p):  # defined on [0, 2 pi] only: an index beyond the table raises IndexError
        return table[np.round(p / (2 * np.pi) * 64).astype(int)][:, None]

    s = rt.LinearSystem(1.0, 0.5, 2.0, forcing)
    assert rt.periodic(s, 4, 8).rcond > 0.1


def test_a_system_keeps_its_own_read_only_arrays():
    """LinearSystem kept the caller's K: changing K afterwards changed the frozen system's answer."""
    K = np.array([[1.0]])
    s = rt.LinearSystem(1.0, 0.1, K, 1.0)
    before = rt.periodic(s, 2, 6).q0.copy()
    K[0, 0] = 4.0
    np.testing.assert_array_equal(rt.periodic(s, 2, 6).q0, before)
    for name in ("M", "C", "K", "F"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(s, name)[...] = 0.0
    n = rt.NonlinearSystem(np.eye(2), lambda q, qd, p: q)
    with pytest.raises(ValueError, match="read-only"):
        n.M[0, 0] = 2.0



@pytest.mark.parametrize("make", [
    lambda: rt.models.flapping(mu=0.3),
    lambda: rt.models.blade_chain(nd=3, coupling=0.3),
    lambda: rt.models.synthetic.random_system(7),
    lambda: rt.LinearSystem([[1.0, 0.1], [0.1, 2.0]], np.eye(2), [[3.0, 1.0], [1.0, 4.0]], [1.0, 0.5]),
], ids=["flapping", "blade_chain", "random_system", "constant"])
def test_model_systems_pickle_and_copy_with_read_only_arrays(make):
    """The models held closures: pickle refused them, so no system could go to a worker process
    (``sweep(rt.models.flapping, grid)`` failed at every point)."""
    import copy
    import pickle

    s = make()
    want = rt.periodic(s, 3, 7)
    for other in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        assert other is not s and other.nd == s.nd
        got = rt.periodic(other, 3, 7)
        np.testing.assert_array_equal(got.element_nodes, want.element_nodes)
        np.testing.assert_array_equal(got.qdot_ends, want.qdot_ends)
        for name in ("M", "C", "K", "F"):
            value = getattr(other, name)
            if isinstance(value, np.ndarray):
                with pytest.raises(ValueError, match="read-only"):
                    value[...] = 0.0


def test_a_nonlinear_system_pickles_with_a_read_only_mass():
    import copy
    import pickle

    s = rt.models.flap_lag(mu=0.2, inflow=0.05, theta0=0.2)
    q, qd, psi = np.full((3, 2), 0.01), np.zeros((3, 2)), np.array([0.0, 1.0, 2.0])
    for other in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        assert other.jacobian_method == s.jacobian_method
        np.testing.assert_array_equal(other.residual(q, qd, psi), s.residual(q, qd, psi))
        with pytest.raises(ValueError, match="read-only"):
            other.M[0, 0] = 2.0


def test_a_linearized_system_pickles():
    """linearize() built its C and K from closures: a flap-lag stability system could not go to a worker."""
    import pickle

    s = rt.models.flap_lag(mu=0.2, inflow=0.05, theta0=0.2)
    lin = rt.linearize(s, rt.periodic(s, 4, 8))
    other = pickle.loads(pickle.dumps(lin))
    np.testing.assert_array_equal(rt.floquet(other, 6, 8).exponents, rt.floquet(lin, 6, 8).exponents)

def test_a_complex_coefficient_callable_is_refused():
    s = rt.LinearSystem(1.0, 0.1, lambda p: (1.0 + 0j * p)[:, None, None], 1.0)
    with pytest.raises(InputTypeError, match="complex values"):
        rt.periodic(s, 4, 8)


def test_the_invertibility_test_of_M_does_not_depend_on_units():
    """diag(1e-7, 1e6) is as invertible as the identity (a change of units q = D p scales M as D M D)."""
    s = rt.LinearSystem(np.diag([1e-7, 1e6]), np.diag([1e-8, 1e5]), np.diag([2e-7, 2e6]), [1e-7, 1e6])
    r = rt.periodic(s, 4, 8)
    np.testing.assert_allclose(r.q0, [0.5, 0.5], rtol=1e-12)  # the static deflection F / K in both units
    np.testing.assert_allclose(r.qdot0, [0.0, 0.0], atol=1e-12)
    with pytest.raises(InputError, match=r"after scaling its diagonal to 1\) is .* \(> 1e12\)"):
        rt.LinearSystem([[1.0, 1.0], [1.0, 1.0 + 1e-14]], np.zeros((2, 2)), np.eye(2))


def test_a_nonlinear_g_returning_nested_lists_is_differentiated():
    g = lambda q, v, p: (q + 0.1 * v - np.column_stack([np.cos(p), 0 * p])).tolist()  # noqa: E731
    s = rt.NonlinearSystem(np.eye(2), g)
    r = rt.periodic(s, 4, 8)
    # q'' + 0.1 q' + q = cos psi: q = sin(psi) / 0.1 = 10 sin psi, so q(0) = 0, q'(0) = 10
    np.testing.assert_allclose(r.qdot0, [10.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(r.q0, [0.0, 0.0], atol=1e-8)


def _in_units(d, seed=12):
    """One 4-DOF periodic system written in the units q = D p, D = diag(d): the same physics for any d."""
    nd = 4
    rng = np.random.default_rng(seed)
    A, Sm, B, S = rng.standard_normal((4, nd, nd))
    M0 = A @ A.T / nd + np.eye(nd) + 0.3 * (Sm - Sm.T)
    K0 = B @ B.T / nd + np.diag(np.linspace(1, 4, nd))
    C0 = 0.5 * (S - S.T) + 0.05 * (M0 + M0.T) / 2
    K1, K2 = 0.3 * rng.standard_normal((2, nd, nd))
    f0, f1 = rng.standard_normal((2, nd))
    D = np.diag(d)
    return rt.LinearSystem(D @ M0 @ D, D @ C0 @ D,
                           lambda p: D @ (K0 + np.cos(p)[:, None, None] * K1 + np.sin(2 * p)[:, None, None] * K2) @ D,
                           lambda p: (np.outer(np.cos(p), f0) + np.outer(np.sin(p), f1)) @ D)


def test_a_change_of_units_of_the_dofs_costs_no_digits():
    """D = diag(1e-3, 0.1, 10, 100): the condensation's LU pivoted by the units (6e-9 off at (8, 16)
    against 3e-13), floquet's eigenvector conditioning saw them (floor 2e-6: floquet(tol=1e-6)
    refused) and periodic(tol=1e-10) returned a true error of 3e-9."""
    d = np.array([1e-3, 1e-1, 1e1, 1e2])
    plain, scaled = _in_units(np.ones(4)), _in_units(d)
    ref = rt.reference.fourier_periodic(plain, 64)
    grid = np.linspace(0, 2 * np.pi, 721)
    qmax = np.abs(ref.q(grid) / d).max()

    def error(r):  # the error periodic(tol=) bounds, in the scaled units
        vmax = max(np.abs(ref.qdot(grid) / d).max(), qmax)
        return max(np.abs(r.q_nodes - ref.q(r.psi_nodes) / d).max() / qmax,
                   np.abs(r.qdot_ends - ref.qdot(r.psi_ends) / d).max() / vmax)

    assert error(rt.periodic(scaled, 8, 16)) < 1e-11
    assert error(rt.periodic(scaled, tol=1e-10)) <= 1e-10
    eta = np.sort_complex(rt.floquet(plain, 4, 16).exponents)
    assert np.abs(np.sort_complex(rt.floquet(scaled, 4, 16).exponents) - eta).max() < 1e-12
    r = rt.floquet(scaled, tol=1e-6)
    assert np.abs(np.sort_complex(r.exponents) - np.sort_complex(rt.floquet(plain, 8, 20).exponents)).max() <= 1e-6


def test_the_complex_step_check_sees_a_term_that_acts_beyond_the_unit_states():
    # a freeplay spring acting beyond |q| = 0.8 passed the 4 probes in [-1, 1]: complex step
    # gave dg/dq = 1.96 for 6 at q = 1.3, and floquet of the linearized orbit said unstable
    # (multipliers 2.20, 0.28) where it is stable (-0.591 +- 0.517j, as shooting)
    w = 1.3

    def g(q, v, p):
        return 0.1 * v + q + 5 * np.maximum(np.abs(q) - 0.8, 0) ** 2 * np.sign(q) - np.cos(w * p)[:, None]

    def jac(q, v, p):
        return (1 + 10 * np.maximum(np.abs(q) - 0.8, 0))[:, :, None], np.full(q.shape + (1,), 0.1)

    auto = rt.NonlinearSystem(1.0, g, period=2 * np.pi / w)
    exact = rt.NonlinearSystem(1.0, g, jacobian=jac, period=2 * np.pi / w)
    assert auto.jacobian_method == "finite-difference"
    sol = rt.periodic(exact, 32, 8)
    a = rt.floquet(rt.linearize(auto, sol), 32, 8)
    b = rt.floquet(rt.linearize(exact, sol), 32, 8)
    assert a.stable and b.stable
    np.testing.assert_allclose(np.sort_complex(a.multipliers), np.sort_complex(b.multipliers), rtol=0, atol=1e-6)


def test_an_ill_conditioned_mass_matrix_warns_and_a_light_dof_does_not():
    # cond 2e11 (after unit-diagonal scaling) was accepted silently, and q' came out 185 % off on (8, 10)
    import warnings

    e = 1e-9
    with pytest.warns(rt.errors.AccuracyWarning, match=r"`M` is ill-conditioned: .* is 2e\+09"):
        rt.LinearSystem([[1.0, 1.0 - e], [1.0 - e, 1.0]], 0.1 * np.eye(2), np.diag([1.0, 3.0]))
    with pytest.warns(rt.errors.AccuracyWarning, match="`M` is ill-conditioned"):
        rt.NonlinearSystem([[1.0, 1.0 - e], [1.0 - e, 1.0]], lambda q, v, p: q + 0.1 * v)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a light DOF is a change of units, not ill-conditioning
        rt.LinearSystem(np.diag([1e-11, 1.0]), 0.1 * np.eye(2), np.diag([1.0, 3.0]))
        rt.LinearSystem([[1.0, 0.5], [0.5, 1.0]], 0.1 * np.eye(2), np.diag([1.0, 3.0]))


def test_an_empty_mass_matrix_is_refused():
    with pytest.raises(rt.errors.InputError, match=r"ND >= 1, got shape \(0, 0\)"):
        rt.LinearSystem(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)))


def test_a_complex_jacobian_or_a_non_numeric_g_is_refused():
    # a complex Jacobian lost its imaginary part with only numpy's ComplexWarning; an object array
    # from g died in numpy's "ufunc 'isfinite' not supported"
    duff = lambda q, v, p: q + 0.1 * v + 0.5 * q**3 - np.cos(p)[:, None]  # noqa: E731
    jac = lambda q, v, p: ((1 + 1.5 * q**2)[:, :, None] + 5j, np.full((len(p), 1, 1), 0.1 + 3j))  # noqa: E731
    with pytest.raises(rt.errors.InputError, match=r"`jacobian` disagrees .* = 1\.21817\+5j against 1\.21817"):
        rt.NonlinearSystem(1.0, duff, jacobian=jac)  # (the constructor's check cast it to float)
    s = rt.NonlinearSystem(1.0, duff, jacobian=jac, check_jacobian=False)
    with pytest.raises(rt.errors.InputTypeError, match="`jacobian` returned complex values"):
        rt.periodic(s, 4, 6)
    real = lambda q, v, p: ((1 + 1.5 * q**2)[:, :, None] + 0j, np.full((len(p), 1, 1), 0.1 + 0j))  # noqa: E731
    np.testing.assert_allclose(rt.periodic(rt.NonlinearSystem(1.0, duff, jacobian=real), 4, 6).q0,
                               rt.periodic(rt.NonlinearSystem(1.0, duff), 4, 6).q0, rtol=1e-12)
    for g in (lambda q, v, p: np.array(q + 0.1 * v + 1, dtype=object), lambda q, v, p: np.full(q.shape, "a")):
        with pytest.raises(rt.errors.InputTypeError, match="must return an array of real numbers"):
            rt.periodic(rt.NonlinearSystem(1.0, g), 4, 6)
