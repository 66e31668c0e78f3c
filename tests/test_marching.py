"""Marching mode (Eqs. 22-34) and element transfer maps."""

import importlib
import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp

import rotortfe as rt
from rotortfe.errors import InputError, InputTypeError
from rotortfe.marching import element_transfer


def random_constant_system(rng, nd):
    """A random constant-coefficient system with SPD mass (well conditioned)."""
    a = rng.standard_normal((nd, nd))
    M = a @ a.T + nd * np.eye(nd)
    C = 0.3 * rng.standard_normal((nd, nd))
    K = rng.standard_normal((nd, nd)) + 2 * np.eye(nd)
    return rt.LinearSystem(M, C, K)


@settings(max_examples=25, deadline=None)
@given(nd=st.integers(1, 4), seed=st.integers(0, 2**31 - 1))
def test_march_of_constant_system_matches_expm(nd, seed):
    rng = np.random.default_rng(seed)
    s = random_constant_system(rng, nd)
    x0 = rng.standard_normal(2 * nd)
    A = s.state_matrix([0.0])[0]
    exact = sla.expm(A * s.period) @ x0
    r = rt.march(s, x0[:nd], x0[nd:], 16, 10)
    scale = max(1.0, np.abs(exact).max())
    np.testing.assert_allclose(np.concatenate([r.q_end, r.qdot_end]), exact, atol=1e-9 * scale)


