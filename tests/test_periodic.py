"""Imposed-periodicity mode (Eqs. 35-43)."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import rotortfe as rt
from rotortfe.errors import InputError, InputTypeError, NoUniquePeriodicSolution


@pytest.fixture(scope="module")
def flap():
    return rt.models.flapping()


@pytest.fixture(scope="module")
def exact(flap):
    return rt.reference.fourier_periodic(flap)


@pytest.mark.filterwarnings("ignore:the mesh does not resolve the data")  # (routes compared, not accuracy)
@pytest.mark.parametrize("nt, ns", [(1, 3), (2, 2), (3, 5), (8, 8)])
def test_routes_agree(flap, nt, ns):
    res = {m: rt.periodic(flap, nt, ns, method=m) for m in ("dense", "sparse", "structured")}
    for m in ("dense", "sparse"):
        np.testing.assert_allclose(res[m].q_nodes, res["structured"].q_nodes, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(res[m].qdot_ends, res["structured"].qdot_ends, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(res[m].transition_matrix, res["structured"].transition_matrix, atol=1e-10)
        assert res[m].rcond == pytest.approx(res["structured"].rcond, rel=1e-6)
    assert rt.periodic(flap, nt, ns).method == "structured"


def test_assemble_is_sparse_and_consistent(flap):
    A, b = rt.assemble(flap, 4, 6)
    assert sp.isspmatrix_csr(A) and A.shape == (24, 24) and b.shape == (24,)
    x = np.linalg.solve(A.toarray(), b).reshape(4, 6, 1)
    r = rt.periodic(flap, 4, 6)
    np.testing.assert_allclose(x[-1, 4, 0], r.q0[0], rtol=1e-12)  # last node of the last element
    np.testing.assert_allclose(x[-1, 5, 0], r.qdot0[0], rtol=1e-12)  # its end velocity
    # banded plus the periodicity corner: element 0's rows reach the last element's columns
    rows, cols = A.nonzero()
    assert np.max(cols[rows < 6]) >= 18
    assert np.max(np.abs(rows - cols)[(rows >= 6)]) < 12


def test_solution_callables(flap, exact):
    r = rt.periodic(flap, 8, 10)
    psi = np.linspace(-1.0, 15.0, 301)
    q_err = np.abs(r.q(psi) - exact.q(psi)).max() / np.abs(exact.q(psi)).max()
    v_err = np.abs(r.qdot(psi) - exact.qdot(psi)).max() / np.abs(exact.qdot(psi)).max()
    assert q_err < 1e-8 and v_err < 1e-6
    ends = r.psi_ends
    np.testing.assert_allclose(r.qdot(ends), r.qdot_ends)
    np.testing.assert_allclose(r.q(r.psi_nodes), r.q_nodes, atol=1e-15)
    np.testing.assert_allclose(r.q([0.0, 2 * np.pi]), [r.q0, r.q0], atol=1e-15)
    assert r.q(psi).shape == (301, 1)


def test_multi_dof_constant_forcing_static_limit():
    """K q = F with no dynamics: the periodic solution of constant forcing is the static one."""
    M, C, K = np.eye(3), 0.2 * np.eye(3), np.array([[4.0, -1, 0], [-1, 4, -1], [0, -1, 4]])
    F = np.array([1.0, 2.0, 3.0])
    r = rt.periodic(rt.LinearSystem(M, C, K, F), 3, 4)
    np.testing.assert_allclose(r.q0, np.linalg.solve(K, F), rtol=1e-12)
    np.testing.assert_allclose(r.qdot0, 0.0, atol=1e-12)


@pytest.mark.parametrize("method", ["dense", "sparse", "structured"])
def test_undamped_resonance_raises(method):
    s = rt.LinearSystem([[1.0]], [[0.0]], [[1.0]], lambda p: np.cos(p)[:, None])
    with pytest.raises(NoUniquePeriodicSolution, match="reciprocal condition number") as info:
        rt.periodic(s, 4, 8, method=method)
    assert info.value.rcond < 1e-10


@pytest.mark.parametrize("method", ["dense", "sparse", "structured"])
@pytest.mark.parametrize("period", [1.0, 2 * np.pi, 100.0])
def test_free_dof_has_no_unique_periodic_solution(method, period):
    """q'' = cos(2 pi psi / T): the displacement is free up to a constant (double multiplier
    at 1, Phi = [[1, T], [0, 1]]).  Roundoff splits the multiplier into 1 +- 5e-7 i, which the
    eigenvalues alone took for a well-posed rcond of 1e-7 (each route then returned its own q0)."""
    s = rt.LinearSystem(1.0, 0.0, 0.0, lambda p: np.cos(2 * np.pi * p / period)[:, None], period=period)
    with pytest.raises(NoUniquePeriodicSolution, match="neither stiffness nor damping") as info:
        rt.periodic(s, 4, 8, method=method)
    assert info.value.rcond < 1e-10


def test_free_dof_in_a_coupled_system_and_under_error_control():
    s = rt.LinearSystem(np.eye(2), np.diag([0.1, 0.0]), np.diag([2.0, 0.0]),
                        lambda p: np.stack([np.cos(p), np.sin(p)], axis=1))
    with pytest.raises(NoUniquePeriodicSolution):
        rt.periodic(s, 4, 8)
    with pytest.raises(NoUniquePeriodicSolution):
        rt.periodic(rt.LinearSystem(1.0, 0.0, 0.0, 1.0), tol=1e-6)


def test_exactly_singular_raises_even_with_rcond_min_zero():
    # rcond_min = 0 switches the test off, but an exactly singular system has no solution to return
    for method in ("dense", "sparse", "structured"):
        with pytest.raises(NoUniquePeriodicSolution):
            rt.periodic(rt.LinearSystem(1.0, 0.0, 0.0, 1.0), 2, 2, method=method, rcond_min=0.0)


def test_slow_mode_is_still_solved():
    """A very soft spring (omega = 1e-4) is close to the free DOF but has a unique solution."""
    r = rt.periodic(rt.LinearSystem(1.0, 0.0, 1e-8, lambda p: np.cos(p)[:, None]), 4, 8)
    assert r.q0[0] == pytest.approx(-1 / (1 - 1e-8), rel=1e-7)


def test_lightly_damped_near_resonance_is_solved():
    s = rt.LinearSystem([[1.0]], [[1e-6]], [[1.0]], lambda p: np.cos(p)[:, None])
    r = rt.periodic(s, 8, 12)
    # exact: q = sin(psi) / c  -> q(0) = 0, q'(0) = 1/c
    assert r.rcond > 1e-10
    np.testing.assert_allclose(r.qdot0[0], 1e6, rtol=1e-6)


def test_det_and_transition_matrix_reported(flap):
    r = rt.periodic(flap, 8, 12)
    f = rt.floquet(flap, 8, 12)
    np.testing.assert_allclose(r.transition_matrix, f.transition_matrix, atol=1e-13)
    assert r.det_I_minus_Phi == pytest.approx(np.linalg.det(np.eye(2) - f.transition_matrix), rel=1e-12)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(nt=0, ns=4), InputError, "`nt` must be >= 1"),
        (dict(nt=2, ns=1), InputError, "`ns` must be >= 2"),
        (dict(nt=2, ns=4.5), InputTypeError, "`ns` must be an integer"),
        (dict(nt=2, ns=4, nq=0), InputError, "`nq` must be >= ns - 1 = 3"),
        (dict(nt=4, ns=8, nq=4), InputError, "`nq` must be >= ns - 1 = 7"),
        (dict(nt=4, ns=8, nq=2, method="dense"), InputError, "under-integrate the inertia"),
        (dict(nt=2, ns=4, method="lu"), InputError, "`method` must be one of"),
        (dict(nt=2), InputError, "`nt` and `ns` are required"),
    ],
)
def test_bad_periodic_input(flap, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        rt.periodic(flap, **kwargs)


@pytest.mark.parametrize("c", [-5.0, -10.0, -20.0])
def test_strongly_growing_modes_are_not_taken_for_resonance(c):
    """Negative damping: the homogeneous solutions grow by up to e^60 per period, the
    periodic solution is unique and well determined (no multiplier near 1)."""
    s = rt.LinearSystem([[1.0]], [[c]], lambda p: (2 + np.cos(p))[:, None, None], lambda p: np.cos(p)[:, None])
    ref = rt.reference.fourier_periodic(s)
    psi = np.linspace(0, 2 * np.pi, 50)
    for method in ("auto", "sparse", "dense"):
        r = rt.periodic(s, 32, 10, method=method)
        err = np.abs(r.q(psi) - ref.q(psi)).max() / np.abs(ref.q(psi)).max()
        assert err < 1e-11, (method, err)
        assert r.rcond > 0.1


def _unstable_2dof(c, scale):
    """A 2-DOF system whose DOF 0 has damping c < 0 (a growing mode), in units 1/scale and scale,
    forced by cos psi; with constant coefficients its periodic response is exact: Re(X e^(i psi))."""
    M0, K0 = np.array([[1.0, 0.2], [0.2, 1.5]]), np.array([[4.0, 1.0], [-0.5, 9.0]])
    C0, F0 = np.array([[c, 0.3], [-0.2, 0.05]]), np.array([1.0, -0.5])
    D = np.diag([1 / scale, scale])
    M, C, K, F = D @ M0 @ D, D @ C0 @ D, D @ K0 @ D, D @ F0
    s = rt.LinearSystem(M, C, K, lambda p, F=F: np.cos(p)[:, None] * F[None, :])
    return s, np.linalg.solve(-M + 1j * C + K, F)


def _exact_error(r, X):
    """max over nodes and element ends of |q_h - q| and |q'_h - q'|, per DOF relative to |X_d|."""
    q = np.real(np.exp(1j * r.psi_nodes)[:, None] * X[None, :])
    v = np.real(1j * np.exp(1j * r.psi_ends)[:, None] * X[None, :])
    return max(np.max(np.abs(r.q_nodes - q) / np.abs(X)), np.max(np.abs(r.qdot_ends - v) / np.abs(X)))


@pytest.mark.parametrize("scale", [1.0, 1e6])
@pytest.mark.parametrize("c, nt, ns", [(-10.0, 2, 30), (-10.0, 3, 24), (-10.0, 8, 16), (-3.0, 2, 30)])
def test_an_element_that_multiplies_a_mode_by_more_than_100_is_solved_assembled(scale, c, nt, ns):
    # the element maps carry the other modes with a roundoff of eps times the growth (1.2e2 .. 2.8e13
    # per element here), which no solve of the chain recovers: the structured route returned 2.6e-3
    # ((2, 30), c = -10), 5.7e-6 ((3, 24), units 1e6) and 3.8e-11 ((8, 16), units 1e6) off
    s, X = _unstable_2dof(c, scale)
    r = rt.periodic(s, nt, ns)
    assert r.method == "sparse"
    assert _exact_error(r, X) < 1e-12


@pytest.mark.parametrize("scale", [1.0, 1e6])
@pytest.mark.parametrize("nt, ns", [(4, 20), (32, 10)])
def test_single_shooting_gives_way_to_the_chain_lu_for_a_mode_growing_1e4_per_period(scale, nt, ns):
    # shooting through Phi_h ~ 1.5e4 closed the chain to 7e-12 .. 3e-11 and was 5e-12 .. 1.1e-11 off,
    # below the old closure tolerance of 1e-9; the chain LU is 1e-14 .. 8e-13 off
    s, X = _unstable_2dof(-3.0, scale)
    r = rt.periodic(s, nt, ns)
    assert r.method == "structured"
    assert _exact_error(r, X) < 1.5e-12


def _resonance_behind_a_growing_mode(damping_b):
    """Mode a: q'' - 11 q' + q (x5.8e29 a period); mode b: q'' + damping_b q' + 4 q forced at 2/rev, rotated."""
    c, s = np.cos(0.6), np.sin(0.6)
    Q = np.array([[c, -s], [s, c]])
    return rt.LinearSystem(np.eye(2), Q @ np.diag([-11.0 if damping_b == 0 else -8.0, damping_b]) @ Q.T,
                           Q @ np.diag([1.0, 4.0]) @ Q.T, lambda p: Q[:, 1][None, :] * np.cos(2 * p)[:, None]), Q


def test_a_resonance_behind_a_growing_mode_is_not_hidden_by_the_chain_lu():
    # shooting did not close, the chain LU solved, and the uniqueness test still read Phi_h, whose
    # multipliers near 1 drowned under the 1e29 mode: rcond 1.0 and q0 ~ 1e14 returned with no
    # warning, where there is no periodic solution (the sparse route raised, rcond 5e-12)
    s, _ = _resonance_behind_a_growing_mode(0.0)
    with pytest.raises(NoUniquePeriodicSolution):
        rt.periodic(s, 64, 10)
    # lightly damped (1e-9): q_b' (0) = 1e9; (12, 5) is far off and said nothing (rcond 1.0)
    s, Q = _resonance_behind_a_growing_mode(1e-9)
    with pytest.warns(rt.errors.AccuracyWarning, match="cannot be estimated"):  # (Phi_h holds it in roundoff)
        r = rt.periodic(s, 12, 5)
    assert r.rcond < 1e-6
    with pytest.warns(rt.errors.AccuracyWarning, match="cannot be estimated"):
        r = rt.periodic(s, 32, 5)  # (resolved enough: 2e-3 off, as the sparse route)
    assert (Q.T @ r.qdot0)[1] == pytest.approx(1e9, rel=3e-3)
    # and the rcond of a growing system solved by the chain is its true one (was 1.0)
    r = rt.periodic(rt.LinearSystem(1.0, -11.0, 1.0, lambda p: np.cos(p)[:, None]), 16, 12)
    lam = np.exp(2 * np.pi * np.roots([1.0, -11.0, 1.0]))
    assert r.rcond == pytest.approx(np.min(np.abs(1 - lam) / np.maximum(1, np.abs(lam))), rel=1e-9)


def test_the_resonance_check_of_a_strongly_growing_system_warns_instead_of_failing():
    # q'' - 200 q' + q = cos psi: one multiplier 0.97 (rcond 0.03 < 0.1, so the check runs), the other
    # e^1256.  The check's Phi_h overflowed and periodic() raised NumericalError for a well-posed
    # problem; on (16, 12) it claimed an unresolved resonance.  The answer is q = -sin(psi) / 200.
    s = rt.LinearSystem(1.0, -200.0, 1.0, lambda p: np.cos(p)[:, None])
    for nt in (16, 64):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            r = rt.periodic(s, nt, 12)
        messages = [str(w.message) for w in caught]
        assert len(messages) == 1 and "cannot be estimated" in messages[0], messages  # (no overflow warnings)
        assert r.qdot0[0] == pytest.approx(-0.005, rel=1e-11)
        assert abs(r.q0[0]) < 1e-14


def test_a_stiff_oscillator_keeps_the_structured_route():
    # its element maps have a norm of ~1e3 (the growth gate's cheap bound) but multipliers of modulus 1.
    # (Its roundoff floor: 1.6e-13 .. 3.7e-12 on six meshes of 100 .. 1000 elements, by either route.)
    w = 1e3
    s = rt.LinearSystem(1.0, 0.01, w * w, lambda p: np.cos(p)[:, None])
    r = rt.periodic(s, 800, 16)
    assert r.method == "structured"
    X = 1 / (w * w - 1 + 0.01j)
    assert np.abs(r.q_nodes[:, 0] - np.real(np.exp(1j * r.psi_nodes) * X)).max() < 1e-11 * abs(X)


def test_periodicity_rcond_measures_the_distance_of_multipliers_from_one():
    from rotortfe.floquet import periodicity_rcond

    assert periodicity_rcond(np.eye(2) * (1 - 1e-9)) == pytest.approx(1e-9, rel=1e-6)
    assert periodicity_rcond(np.diag([1e20, 1e-20])) == pytest.approx(1.0)
    lam = np.diag([1e20, 0.5])
    np.testing.assert_allclose(periodicity_rcond(lam, inverse=np.linalg.inv(np.eye(2) - lam)), 0.5, rtol=1e-12)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_periodicity_rcond_of_a_non_finite_transition_matrix_is_zero(bad):
    from rotortfe.floquet import periodicity_rcond

    for shape in ((2, 2), (4, 4)):  # the closed form of one DOF and the general eigenvalue path
        Phi = 0.5 * np.eye(shape[0])
        Phi[0, -1] = bad
        assert periodicity_rcond(Phi, period=2 * np.pi) == 0.0


def test_periodicity_rcond_sees_a_defective_multiplier_at_one():
    from rotortfe.floquet import DEFECTIVE_GATE, periodicity_rcond

    T = 2 * np.pi
    jordan = np.array([[1.0, T], [0.0, 1.0]]) + 1e-16 * np.array([[0.3, -0.2], [0.7, 0.1]])
    assert periodicity_rcond(jordan, period=T) < 1e-13
    # the same block on a 4 x 4 state (LAPACK path, not the 2 x 2 closed form)
    Phi = np.zeros((4, 4))
    Phi[np.ix_([0, 2], [0, 2])] = jordan
    Phi[np.ix_([1, 3], [1, 3])] = [[0.2, 0.1], [-0.3, 0.4]]
    assert periodicity_rcond(Phi, period=T) < 1e-13
    # well-separated multipliers: the singular values are not consulted
    rot = np.array([[np.cos(2.0), np.sin(2.0)], [-np.sin(2.0), np.cos(2.0)]])
    assert periodicity_rcond(rot, period=T) > DEFECTIVE_GATE


def test_one_dof_closed_forms_match_lapack():
    from rotortfe.periodic import _det_I_minus, _solve_I_minus_2x2

    rng = np.random.default_rng(7)
    for _ in range(500):
        Phi = rng.standard_normal((2, 2)) * 10.0 ** rng.uniform(-3, 3)
        x = rng.standard_normal(2)
        D = np.eye(2) - Phi
        ref = np.linalg.solve(D, x)
        cond = np.linalg.cond(D)
        s = _solve_I_minus_2x2(Phi, x)
        # forward error of the same order as partial pivoting's (both ~ cond * eps)
        assert np.max(np.abs(s - ref)) <= 50 * cond * np.finfo(float).eps * np.max(np.abs(ref))
        assert abs(_det_I_minus(Phi) - np.linalg.det(D)) <= 1e-13 * max(1.0, np.abs(D).max()) ** 2
    assert _solve_I_minus_2x2(np.eye(2), np.ones(2)) is None  # det(I - Phi) = 0 exactly
    Phi4 = rng.standard_normal((4, 4))
    assert np.isclose(_det_I_minus(Phi4), np.linalg.det(np.eye(4) - Phi4), rtol=1e-12)


def test_node_fractions_are_the_element_nodes_in_0_1():
    from rotortfe.basis import node_fractions, nodes

    for ns in (2, 3, 8, 17):
        f = node_fractions(ns)
        np.testing.assert_allclose(f, 0.5 * (nodes(ns)[:-1] + 1.0), rtol=0, atol=0)
        assert f[0] == 0.0 and np.all(np.diff(f) > 0) and f[-1] < 1.0
        assert not f.flags.writeable


def test_nonlinear_solve_falls_back_to_the_assembled_route_when_shooting_fails():
    """g = -100 q - cos psi: homogeneous solutions grow by e^63 per period, so single
    shooting cannot close the chain and Newton's step is solved assembled (it raised
    UnboundLocalError there).  The system is linear, so the answer is known: q = cos psi / 101."""
    s = rt.NonlinearSystem(1.0, lambda q, qd, p: -100 * q - np.cos(p)[:, None])
    r = rt.periodic(s, 8, 8)
    lin = rt.periodic(rt.LinearSystem(1.0, 0.0, -100.0, lambda p: np.cos(p)[:, None]), 8, 8)
    np.testing.assert_allclose(r.q0, lin.q0, rtol=1e-10)
    assert r.q0[0] == pytest.approx(-1 / 101, rel=1e-3)


def test_nonlinear_periodic_takes_method_and_rcond_min():
    duffing = rt.NonlinearSystem(1.0, lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - np.cos(p)[:, None])
    q0 = {m: rt.periodic(duffing, 8, 10, method=m).q0 for m in ("dense", "sparse", "structured")}
    assert rt.periodic(duffing, 8, 10, method="dense").method == "dense"
    np.testing.assert_allclose(q0["dense"], q0["structured"], rtol=1e-10)
    np.testing.assert_allclose(q0["sparse"], q0["structured"], rtol=1e-10)
    with pytest.raises(InputError, match="`method` must be one of"):
        rt.periodic(duffing, 8, 10, method="bogus")
    # rcond_min reaches every Newton step: the orbit of a weak cubic has rcond 0.27 (that of the linear
    # problem) and is refused at 0.99 ...
    weak = rt.NonlinearSystem(1.0, lambda q, qd, p: 0.1 * qd + q + 0.01 * q**3 - 0.1 * np.cos(p)[:, None])
    assert rt.periodic(weak, 8, 10).rcond < 0.3
    with pytest.raises(NoUniquePeriodicSolution):
        rt.periodic(weak, 8, 10, rcond_min=0.99)
    # ... while the stiffened orbit of this one has rcond 1.7: only its linearized guess (0.27) is refused,
    # and the march from rest gives the start (it raised before)
    sol = rt.periodic(duffing, 8, 10, rcond_min=0.99)
    assert sol.rcond > 0.99 and sol.start == "settled march"
    np.testing.assert_allclose(sol.q0, q0["structured"], rtol=1e-10)


def test_qdot_at_element_ends_far_from_the_first_period(flap):
    r = rt.periodic(flap, 8, 10)
    for k in (1, 1e3, 1e6):
        np.testing.assert_array_equal(r.qdot([2 * np.pi * k]), r.qdot0[None, :])


def _forced_at_resonance(c, w):
    """q'' + c q' + w^2 q = cos(w psi): at resonance, no periodic solution for c = 0."""
    return rt.LinearSystem(1.0, c, w * w, lambda p: np.cos(w * p)[:, None])


