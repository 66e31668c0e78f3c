"""Marching mode (Eqs. 22-34) and the element transfer maps it is built on.

Within one element the start state s_a = (q_a, q'_a) is known.  The test
functions that vanish at the element end (Eq. 18, v(h) = 0: G_0 .. G_(NS-2))
remove the unknown end momentum from the equations, which then fix the nodal
displacements p_1 .. p_(NS-1) (Eq. 32); the remaining equation, that of G_(NS-1),
gives the end momentum lambda = P_end (Eq. 33), and the end velocity is
M^-1 lambda (Eq. 34).  This is linear in s_a, so every element is an affine map

    s_b = T_e s_a + g_e,       T_e: (2ND, 2ND),  g_e: (2ND,),

computed here for all elements at once with one batched solve.  Marching
applies the maps in sequence; the Floquet transition matrix is their product.
"""

from dataclasses import dataclass

import numpy as np

from . import _validate
from .basis import element_basis
from .basis import nodes as _nodes
from .element import (
    ElementMatrices,
    blocks_at,
    check_counts,
    element_matrices,
    system_period,
)
from .errors import NumericalError, SingularMatrixError
from .systems import LinearSystem, NonlinearSystem

__all__ = [
    "MarchResult",
    "Transfer",
    "element_transfer",
    "march",
    "product",
    "transfer_chunked",
    "transfer_from_matrices",
]


@dataclass(frozen=True)
class Transfer:
    """Affine element maps s_b = T s_a + g of the element-end state s = (q, q').

    Attributes
    ----------
    T : ndarray, shape (NT, 2ND, 2ND)
    g : ndarray, shape (NT, 2ND)
    Y : ndarray, shape (NT, (NS-1)*ND, 2ND+1)
        Nodal displacements p_1..p_(NS-1) of each element (node-major) as
        ``Y[..., :2ND] @ s_a + Y[..., 2ND]``.
    matrices : ElementMatrices or None
        The element matrices condensed (None from :func:`transfer_chunked`).
    """

    T: np.ndarray
    g: np.ndarray
    Y: np.ndarray
    matrices: ElementMatrices


def _condense(B, f, M, minv):
    """T, g, Y of the elements whose blocks are B (n, NS*ND, NS*ND), f (n, NS*ND) (see Transfer)."""
    nt = B.shape[0]
    nd = M.shape[0]
    m = B.shape[1] - nd
    n2 = 2 * nd
    S = B[:, :m, nd:]  # rows: test functions vanishing at the end; cols: unknown nodes
    rhs = np.empty((nt, m, n2 + 1))
    np.negative(B[:, :m, :nd], out=rhs[:, :, :nd])  # start displacement p_0 = q_a
    rhs[:, :, nd:n2] = 0.0
    rhs[:, :nd, nd:n2] -= M  # -G_0(0) P_start, P_start = M q'_a
    np.negative(f[:, :m], out=rhs[:, :, n2])
    try:
        Y = np.linalg.solve(S, rhs)
    except np.linalg.LinAlgError:
        bad = [e for e in range(nt) if np.linalg.matrix_rank(S[e]) < m]
        raise SingularMatrixError(
            f"the element equations (Eq. 32) are singular in element(s) {bad[:5]}; "
            "refine the mesh (larger nt) or check C, K."
        ) from None
    Bend = B[:, m:, :]  # the equation of G_(NS-1): gives the end momentum (Eq. 33)
    # (P_end | const) = Bend[:, :, nd:] (Y_state | Y_const) + (Bend[:, :, :nd] q_a | f_end)
    P = Bend[:, :, nd:] @ Y
    P[:, :, :nd] += Bend[:, :, :nd]
    P[:, :, n2] += f[:, m:]
    TG = np.empty((nt, n2, n2 + 1))
    TG[:, :nd] = Y[:, m - nd : m]
    np.matmul(minv, P, out=TG[:, nd:])  # end velocity = M^-1 P_end (Eq. 34)
    return TG[:, :, :n2], TG[:, :, n2], Y