def test_forced_periodic_coefficients_vs_solve_ivp():
    s = rt.models.flapping(mu=0.3)
    rhs = lambda t, y: s.state_matrix([t])[0] @ y + np.concatenate([[0.0], s.forcing([t])[0]])  # noqa: E731
    ref = solve_ivp(rhs, (0, 4 * np.pi), [0.01, -0.02], method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    r = rt.march(s, [0.01], [-0.02], 8, 12, revolutions=2)
    np.testing.assert_allclose([r.q_end[0], r.qdot_end[0]], ref, rtol=1e-9)
    assert r.revolutions == 2
    assert r.psi.shape == (2 * 8 * 11 + 1,) and r.q.shape == (2 * 8 * 11 + 1, 1)
    assert r.qdot_ends.shape == (17, 1) and r.psi_ends[-1] == pytest.approx(4 * np.pi)


def test_end_velocity_from_momentum_beats_shape_derivative():
    """Eq. 34: M^-1 lambda is far more accurate than H'(1) p (the issue quotes 20-2500x)."""
    s = rt.models.flapping()
    x = rt.reference.periodic_ivp(s)
    r = rt.march(s, x.q0, x.qdot0, 4, 6)
    tr = element_transfer(s, 4, 6)
    # derivative of the shape functions at the end of the last element
    _, dH = rt.shape_functions([1.0], 6)
    nodes_last = r.q[-6:, 0]
    h = 2 * np.pi / 4
    shape_derivative = (dH @ nodes_last)[0] * 2 / h
    err_momentum = abs(r.qdot_end[0] - x.qdot0[0])
    err_shape = abs(shape_derivative - x.qdot0[0])
    assert tr.T.shape == (4, 2, 2)
    assert err_shape > 20 * err_momentum, (err_shape, err_momentum)


def test_until_periodic_reaches_the_periodic_solution():
    s = rt.models.flapping()
    r = rt.march(s, [0.0], [0.0], 4, 8, until_periodic=True)
    p = rt.periodic(s, 4, 8)
    assert r.revolutions > 5
    np.testing.assert_allclose(r.q_end, p.q0, rtol=1e-10)
    np.testing.assert_allclose(r.qdot_end, p.qdot0, rtol=1e-10)
    assert r.end_history.shape == (r.revolutions, 2)


@pytest.mark.parametrize(
    "args, kwargs, exc, match",
    [
        (([0.0], [0.0], 0, 4), {}, InputError, "`nt` must be >= 1"),
        (([0.0], [0.0], 2, 1), {}, InputError, "`ns` must be >= 2"),
        (([0.0], [0.0], 2.0, 4), {}, InputTypeError, "`nt` must be an integer"),
        (([0.0], [0.0], 2, 4), {"nq": 0}, InputError, "`nq` must be >= ns - 1 = 3"),
        (([0.0, 1.0], [0.0], 2, 4), {}, InputError, r"`q0` must have shape \(1,\)"),
        (([0.0], [np.nan], 2, 4), {}, InputError, "`qdot0` must be finite"),
        (([0.0], [0.0], 2, 4), {"revolutions": 0}, InputError, "`revolutions` must be >= 1"),
    ],
)
def test_bad_march_input(args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        rt.march(rt.models.flapping(), *args, **kwargs)


def test_march_rejects_non_system():
    with pytest.raises(InputTypeError, match="`system` must be"):
        rt.march("not a system", [0.0], [0.0], 2, 4)


# --------------------------------------------------------------- banded condensation


def random_banded_system(rng, nd, lower, upper):
    """Periodic M, C(psi), K(psi) with an asymmetric band (lower, upper) and a non-diagonal M."""
    band = np.triu(np.tril(np.ones((nd, nd)), upper), -lower)
    a = rng.standard_normal((nd, nd)) * band
    M = np.eye(nd) * (2.0 + lower + upper) + 0.3 * np.tril(np.triu(a, -1), 1)
    C0, C1, K0, K1 = (rng.standard_normal((nd, nd)) * band for _ in range(4))
    K0 = K0 + 3 * np.eye(nd)

    def damping(psi):
        return 0.2 * C0 + 0.1 * np.sin(psi)[:, None, None] * C1

    def stiffness(psi):
        return K0 + 0.3 * np.cos(psi)[:, None, None] * K1

    def forcing(psi):
        return np.cos(psi)[:, None] * np.arange(1.0, nd + 1)

    return rt.LinearSystem(M, damping, stiffness, F=forcing)


@pytest.mark.parametrize("nd, lower, upper, nt, ns", [(7, 2, 1, 5, 4), (9, 0, 3, 3, 6), (6, 1, 1, 4, 2), (5, 4, 4, 2, 5)])
def test_banded_condensation_equals_dense(nd, lower, upper, nt, ns):
    from rotortfe.marching import transfer_chunked

    s = random_banded_system(np.random.default_rng(nd + 10 * lower + 100 * upper), nd, lower, upper)
    dense = transfer_chunked(s, nt, ns, banded=False)
    for chunk_bytes in (10**9, 1):
        banded = transfer_chunked(s, nt, ns, banded=True, chunk_bytes=chunk_bytes)
        scale = np.max(np.abs(dense.T))
        assert np.max(np.abs(banded.T - dense.T)) < 1e-12 * scale
        assert np.max(np.abs(banded.g - dense.g)) < 1e-12 * max(1.0, np.max(np.abs(dense.g)))
        assert np.max(np.abs(banded.Y - dense.Y)) < 1e-12 * max(1.0, np.max(np.abs(dense.Y)))
    assert transfer_chunked(s, nt, ns, banded=True, nodal=False).Y is None


def test_banded_route_is_chosen_for_a_wide_chain_and_matches_element_transfer():
    from rotortfe.marching import banded_pays, transfer_chunked

    assert banded_pays(9, 100, 1, 1) and not banded_pays(9, 100, 99, 99) and not banded_pays(10, 10, 1, 1)
    chain = rt.models.blade_chain(40)
    auto = transfer_chunked(chain, 3, 5)  # auto: the tridiagonal chain takes the banded route
    ref = element_transfer(chain, 3, 5)  # always dense
    assert np.max(np.abs(auto.T - ref.T)) < 1e-12 * np.max(np.abs(ref.T))
    assert np.max(np.abs(auto.Y - ref.Y)) < 1e-12 * np.max(np.abs(ref.Y))


def test_banded_option_is_checked():
    from rotortfe.marching import transfer_chunked

    s = rt.LinearSystem(np.eye(3), np.zeros((3, 3)), np.eye(3))
    with pytest.raises(InputTypeError, match="banded"):
        transfer_chunked(s, 2, 3, banded="yes")


def test_chunks_sized_for_the_banded_route_fall_back_to_dense_where_the_coupling_widens():
    from rotortfe.marching import _bytes_per_element, banded_pays, transfer_chunked

    nd, nt, ns = 30, 6, 5
    assert banded_pays(ns, nd, 1, 1)
    chain = rt.models.blade_chain(nd)
    full = 0.01 * np.ones((nd, nd))

    def stiffness(psi):  # tridiagonal in the first half period, full in the second
        return chain.stiffness(psi) + (np.asarray(psi) > np.pi)[:, None, None] * full

    s = rt.LinearSystem(chain.M, chain.damping, stiffness, F=chain.forcing)
    ref = element_transfer(s, nt, ns)
    dense_bytes = _bytes_per_element(ns, ns, nd, None)
    for chunk_bytes in (2 * dense_bytes, nt * dense_bytes - 1):  # banded probe: chunks of all / many elements
        tr = transfer_chunked(s, nt, ns, chunk_bytes=chunk_bytes)
        assert np.max(np.abs(tr.T - ref.T)) < 1e-12 * np.max(np.abs(ref.T))
        assert np.max(np.abs(tr.g - ref.g)) < 1e-12 * np.max(np.abs(ref.g))
        assert np.max(np.abs(tr.Y - ref.Y)) < 1e-12 * np.max(np.abs(ref.Y))


def _recording_chain(nd, calls):
    """blade_chain(nd) whose coefficient callables record the thread they run on."""
    import threading

    chain = rt.models.blade_chain(nd)

    def recorded(f):
        def g(psi):
            calls.add(threading.get_ident())
            return f(psi)

        return g

    return rt.LinearSystem(chain.M, recorded(chain.damping), recorded(chain.stiffness), F=recorded(chain.forcing))


def test_threaded_condensation_is_bit_identical_and_runs_user_code_on_the_calling_thread(monkeypatch):
    import threading

    import rotortfe.marching as marching

    monkeypatch.setattr(marching, "PARALLEL_FLOPS", 0.0)  # share even this small problem
    calls = set()
    s = _recording_chain(3, calls)
    results = {}
    for threads in ("1", "3"):
        monkeypatch.setenv("ROTORTFE_THREADS", threads)
        for chunk_bytes in (marching.CHUNK_BYTES, 1):  # two chunks (the split), one element per chunk
            tr = marching.transfer_chunked(s, 7, 6, chunk_bytes=chunk_bytes)
            results[threads, chunk_bytes] = (tr.T, tr.g, tr.Y)
    ref = marching.element_transfer(s, 7, 6)
    for key, (T, g, Y) in results.items():
        for a, b in zip((T, g, Y), results["1", 1]):
            assert np.array_equal(a, b), key
        assert np.max(np.abs(T - ref.T)) < 1e-12 * np.max(np.abs(ref.T))
    assert calls == {threading.get_ident()}
    monkeypatch.setenv("ROTORTFE_THREADS", "2")
    r2 = rt.periodic(s, 7, 6)
    monkeypatch.setenv("ROTORTFE_THREADS", "1")
    r1 = rt.periodic(s, 7, 6)
    assert np.array_equal(r1.q_nodes, r2.q_nodes) and np.array_equal(r1.qdot_ends, r2.qdot_ends)


def test_a_failing_chunk_on_a_worker_thread_raises_in_the_caller(monkeypatch):
    import rotortfe.marching as marching
    from rotortfe.errors import SingularMatrixError

    original = marching._condense_coefficients

    def failing(*args):
        if args[-1] == 3:  # the chunk that starts at element 3
            raise marching._singular([3])
        return original(*args)

    monkeypatch.setattr(marching, "_condense_coefficients", failing)
    monkeypatch.setenv("ROTORTFE_THREADS", "2")
    with pytest.raises(SingularMatrixError, match=r"element\(s\) \[3\]"):
        marching.transfer_chunked(rt.models.blade_chain(2), 6, 4, chunk_bytes=1)


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_rotortfe_threads_must_be_a_positive_integer(monkeypatch, value):
    from rotortfe.marching import condense_threads

    monkeypatch.setenv("ROTORTFE_THREADS", value)
    with pytest.raises(InputError, match="ROTORTFE_THREADS"):
        condense_threads()
    monkeypatch.setenv("ROTORTFE_THREADS", " 3 ")
    assert condense_threads() == 3
    monkeypatch.delenv("ROTORTFE_THREADS")
    assert 1 <= condense_threads() <= 8


def test_nonlinear_march_refuses_until_periodic():
    duffing = rt.NonlinearSystem(1.0, lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - np.cos(p)[:, None])
    for kwargs in (dict(until_periodic=True), dict(max_revolutions=10)):
        with pytest.raises(rt.errors.InputTypeError, match="LinearSystem only"):
            rt.march(duffing, [0.0], [0.0], 8, 10, **kwargs)


def test_an_overflowing_march_raises_without_numpy_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's overflow RuntimeWarnings came first
        with pytest.raises(rt.errors.NumericalError, match="overflowed in revolution"):
            rt.march(rt.LinearSystem(1.0, -5.0, 1.0), [1.0], [0.0], nt=8, ns=8, revolutions=200)


def test_a_march_that_grows_on_a_mesh_that_does_not_resolve_a_stiff_mode_warns():
    """M = diag(1, 1e-6), lightly damped: 8 elements reached |q| = 6e6 in 5 revolutions (exact: 0.18)."""
    import warnings

    from rotortfe.errors import AccuracyWarning

    s = rt.LinearSystem(np.diag([1.0, 1e-6]), [[0.1, 0.5], [-0.5, 0.1]], [[3.0, 0.5], [0.5, 2.0]])
    with pytest.warns(AccuracyWarning, match="does not resolve a strongly damped mode") as caught:
        rt.march(s, [1.0, 0.0], [0.0, 0.0], 8, 12, revolutions=5)
    assert caught[0].filename == __file__  # points at the caller's line
    with warnings.catch_warnings(record=True) as other:
        warnings.simplefilter("always")
        fine = rt.march(s, [1.0, 0.0], [0.0, 0.0], 128, 12, revolutions=5)
        rt.march(rt.models.flapping(gamma=11.2, mu=1.6), [0.0], [0.0], 8, 12, revolutions=3)  # resolved growth
    assert np.abs(fine.q_end).max() < 0.2
    assert not [w for w in other if "strongly damped" in str(w.message)]


@pytest.mark.parametrize("n", [1, 3])
def test_singular_interior_equations_name_their_element_on_either_solve_path(n):
    # one element goes to LAPACK's gesv directly, a stack to np.linalg.solve (_solve_stack)
    import rotortfe.marching as marching
    from rotortfe.errors import SingularMatrixError

    ns = 5
    B = np.tile(np.eye(ns)[None] + 0.1, (n, 1, 1))
    B[n - 1, : ns - 1, 1:] = 0.0  # the interior matrix S of the last element is zero
    with pytest.raises(SingularMatrixError, match=rf"element\(s\) \[{n - 1 + 7}\]"):
        marching._condense(B, np.zeros((n, ns)), np.eye(1), np.eye(1), first=7)


def test_single_element_solve_matches_the_stacked_solve():
    import rotortfe.marching as marching

    rng = np.random.default_rng(3)
    S, rhs = rng.standard_normal((1, 22, 22)), rng.standard_normal((1, 22, 3))
    np.testing.assert_allclose(marching._solve_stack(S, rhs), np.linalg.solve(S, rhs), rtol=1e-12, atol=1e-13)


def test_until_periodic_must_be_a_flag():
    with pytest.raises(rt.errors.InputTypeError, match="`until_periodic` must be True or False"):
        rt.march(rt.models.flapping(), [0.0], [0.0], 4, 6, until_periodic="no")


def test_one_condensation_thread_is_bit_identical_to_two_on_a_split_problem(monkeypatch):
    # above PARALLEL_FLOPS the elements form chunks; with one thread BLAS kept its own threads and
    # the sums came out 1.3e-14 apart (blade_chain(10) at (200, 9))
    import rotortfe.marching as marching

    s = rt.models.blade_chain(10)
    assert 200 * marching._condense_flops(9, 10) > marching.PARALLEL_FLOPS
    out = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("ROTORTFE_THREADS", threads)
        out[threads] = rt.periodic(s, 200, 9)
    assert np.array_equal(out["1"].q_nodes, out["2"].q_nodes)
    assert np.array_equal(out["1"].qdot_ends, out["2"].qdot_ends)


def test_banded_condensation_is_equilibrated_like_the_dense_one():
    # a blade chain with its DOFs in units 1e-3 and 1e3: the banded route lost 5 digits (6.7e-8
    # against 7e-13 for the dense condensation), the exponents 4 (1.3e-10)
    import rotortfe.marching as marching

    base = rt.models.blade_chain(20)
    assert marching.banded_pays(10, 20, 1, 1)
    D = np.tile([1e-3, 1e3], 10)
    s = rt.LinearSystem(np.diag(D * D), lambda p: D[:, None] * base.damping(p) * D,
                        lambda p: D[:, None] * base.stiffness(p) * D, lambda p: base.forcing(p) * D)
    ref = rt.periodic(base, 8, 10, method="sparse")
    for banded in (True, False):
        tr = marching.transfer_chunked(s, 8, 10, banded=banded)
        tr0 = marching.transfer_chunked(base, 8, 10, banded=banded)
        # T of the scaled system is S^-1 T0 S with S = diag(D, D) (states in the new units)
        S = np.concatenate([D, D])
        np.testing.assert_allclose(tr.T * S[None, :, None] / S[None, None, :], tr0.T, rtol=0, atol=1e-11)
    r = rt.periodic(s, 8, 10)
    assert np.abs(r.q_nodes * D - ref.q_nodes).max() < 1e-11 * np.abs(ref.q_nodes).max()
    np.testing.assert_allclose(rt.floquet(s, 8, 10).exponents, rt.floquet(base, 8, 10).exponents, rtol=0, atol=1e-13)


def _in_units(M0, C0, K0, d, period=1.0):
    D = np.diag(d)
    return rt.LinearSystem(D @ M0 @ D, D @ C0 @ D, D @ K0 @ D, period=period)


def test_the_factors_path_of_the_condensation_is_equilibrated_too():
    # _condense(factors=True) (the adjoints of floquet's error estimate) skipped the DOF scaling:
    # in units 1e-6 and 1e6 its T was 4 % off that of the plain condensation on the same mesh
    import rotortfe.marching as marching
    from rotortfe.element import element_matrices

    M0, C0, K0 = np.array([[1, .2], [.2, 1.5]]), np.array([[.1, .3], [-.2, .05]]), np.array([[4, 1], [-.5, 9.]])
    d = np.array([1e-6, 1e6])
    s = _in_units(M0, C0, K0, d)
    em = element_matrices(s, 1, 18)
    minv = np.linalg.inv(s.M)
    T, g, Y = marching._condense(em.B, em.f, s.M, minv)
    T2, g2, Y2, factors = marching._condense(em.B, em.f, s.M, minv, factors=True)
    S = np.concatenate([d, d])
    em0 = element_matrices(_in_units(M0, C0, K0, np.ones(2)), 1, 18)
    T0 = marching._condense(em0.B, em0.f, M0, np.linalg.inv(M0))[0]
    for t in (T, T2):
        np.testing.assert_allclose(t * S[None, :, None] / S[None, None, :], T0, rtol=0, atol=1e-12)
    # the factors solve with S = Dt S0 Dt and S^T as S0 does (Dt: the DOF units tiled over the nodes)
    m = 17 * 2
    S0 = em0.B[0, :m, 2:]
    Dt = np.tile(d, 17)[:, None]
    b = np.random.default_rng(0).standard_normal((1, m, 3))
    for got, S0_ in ((factors.solve(b), S0), (factors.solve_transposed(b), S0.T)):
        want = np.linalg.solve(S0_, b[0] / Dt) / Dt
        np.testing.assert_allclose(got[0] * Dt, want * Dt, rtol=0, atol=1e-12 * np.abs(want * Dt).max())


@pytest.mark.parametrize("scale", [1e-2, 1e-4, 1e-6])
def test_error_controlled_floquet_meets_tol_whatever_the_units(scale):
    # floquet(tol=1e-10) in units (1e-6, 1e6) returned exponents 1.3e-3 off, estimate 8e-13
    M0, C0, K0 = np.array([[1, .2], [.2, 1.5]]), np.array([[.1, .3], [-.2, .05]]), np.array([[4, 1], [-.5, 9.]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M0, K0), -np.linalg.solve(M0, C0)]])
    exact = np.exp(np.linalg.eigvals(A))  # the multipliers over the period 1
    s = _in_units(M0, C0, K0, np.array([scale, 1.0 / scale]))
    for tol in (1e-6, 1e-10):
        r = rt.floquet(s, tol=tol)
        error = max(np.min(np.abs(exact - lam)) for lam in r.multipliers)  # |d Lambda| = |Lambda| |d eta|, |Lambda| < 1
        assert error <= tol, (scale, tol, error, r.error_estimate)
        fixed = rt.floquet(s, r.nt, r.ns)
        np.testing.assert_allclose(r.transition_matrix, fixed.transition_matrix, rtol=1e-10,
                                   atol=1e-12 * np.abs(fixed.transition_matrix).max())


