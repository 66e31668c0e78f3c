"""The hierarchical-bubble error estimate (rotortfe.estimate)."""

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.basis import nodes
from rotortfe.errors import InputError, InputTypeError
from rotortfe.estimate import bubble_correction


def polynomial_system(k=1.0):
    """q'' + k q = 2 + k psi^2: q = psi^2 solves it on every element (periodicity plays no part)."""
    return rt.LinearSystem(np.eye(1), 0.0, k, lambda p: (2.0 + k * p**2)[:, None])


def nodal(fun, nt, ns, period=2 * np.pi):
    h = period / nt
    psi = h * np.arange(nt)[:, None] + 0.5 * h * (nodes(ns)[None, :] + 1.0)
    return fun(psi)[..., None], psi


def test_exact_polynomial_has_no_correction():
    system = polynomial_system()
    q, _ = nodal(lambda p: p**2, 3, 4)  # degree 2 <= NS - 1: q_h is the exact solution
    c, at_nodes = bubble_correction(system, q)
    assert c.shape == (3, 2, 1) and at_nodes.shape == (3, 4, 1)
    assert np.max(np.abs(c)) < 1e-12 * np.max(np.abs(q))


def test_recovers_an_error_that_lies_in_the_bubbles():
    # the linear interpolant of psi^2 misses exactly a degree-2 bubble in each element
    system = polynomial_system(k=0.7)
    nt = 4
    h = 2 * np.pi / nt
    q, _ = nodal(lambda p: p**2, nt, 2)
    c, _ = bubble_correction(system, q)
    # psi^2 - interpolant = -(h/2)^2 (1 - tau^2) = (h/2)^2 (2/3) (P_2 - P_0) on every element
    np.testing.assert_allclose(c[:, 0, 0], (h / 2) ** 2 * 2 / 3, rtol=1e-12)
    np.testing.assert_allclose(c[:, 1, 0], 0.0, atol=1e-12)


@pytest.mark.parametrize(("nt", "ns"), [(1, 9), (1, 14), (2, 8), (2, 12), (4, 7)])
def test_estimates_the_nodal_error_of_a_periodic_response(nt, ns):
    system = rt.models.flapping(mu=0.35, gamma=7.5)
    ref = rt.reference.fourier_periodic(system)
    r = rt.periodic(system, nt, ns)
    true = np.max(np.abs(r.q_nodes - ref.q(r.psi_nodes)))
    _, at_nodes = bubble_correction(system, r.element_nodes)
    assert 1e-12 < true < 1e-2  # above roundoff, inside the asymptotic range
    assert 0.25 < np.max(np.abs(at_nodes)) / true < 4.0
    # the bubbles vanish at the element ends
    assert np.max(np.abs(at_nodes[:, [0, -1]])) <= 1e-12 * np.max(np.abs(at_nodes))


def test_homogeneous_columns_skip_the_forcing():
    system = polynomial_system()
    q, _ = nodal(lambda p: p**2, 2, 3)
    c_forced, _ = bubble_correction(system, q)
    c_free, _ = bubble_correction(system, q, forcing=False)
    assert np.max(np.abs(c_forced)) < 1e-12 < np.max(np.abs(c_free))


def test_arguments():
    system = polynomial_system()
    q, _ = nodal(lambda p: p**2, 2, 3)
    with pytest.raises(InputTypeError, match="LinearSystem"):
        bubble_correction("system", q)
    with pytest.raises(InputError, match="element_nodes"):
        bubble_correction(system, q[..., 0])
    with pytest.raises(InputError, match="element_nodes"):
        bubble_correction(system, np.full((2, 3, 1), np.nan))
    with pytest.raises(InputError, match="extra"):
        bubble_correction(system, q, extra=0)
    with pytest.raises(InputError, match="NS"):
        bubble_correction(system, q[:, :1])


# --- the dual-weighted estimate of the transition matrix (transition_correction) ---

# measured ||Phi - Phi_h - correction|| / ||Phi - Phi_h||: 0.35, 0.27, 0.41, 0.07 (an estimate, not a corrector)
FLOQUET_CASES = [("flapping", 1, 9), ("flapping", 2, 7), ("chain", 1, 12), ("chain", 3, 6)]


@pytest.fixture(scope="module")
def exact_transition():
    systems = {"flapping": rt.models.flapping(mu=0.35, gamma=7.5), "chain": rt.models.blade_chain(nd=2, mu=0.2)}
    return {k: (s, rt.reference.transition_matrix_ivp(s)) for k, s in systems.items()}


