"""Element matrices of the bilinear form for all elements at once (Eqs. 13, 14, 26, 31).

For an element [psi_a, psi_a + h] with q = sum_j H_j p_j and test functions
v = G_i (the same Legendre-node set), the bilinear form of Eq. (13),

    B(q, v) = int ( v'^T M q' - v^T C q' - v^T K q ) dpsi,

and the linear form of Eq. (14), A(v) = [v^T P]_0^h - int v^T F dpsi, give per element

    sum_j B_ij p_j = G_i(h) P_end - G_i(0) P_start - f_i,      f_i = int G_i F dpsi,

with B_ij = int (G_i' H_j' M - G_i H_j' C(psi) - G_i H_j K(psi)) dpsi an (ND, ND) block.
Blocks are stored node-major: row/column index ``j * ND + d`` (node j, dof d);
node 0 is the element start and node NS-1 its end.
"""

from dataclasses import dataclass

import numpy as np

from . import _validate
from .basis import element_basis
from .systems import LinearSystem

__all__ = ["ElementMatrices", "check_counts", "element_blocks", "element_grid", "element_matrices"]


def check_counts(nt, ns, nq):
    """Validate the discretization counts NT >= 1, NS >= 2, NQ >= 1 (None = NS)."""
    nt = _validate.count(nt, "nt", minimum=1)
    ns = _validate.count(ns, "ns", minimum=2)
    nq = ns if nq is None else _validate.count(nq, "nq", minimum=1)
    return nt, ns, nq


def element_grid(period, nt, tau):
    """psi at reference points ``tau`` of every element: shape (NT, len(tau)); and h = T/NT."""
    h = period / nt
    start = h * np.arange(nt)
    return start[:, None] + 0.5 * h * (np.asarray(tau)[None, :] + 1.0), h


@dataclass(frozen=True)
class ElementMatrices:
    """The discrete bilinear and linear forms of every element.

    Attributes
    ----------
    B : ndarray, shape (NT, NS*ND, NS*ND)
        Element matrices of B(q, v) (Eq. 13), node-major.
    f : ndarray, shape (NT, NS*ND)
        f_i = int G_i F dpsi (the forcing part of A(v), Eq. 14).
    psi_start : ndarray, shape (NT,)
        Start of each element (rad).
    h : float
        Element length (rad), uniform: period / NT.
    nt, ns, nq, nd : int
    """

    B: np.ndarray
    f: np.ndarray
    psi_start: np.ndarray
    h: float
    nt: int
    ns: int
    nq: int
    nd: int


def element_blocks(eb, h, M, C, K):
    """B of Eq. (13) for every element from C, K tabulated at its Gauss points.

    Parameters
    ----------
    eb : ElementBasis
    h : float
        Element length (rad).
    M : ndarray, shape (ND, ND)
    C, K : ndarray, shape (NT, NQ, ND, ND)
        Damping and stiffness at the Gauss points (for a nonlinear system: the
        Jacobians dg/dq' and dg/dq on the current iterate).

    Returns
    -------
    ndarray, shape (NT, NS*ND, NS*ND), node-major.
    """
    nt, _, nd, _ = C.shape
    ns = eb.ns
    jac = 0.5 * h  # dpsi = (h/2) dtau
    G, dG = eb.H, eb.dH / jac  # d/dpsi = (2/h) d/dtau
    w = eb.weights * jac
    # inertia: the same (NS, NS) matrix for every element
    S = np.einsum("q,qi,qj->ij", w, dG, dG)
    B = np.einsum("ij,ab->iajb", S, M)[None]
    B = B - np.einsum("q,qi,qj,eqab->eiajb", w, G, dG, C, optimize=True)
    B = B - np.einsum("q,qi,qj,eqab->eiajb", w, G, G, K, optimize=True)
    return np.ascontiguousarray(np.broadcast_to(B, (nt, ns, nd, ns, nd))).reshape(nt, ns * nd, ns * nd)


def element_matrices(system, nt, ns, nq=None, forcing=True):
    """Build B and f of all NT elements in one vectorized pass.

    Parameters
    ----------
    system : LinearSystem
    nt, ns : int
        Number of time elements over one period and of shape functions per element.
    nq : int, optional
        Gauss points per element (default NS, the paper's rule; see
        :func:`rotortfe.basis.element_basis`).
    forcing : bool
        Evaluate f (False: f = 0, for the homogeneous problem).

    Returns
    -------
    ElementMatrices
    """
    if not isinstance(system, LinearSystem):
        raise _validate.InputTypeError(
            f"`system` must be a rotortfe.LinearSystem, got {type(system).__name__}."
        )
    nt, ns, nq = check_counts(nt, ns, nq)
    nd = system.nd
    eb = element_basis(ns, nq)
    psi, h = element_grid(system.period, nt, eb.tau)  # (NT, NQ)
    flat = psi.reshape(-1)
    C = system.damping(flat).reshape(nt, nq, nd, nd)
    K = system.stiffness(flat).reshape(nt, nq, nd, nd)
    B = element_blocks(eb, h, system.M, C, K)
    jac = 0.5 * h
    G, w = eb.H, eb.weights * jac
    if forcing and system.has_forcing:
        F = system.forcing(flat).reshape(nt, nq, nd)
        f = np.einsum("q,qi,eqa->eia", w, G, F).reshape(nt, ns * nd)
    else:
        f = np.zeros((nt, ns * nd))
    return ElementMatrices(B, f, h * np.arange(nt), h, nt, ns, nq, nd)