@pytest.mark.parametrize("nonlinear", [False, True])
def test_marching_several_revolutions_needs_periodic_coefficients(nonlinear):
    # a forcing cos(1.3 psi) with period 2 pi: every revolution reused psi in [0, 2 pi], and 3
    # revolutions ended at 1.23 (linear) / 0.812 (Duffing) where the solutions are -0.144 / -0.973
    if nonlinear:
        s = rt.NonlinearSystem(1.0, lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.3 * np.cos(1.3 * p)[:, None])
    else:
        s = rt.LinearSystem(1.0, 0.1, 1.0, F=lambda p: 0.3 * np.cos(1.3 * p)[:, None])
    one = rt.march(s, [0.2], [0.0], 32, 10)  # one revolution: psi in [0, T] is all it needs
    assert np.isfinite(one.q_end).all()
    with pytest.raises(rt.errors.InputError, match=r"not periodic.*several revolutions do"):
        rt.march(s, [0.2], [0.0], 32, 10, revolutions=3)
    if not nonlinear:
        with pytest.raises(rt.errors.InputError, match="not periodic"):
            rt.march(s, [0.2], [0.0], 32, 10, until_periodic=True)


@pytest.mark.parametrize("banded", [False, True])
@pytest.mark.parametrize("period, nt, bound", [(0.01, 8, 2e-12), (0.01, 128, 2e-11), (2 * np.pi, 2048, 1e-10)])
def test_transfer_maps_do_not_lose_digits_as_the_elements_shrink(banded, period, nt, bound):
    # the condensation solves for displacements relative to the start node (element_shift): with
    # absolute ones B's inertia part, ~NS^2 / h times the result, cancelled, and Phi of this
    # system was 1.9e-10 / 3.5e-10 (dense / banded; T = 0.01, NT = 8), 9.3e-8 / 1.2e-7 (NT = 128)
    # and 1.0e-8 / 1.2e-8 (T = 2 pi, NT = 2048) off; now 1.2e-13 ... 2.5e-11
    from rotortfe.marching import product, transfer_chunked

    K = 4.0 * np.eye(3) - np.eye(3, k=1) - np.eye(3, k=-1)
    s = rt.LinearSystem(np.eye(3), 0.1 * np.eye(3), K, period=period)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -0.1 * np.eye(3)]])
    exact = sla.expm(A * period)
    Phi = product(transfer_chunked(s, nt, 10, banded=banded).T)
    assert np.abs(Phi - exact).max() <= bound * np.abs(exact).max()


