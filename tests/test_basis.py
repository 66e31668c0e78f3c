"""Legendre-node shape functions (Eqs. 44-48)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.polynomial import legendre as npleg

from rotortfe import basis
from rotortfe.errors import InputError, InputTypeError


@pytest.mark.parametrize("ns", [2, 3, 4, 8, 16, 30])
def test_nodes_are_ends_and_legendre_roots(ns):
    x = basis.nodes(ns)
    assert x.shape == (ns,)
    assert x[0] == -1.0 and x[-1] == 1.0
    assert np.all(np.diff(x) > 0)
    if ns > 2:
        roots = np.sort(npleg.legroots(np.eye(ns - 1)[ns - 2]))
        np.testing.assert_allclose(x[1:-1], roots, atol=1e-14)


@pytest.mark.parametrize("ns", [2, 3, 5, 8, 12, 16, 30])
def test_kronecker_delta_at_nodes(ns):
    H, _ = basis.shape_functions(basis.nodes(ns), ns)
    np.testing.assert_allclose(H, np.eye(ns), atol=1e-13)


@settings(max_examples=40, deadline=None)
@given(ns=st.integers(2, 24), tau=st.lists(st.floats(-1, 1), min_size=1, max_size=20))
def test_partition_of_unity_and_derivative_sum(ns, tau):
    H, dH = basis.shape_functions(np.array(tau), ns)
    np.testing.assert_allclose(H.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(dH.sum(axis=1), 0.0, atol=1e-10 * ns**2)


@settings(max_examples=30, deadline=None)
@given(ns=st.integers(2, 12), seed=st.integers(0, 2**31 - 1))
def test_interpolates_polynomials_of_degree_ns_minus_1_exactly(ns, seed):
    rng = np.random.default_rng(seed)
    c = rng.standard_normal(ns)  # a random polynomial of degree NS-1 (Legendre coefficients)
    x = basis.nodes(ns)
    tau = np.linspace(-1, 1, 17)
    H, dH = basis.shape_functions(tau, ns)
    np.testing.assert_allclose(H @ npleg.legval(x, c), npleg.legval(tau, c), atol=1e-11)
    np.testing.assert_allclose(dH @ npleg.legval(x, c), npleg.legval(tau, npleg.legder(c)), atol=1e-9)


def test_legendre_matrix_is_eq_46():
    ns = 5
    EL = basis.legendre_matrix(ns)
    x = basis.nodes(ns)
    for k in range(ns):
        np.testing.assert_allclose(EL[:, k], npleg.legval(x, np.eye(ns)[k]), atol=1e-15)


def test_element_basis_weights_integrate_exactly():
    eb = basis.element_basis(6)
    assert eb.nq == 6 and eb.H.shape == (6, 6)
    # Gauss with NQ points is exact to degree 2NQ-1: the weighted Vandermonde Gram matrix is diagonal
    V = npleg.legvander(eb.tau, 5)
    G = V.T @ (eb.weights[:, None] * V)
    np.testing.assert_allclose(G, np.diag(2.0 / (2 * np.arange(6) + 1)), atol=1e-14)
    assert basis.element_basis(4, nq=9).nq == 9


@pytest.mark.parametrize(
    "ns, exc, match",
    [(1, InputError, "`ns` must be >= 2"), (0, InputError, "`ns`"), (2.0, InputTypeError, "`ns` must be an integer"), ("4", InputTypeError, "`ns`")],
)
def test_bad_ns(ns, exc, match):
    with pytest.raises(exc, match=match):
        basis.nodes(ns)


def test_bad_nq_and_tau():
    with pytest.raises(InputError, match="`nq` must be >= 1"):
        basis.element_basis(4, nq=0)
    with pytest.raises(InputError, match="`tau` must be finite"):
        basis.shape_functions([0.0, np.nan], 4)
    # outside the element the polynomials were extrapolated silently (H_j(3) up to ~1e3 at NS = 8)
    with pytest.raises(InputError, match=r"`tau` must lie in the reference element \[-1, 1\], got values from -1.0 to 3.0"):
        basis.shape_functions([-1.0, 0.0, 3.0], 8)
    H, _ = basis.shape_functions([-1.0 - 1e-13, 1.0 + 1e-13], 8)  # roundoff at the ends is accepted
    np.testing.assert_allclose(H.sum(axis=1), 1.0, rtol=1e-10)


def test_tabulated_is_bit_identical_cached_and_read_only():
    from rotortfe.basis import TABLE_POINTS, _tabulated, shape_functions, tabulated

    rng = np.random.default_rng(3)
    tau = rng.uniform(-1, 1, 50)
    H, dH = tabulated(tau, 7)
    H0, dH0 = shape_functions(tau, 7)
    assert np.array_equal(H, H0) and np.array_equal(dH, dH0)
    assert not H.flags.writeable and not dH.flags.writeable
    hits = _tabulated.cache_info().hits
    again = tabulated(tau.copy(), 7)  # equal points, another array: served from the table
    assert again[0] is H and _tabulated.cache_info().hits == hits + 1
    assert tabulated(tau, 8)[0].shape == (50, 8)  # NS is part of the key
    big = rng.uniform(-1, 1, TABLE_POINTS + 1)  # too many points to keep: computed, writeable
    Hb, _ = tabulated(big, 5)
    assert Hb.flags.writeable and np.array_equal(Hb, shape_functions(big, 5)[0])
    H0[0, 0] = 99.0  # the public function returns fresh arrays
    assert shape_functions(tau, 7)[0][0, 0] != 99.0