@pytest.mark.parametrize(("name", "nt", "ns"), FLOQUET_CASES)
def test_transition_correction_estimates_the_error_of_phi(exact_transition, name, nt, ns):
    system, Phi = exact_transition[name]
    tc = rt.estimate.transition_correction(system, nt, ns)
    np.testing.assert_allclose(tc.transition_matrix, rt.floquet(system, nt, ns).transition_matrix, rtol=0, atol=1e-13)
    assert tc.correction.shape == tc.transition_matrix.shape == (2 * system.nd,) * 2
    assert tc.element_corrections.shape == tc.transfer.shape == (nt, 2 * system.nd, 2 * system.nd)
    before = np.linalg.norm(Phi - tc.transition_matrix)
    after = np.linalg.norm(Phi - tc.transition_matrix - tc.correction)
    assert 1e-11 < before < 1e-2  # the asymptotic range, above the reference's own error
    assert after < 0.6 * before  # right direction and size, to first order


@pytest.mark.parametrize(("name", "nt", "ns"), FLOQUET_CASES)
def test_exponent_errors_estimate_every_exponent(exact_transition, name, nt, ns):
    system, Phi = exact_transition[name]
    r = rt.floquet(system, nt, ns)
    est = rt.estimate.exponent_errors(r, rt.estimate.transition_correction(system, nt, ns))
    eta = np.log(np.linalg.eigvals(Phi).astype(complex)) / system.period
    # each exponent against the nearest exact one (modulo the branch of the log)
    true = np.array([np.min(np.abs(np.exp((e - eta) * system.period) - 1)) / system.period for e in r.exponents])
    assert est.shape == r.exponents.shape
    big = true > 1e-11
    assert big.any()
    ratio = true[big] / est[big]
    assert np.all((ratio > 0.3) & (ratio < 3.0)), ratio


def test_transition_correction_arguments():
    system = rt.models.flapping()
    with pytest.raises(InputTypeError, match="LinearSystem"):
        rt.estimate.transition_correction("system", 2, 5)
    with pytest.raises(InputError, match="ns"):
        rt.estimate.transition_correction(system, 2, 1)
    with pytest.raises(InputError, match="extra"):
        rt.estimate.transition_correction(system, 2, 5, extra=0)


def test_roundoff_floor_follows_the_eigenvector_conditioning():
    double = rt.floquet(rt.LinearSystem(np.eye(1), 2.0, 1.0), 1, 15)  # critical damping
    simple = rt.floquet(rt.models.flapping(), 1, 15)
    assert np.all(rt.estimate.exponent_roundoff(double) > 1e-8)
    assert np.all(rt.estimate.exponent_roundoff(simple) < 1e-12)


def test_banded_and_dense_condensations_give_the_same_correction():
    system = rt.models.blade_chain(nd=6, mu=0.3)
    dense = rt.estimate.transition_correction(system, 3, 7, banded=False)
    band = rt.estimate.transition_correction(system, 3, 7, banded=True)
    np.testing.assert_allclose(band.transition_matrix, dense.transition_matrix, rtol=0, atol=1e-13)
    np.testing.assert_allclose(band.correction, dense.correction, rtol=0, atol=1e-10 * np.abs(dense.correction).max())
    with pytest.raises(InputTypeError, match="banded"):
        rt.estimate.transition_correction(system, 3, 7, banded="yes")


@pytest.mark.filterwarnings("ignore::rotortfe.errors.AccuracyWarning")
@pytest.mark.parametrize(("c", "k"), [(2.5, 1.0), (3.0, 1.0), (4.0, 1.0), (5.0, 1.0), (6.0, 1.0), (0.0, -4.0)])
@pytest.mark.parametrize(("nt", "ns"), [(16, 20), (32, 16)])
def test_roundoff_floor_bounds_the_error_of_a_multiplier_far_below_the_largest(c, k, nt, ns):
    """q'' + c q' + k q = 0: the small multiplier is 1e-5 .. 1e-16 of the large one, so eig finds it
    only to ~eps ||Phi|| absolute (ROUNDOFF_ABSOLUTE); on resolved meshes its exponent's error
    (against the exact roots) stays below the floor of exponent_roundoff."""
    f = rt.floquet(rt.LinearSystem(1.0, c, k), nt, ns)
    roots = np.roots([1.0, c, k]).astype(complex)
    small = np.argmin(np.abs(f.multipliers))
    error = np.min(np.abs(f.exponents[small] - roots))
    assert error <= rt.estimate.exponent_roundoff(f)[small]