def test_a_fine_mesh_keeps_the_forced_response_to_roundoff():
    # q'' + 0.1 q' + 4 q = cos psi on (2048, 10): 1.7e-9 relative with absolute displacements
    s = rt.LinearSystem(1.0, 0.1, 4.0, lambda p: np.cos(p)[:, None])
    H = 1.0 / (3.0 + 0.1j)
    r = rt.periodic(s, 2048, 10)
    assert np.abs(r.q_nodes[:, 0] - (H * np.exp(1j * r.psi_nodes)).real).max() <= 1e-11 * abs(H)


def test_the_sums_of_the_element_blocks_are_the_sums_of_B():
    # element_blocks(sums=True) forms them from C and K; they must be what summing B gives
    from rotortfe.basis import element_basis
    from rotortfe.element import coefficients_at, coupling_pattern, element_blocks, pattern_blocks

    s = random_banded_system(np.random.default_rng(3), 4, 1, 1)
    eb = element_basis(6, 6)
    nt, nd, ns = 3, 4, 6
    h = s.period / nt
    C, K, _ = coefficients_at(s, eb, h, np.arange(nt), forcing=False)
    B, shift, balance = element_blocks(eb, h, s.M, C, K, sums=True)
    blocks = B.reshape(nt, ns, nd, ns, nd)
    scale = np.abs(B).max()
    assert np.abs(blocks.sum(axis=3).reshape(nt, ns * nd, nd) - shift).max() <= 1e-12 * scale
    assert np.abs(blocks.sum(axis=1).reshape(nt, nd, ns * nd) - balance).max() <= 1e-12 * scale
    rows, cols = coupling_pattern(s.M, C.reshape(-1, nd, nd), K.reshape(-1, nd, nd))
    V, vshift, vbalance = pattern_blocks(eb, h, s.M, C, K, rows, cols, sums=True)
    np.testing.assert_allclose(vshift, shift.reshape(nt, ns, nd, nd)[:, :, rows, cols].transpose(1, 0, 2), atol=1e-13 * scale)
    np.testing.assert_allclose(vbalance, balance.reshape(nt, nd, ns, nd)[:, rows, :, cols].transpose(2, 1, 0),
                               atol=1e-13 * scale)
    np.testing.assert_allclose(V, pattern_blocks(eb, h, s.M, C, K, rows, cols), rtol=0, atol=0)


