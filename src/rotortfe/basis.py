"""Legendre-node shape functions of any order (Eqs. 44-48).

An element uses NS nodes on the reference interval tau in [-1, 1]:
tau_1 = -1, tau_2..tau_(NS-1) = the roots of the Legendre polynomial P_(NS-2),
tau_NS = +1.  Node 1 is the element start, node NS its end.  The shape
functions H_j are the polynomials of degree NS-1 with H_j(tau_i) = delta_ij,
found, as in the paper, from the Legendre expansion: E_L^T H(tau) = L(tau)
(Eq. 47) and E_L^T H'(tau) = L'(tau) (Eq. 48), where E_L[i, k] = P_k(tau_i)
(Eq. 46).  The test functions are the same set (Galerkin).
"""

from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np
from numpy.polynomial import legendre as npleg

from . import _validate
from ._resources import physical_memory, require_size

__all__ = ["ElementBasis", "element_basis", "gauss_points", "legendre_matrix", "nodes", "shape_functions"]


def _check_order(ns, points=0):
    """Refuse an NS whose nodes (an NS^2 eigenvalue problem, with LAPACK's copies) and tables cannot fit in RAM.

    (shape_functions([0.], 10**6) died in numpy's MemoryError; the solvers' check_counts guards their own NS.)
    """
    require_size(lambda x: 8 * (4 * x * x + 4 * points * x), ns, f"ns = {ns} shape functions", "ns",
                 physical_memory(), "the nodes are the roots of a degree NS - 2 polynomial, found as an eigenvalue problem")


def nodes(ns):
    """The NS element nodes in [-1, 1]: -1, roots of P_(NS-2) (ascending), +1.  Shape (NS,)."""
    ns = _validate.count(ns, "ns", minimum=2)
    _check_order(ns)
    return _nodes_cached(ns).copy()


@lru_cache(maxsize=None)
def _nodes_cached(ns):
    # leggauss costs ~0.1 ms; the periodic solver needs the nodes on every call
    if ns == 2:
        return np.array([-1.0, 1.0])
    roots = npleg.leggauss(ns - 2)[0]  # the Gauss points are the roots of P_(NS-2)
    return np.concatenate(([-1.0], roots, [1.0]))


@lru_cache(maxsize=None)
@lru_cache(maxsize=256)
def node_fractions(ns):
    """Where the nodes 0 .. NS-2 of an element lie, as fractions of its length in [0, 1).  Shape (NS-1,), read-only.

    The last node is the next element's first, so it is left out.  The periodic
    solvers place NT copies of these in the period on every call.
    """
    out = 0.5 * (_nodes_cached(ns)[:-1] + 1.0)
    out.setflags(write=False)
    return out


def legendre_matrix(ns):
    """E_L of Eq. (46): E_L[i, k] = P_k(tau_i), shape (NS, NS)."""
    return npleg.legvander(nodes(ns), ns - 1)


def shape_functions(tau, ns):
    """Shape functions and their tau-derivatives at the points ``tau``.

    Parameters
    ----------
    tau : array_like, shape (n,)
        Points of the reference interval [-1, 1].
    ns : int
        Number of shape functions (nodes), NS >= 2.

    Returns
    -------
    H, dH : ndarray, shape (n, NS)
        H[m, j] = H_j(tau_m) and dH[m, j] = dH_j/dtau(tau_m) (Eqs. 47, 48).
    """
    ns = _validate.count(ns, "ns", minimum=2)
    tau = _validate.array(np.atleast_1d(tau), "tau")
    if tau.ndim != 1:
        raise _validate.InputError(f"`tau` must be 1-dimensional, got shape {tau.shape}.")
    if tau.size and np.abs(tau).max() > 1.0 + 1e-12:
        # outside the element the Lagrange polynomials grow like |tau|^(NS-1): no longer shape functions
        raise _validate.InputError(
            f"`tau` must lie in the reference element [-1, 1], got values from {float(tau.min())!r} to {float(tau.max())!r}."
        )
    _check_order(ns, tau.size)
    return _shape_functions(tau, ns)


