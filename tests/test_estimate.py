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