def test_a_long_chain_of_elements_keeps_the_periodic_response_to_roundoff():
    # the README's claim: blade_chain(10) on (3000, 10) is 1.3e-14 from the Fourier reference (2e-8
    # while the condensation solved for absolute displacements)
    from rotortfe.reference import fourier_periodic

    s = rt.models.blade_chain(nd=10)
    r = rt.periodic(s, 3000, 10)
    q = fourier_periodic(s).q(r.psi_nodes)
    assert np.abs(r.q_nodes - q).max() <= 1e-12 * np.abs(q).max()


def test_a_long_march_keeps_its_roundoff_near_eps():
    # march condensed the element matrices of element_transfer, in absolute displacements: an element's
    # inertia terms (~NS^2 / h times the result) cancelled, and the end state of q'' + 0.1 q' + 4 q = 0 was
    # 1.3e-9 off on (1024, 6) and 3e-8 on (4096, 6); with the element sums 3.8e-14 and 1.5e-13
    import scipy.linalg as sla

    s = rt.LinearSystem(1.0, 0.1, 4.0)
    exact = sla.expm(np.array([[0.0, 1.0], [-4.0, -0.1]]) * 2 * np.pi) @ [1.0, 0.0]
    for nt in (1024, 4096):
        m = rt.march(s, [1.0], [0.0], nt, 6)
        end = np.array([m.q_end[0], m.qdot_end[0]])
        assert np.abs(end - exact).max() <= 1e-12 * np.abs(exact).max(), nt


def test_many_revolutions_need_no_max_revolutions_without_until_periodic():
    # max_revolutions caps until_periodic; revolutions=1000 alone was refused ("must be >= 1000, got 500")
    system = rt.models.flapping()
    run = rt.march(system, [0.0], [0.0], 4, 8, revolutions=1000)
    assert run.revolutions == 1000
    np.testing.assert_allclose(run.q_end, rt.periodic(system, 4, 8).q0, rtol=1e-12)
    with pytest.raises(rt.errors.InputError, match="`max_revolutions` must be >= 1000"):
        rt.march(system, [0.0], [0.0], 4, 8, revolutions=1000, until_periodic=True)