#: Point sets up to this size have their tabulated shape functions kept by :func:`tabulated`.
TABLE_POINTS = 2048


def tabulated(tau, ns):
    """:func:`shape_functions` for validated ``tau`` (float64, shape (n,)), cached for small point sets.

    The trim and the nonlinear solvers evaluate solutions at the same points on
    every iteration (a fixed azimuth grid, the nodes of an unchanged mesh).
    Those tables are computed once and returned read-only.  The result is
    bit-identical to :func:`shape_functions`.  At most 16 tables of at most
    TABLE_POINTS points are kept (< 21 MB at NS = 40).
    """
    if tau.size > TABLE_POINTS:
        return _shape_functions(tau, ns)
    return _tabulated(ns, np.ascontiguousarray(tau, dtype=float).tobytes())


@lru_cache(maxsize=16)
def _tabulated(ns, key):
    H, dH = _shape_functions(np.frombuffer(key, dtype=float), ns)
    for a in (H, dH):
        a.setflags(write=False)
    return H, dH


def _shape_functions(tau, ns):
    EL = legendre_matrix(ns)
    L = npleg.legvander(tau, ns - 1)  # (n, NS): P_k(tau_m)
    # dP_k/dtau: differentiate each unit coefficient vector once
    dL = L @ _derivative_matrix(ns)
    # E_L^T H = L for every tau  ->  H^T = solve(E_L^T, L^T)
    H = np.linalg.solve(EL.T, L.T).T
    dH = np.linalg.solve(EL.T, dL.T).T
    return H, dH


@cache
def _derivative_matrix(ns):
    """D with legder(c) = D @ c for Legendre coefficient vectors of length NS (padded)."""
    D = np.zeros((ns, ns))
    for k in range(ns):
        e = np.zeros(ns)
        e[k] = 1.0
        d = npleg.legder(e)
        D[: d.size, k] = d
    return D


def gauss_points(nq):
    """Gauss-Legendre points and weights on [-1, 1] (numpy's leggauss), each shape (NQ,)."""
    nq = _validate.count(nq, "nq", minimum=1)
    return npleg.leggauss(nq)


@dataclass(frozen=True)
class ElementBasis:
    """Shape functions tabulated at the Gauss points of one reference element.

    Attributes
    ----------
    ns : int
        Number of shape functions.
    nq : int
        Number of quadrature points.
    tau : ndarray, shape (NQ,)
        Gauss-Legendre points on [-1, 1].
    weights : ndarray, shape (NQ,)
        Their Gauss-Legendre weights.
    H : ndarray, shape (NQ, NS)
        Shape functions at the Gauss points.
    dH : ndarray, shape (NQ, NS)
        Their derivatives d/dtau at the Gauss points.
    fractions : ndarray, shape (NQ,)
        The Gauss points as fractions of the element length, (tau + 1) / 2 in (0, 1).
    """

    ns: int
    nq: int
    tau: np.ndarray
    weights: np.ndarray
    H: np.ndarray
    dH: np.ndarray
    fractions: np.ndarray


@lru_cache(maxsize=256)
def element_basis(ns, nq=None):
    """The :class:`ElementBasis` for NS shape functions and NQ Gauss points (default NQ = NS).

    With NQ = NS the rule integrates polynomials of degree 2NS-1 exactly: the
    inertia term H'H' (degree 2NS-4) exactly, the periodic-coefficient terms
    approximately.  This is the paper's rule and reproduces Tables 1 and 2 to
    every printed digit.  A larger NQ integrates C(psi), K(psi), F(psi) more
    accurately; it changes the discrete solution by the quadrature error, which
    at NQ = NS is of the same order as the element-end discretization error.
    """
    ns = _validate.count(ns, "ns", minimum=2)
    nq = ns if nq is None else _validate.count(nq, "nq", minimum=1)
    tau, w = gauss_points(nq)
    H, dH = shape_functions(tau, ns)
    fractions = 0.5 * (tau + 1.0)
    for a in (tau, w, H, dH, fractions):
        a.setflags(write=False)
    return ElementBasis(ns, nq, tau, w, H, dH, fractions)