@pytest.mark.parametrize("mesh", [(2, 6), (2, 8), (4, 8)])
def test_a_resonance_the_mesh_does_not_resolve_warns(mesh):
    """The undamped resonance has no periodic solution, but these meshes put the discrete
    multiplier 1e-2 ... 4e-10 away from 1 and returned q0 = -7.5e3 ... -7e9 silently."""
    with pytest.warns(rt.errors.AccuracyWarning, match="does not resolve how near the system is to resonance") as record:
        r = rt.periodic(_forced_at_resonance(0.0, 2.0), *mesh)
    assert r.rcond < 0.1
    assert "times its distance from 1" in str(record[0].message)


def test_the_resolved_resonance_raises():
    with pytest.raises(NoUniquePeriodicSolution):
        rt.periodic(_forced_at_resonance(0.0, 2.0), 8, 12)


@pytest.mark.parametrize("c, mesh", [(1e-9, (4, 8)), (1e-9, (8, 12)), (1e-6, (8, 12)), (1e-4, (4, 8))])
def test_a_resolved_near_resonance_does_not_warn(c, mesh):
    """Lightly damped at resonance: rcond 3e-9 ... 3e-4 (checked), multipliers resolved, no warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", rt.errors.AccuracyWarning)
        r = rt.periodic(_forced_at_resonance(c, 1.0), *mesh)
    from rotortfe.periodic import RESONANCE_CHECK

    assert r.rcond < RESONANCE_CHECK  # the check ran
    # exact: q = sin(psi) / c
    np.testing.assert_allclose(r.qdot0[0] * c, 1.0, rtol=2e-4)


def test_resonance_amplification_separates_resolved_from_unresolved():
    from rotortfe.estimate import resonance_amplification

    disc, floor = resonance_amplification(_forced_at_resonance(0.0, 2.0), 4, 8)
    assert disc > 0.5  # the mesh cannot tell whether the multiplier is 1
    disc, floor = resonance_amplification(_forced_at_resonance(1e-6, 1.0), 8, 12)
    assert disc < 1e-12 and 1e-9 < floor < 1e-6  # resolved; roundoff / (pi c) ~ 3e-8
    disc, floor = resonance_amplification(rt.models.flapping(), 8, 12)
    assert disc < 1e-12 and floor < 1e-12  # far from resonance (rcond 0.87)


@pytest.mark.parametrize("k, nt, ns", [(-1e4, 64, 8), (-3e4, 128, 6)])
def test_strongly_growing_modes_do_not_fake_a_resonance(k, nt, ns):
    # Phi_h reaches 1e287 (and overflows for k = -3e4): the uniqueness test gave rcond = NaN with a
    # false resonance warning, and NoUniquePeriodicSolution(rcond = 0) for the overflow
    s = rt.LinearSystem(1.0, 0.0, k, F=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rt.errors.AccuracyWarning)
        r = rt.periodic(s, nt, ns)
    assert r.q0[0] == pytest.approx(1.0 / k, rel=1e-10)
    assert 0.0 < r.rcond <= 2.0
    assert not np.isnan(r.det_I_minus_Phi)


def test_closed_form_rcond_and_det_of_huge_transition_matrices_are_not_nan():
    import importlib

    from rotortfe.floquet import _rcond_2x2

    periodic_module = importlib.import_module("rotortfe.periodic")
    huge = np.array([[1.7e285, 1.7e283], [1.7e287, 1.7e285]])
    assert _rcond_2x2(huge) == pytest.approx(1.0, abs=1e-12)  # |1 - Lambda| / |Lambda| of the growing mode
    assert _rcond_2x2(np.diag([1.7e308, 0.5])) == pytest.approx(0.5)
    assert periodic_module._det_I_minus(np.array([[1e200, 1e200], [1e200, 1e200]])) == 0.0  # (exactly: -2e200 + 1)
    assert periodic_module._det_I_minus(np.diag([1e200, 1e200])) == np.inf


@pytest.mark.filterwarnings("ignore:the mesh does not resolve the data")  # (routes compared, not accuracy)
@pytest.mark.parametrize("nd", [1, 2, 3])
def test_condensed_and_assembled_routes_agree_on_every_small_mesh(nd):
    # numpy 2.4's np.negative(x, out=strided) is wrong for an input stride of 64 bytes: the
    # condensation of one DOF on one element of NS = 8 (Eq. 49 at (1, 8)) was 7.5e-3 off
    from rotortfe.models.synthetic import random_system

    systems = [rt.models.flapping()] if nd == 1 else []
    systems += [s for s in (random_system(seed) for seed in range(40)) if s.nd == nd][:2]
    assert systems
    for s in systems:
        for nt in (1, 2, 3):
            for ns in range(2, 17):
                a = rt.periodic(s, nt, ns)
                b = rt.periodic(s, nt, ns, method="sparse")
                scale = np.abs(b.q_nodes).max()
                assert np.abs(a.q_nodes - b.q_nodes).max() <= 1e-10 * scale, (nd, nt, ns)
                assert np.abs(a.qdot_ends - b.qdot_ends).max() <= 1e-10 * np.abs(b.qdot_ends).max(), (nd, nt, ns)


def test_one_element_chunks_give_the_same_element_maps():
    from rotortfe.marching import transfer_chunked

    s = rt.models.flapping()
    for ns in (4, 8, 12):
        whole, single = transfer_chunked(s, 4, ns), transfer_chunked(s, 4, ns, chunk_bytes=1)
        np.testing.assert_allclose(single.T, whole.T, rtol=0, atol=1e-13)
        np.testing.assert_allclose(single.g, whole.g, rtol=0, atol=1e-13)


@pytest.mark.parametrize("c", [-3.0, -6.0, -10.0])
def test_one_element_whose_map_buries_a_mode_goes_to_the_assembled_route(c):
    # q'' + c q' + q = cos psi + 0.5: on (1, 30) the single element map (|T| up to 1e27) loses the
    # slower mode; q0 was 0.617 (c = -6), and 1.4e11 with the closure check skipped at NT = 1
    s = rt.LinearSystem(1.0, c, 1.0, lambda p: (np.cos(p) + 0.5)[:, None])
    r = rt.periodic(s, 1, 30)
    ref = rt.reference.fourier_periodic(s)
    assert np.abs(r.q(np.linspace(0, 2 * np.pi, 50)) - ref.q(np.linspace(0, 2 * np.pi, 50))).max() < 1e-8


@pytest.mark.parametrize("system, mesh", [((1.0, 0.1, 1e-10, 1e300), (4, 6)), ((1.0, 0.1, 1.0, 1e308), (1, 6))])
def test_an_overflowing_response_raises_instead_of_returning_inf_or_nan(system, mesh):
    with pytest.raises(rt.errors.NumericalError, match="overflows double"):
        rt.periodic(rt.LinearSystem(*system), *mesh)


def test_singular_element_message_lists_plain_integers():
    s = rt.LinearSystem(1.0, 0.0, -6.0 / (2 * np.pi) ** 2, 1.0)  # one linear element: interior pivot 0
    with pytest.raises(rt.errors.SingularMatrixError, match=r"element\(s\) \[0\];"):
        rt.periodic(s, 1, 2)


def test_the_sparse_fallback_keeps_the_element_maps_transition_matrix():
    # q'' - 10 q' + q = 1 fell back to the sparse route on (20, 10), whose Phi_h recovered from
    # (I - Phi_h)^-1 had multipliers 1.9 and 2.3e14 for 1.03e27 and ~0.  (Since I - Phi_h exactly
    # singular goes to the chain LU, (20, 10) stays structured; on (4, 20) each element multiplies
    # the growing mode by 5.6e6, above ELEMENT_GROWTH, and the fallback is taken.)
    s = rt.LinearSystem(1.0, -10.0, 1.0, 1.0)
    for nt, ns, route in ((4, 20, "sparse"), (20, 10, "structured")):
        r = rt.periodic(s, nt, ns)
        assert r.method == route
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rt.errors.AccuracyWarning)  # (its decaying multiplier is at roundoff)
            f = rt.floquet(s, nt, ns)
        np.testing.assert_array_equal(r.transition_matrix, f.transition_matrix)
        assert r.q0[0] == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("method", ["dense", "sparse", "auto"])
def test_assembled_routes_are_equilibrated_when_the_units_differ(method):
    # the dense and sparse routes (and 'auto', whose structured route falls back to 'sparse' for
    # the growing mode of C0[0, 0] = -10) did not scale the DOFs: in units 1e-6 and 1e6 they came
    # out 7e-4 (q) off, against 5e-14 by the structured route
    M0, K0 = np.array([[1.0, 0.2], [0.2, 1.5]]), np.array([[4.0, 1.0], [-0.5, 9.0]])
    C0 = np.array([[-10.0, 0.3], [-0.2, 0.05]])
    F0 = np.array([1.0, -0.5])
    for scale in (1.0, 1e6):
        D = np.diag([1 / scale, scale])
        M, C, K, F = D @ M0 @ D, D @ C0 @ D, D @ K0 @ D, D @ F0
        X = np.linalg.solve(-M + 1j * C + K, F)  # q = Re(X e^(i psi))
        s = rt.LinearSystem(M, C, K, lambda p, F=F: np.cos(p)[:, None] * F[None, :])
        # 'auto': (4, 24) multiplies the growing mode by 5e6 per element, so the structured route
        # gives way to the assembled one (the fallback is what this case checks).  (On (48, 12) it
        # fell back only when I - Phi_h came out exactly singular, which roundoff decided.)
        r = rt.periodic(s, *((4, 24) if method == "auto" else (48, 12)), method=method)
        if method == "auto":
            assert r.method == "sparse"
        q = np.real(np.exp(1j * r.psi_nodes)[:, None] * X[None, :])
        v = np.real(1j * np.exp(1j * r.psi_ends)[:, None] * X[None, :])
        # per DOF, relative to that DOF's amplitude (its units)
        assert np.max(np.abs(r.q_nodes - q) / np.abs(X)) < 1e-11, (scale, r.method)
        assert np.max(np.abs(r.qdot_ends - v) / np.abs(X)) < 1e-11, (scale, r.method)


def test_dofs_in_units_spread_over_1e12_lose_no_digits_to_the_inverse_of_m():
    # M^-1 by LU with partial pivoting picks its pivots by the units: a tridiagonal 8-DOF system in
    # units 1e-6 .. 1e6 had M^-1 9.7e-9 off, its periodic response 7.9e-9 and its Phi 5.5e-8 (the
    # assembled routes, which do not invert M, 2e-12); equilibrated (systems.inverse_mass) 2e-15
    import scipy.linalg as sla

    rng = np.random.default_rng(46)
    nd = 8
    band = np.abs(np.subtract.outer(range(nd), range(nd))) <= 1
    M0 = np.where(band, 0.3 * rng.standard_normal((nd, nd)), 0.0)
    M0 = (M0 + M0.T) / 2 + nd * np.eye(nd)
    K0 = np.where(band, 0.5 * rng.standard_normal((nd, nd)), 0.0) + 3 * np.eye(nd)
    C0 = np.where(band, 0.05 * rng.standard_normal((nd, nd)), 0.0) + 0.3 * np.eye(nd)
    F0 = rng.standard_normal(nd)
    X0 = np.linalg.solve(-M0 + 1j * C0 + K0, F0)  # physical response Re(X0 e^(i psi))
    D = np.diag(np.geomspace(1e-6, 1e6, nd))  # q = D^-1 p: M = D M0 D, ...
    s = rt.LinearSystem(D @ M0 @ D, D @ C0 @ D, D @ K0 @ D, lambda p, F=D @ F0: np.cos(p)[:, None] * F[None, :])
    r = rt.periodic(s, 20, 10)
    physical = r.q_nodes @ D
    exact = np.real(np.exp(1j * r.psi_nodes)[:, None] * X0[None, :])
    assert np.abs(physical - exact).max() <= 1e-12 * np.abs(exact).max()
    A0 = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-np.linalg.solve(M0, K0), -np.linalg.solve(M0, C0)]])
    Dx = np.kron(np.eye(2), D)
    Phi = Dx @ rt.floquet(s, 20, 10).transition_matrix @ np.linalg.inv(Dx)
    exact_Phi = sla.expm(A0 * 2 * np.pi)
    assert np.abs(Phi - exact_Phi).max() <= 1e-12 * np.abs(exact_Phi).max()


def test_an_exactly_singular_shooting_matrix_goes_to_the_chain_lu():
    # a DOF with damping 1e-6 next to one with K = -49 (growth 1e19 a period, ~2x per element): I - Phi_h
    # comes out exactly singular, and the assembled route solved it with its absolute displacements,
    # 8.6e-7 off on (64, 12); the chain LU is 1.1e-8 off (the resonant DOF alone 2.5e-9)
    s = rt.LinearSystem(np.eye(2), np.diag([0.05, 1e-6]), np.diag([-49.0, 4.0]),
                        lambda p: np.stack([np.cos(p) + 0.5, np.cos(2 * p)], 1))
    r = rt.periodic(s, 64, 12)
    assert r.method == "structured"
    X1, X2 = 1 / (-1 + 0.05j - 49), 1 / (-4 + 2e-6j + 4)
    assert np.abs(r.q_nodes[:, 0] - np.real(X1 * np.exp(1j * r.psi_nodes)) + 0.5 / 49).max() < 1e-12 * abs(X1)
    assert np.abs(r.q_nodes[:, 1] - np.real(X2 * np.exp(2j * r.psi_nodes))).max() < 5e-8 * abs(X2)


def test_a_mesh_that_cannot_follow_the_forcing_warns():
    """An outside review: q'' + 0.1 q' + q = cos 8 psi gave q0 = -0.783 on (2, 6) and +0.462 on (1, 8)
    for -0.0159, without a word."""
    import importlib
    import warnings

    s = rt.LinearSystem(1.0, 0.1, 1.0, lambda p: np.cos(8 * p)[:, None])
    exact = -63 / (63**2 + 0.8**2)  # q0 = Re 1 / (1 - 64 + 0.8 i)
    for nt, ns, need in ((2, 6, 7), (1, 8, 5)):
        with pytest.warns(rt.errors.AccuracyWarning, match=rf"does not resolve the data: C, K or F carries harmonic 8 "
                                                            rf".*\({nt}, {ns}\).*nt >= {need} at this ns"):
            r = rt.periodic(s, nt, ns)
        assert abs(r.q0[0] - exact) > 10 * abs(exact)  # what it warns of
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fine = rt.periodic(s, 8, 8)
        rt.periodic(rt.models.flapping(), 4, 8)  # the book's meshes
        rt.periodic(rt.models.flapping(), 1, 23)  # row 1 of the benchmarks
        # a square wave (not smooth: not judged) with its jumps on the element ends is resolved
        square = rt.LinearSystem(1.0, 0.5, 1.0, lambda p: np.where(np.mod(p, 2 * np.pi) < np.pi, 1.0, -1.0)[:, None])
        rt.periodic(square, 2, 8)
    assert fine.q0[0] == pytest.approx(exact, rel=1e-6)
    # one threshold for the data (periodic) and for the oscillation (floquet, march)
    assert importlib.import_module("rotortfe.periodic").DATA_RESOLUTION == importlib.import_module(
        "rotortfe.floquet").OSCILLATION_RESOLUTION


def test_the_data_harmonics_are_computed_once_per_system(monkeypatch):
    import importlib

    adaptive = importlib.import_module("rotortfe.adaptive")
    calls = []
    real = adaptive.data_harmonics
    monkeypatch.setattr(adaptive, "data_harmonics", lambda *a, **k: calls.append(a) or real(*a, **k))
    s = rt.models.flapping()
    for nt in (2, 4, 8):
        rt.periodic(s, nt, 8)
    assert len(calls) == 1