def test_the_march_says_why_it_stopped_and_how_far_from_periodic_it_is():
    # the paper's rule stops Eq. 49 on (2, 2) at revolution 6, 1.1 % from the periodic state of the same
    # discrete equations; nothing in the result said so
    system = rt.models.flapping()
    with pytest.warns(rt.errors.AccuracyWarning, match="from the periodic state"):
        rough = rt.march(system, [0.0], [0.0], 2, 2, until_periodic=True)
    assert rough.stopped_by == "change stopped decreasing" and 5e-3 < rough.periodic_gap < 5e-2
    star = rt.periodic(system, 2, 2)
    s_end = np.concatenate([rough.q_end, rough.qdot_end])
    s_star = np.concatenate([star.q0, star.qdot0])
    assert abs(rough.periodic_gap - np.abs(s_end - s_star).max() / np.abs(s_star).max()) < 1e-12
    settled = rt.march(system, [0.0], [0.0], 4, 8, until_periodic=True)
    assert settled.stopped_by == "change zero" and settled.periodic_gap < 1e-12
    assert settled.revolutions == 20  # (the README's example prints 20, 'change zero', ~1e-16)
    assert rt.march(system, [0.0], [0.0], 4, 8, revolutions=3).stopped_by == "revolutions"
    with pytest.warns(rt.errors.AccuracyWarning, match=r"stopped \(max_revolutions\) after 2 revolutions"):
        capped = rt.march(system, [0.0], [0.0], 4, 8, until_periodic=True, max_revolutions=2)
    assert capped.stopped_by == "max_revolutions" and capped.revolutions == 2
    # no unique periodic state (undamped, a multiplier at 1): no gap
    assert rt.march(rt.LinearSystem(1.0, 0.0, 1.0), [1.0], [0.0], 4, 8).periodic_gap is None
    # a nonlinear march has none either
    duffing = rt.NonlinearSystem(1.0, lambda q, v, p: 0.1 * v + q + q**3 - np.cos(p)[:, None])
    nl = rt.march(duffing, [0.0], [0.0], 4, 8)
    assert nl.stopped_by == "revolutions" and nl.periodic_gap is None