def transfer_from_matrices(em, M):
    """Condense element matrices ``em`` (ElementMatrices) into :class:`Transfer` maps."""
    T, g, Y = _condense(em.B, em.f, M, np.linalg.inv(M))
    return Transfer(T, g, Y, em)


def element_transfer(system, nt, ns, nq=None, forcing=True):
    """Element transfer maps of a LinearSystem (see :class:`Transfer`)."""
    em = element_matrices(system, nt, ns, nq, forcing=forcing)
    return transfer_from_matrices(em, system.M)


#: Largest element-matrix stack (bytes) built at once by :func:`transfer_chunked`.
CHUNK_BYTES = 64 * 2**20


def transfer_chunked(system, nt, ns, nq=None, forcing=True, chunk_bytes=CHUNK_BYTES):
    """:func:`element_transfer` built in chunks of elements, never holding all element matrices.

    Same T, g, Y (to roundoff); ``matrices`` of the result is None.  Peak memory
    is that of T, g, Y (NT (NS ND) (2ND+1) floats) plus one chunk of element
    matrices (``chunk_bytes``), instead of NT (NS ND)^2 floats for all of B.
    """
    nt, ns, nq = check_counts(nt, ns, nq)
    h = system_period(system) / nt
    nd = system.nd
    eb = element_basis(ns, nq)
    M = system.M
    minv = 1.0 / M if nd == 1 else np.linalg.inv(M)  # (the 1x1 case saves ~5 us per call)
    n2 = 2 * nd
    m = (ns - 1) * nd
    per_element = 8 * (ns * nd) ** 2 * 3  # B, its transposed GEMM output, the solve copy
    chunk = max(1, min(nt, int(chunk_bytes // per_element)))
    if chunk == nt:  # one pass: no copies into preallocated arrays
        B, f = blocks_at(system, eb, h, np.arange(nt), forcing)
        return Transfer(*_condense(B, f, M, minv), None)
    T = np.empty((nt, n2, n2))
    g = np.empty((nt, n2))
    Y = np.empty((nt, m, n2 + 1))
    for e0 in range(0, nt, chunk):  # chunks only bound the memory; each is one vectorized pass
        B, f = blocks_at(system, eb, h, np.arange(e0, min(nt, e0 + chunk)), forcing)
        e1 = e0 + B.shape[0]
        T[e0:e1], g[e0:e1], Y[e0:e1] = _condense(B, f, M, minv)
        del B, f
    return Transfer(T, g, Y, None)


def product(T):
    """Ordered product T[n-1] @ ... @ T[1] @ T[0] of a stack (n, k, k), by pairwise batched matmul."""
    T = np.asarray(T)
    while T.shape[0] > 1:
        if T.shape[0] % 2:
            last = T[-1:]
            T = T[:-1]
        else:
            last = None
        T = T[1::2] @ T[0::2]
        if last is not None:
            T = np.concatenate([T, last])
    return T[0]


@dataclass(frozen=True)
class MarchResult:
    """Result of :func:`march`.

    Attributes
    ----------
    q_end, qdot_end : ndarray, shape (ND,)
        State at the end of the march; ``qdot_end`` is M^-1 times the end
        momentum (Eq. 34), not the derivative of the shape functions.
    psi : ndarray, shape (NT*R*(NS-1) + 1,)
        Nodal times over the R marched revolutions (rad).
    q : ndarray, shape (NT*R*(NS-1) + 1, ND)
        Nodal displacements.
    psi_ends : ndarray, shape (NT*R + 1,)
        Element-end times; ``qdot_ends`` (same length, ND) the end velocities.
    revolutions : int
        Number of periods marched (R).
    end_history : ndarray, shape (R, 2ND)
        State (q, q') at the end of every revolution (for the paper's Table 1 procedure).
    nt, ns, nq : int
    """

    q_end: np.ndarray
    qdot_end: np.ndarray
    psi: np.ndarray
    q: np.ndarray
    psi_ends: np.ndarray
    qdot_ends: np.ndarray
    revolutions: int
    end_history: np.ndarray
    nt: int
    ns: int
    nq: int


def _state(q0, qdot0, nd):
    q0 = _validate.array(np.atleast_1d(q0), "q0", shape=(nd,))
    qdot0 = _validate.array(np.atleast_1d(qdot0), "qdot0", shape=(nd,))
    return np.concatenate([q0, qdot0])


def march(system, q0, qdot0, nt, ns, *, nq=None, revolutions=1, until_periodic=False, max_revolutions=500, **kwargs):
    """Integrate M q'' + C q' + K q = F from a given state by marching (Eqs. 22-34).

    Parameters
    ----------
    system : LinearSystem or NonlinearSystem
    q0, qdot0 : array_like, shape (ND,)
        Displacement and velocity at psi = 0.
    nt, ns : int
        Time elements per period (NT >= 1) and shape functions per element (NS >= 2).
    nq : int, optional
        Gauss points per element (default NS).
    revolutions : int
        Number of periods to march (>= 1).
    **kwargs
        For a NonlinearSystem: ``solver`` ('newton' or 'lm'), ``tol``,
        ``max_iterations`` (:func:`rotortfe.nonlinear.march_nonlinear`).
    until_periodic : bool
        The paper's procedure of Table 1: march period after period until the
        change of q(T) between consecutive periods stops decreasing (or reaches
        zero), at most ``max_revolutions``.  ``revolutions`` is then the minimum.

    Returns
    -------
    MarchResult
    """
    if isinstance(system, NonlinearSystem):
        from .nonlinear import march_nonlinear

        return march_nonlinear(system, q0, qdot0, nt, ns, nq=nq, revolutions=revolutions, **kwargs)
    if kwargs:
        raise _validate.InputTypeError(f"unexpected keyword argument(s) {sorted(kwargs)} for a LinearSystem.")
    if not isinstance(system, LinearSystem):
        raise _validate.InputTypeError(
            f"`system` must be a LinearSystem or NonlinearSystem, got {type(system).__name__}."
        )
    nt, ns, nq = check_counts(nt, ns, nq)
    revolutions = _validate.count(revolutions, "revolutions", minimum=1)
    max_revolutions = _validate.count(max_revolutions, "max_revolutions", minimum=revolutions)
    nd = system.nd
    s = _state(q0, qdot0, nd)
    tr = element_transfer(system, nt, ns, nq)
    m = (ns - 1) * nd
    states = [s]
    ends = []
    previous_change = np.inf
    rev = 0
    while True:
        for e in range(nt):  # sequential by nature: each element starts where the last ended
            s = tr.T[e] @ s + tr.g[e]
            states.append(s)
        rev += 1
        ends.append(s.copy())
        if not np.all(np.isfinite(s)):
            raise NumericalError(f"the marched state overflowed in revolution {rev} (unstable system?).")
        if rev < revolutions:
            continue
        if not until_periodic:
            break
        change = np.inf if rev == 1 else np.max(np.abs(ends[-1][:nd] - ends[-2][:nd]))
        if rev > 1 and (change >= previous_change or change == 0.0):
            break
        if rev >= max_revolutions:
            break
        previous_change = change
    starts = np.array(states[:-1])  # (NT*R, 2ND)
    Yr = np.tile(tr.Y, (rev, 1, 1))
    p = np.einsum("eij,ej->ei", Yr[:, :, : 2 * nd], starts) + Yr[:, :, 2 * nd]
    q_nodes = np.concatenate([starts[:1, :nd], p.reshape(-1, nd)])
    tau = _nodes(ns)[1:]
    h = tr.matrices.h
    e0 = h * np.arange(nt * rev)
    psi = np.concatenate([[0.0], (e0[:, None] + 0.5 * h * (tau[None, :] + 1.0)).reshape(-1)])
    allstates = np.array(states)
    return MarchResult(
        q_end=s[:nd].copy(),
        qdot_end=s[nd:].copy(),
        psi=psi,
        q=q_nodes,
        psi_ends=h * np.arange(nt * rev + 1),
        qdot_ends=allstates[:, nd:],
        revolutions=rev,
        end_history=np.array(ends),
        nt=nt,
        ns=ns,
        nq=nq,
    )