def test_periodic_gap_is_none_where_i_minus_phi_is_singular_in_floating_point():
    # a stiff two-mass chain marched on meshes that cannot follow it grows ~1e30 a period: rcond of
    # I - Phi_h from the multipliers passes, but I - Phi_h is singular in floating point, and the march
    # raised LinAlgError (the bilinear notebook's parameter test, in CI)
    M, C = np.diag([1.0, 0.01]), np.array([[0.1, -0.1], [-0.1, 0.1]])
    K = np.array([[150.0, -100.0], [-100.0, 100.0]])
    system = rt.LinearSystem(M, C, K, F=np.array([1.0, 0.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rt.errors.AccuracyWarning)  # (the spurious growth is warned about)
        for nt, ns in ((32, 4), (64, 2)):
            gap = rt.march(system, np.zeros(2), np.zeros(2), nt, ns).periodic_gap
            assert gap is None or np.isfinite(gap)


@pytest.mark.parametrize("mass", [1.0, 1.2, -2.0, 3.7, 1e-4])  # (1.2: m / jac and m * (1 / jac) differ)
@pytest.mark.parametrize("nt, ns, nq", [(1, 24, None), (1, 2, None), (4, 12, 14), (8, 9, None), (64, 6, 5)])
def test_one_dof_condensation_is_bit_identical_to_the_general_one(mass, nt, ns, nq):
    # _condense_one_dof repeats element_blocks + _condense without their ND x ND axes (a speed path):
    # the same arithmetic in the same order, so the same bits, forced and unforced
    import rotortfe.marching as marching
    from rotortfe.basis import element_basis
    from rotortfe.element import coefficients_at, element_blocks

    base = rt.models.flapping(mu=0.4)
    for F in (base.F, None):
        s = rt.LinearSystem(M=[[mass]], C=base.C, K=base.K, F=F)
        eb = element_basis(ns, ns if nq is None else nq)
        h = s.period / nt
        C, K, f = coefficients_at(s, eb, h, np.arange(nt))
        B, *sums = element_blocks(eb, h, s.M, C, K, sums=True)
        general = marching._condense(B, f, s.M, rt.systems.inverse_mass(s.M), sums=sums)
        fast = marching._condense_one_dof(eb, h, mass, C[:, :, 0, 0], K[:, :, 0, 0], f)
        for a, b in zip(fast, general):
            assert a.shape == b.shape and np.array_equal(a, b)
        # and the route that periodic() and floquet() take, also split into sub-chunks of 3 elements
        # (compared with the general condensation of the same chunks: the GEMM and the stack solve of
        # 3 elements and those of 8 may differ in the last bit)
        tr = marching._transfer_chunked(s, nt, ns, nq)
        assert all(np.array_equal(a, b) for a, b in zip((tr.T, tr.g, tr.Y), general))
        split = marching._condense_coefficients(s, eb, h, C, K, f, None, None, True, 3)
        parts = []
        for a in range(0, nt, 3):
            Bc, *sums_c = element_blocks(eb, h, s.M, C[a : a + 3], K[a : a + 3], sums=True)
            parts.append(marching._condense(Bc, f[a : a + 3], s.M, rt.systems.inverse_mass(s.M), sums=sums_c))
        for a, b in zip(split, (np.concatenate(x) for x in zip(*parts))):
            assert np.array_equal(a, b)


def test_one_dof_condensation_names_a_singular_element():
    import rotortfe.marching as marching
    from rotortfe.basis import element_basis
    from rotortfe.errors import SingularMatrixError

    eb = element_basis(5, 5)
    K = np.ones((3, 5))
    K[1] = 0.0  # with C = 0 and no inertia (M = 0, which only this private function lets through)
    with pytest.raises(SingularMatrixError, match=r"element\(s\) \[10\]"):
        marching._condense_one_dof(eb, 1.0, 0.0, np.zeros((3, 5)), K, np.zeros((3, 5)), first=9)


def test_one_dof_condensation_is_bit_identical_on_random_systems():
    # random masses (of either sign, 1e-6 .. 3e5), periods, meshes and Gauss points
    import rotortfe.marching as marching
    from rotortfe.basis import element_basis
    from rotortfe.element import coefficients_at, element_blocks

    rng = np.random.default_rng(7)
    for _ in range(40):
        m = float(rng.choice([1.0, -2.0, 1e-6, 3e5]) * rng.uniform(0.5, 2))
        T = float(rng.choice([2 * np.pi, 1.0, 7.3]))
        w, c, k = 2 * np.pi / T, rng.uniform(-0.5, 1.0, 2), rng.uniform(-1.0, 5.0, 2)
        s = rt.LinearSystem(M=[[m]], C=lambda p: (m * (c[0] + c[1] * np.sin(w * p)))[:, None, None],
                            K=lambda p: (m * (k[0] + k[1] * np.cos(w * p)))[:, None, None],
                            F=lambda p: (m * np.cos(w * p))[:, None], period=T)
        nt, ns = int(rng.choice([1, 2, 3, 8, 40])), int(rng.integers(2, 16))
        eb = element_basis(ns, ns + int(rng.integers(0, 4)))
        h = T / nt
        C, K, f = coefficients_at(s, eb, h, np.arange(nt))
        B, *sums = element_blocks(eb, h, s.M, C, K, sums=True)
        general = marching._condense(B, f, s.M, rt.systems.inverse_mass(s.M), sums=sums)
        fast = marching._condense_one_dof(eb, h, m, C[:, :, 0, 0], K[:, :, 0, 0], f)
        assert all(np.array_equal(a, b) for a, b in zip(fast, general)), (m, T, nt, ns, eb.nq)


def test_until_periodic_warns_when_the_rule_stops_away_from_the_periodic_state():
    # the paper's rule stalls at NT = NS = 2 after 6 revolutions, 1.1e-2 from the periodic state; it
    # returned that with stopped_by 'change stopped decreasing' and no word
    s = rt.models.flapping()
    with pytest.warns(rt.errors.AccuracyWarning, match=r"stopped \(change stopped decreasing\) after 6 "
                      r"revolutions, but its end state is 1\.1e-02 \(relative\) from the periodic state"):
        r = rt.march(s, [0.0], [0.0], 2, 2, until_periodic=True)
    assert r.periodic_gap > rt.marching.UNTIL_PERIODIC_GAP


def test_until_periodic_is_silent_where_the_march_settles():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = rt.march(rt.models.flapping(), [0.0], [0.0], 4, 8, until_periodic=True)
        table = rt.studies.convergence.convergence_table("marching", nts=(2, 4), nss=(2, 8), repeats=1)
    assert r.periodic_gap < 1e-14
    assert len(table) == 4  # (2, 2) stalls, but the paper's procedure is what the table reproduces


@pytest.mark.parametrize("c, match", [(-0.1, r"after 3 revolutions, but its end state is 2\.6e\+00"),
                                      (0.0, "no unique periodic state")])
def test_until_periodic_warns_for_unstable_and_resonant_systems(c, match):
    s = rt.LinearSystem(1.0, c, 1.0, F=lambda p: np.cos((2.0 if c else 1.0) * p)[:, None])
    with pytest.warns(rt.errors.AccuracyWarning, match=match):
        rt.march(s, [0.0], [0.0], 8, 8, until_periodic=True)


def test_a_march_whose_period_map_overflows_returns_its_finite_result():
    # q = 1 is the static solution of q'' - 100 q' + q = 1; the product of the element maps over the
    # period (growth ~ e^(100 psi)) overflows, and the growth check raised numpy's LinAlgError from eigvals
    # instead of returning the march (whose state roundoff drives to ~3e297: finite, and warned about)
    s = rt.LinearSystem(1.0, -100.0, 1.0, 1.0)
    with pytest.warns(rt.errors.AccuracyWarning, match="fastest growing mode"):
        r = rt.march(s, [1.0], [0.0], 64, 8)
    assert np.isfinite(r.q_end).all() and r.q.shape == (64 * 7 + 1, 1)


def test_march_progress_bar_is_shown_on_request_for_long_marches_and_refuses_a_non_flag(capsys, monkeypatch):
    marching = importlib.import_module("rotortfe.marching")
    duffing = rt.NonlinearSystem([[1.0]], lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None])
    for system, unit in ((rt.models.flapping(), "revolution"), (duffing, "element")):
        rt.march(system, [0.0], [0.0], 4, 6, revolutions=3)  # short: silent by default
        assert "march" not in capsys.readouterr().err
        rt.march(system, [0.0], [0.0], 4, 6, revolutions=3, progress=True)
        err = capsys.readouterr().err
        assert "march" in err and f"{3 if unit == 'revolution' else 12}/{3 if unit == 'revolution' else 12}" in err, err
        monkeypatch.setitem(marching.PROGRESS_ELEMENTS, "linear" if unit == "revolution" else "nonlinear", 10)
        rt.march(system, [0.0], [0.0], 4, 6, revolutions=3)  # long (12 > 10 elements): shown
        assert "march" in capsys.readouterr().err
        rt.march(system, [0.0], [0.0], 4, 6, revolutions=3, progress=False)
        assert "march" not in capsys.readouterr().err
        with pytest.raises(rt.errors.InputTypeError, match="`progress` must be True or False"):
            rt.march(system, [0.0], [0.0], 4, 6, progress="yes")


def _damped_forced_exact(t, q0, v0):
    """q'' + 0.1 q' + 4 q = cos t from (q0, v0): the closed-form q(t) and q'(t)."""
    a, b = 300 / 901, 10 / 901  # the particular solution a cos t + b sin t
    w = np.sqrt(4 - 0.05**2)
    c1 = q0 - a
    c2 = (v0 - b + 0.05 * c1) / w
    decay, c, s = np.exp(-0.05 * t), np.cos(w * t), np.sin(w * t)
    q = decay * (c1 * c + c2 * s) + a * np.cos(t) + b * np.sin(t)
    v = decay * (-0.05 * (c1 * c + c2 * s) + w * (c2 * c - c1 * s)) - a * np.sin(t) + b * np.cos(t)
    return q, v


@pytest.fixture(scope="module")
def damped_forced_march():
    s = rt.LinearSystem(1.0, 0.1, 4.0, lambda p: np.cos(p)[:, None])
    return rt.march(s, [1.0], [-0.5], 16, 8, revolutions=3)


def test_q_at_the_nodal_times_returns_the_nodal_displacements(damped_forced_march):
    r = damped_forced_march
    np.testing.assert_allclose(r.q_at(r.psi), r.q, rtol=0, atol=1e-14)  # measured 1.7e-15
    assert r.element_nodes.shape == (48, 8, 1) and not r.element_nodes.flags.writeable
    np.testing.assert_array_equal(r.element_nodes[:, 0], r.q[:-1:7])  # element e starts at node 7 e
    np.testing.assert_array_equal(r.element_nodes[:-1, -1], r.element_nodes[1:, 0])  # ends are shared nodes
    assert r.q_at(1.0).shape == (1, 1) and r.q_at([]).shape == (0, 1) and r.qdot_at([]).shape == (0, 1)


def test_q_at_and_qdot_at_match_the_exact_solution_between_the_nodes(damped_forced_march):
    r = damped_forced_march
    t = np.random.default_rng(1).uniform(r.psi[0], r.psi[-1], 200)
    q, v = _damped_forced_exact(t, 1.0, -0.5)
    # measured on (16, 8) over 3 revolutions: 1.0e-10 (q) and 7.4e-9 (q'); nodal q alone is ~1e-14 off
    np.testing.assert_allclose(r.q_at(t)[:, 0], q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.qdot_at(t)[:, 0], v, rtol=0, atol=1e-7)
    # end velocities (Eq. 34): measured 1.6e-14, where the shape derivative is ~1e-8 off
    np.testing.assert_allclose(r.qdot_at(r.psi_ends)[:, 0], _damped_forced_exact(r.psi_ends, 1.0, -0.5)[1],
                               rtol=0, atol=1e-12)


def test_qdot_at_the_element_ends_is_the_end_momentum_velocity(damped_forced_march):
    r = damped_forced_march
    np.testing.assert_array_equal(r.qdot_at(r.psi_ends), r.qdot_ends)
    np.testing.assert_array_equal(r.qdot_at(r.psi[:: r.ns - 1]), r.qdot_ends)  # the nodal times of the ends
    # just inside an element, the shape functions' derivative (continuous, close to the end velocity)
    inside = r.qdot_at(r.psi_ends[1:-1] + 1e-9)
    assert not np.array_equal(inside, r.qdot_ends[1:-1])
    np.testing.assert_allclose(inside, r.qdot_ends[1:-1], rtol=0, atol=1e-6)


@pytest.mark.parametrize("method", ["q_at", "qdot_at"])
def test_q_at_refuses_azimuths_outside_the_march(damped_forced_march, method):
    r = damped_forced_march
    end = r.psi[-1]
    for bad in (end + 1e-9, -1e-9, end + 2 * np.pi):
        with pytest.raises(InputError, match=r"`psi` = .* outside the marched interval \[0\.0, 18\.849"):
            getattr(r, method)([1.0, bad])
    with pytest.raises(InputError, match="`psi` must be finite"):
        getattr(r, method)([np.nan])
    # roundoff at the two ends is allowed: the end values themselves
    at_ends = getattr(r, method)([-1e-17, end * (1 + 2e-16)])
    np.testing.assert_allclose(at_ends, getattr(r, method)([0.0, end]), rtol=0, atol=1e-14)


def test_a_nonlinear_march_evaluates_between_its_nodes_too():
    duffing = rt.NonlinearSystem(1.0, lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - np.cos(p)[:, None])
    r = rt.march(duffing, [0.2], [0.0], 16, 8, revolutions=2)
    assert isinstance(r, rt.NonlinearMarchResult)
    rhs = lambda t, y: [y[1], np.cos(t) - 0.1 * y[1] - y[0] - 0.5 * y[0] ** 3]  # noqa: E731
    ref = solve_ivp(rhs, (0, 4 * np.pi), [0.2, 0.0], method="DOP853", rtol=1e-13, atol=1e-15, dense_output=True)
    t = np.random.default_rng(2).uniform(r.psi[0], r.psi[-1], 200)
    exact = ref.sol(t)
    # measured: 7.4e-9 (q) and 3.2e-7 (q')
    np.testing.assert_allclose(r.q_at(t)[:, 0], exact[0], rtol=0, atol=1e-7)
    np.testing.assert_allclose(r.qdot_at(t)[:, 0], exact[1], rtol=0, atol=3e-6)
    np.testing.assert_allclose(r.q_at(r.psi), r.q, rtol=0, atol=1e-14)  # measured 2.0e-15
    np.testing.assert_array_equal(r.qdot_at(r.psi_ends), r.qdot_ends)
