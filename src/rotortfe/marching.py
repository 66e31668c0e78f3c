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

When M, C(psi), K(psi) couple each DOF only to a few neighbours (a banded
pattern in the DOF index, detected at the Gauss points), the element equations
ordered DOF-major are a band matrix and the condensation is one banded LU
(:func:`_condense_banded`) instead of a dense one: O(n bw (bw + 2ND)) instead
of O(n^3) for n = NS ND unknowns per element; :func:`transfer_chunked` picks
it when its flop model says it pays (:func:`banded_pays`).  A system of one DOF
(the paper's Eq. 49) is condensed by :func:`_condense_one_dof`, the dense
condensation without the ND x ND axes, which at the paper's meshes are
dispatch overhead only (same bits).
"""

import collections
import os
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import dgesv as _gesv
from tqdm.auto import tqdm

from . import _lapack, _validate
from ._blas import limit_blas
from ._results import ReadOnlyArrays
from .basis import element_basis, tabulated
from .basis import nodes as _nodes
from .element import (
    ElementMatrices,
    _gemm_weights,
    check_counts,
    check_march_memory,
    check_memory,
    coefficients_at,
    coupling_pattern,
    element_blocks,
    element_matrices,
    pattern_blocks,
    system_period,
)
from .errors import AccuracyWarning, NumericalError, SingularMatrixError
from .systems import LinearSystem, NonlinearSystem, _dof_scales, inverse_mass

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
    Y : ndarray, shape (NT, (NS-1)*ND, 2ND+1), or None
        Nodal displacements p_1..p_(NS-1) of each element (node-major) as
        ``Y[..., :2ND] @ s_a + Y[..., 2ND]`` (None from :func:`transfer_chunked`
        with ``nodal=False``).
    matrices : ElementMatrices or None
        The element matrices condensed (None from :func:`transfer_chunked`).
    """

    T: np.ndarray
    g: np.ndarray
    Y: np.ndarray
    matrices: ElementMatrices


def _condense(B, f, M, minv, factors=False, first=0, sums=None):
    """T, g, Y of the elements whose blocks are B (n, NS*ND, NS*ND), f (n, NS*ND) (see Transfer).

    ``sums`` = (shift, balance), shapes (n, NS*ND, ND) and (n, ND, NS*ND): the sums of B over
    its nodes and over its test functions formed from C and K (:func:`rotortfe.element.element_blocks`
    with ``sums=True``).  With them the interior unknowns are then the
    displacements relative to the start node, d_j = p_j - q_a (right-hand side -shift q_a
    instead of -B_(:, 0) q_a), and the end momentum comes from the element's momentum
    balance (the sum of its equations) instead of from its last equation.  Either way B's
    inertia part, ~NS^2 / h times the result, is kept out of a cancellation, and the roundoff
    stops growing like 1 / h: q'' + 0.1 q' + 4 q = 0 with T = 0.01 on (128, 10) had Phi
    9.3e-8 off, 5e-15 now; the forced response on (2048, 10) 1.7e-9, 1.2e-14; q'' + q = 0,
    exactly conservative, lost det Phi = 1 by 1.3e-12 on (32, 16), by 6e-15 now.  (With the
    shift alone the two identities were treated unequally and det Phi drifted by 5e-13 on
    (8, 12).)  Without them (element matrices without their C and K, e.g. Newton's Jacobian
    blocks) the absolute displacements are solved for.

    With ``factors=True`` also the batched LU factors of the interior matrices
    S = B[:, :m, ND:] (m = (NS-1) ND), for solves with S^T (the discrete adjoint of
    :func:`rotortfe.estimate.transition_correction`): returns (T, g, Y, DenseFactors).
    Both paths equilibrate DOFs whose units differ (:func:`_dof_scales`).  (The factors
    path did not: floquet(tol=1e-10) of a 2-DOF system in units 1e-6 and 1e6 returned
    exponents 1.3e-3 off with an estimate of 8e-13, its transition matrix 4 % from that
    of floquet on the same mesh.)  ``first``: index of the first element (for messages).
    """
    nt = B.shape[0]
    nd = M.shape[0]
    m = B.shape[1] - nd
    n2 = 2 * nd
    S = B[:, :m, nd:]  # rows: test functions vanishing at the end; cols: unknown nodes
    rhs = np.empty((nt, m, n2 + 1))
    # (np.multiply by -1, not np.negative(..., out=): numpy 2.4's negative writes wrong values
    # for an input stride of 64 bytes into a strided out, which B[:, :m, :nd] is for NS ND = 8:
    # Eq. 49 at (NT, NS) = (1, 8) came out 7.5e-3 off; tests/test_periodic.py scans the meshes)
    shift, balance = (None, None) if sums is None else sums
    np.multiply(B[:, :m, :nd] if sums is None else shift[:, :m], -1.0, out=rhs[:, :, :nd])  # start displacement q_a
    rhs[:, nd:, nd:n2] = 0.0
    np.multiply(M, -1.0, out=rhs[:, :nd, nd:n2])  # -G_0(0) P_start, P_start = M q'_a
    np.multiply(f[:, :m], -1.0, out=rhs[:, :, n2])
    w = _dof_scales(M)
    if w is not None:  # equilibrated: LU's pivoting and backward error then do not depend on the units
        w = np.tile(w, m // nd)
    if factors:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)  # a zero pivot is reported below
            lu = sla.lu_factor(S if w is None else w[:, None] * S * w[None, :], check_finite=False)
        singular = ~np.all(np.diagonal(lu[0], axis1=-2, axis2=-1) != 0, axis=-1)
        if np.any(singular):
            raise _singular(first + np.flatnonzero(singular))
        lu = DenseFactors(*lu, w)
        Y = lu.solve(rhs)
    else:
        try:
            if w is None:
                Y = _solve_stack(S, rhs)
            else:
                Y = w[:, None] * _solve_stack(w[:, None] * S * w[None, :], w[:, None] * rhs)
        except np.linalg.LinAlgError:
            raise _singular(first + e for e in range(nt) if np.linalg.matrix_rank(S[e]) < m) from None
    Bend = B[:, m:, :]  # the equation of G_(NS-1): gives the end momentum (Eq. 33)
    # (P_end | const) = Bend[:, :, nd:] (Y_state | Y_const) + (Bend[:, :, :nd] q_a | f_end)
    if sums is None:
        P = Bend[:, :, nd:] @ Y
        P[:, :, :nd] += Bend[:, :, :nd]
        P[:, :, n2] += f[:, m:]
    else:  # P_end = P_start + sum_j balance_j p_j + sum_i f_i, p_j = q_a + d_j
        P = balance[:, :, nd:] @ Y
        P[:, :, :nd] += shift.reshape(nt, m // nd + 1, nd, nd).sum(axis=1)  # sum_j balance_j = sum_i shift_i
        P[:, :, nd:n2] += M
        P[:, :, n2] += f.reshape(nt, m // nd + 1, nd).sum(axis=1)
        Y[:, :, :nd] += _stacked_eye(m // nd, nd)  # back to absolute displacements: p_j = q_a + d_j
    TG = np.empty((nt, n2, n2 + 1))
    TG[:, :nd] = Y[:, m - nd : m]
    np.matmul(minv, P, out=TG[:, nd:])  # end velocity = M^-1 P_end (Eq. 34)
    if factors:
        return TG[:, :, :n2], TG[:, :, n2], Y, lu
    return TG[:, :, :n2], TG[:, :, n2], Y


def _condense_one_dof(eb, h, m_mass, C, K, f, first=0):
    """:func:`_condense` (with the sums) of a system of one DOF, from C, K (n, NQ) and f (n, NS).

    The same arithmetic in the same order (bit-identical T, g, Y, tested), on (n, NS, NS) blocks
    formed straight from the GEMM: the ND x ND axes of :func:`rotortfe.element.element_blocks`
    and :func:`_condense` cost their reshapes, transposes and 4-D broadcasts for nothing at
    ND = 1.  Counted with callgrind, periodic() of Eq. 49 on (1, 23) takes 0.81 M instructions
    a call, 0.90 M through element_blocks and _condense.  ``m_mass``: M as a float.
    """
    n, nq = C.shape
    ns = eb.ns
    m = ns - 1
    jac = 0.5 * h
    CK = np.empty((2 * nq + 1, n))  # the right operand of rotortfe.element._gemm_operand
    np.multiply(C.T, -1.0, out=CK[:nq])
    np.multiply(K.T, -jac, out=CK[nq : 2 * nq])
    CK[2 * nq] = m_mass * (1.0 / jac)  # (as _gemm_operand: m / jac differs in the last bit)
    X = _gemm_weights(ns, nq, True).T @ CK  # (NS^2 + 2 NS, n): B, then shift, then balance
    shift, balance = X[ns * ns : ns * ns + ns].T, X[ns * ns + ns :].T
    rhs = np.empty((n, m, 3))  # columns: q_a, q'_a, constant (as in _condense)
    np.multiply(shift[:, :m], -1.0, out=rhs[:, :, 0])
    rhs[:, :, 1] = 0.0
    rhs[:, 0, 1] = -m_mass
    np.multiply(f[:, :m], -1.0, out=rhs[:, :, 2])
    S = X[: ns * ns].T.reshape(n, ns, ns)[:, :m, 1:]
    try:
        Y = _solve_stack(S, rhs)
    except np.linalg.LinAlgError:
        raise _singular(first + e for e in range(n) if np.linalg.matrix_rank(S[e]) < m) from None
    P = (balance[:, None, 1:] @ Y)[:, 0]
    P[:, 0] += shift.sum(axis=1)
    P[:, 1] += m_mass
    P[:, 2] += f.sum(axis=1)
    Y[:, :, 0] += 1.0  # absolute displacements p_j = q_a + d_j
    TG = np.empty((n, 2, 3))
    TG[:, 0] = Y[:, m - 1]
    np.multiply(P, 1.0 / m_mass, out=TG[:, 1])
    return TG[:, :, :2], TG[:, :, 2], Y


@lru_cache(maxsize=32)
def _stacked_eye(k, nd):
    """k identities of size nd stacked, (k nd, nd), read-only."""
    out = np.tile(np.eye(nd), (k, 1))
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class DenseFactors:
    """Batched LU factors of the interior matrices S (n, m, m) of :func:`_condense`.

    ``lu``, ``piv``: scipy.linalg.lu_factor of S, or of W S W when ``w`` (m,), the DOF scales
    tiled over the nodes, is given (S = W^-1 (W S W) W^-1).
    """

    lu: np.ndarray
    piv: np.ndarray
    w: np.ndarray = None

    def solve(self, b):
        """S^-1 b for b (n, m, k)."""
        return self._solve(b, 0)

    def solve_transposed(self, b):
        """S^-T b for b (n, m, k)."""
        return self._solve(b, 1)

    def _solve(self, b, trans):
        if self.w is None:
            return sla.lu_solve((self.lu, self.piv), b, trans=trans, check_finite=False)
        w = self.w[:, None]
        return w * sla.lu_solve((self.lu, self.piv), w * b, trans=trans, check_finite=False)


def _solve_stack(S, rhs):
    """np.linalg.solve of a stack (n, m, m), (n, m, k); one matrix by LAPACK's gesv directly.

    A single element (the paper's meshes of one or a few long elements) pays numpy's
    stacked-solve set-up, ~6 of its ~11 us on a 22-square system, for nothing.
    Raises LinAlgError for an exactly singular matrix, as np.linalg.solve does.
    """
    if S.shape[0] != 1:
        return np.linalg.solve(S, rhs)
    _, _, x, info = _gesv(S[0], rhs[0])
    if info > 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return x[None]


def _warn_if_unresolved_stiff_growth(system, T, nt, ns):
    """march(): the AccuracyWarnings of :func:`rotortfe.floquet.check_stiff_modes` for a growing march.

    A light, damped DOF (M = diag(1, 1e-6)) marched from (1, 0) reached 6e6 in 5 revolutions on 8
    elements where the exact solution decays to 0.18, without a word.  Only when Phi_h (the product
    of the element maps over one period) has a multiplier outside the unit circle is the stiff-mode
    test of floquet run: a stable march pays the product and its eigenvalues (~30 us for Eq. 49 on
    4 elements; the state-matrix bound first cost ~150 us), and the oscillation test of
    :func:`rotortfe.floquet.check_oscillation`, whose bound is computed once per system.
    """
    from .floquet import check_oscillation, check_stiff_modes

    with np.errstate(all="ignore"):
        Phi = product(T)
    # an overflowing product grows by definition (eigvals raised LinAlgError on it: q'' - 100 q' + q = 1
    # marched from its static solution q = 1, where roundoff then grows like e^(100 psi) to ~3e297)
    rho = np.abs(np.linalg.eigvals(Phi)).max() if np.isfinite(Phi).all() else np.inf
    if not np.isfinite(rho) or rho > 1.0:
        check_stiff_modes(system, nt, stacklevel=4, ns=ns)  # (the caller of march)
    else:  # (its bound, ~100 us for Eq. 49, is computed once per system)
        check_oscillation(system, nt, ns, stacklevel=4)


def _singular(elements):
    return SingularMatrixError(
        f"the element equations (Eq. 32) are singular in element(s) {[int(e) for e in elements][:5]}; "
        "refine the mesh (larger nt) or check C, K."
    )


def banded_pays(ns, nd, kl_dof, ku_dof):
    """Whether the banded condensation beats the dense one for DOF bandwidths (kl_dof, ku_dof).

    Flop counts of the two (dense: LU of the ((NS-1) ND)-square S and 2ND+1
    solves; banded: LAPACK gbtrf/gbtrs of the (NS ND)-square band, see
    :func:`_condense_banded`) with the banded one weighted 4x: gbtrs runs at
    level-2 speed and the band is built by scatter.  Measured on 2 cores, BLAS 1
    thread, blade chain (tridiagonal K), NS = 10: ND = 10 dense 12.5 ms vs
    banded 14.4 ms (stays dense), ND = 20 26 vs 21 ms, ND = 100 250 vs 49 ms
    (NT = 100, 50, 10 elements); Floquet at ND = 100, (NT, NS) = (3, 9):
    condensation 53 -> 11 ms.  Those times predate the band LU without the GIL
    (:mod:`rotortfe._lapack`), which parallelizes the banded chunks too: re-measured,
    ND = 10 at NT = 100 banded 11-12 ms against dense 15-18 ms (banded now pays), at
    NT = 10^4 dense 0.83 s against banded 1.21 s (dense still pays).  The weight is
    kept; it decides by flops, and the crossover now depends on NT as well.
    """
    m, n, nc = (ns - 1) * nd, ns * nd, 2 * nd + 1
    kl, ku = (kl_dof + 1) * ns - 1, (ku_dof + 1) * ns - 1
    dense = 2.0 / 3.0 * m**3 + 2.0 * m * m * nc + 2.0 * nd * m * nc
    banded = 2.0 * n * kl * (kl + ku + 1) + 2.0 * n * (2 * kl + ku + 1) * nc
    return 4.0 * banded < dense


def _condense_banded(V, f, M, minv, rows, cols, nodal=True, factors=False, first=0, sums=None):
    """T, g, Y (see Transfer) from the pattern entries V (NS, NS, n, npat) of B (:func:`pattern_blocks`).

    ``sums`` = (shift, balance), each (NS, n, npat), from :func:`rotortfe.element.pattern_blocks`
    with ``sums=True``: displacements relative to the start node and the end momentum from the
    momentum balance, as in :func:`_condense`.

    Unknowns are ordered DOF-major, (p_1 .. p_(NS-1), P_end) of DOF 0, then of
    DOF 1, ...: with the equation of G_(NS-1) appended (sum_j B_(NS-1) j p_j -
    P_end = -B_(NS-1) 0 q_a - f_end, Eq. 33) every element is one square
    (NS ND) system whose band is (kl_dof + 1) NS - 1 below and (ku_dof + 1) NS - 1
    above the diagonal, kl_dof/ku_dof the bandwidths of the DOF coupling pattern.
    The n elements are stacked into one block-diagonal band matrix and solved by
    a single LAPACK gbsv (partial pivoting stays inside each element: the
    couplings between elements are zero), so there is no loop over elements.
    Cost O(n NS ND bw (bw + 2ND)) instead of O(n (NS ND)^3).

    With ``factors=True`` the band is factored by gbtrf and solved by gbtrs (the
    same LAPACK steps as gbsv) and (T, g, Y, BandFactors) is returned, for the
    transposed solves of :func:`rotortfe.estimate.transition_correction`.

    DOFs in units that differ (:func:`_dof_scales`) are equilibrated as in :func:`_condense`:
    the system W A W (W x') = W b with W the DOF scales, x = W x'.  (Without it a blade chain
    of 40 DOFs in units 1e-2 and 1e2 came out 1.2e-9 off, 5e-8 for 1e-3 and 1e3, against
    ~1e-12 by the dense condensation.)
    """
    ns, _, n, npat = V.shape
    nd = M.shape[0]
    n1, n2 = ns - 1, 2 * nd
    nc = n2 + 1
    mp = ns * nd  # unknowns per element
    N = n * mp
    kl = (max(0, int(np.max(rows - cols))) + 1) * ns - 1
    ku = (max(0, int(np.max(cols - rows))) + 1) * ns - 1
    ldab = 2 * kl + ku + 1
    e = (np.arange(n) * mp)[None, :, None]
    w = _dof_scales(M)
    # band storage ab[kl + ku + R - U, U] = A[R, U], built transposed so that ab is Fortran-ordered
    abT = np.zeros((N, ldab))
    i = np.arange(ns)[:, None, None, None]
    s = np.arange(n1)[None, :, None, None]
    R = e[None] + rows * ns + i  # equation (DOF rows[p], test function i)
    U = e[None] + cols * ns + s  # unknown (DOF cols[p], node s + 1)
    abT.flat[U * ldab + (kl + ku) + R - U] = V[:, 1:] if w is None else V[:, 1:] * (w[rows] * w[cols])
    Uend = (np.arange(n)[:, None] * mp + np.arange(nd)[None, :] * ns + n1).ravel()  # P_end, row G_(NS-1)
    abT[Uend, kl + ku] = -1.0 if w is None else np.tile(-w * w, n)
    rT = np.zeros((nc, n, nd, ns))  # right-hand sides, transposed: rT[c, e, d, i]
    Ri = np.arange(ns)[:, None, None]
    rT[cols[None, None, :], np.arange(n)[None, :, None], rows[None, None, :], Ri] = -(V[:, 0] if sums is None else sums[0])  # q_a
    rT[nd:n2, :, :, 0] = -M.T[:, None, :]  # -G_0(0) P_start, P_start = M q'_a
    rT[n2] = -f.reshape(n, ns, nd).transpose(0, 2, 1)
    if w is not None:
        rT *= w[None, None, :, None]  # the equations of DOF d
    # gbtrf + gbtrs is what gbsv does; these release the GIL, so chunks condense in parallel (_lapack)
    lu, piv, info = _lapack.gbtrf(abT.T, kl, ku)
    if info > 0:
        raise _singular([first + (info - 1) // mp])
    x = _lapack.gbtrs(lu, kl, ku, rT.reshape(nc, N).T, piv)
    X = x.T.reshape(nc, n, nd, ns)
    if w is not None:
        X = X * w[None, None, :, None]  # the unknowns of DOF d
    if sums is None:
        P = X[:, :, :, n1].transpose(1, 2, 0)  # end momentum; end velocity M^-1 P (Eq. 34)
    else:
        # the momentum balance: P_end = P_start + sum_j balance_j p_j + sum_i f_i (as _condense);
        # the band's own P_end unknown comes from the last equation, whose inertia terms cancel
        shift, balance = sums
        part = np.einsum("jep,cepj->epc", balance[1:], X[:, :, cols, :n1])  # (n, npat, nc)
        to_rows = np.zeros((nd, npat))
        to_rows[rows, np.arange(npat)] = 1.0  # (sum over the entries of each row: a GEMM, not np.add.at)
        P = to_rows @ part
        P[:, rows, cols] += shift.sum(axis=0)  # sum_j balance_j = sum_i shift_i ((rows, cols) pairs are distinct)
        P[:, :, nd:n2] += M
        P[:, :, n2] += f.reshape(n, ns, nd).sum(axis=1)
        d = np.arange(nd)
        X[d, :, d, :n1] += 1.0  # back to absolute displacements, p_j = q_a + d_j
    TG = np.empty((n, n2, nc))
    TG[:, :nd] = X[:, :, :, n1 - 1].transpose(1, 2, 0)
    dinv = np.diag(minv)
    if np.array_equal(minv, np.diag(dinv)):  # diagonal M (e.g. a blade chain): no (ND x ND) products
        np.multiply(dinv[:, None], P, out=TG[:, nd:])
    else:
        np.matmul(minv, P, out=TG[:, nd:])
    Y = X[:, :, :, :n1].transpose(1, 3, 2, 0).reshape(n, n1 * nd, nc) if nodal else None
    if factors:
        return TG[:, :, :n2], TG[:, :, n2], Y, BandFactors(lu, piv, kl, ku, n, nd, ns, w)
    return TG[:, :, :n2], TG[:, :, n2], Y


@dataclass(frozen=True)
class BandFactors:
    """gbtrf factors of the block-diagonal band of :func:`_condense_banded` (n elements, DOF-major).

    ``solve_transposed(c)`` solves A^T x = c for c of shape (n, ND, NS, k) indexed like the
    unknowns (DOF, node 1..NS-1 then P_end); x comes back indexed like the equations
    (DOF, test function G_0..G_(NS-1)).
    """

    lu: np.ndarray
    piv: np.ndarray
    kl: int
    ku: int
    n: int
    nd: int
    ns: int
    w: np.ndarray = None  # the DOF scales of an equilibrated band (factors of W A W), or None

    def solve_transposed(self, c):
        k = c.shape[-1]
        N = self.n * self.nd * self.ns
        if self.w is not None:  # A^T x = c  <=>  (W A W)^T (W^-1 x) = W c
            c = c * self.w[None, :, None, None]
        x = _lapack.gbtrs(self.lu, self.kl, self.ku, np.array(c.reshape(N, k), dtype=float, order="F"), self.piv,
                          transpose=True)
        if self.w is not None:
            return x.reshape(self.n, self.nd, self.ns, k) * self.w[None, :, None, None]
        return x.reshape(self.n, self.nd, self.ns, k)


def _banded_pattern(system, eb, C, K, banded):
    """(rows, cols) of the DOF coupling pattern if the banded route is taken for C, K, else None."""
    nd = system.nd
    if banded is False or nd == 1:
        return None
    rows, cols = coupling_pattern(system.M, C.reshape(-1, nd, nd), K.reshape(-1, nd, nd))
    kl_dof = max(0, int(np.max(rows - cols)))
    ku_dof = max(0, int(np.max(cols - rows)))
    return (rows, cols) if banded or banded_pays(eb.ns, nd, kl_dof, ku_dof) else None


def _bytes_per_element(ns, nq, nd, pattern):
    """Working memory of one element's condensation, dense (pattern None) or banded."""
    if pattern is None:
        return 8 * (ns * nd) ** 2 * 3  # B, its transposed GEMM output, the solve copy
    rows, cols = pattern
    kl_dof, ku_dof = max(0, int(np.max(rows - cols))), max(0, int(np.max(cols - rows)))
    band = 2 * (kl_dof + 1) * ns + (ku_dof + 1) * ns
    # C, K; V and the int64 scatter indices; the band; right-hand sides and solution
    return 8 * (2 * nq * nd * nd + 4 * ns * ns * len(rows) + ns * nd * band + 3 * ns * nd * (2 * nd + 1))


def _condense_elements(system, eb, h, elements, forcing, minv, banded, nodal, dense_chunk):
    """T, g, Y of the elements ``elements``: banded condensation when it pays, dense otherwise."""
    return _condense_coefficients(system, eb, h, *coefficients_at(system, eb, h, elements, forcing), minv, banded, nodal,
                                  dense_chunk, elements[0])


def _condense_coefficients(system, eb, h, C, K, f, minv, banded, nodal, dense_chunk, first=0):
    """T, g, Y from C, K (n, NQ, ND, ND) and f (n, NS*ND) of n consecutive elements from ``first``.

    Dense condensation runs in sub-chunks of at most ``dense_chunk`` elements
    (a chunk sized for the banded route may meet a wider coupling pattern).
    Calls no user code, so chunks may run on worker threads.
    """
    M = system.M
    pattern = _banded_pattern(system, eb, C, K, banded)
    if pattern is not None:
        V, *sums = pattern_blocks(eb, h, M, C, K, *pattern, sums=True)
        return _condense_banded(V, f, M, minv, *pattern, nodal, first=first, sums=sums)
    n = C.shape[0]

    def part(a, b):
        if M.shape == (1, 1):
            return _condense_one_dof(eb, h, float(M[0, 0]), C[a:b, :, 0, 0], K[a:b, :, 0, 0], f[a:b], first + a)
        B, *sums = element_blocks(eb, h, M, C[a:b], K[a:b], sums=True)
        return _condense(B, f[a:b], M, minv, first=first + a, sums=sums)

    if n <= dense_chunk:
        T, g, Y = part(0, n)
        return T, g, (Y if nodal else None)

    parts = [part(a, a + dense_chunk) for a in range(0, n, dense_chunk)]  # memory bound only; each part one vectorized pass
    T, g, Y = (np.concatenate(x) for x in zip(*parts))
    return T, g, (Y if nodal else None)


def transfer_from_matrices(em, M):
    """Condense element matrices ``em`` (ElementMatrices) into :class:`Transfer` maps."""
    T, g, Y = _condense(em.B, em.f, M, inverse_mass(M))
    return Transfer(T, g, Y, em)


def element_transfer(system, nt, ns, nq=None, forcing=True):
    """Element transfer maps of a LinearSystem (see :class:`Transfer`)."""
    em = element_matrices(system, nt, ns, nq, forcing=forcing)
    return transfer_from_matrices(em, system.M)


#: Largest element-matrix stack (bytes) built at once by :func:`transfer_chunked`.
CHUNK_BYTES = 64 * 2**20

#: Dense-condensation work (flops, NT (2/3 m^3 + 2 m^2 (2ND+1)), m = (NS-1) ND) above which
#: :func:`transfer_chunked` splits the elements into at least two chunks condensed on
#: worker threads.  Measured on 2 cores: 5e7 flops is ~20 ms of condensation, against
#: 0.45 ms for a pool of 2 threads, the BLAS limit and two hand-overs.
PARALLEL_FLOPS = 5e7

#: Upper bound of the condensation threads (the environment variable ROTORTFE_THREADS overrides).
MAX_THREADS = 8


def condense_threads():
    """Threads that condense element chunks: ROTORTFE_THREADS, else the CPUs this process may use (<= MAX_THREADS)."""
    value = os.environ.get("ROTORTFE_THREADS", "").strip()
    if value:
        try:
            n = int(value)
        except ValueError:
            n = 0
        if n < 1:
            raise _validate.InputError(f"ROTORTFE_THREADS must be a positive integer, got {value!r}.")
        return n
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(MAX_THREADS, cpus))


def _condense_flops(ns, nd):
    m = (ns - 1) * nd
    return 2.0 * m**3 / 3.0 + 2.0 * m * m * (2 * nd + 1)


def transfer_chunked(system, nt, ns, nq=None, forcing=True, chunk_bytes=CHUNK_BYTES, *, banded=None, nodal=True):
    """:func:`element_transfer` built in chunks of elements, never holding all element matrices.

    Same T, g, Y (to roundoff); ``matrices`` of the result is None.  Peak memory
    is that of T, g, Y (NT (NS ND) (2ND+1) floats) plus one chunk of element
    matrices (``chunk_bytes``) per condensation thread, instead of NT (NS ND)^2
    floats for all of B.  Above ``PARALLEL_FLOPS`` of work the elements form at
    least two chunks, condensed on :func:`condense_threads` worker threads (BLAS
    limited to one thread meanwhile): 1.5x on 2 cores at 10^6 unknowns (blade
    chain ND = 10, NS = 10, NT = 10^4: 7.6 -> 5.1 s on a slow machine).  The
    result does not depend on the thread count (bit-identical).

    Parameters
    ----------
    banded : bool or None
        Condense by banded LU in the DOF-major ordering (:func:`_condense_banded`):
        None (default) when the coupling pattern of M, C, K at the Gauss points
        is narrow enough to pay (:func:`banded_pays`), True always, False never.
    nodal : bool
        Also return the nodal displacements Y (False: ``Y`` is None, for the
        transition matrix alone).
    """
    nt, ns, nq = check_counts(nt, ns, nq)
    if banded is not None and not isinstance(banded, (bool, np.bool_)):
        raise _validate.InputTypeError(f"`banded` must be None, True or False, got {banded!r}.")
    system_period(system)
    nd = system.nd
    check_memory(nt, ns, nd, 4 * nd * nd + 2 * nd + ((ns - 1) * nd * (2 * nd + 1) if nodal else 0))  # T, g (, Y)
    return _transfer_chunked(system, nt, ns, nq, forcing, chunk_bytes, banded, nodal)


def _transfer_chunked(system, nt, ns, nq, forcing=True, chunk_bytes=CHUNK_BYTES, banded=None, nodal=True):
    """:func:`transfer_chunked` on arguments already validated (by the public callers)."""
    h = system.period / nt
    nd = system.nd
    eb = element_basis(ns, nq)
    M = system.M
    minv = inverse_mass(M)  # (1 / M for one DOF: ~5 us less than LAPACK per call)
    n2 = 2 * nd
    m = (ns - 1) * nd
    dense_chunk = chunk = max(1, min(nt, int(chunk_bytes // _bytes_per_element(ns, nq, nd, None))))
    if chunk < nt and banded is not False and nd > 1:
        # the banded route holds far less per element: probe the coupling pattern of element 0
        C0, K0, _ = coefficients_at(system, eb, h, np.arange(1), False)
        pattern = _banded_pattern(system, eb, C0, K0, banded)
        chunk = max(1, min(nt, int(chunk_bytes // _bytes_per_element(ns, nq, nd, pattern))))
    if nt > 1 and nt * _condense_flops(ns, nd) > PARALLEL_FLOPS:
        # enough work to share: at least two chunks (a function of the problem alone, so the
        # result does not depend on how many threads run them)
        chunk = min(chunk, -(-nt // 2))
    args = (forcing, minv, banded, nodal, dense_chunk)
    if chunk == nt:  # one pass: no copies into preallocated arrays
        return Transfer(*_condense_elements(system, eb, h, np.arange(nt), *args), None)
    T = np.empty((nt, n2, n2))
    g = np.empty((nt, n2))
    Y = np.empty((nt, m, n2 + 1)) if nodal else None

    def store(e0, e1, parts):
        T[e0:e1], g[e0:e1] = parts[0], parts[1]
        if nodal:
            Y[e0:e1] = parts[2]

    starts = range(0, nt, chunk)
    threads = min(condense_threads(), len(starts))
    if threads == 1:
        # BLAS on one thread as on the worker threads below: with its own threads the sums came out
        # in another order (1.3e-14 between ROTORTFE_THREADS=1 and 2), and the result is to be
        # bit-identical for any thread count
        with limit_blas(1):
            for e0 in starts:  # chunks only bound the memory; each is one vectorized pass
                e1 = min(nt, e0 + chunk)
                store(e0, e1, _condense_elements(system, eb, h, np.arange(e0, e1), *args))
        return Transfer(T, g, Y, None)
    # The chunks are independent (each element couples to the others only through its end
    # state), and numpy's batched LAPACK and matmul release the GIL, as does the band LU of
    # rotortfe._lapack (scipy's gbsv did not: banded chunks ran one at a time): condense them on
    # worker threads.  The system's coefficients are evaluated here, in the calling thread, so user
    # callables never run concurrently; at most `threads` chunks are in flight (memory).
    pending = collections.deque()

    def drain():  # the oldest chunk's result (or its exception, raised here)
        e0, e1, future = pending.popleft()
        store(e0, e1, future.result())

    with ThreadPoolExecutor(threads) as pool, limit_blas(1):  # no oversubscription
        for e0 in starts:
            e1 = min(nt, e0 + chunk)
            coefficients = coefficients_at(system, eb, h, np.arange(e0, e1), forcing)
            if len(pending) >= threads:
                drain()
            future = pool.submit(_condense_coefficients, system, eb, h, *coefficients, minv, banded, nodal, dense_chunk, e0)
            pending.append((e0, e1, future))
        while pending:
            drain()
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


def affine_product(T, g):
    """Phi_h = T[n-1] ... T[0] and x, the end state over the chain from s_0 = 0, of the maps s -> T_e s + g_e.

    One pairwise product of the augmented (2ND+1)-square maps [[T_e, g_e], [0, 1]]; with one map,
    that map (no product).  T (n, k, k), g (n, k); overflow is left to the caller (inf / NaN entries).
    """
    nt, n, _ = T.shape
    if nt == 1:  # (~4 us at the paper's meshes)
        return T[0], g[0]
    aug = np.zeros((nt, n + 1, n + 1))
    aug[:, :n, :n] = T
    aug[:, :n, n] = g
    aug[:, n, n] = 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        whole = product(aug)
    return whole[:n, :n], whole[:n, n]


def periodic_gap(T, g, s0, s_end, period=None):
    """max|s_end - s*| / max(max|s*|, max|s0|), s* the periodic state of the maps; None if it is not unique.

    s* = (I - Phi_h)^-1 x (:func:`affine_product`): the periodic solution of the same discrete
    equations, where a march that converges goes.  None when rcond(I - Phi_h) is below
    rotortfe.periodic's RCOND_MIN (:func:`rotortfe.floquet.periodicity_rcond`; ``period`` scales q'
    there), and where single shooting cannot form s*: the product overflows, or I - Phi_h is
    singular in floating point under a strongly growing mode (q'' - 10 q' + q = 1 on (8, 6), where
    rotortfe.periodic's chain solve still finds the periodic state, some 1e76 away).
    """
    from .floquet import periodicity_rcond  # (floquet imports this module)
    from .periodic import RCOND_MIN

    Phi, x = affine_product(T, g)
    with np.errstate(all="ignore"):
        # (not the plain condition number: I - Phi_h = d I of an undamped resonance has condition 1)
        if not np.isfinite(Phi).all() or not periodicity_rcond(Phi, period=period) >= RCOND_MIN:
            return None
        try:
            star = np.linalg.solve(np.eye(Phi.shape[0]) - Phi, x)
        except np.linalg.LinAlgError:  # (singular in floating point under a strongly growing mode)
            return None
    if not np.isfinite(star).all():
        return None
    scale = max(float(np.abs(star).max()), float(np.abs(s0).max()))
    return float(np.abs(s_end - star).max() / scale) if scale > 0 else 0.0


def _interpolate(element_nodes, e, tau):
    """Displacements from the shape functions: element ``e[m]`` at ``tau[m]``, shape (n, ND).

    ``element_nodes`` (NE, NS, ND) holds each element's nodal displacements, both ends included.
    """
    H, _ = tabulated(tau, element_nodes.shape[1])
    return np.einsum("nj,njd->nd", H, element_nodes[e])


def _velocity(element_nodes, qdot_ends, e, tau, h, psi, end_tol):
    """Velocities at ``psi`` (element ``e[m]``, ``tau[m]``; elements of length ``h``), shape (n, ND).

    Inside an element: the derivative of the shape functions; at element ends (|tau| = 1 within
    ``end_tol``, or the roundoff eps |psi| / h that locating psi leaves in tau): ``qdot_ends``
    (NE + 1, ND), the end-momentum velocity (Eqs. 34, 41), far more accurate there.
    """
    _, dH = tabulated(tau, element_nodes.shape[1])
    out = np.einsum("nj,njd->nd", dH, element_nodes[e]) * (2.0 / h)
    tol = np.maximum(end_tol, 8 * np.finfo(float).eps * np.abs(psi) / h)
    at_start = tau <= -1.0 + tol
    at_end = tau >= 1.0 - tol
    out[at_start] = qdot_ends[e[at_start]]
    out[at_end] = qdot_ends[e[at_end] + 1]
    return out


@dataclass(frozen=True, eq=False, repr=False)
class MarchResult(ReadOnlyArrays):
    """Result of :func:`march`.

    :meth:`q_at` and :meth:`qdot_at` evaluate the marched solution at any azimuths in
    [psi[0], psi[-1]] (the shape functions; the end velocities at element ends).

    Attributes
    ----------
    q_end : ndarray, shape (ND,)
        Displacement at the end of the march.
    qdot_end : ndarray, shape (ND,)
        Velocity there: M^-1 times the end momentum (Eq. 34), not the derivative
        of the shape functions.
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
    nt : int
        Time elements per period.
    ns : int
        Shape functions (nodes) per element.
    nq : int
        Gauss points per element.
    stopped_by : str
        Why the march ended: 'revolutions' (the number asked for), or, with
        ``until_periodic``, 'change stopped decreasing' (the paper's rule), 'change zero'
        or 'max_revolutions'.
    periodic_gap : float or None
        How far the end state is from the periodic state s* of the same discrete
        equations: max|s_end - s*| / max(max|s*|, max|s_0|) over s = (q, q'), where
        s_0 is the start state (:func:`periodic_gap`).  Near 0 when the march has settled;
        the paper's rule can stop far from it (complex multipliers: tens of per cent).
        None where there is no unique periodic state or it cannot be formed by single shooting
        (:func:`periodic_gap`), and for a NonlinearSystem.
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
    stopped_by: str
    periodic_gap: Any

    @property
    def element_nodes(self):
        """The nodal displacements element by element, both ends included: a read-only view of ``q``.

        Shape (NT*R, NS, ND); node NS - 1 of element e is node 0 of element e + 1 (row
        e*(NS-1) + NS - 1 of ``q``).  What :meth:`q_at` and :meth:`qdot_at` interpolate.
        """
        step = self.ns - 1
        return np.lib.stride_tricks.sliding_window_view(self.q, self.ns, axis=0)[::step].transpose(0, 2, 1)

    def _locate(self, psi):
        """Validated ``psi`` (n,), and its element e (n,), reference point tau (n,) and the element length h."""
        psi = _validate.azimuths(psi)
        ends = self.psi_ends
        ne = ends.size - 1
        h = (ends[-1] - ends[0]) / ne
        lo, hi = self.psi[0], self.psi[-1]
        slack = 4 * np.finfo(float).eps * max(abs(lo), abs(hi), h)
        outside = (psi < lo - slack) | (psi > hi + slack)
        if outside.any():
            raise _validate.InputError(
                f"`psi` = {float(psi[outside][0])!r} is outside the marched interval [{float(lo)!r}, {float(hi)!r}] "
                "(a march is not periodic: evaluate it where it was marched, or march more revolutions).")
        e = np.clip(np.floor((psi - ends[0]) / h).astype(int), 0, ne - 1)
        tau = 2.0 * (psi - ends[e]) / h - 1.0
        return psi, e, np.clip(tau, -1.0, 1.0), h

    def q_at(self, psi):
        """Displacement at ``psi`` (rad, array_like (n,), within [psi[0], psi[-1]]), shape (n, ND).

        Interpolated by the shape functions of the element holding each point; at the nodal
        times it returns ``q`` (to roundoff, ~1e-15).  (``q`` itself is the field of nodal displacements.)
        """
        psi, e, tau, _ = self._locate(psi)
        return _interpolate(self.element_nodes, e, tau)

    def qdot_at(self, psi, end_tol=1e-12):
        """Velocity at ``psi`` (rad, array_like (n,), within [psi[0], psi[-1]]), shape (n, ND).

        Inside an element: the derivative of the shape functions; at element ends (|tau| = 1
        within ``end_tol``): the end-momentum velocity ``qdot_ends`` (Eq. 34), which is far more
        accurate there.  The tolerance grows with |psi| by the roundoff eps |psi| / h of tau.
        """
        end_tol = _validate.real(end_tol, "end_tol", minimum=0.0)
        psi, e, tau, h = self._locate(psi)
        return _velocity(self.element_nodes, self.qdot_ends, e, tau, h, psi, end_tol)


#: progress=None shows a march's progress bar above this many marched elements (NT x revolutions)
#: -- measured here: 12 us an element of a linear march (Eq. 49 on (4, 8)), ~3 ms of a nonlinear one
#: (a Duffing oscillator on (8, 8), Newton)
PROGRESS_ELEMENTS = {"linear": 400_000, "nonlinear": 2_000}


def progress_bar(progress, total, nt, kind, unit):
    """The tqdm bar of a march of ``total`` units (revolutions or elements) of ``nt`` elements; see march()."""
    if progress is not None:
        progress = _validate.flag(progress, "progress")
    elements = total * nt if unit == "revolution" else total
    show = elements > PROGRESS_ELEMENTS[kind] if progress is None else progress
    return tqdm(total=total, unit=unit, desc="march", disable=not show, file=sys.stderr)


#: march(until_periodic=True) warns when its end state is farther than this (relative, MarchResult.periodic_gap)
#: from the periodic state of the same discrete equations.  A march that settles ends 1e-17 ... 2e-13 from it
#: (Eq. 49 on the paper's grid, and mu 0.5 ... 1.3); the paper's stopping rule stalled 1.1e-2 from it at
#: NT = NS = 2, and an unstable system stops after three periods, arbitrarily far.
UNTIL_PERIODIC_GAP = 1e-8


def _warn_if_not_settled(gap, stopped_by, revolutions):
    # the result looks like a periodic state (stopped_by says the change stopped decreasing) and
    # was returned without a word when it was tens of per cent from it
    if gap is not None and gap <= UNTIL_PERIODIC_GAP:
        return
    if gap is None:
        where = ("there is no unique periodic state of these discrete equations that it could approach (a "
                 "multiplier of the period map at or near 1, or an overflowing product; rotortfe.floquet shows "
                 "the multipliers)")
    else:
        where = (f"its end state is {gap:.1e} (relative) from the periodic state of the same discrete equations, "
                 "which rotortfe.periodic solves for directly")
    warnings.warn(
        f"march(until_periodic=True) stopped ({stopped_by}) after {revolutions} revolutions, but {where}.  "
        "The rule stops where the change of q(T) stops decreasing: early for complex multipliers, after "
        "three periods for an unstable system.", AccuracyWarning, stacklevel=3)


def _state(q0, qdot0, nd):
    q0 = _validate.array(np.atleast_1d(q0), "q0", shape=(nd,))
    qdot0 = _validate.array(np.atleast_1d(qdot0), "qdot0", shape=(nd,))
    return np.concatenate([q0, qdot0])


def march(system, q0, qdot0, nt, ns, *, nq=None, revolutions=1, until_periodic=False, max_revolutions=500, progress=None,
          **kwargs):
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
    progress : bool or None
        Show a tqdm progress bar (over revolutions; over elements for a NonlinearSystem).  None
        (default): shown for long marches only, those of more than :data:`PROGRESS_ELEMENTS`
        marched elements (linear: ~5 s here; nonlinear: ~6 s at ~3 ms an element).
    **kwargs
        For a NonlinearSystem: ``solver`` ('newton' or 'lm'), ``tol``,
        ``max_iterations`` (:func:`rotortfe.nonlinear.march_nonlinear`).
    until_periodic : bool
        The paper's procedure of Table 1: march period after period until the
        change of q(T) between consecutive periods stops decreasing (or reaches
        zero), at most ``max_revolutions``.  ``revolutions`` is then the minimum.
        The rule converges only where the homogeneous system decays: for an
        unstable one the change grows from the start and the march stops after
        three periods, far from any periodic state (``end_history`` shows it;
        use :func:`rotortfe.periodic` for the periodic solution of any system),
        and where the multipliers are complex the change can stall early -- Eq. 49 on
        (NT, NS) = (2, 2) stops after six periods, 1.1e-2 from the periodic state (the
        paper's Table 1 entry there is the state after four, where the change still falls:
        the convergence chapter).  The result's
        ``stopped_by`` and ``periodic_gap`` say why it stopped and how far from the
        periodic state of the same discrete equations.

    Returns
    -------
    MarchResult

    Warns
    -----
    AccuracyWarning
        With ``until_periodic``, when the march stops farther than :data:`UNTIL_PERIODIC_GAP`
        (1e-8, relative) from the periodic state of the same discrete equations, or when there is
        none it could approach (``periodic_gap`` None).
    AccuracyWarning
        When the element maps grow (a multiplier of their product over one period outside the
        unit circle) on a mesh that does not resolve a strongly damped mode or the fastest
        oscillation (:func:`rotortfe.floquet.check_stiff_modes`): the growth may be spurious.
    AccuracyWarning
        For a NonlinearSystem, when the error its elements add, estimated along the march
        (:func:`rotortfe.nonlinear.check_resolution`), is above 1e-2 of max|q|: marched 10
        revolutions on (1, 3), a damped Duffing oscillator was 122 times its size off.  The check
        costs about 2 % of the march (``benchmarks/mesh_checks.py --nonlinear``: 2.0 ms of 117 ms
        on (8, 8), 10 revolutions); :func:`rotortfe.nonlinear.march_nonlinear` is the march
        without it.
    """
    if isinstance(system, NonlinearSystem):
        from .nonlinear import check_resolution, march_nonlinear

        if until_periodic is not False or max_revolutions != 500:
            raise _validate.InputTypeError(
                "`until_periodic` and `max_revolutions` apply to a LinearSystem only; for a NonlinearSystem "
                "march a given number of `revolutions`, or solve for the periodic state with rotortfe.periodic."
            )
        unknown = sorted(set(kwargs) - {"solver", "tol", "max_iterations"})
        if unknown:  # (Python's TypeError named the internal march_nonlinear; x0 is periodic()'s)
            raise _validate.InputTypeError(
                f"unexpected keyword argument(s) {unknown} for marching a NonlinearSystem; allowed: "
                "['max_iterations', 'solver', 'tol'] (the start is q0, qdot0).")
        result = march_nonlinear(system, q0, qdot0, nt, ns, nq=nq, revolutions=revolutions, progress=progress,
                                 **kwargs)
        check_resolution(system, result)  # (a NonlinearSystem has no data for the linear checks)
        return result
    if kwargs:
        raise _validate.InputTypeError(f"unexpected keyword argument(s) {sorted(kwargs)} for a LinearSystem.")
    if not isinstance(system, LinearSystem):
        raise _validate.InputTypeError(
            f"`system` must be a LinearSystem or NonlinearSystem, got {type(system).__name__}."
        )
    nt, ns, nq = check_counts(nt, ns, nq)
    nd = system.nd
    check_memory(nt, ns, nd, 4 * nd * nd + 2 * nd + (ns - 1) * nd * (2 * nd + 1))  # T, g, Y of every element
    revolutions = _validate.count(revolutions, "revolutions", minimum=1)
    until_periodic = _validate.flag(until_periodic, "until_periodic")  # ('no' ran 20 revolutions)
    if progress is not None:
        _validate.flag(progress, "progress")
    # (the cap is until_periodic's: revolutions=1000 alone was refused as "`max_revolutions` must be >= 1000")
    max_revolutions = _validate.count(max_revolutions, "max_revolutions", minimum=revolutions if until_periodic else 1)
    if not until_periodic:
        if max_revolutions != 500:  # (it was ignored without a word, as floquet(nt_max=) without tol is not)
            raise _validate.InputTypeError("`max_revolutions` applies with until_periodic=True only; without it "
                                           "the march runs exactly `revolutions` periods.")
        max_revolutions = max(max_revolutions, revolutions)
    # the history (states, the tiled Y, the nodal values) of the revolutions certain to run; an
    # until_periodic march that would need more than that fails later, as few do (~20 revolutions)
    # (6 ND: the list of states, 15 floats its arrays' object headers, then the stacked copies; measured
    # 3.4 kB per revolution of Eq. 49 on (4, 8) against this bound's 2.0 kB)
    check_march_memory(nt, ns, nd, revolutions, 6 * nd + 15 + (ns - 1) * nd * (2 * nd + 3) + (ns - 1))
    if revolutions > 1 or until_periodic:
        # every revolution reuses the element matrices of psi in [0, T]: a forcing cos(1.3 psi) with
        # period 2 pi marched 3 revolutions to 1.23 where the solution is -0.144, without a word
        system.check_periodic()
    nd = system.nd
    s = _state(q0, qdot0, nd)
    # chunked, with the element sums (displacements relative to each element's start, _condense): the
    # roundoff grew like NT^2 through element_transfer (q'' + 0.1 q' + 4 q = 0 from (1, 0) on (1024, 6),
    # (4096, 6): 1.3e-9, 3e-8 off the exact end state; 3.8e-14, 1.5e-13 now), and the element
    # matrices are never all held
    tr = _transfer_chunked(system, nt, ns, nq)
    states = [s]
    ends = []
    previous_change = np.inf
    rev = 0
    with progress_bar(progress, max_revolutions if until_periodic else revolutions, nt, "linear", "revolution") as bar:
        while True:
            with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below, as NumericalError
                for e in range(nt):  # sequential by nature: each element starts where the last ended
                    s = tr.T[e] @ s + tr.g[e]
                    states.append(s)
            rev += 1
            bar.update()
            ends.append(s.copy())
            if not np.all(np.isfinite(s)):
                raise NumericalError(
                    f"the marched state overflowed in revolution {rev} (unstable system? max Re eta of "
                    "rotortfe.floquet tells; march fewer revolutions to follow the growth)."
                )
            if rev < revolutions:
                continue
            if not until_periodic:
                stopped_by = "revolutions"
                break
            change = np.inf if rev == 1 else np.max(np.abs(ends[-1][:nd] - ends[-2][:nd]))
            if rev > 1 and (change >= previous_change or change == 0.0):
                stopped_by = "change zero" if change == 0.0 else "change stopped decreasing"
                break
            if rev >= max_revolutions:
                stopped_by = "max_revolutions"
                break
            previous_change = change
    _warn_if_unresolved_stiff_growth(system, tr.T, nt, ns)
    starts = np.array(states[:-1])  # (NT*R, 2ND)
    Yr = np.tile(tr.Y, (rev, 1, 1))
    p = np.einsum("eij,ej->ei", Yr[:, :, : 2 * nd], starts) + Yr[:, :, 2 * nd]
    q_nodes = np.concatenate([starts[:1, :nd], p.reshape(-1, nd)])
    tau = _nodes(ns)[1:]
    h = system.period / nt
    e0 = h * np.arange(nt * rev)
    psi = np.concatenate([[0.0], (e0[:, None] + 0.5 * h * (tau[None, :] + 1.0)).reshape(-1)])
    allstates = np.array(states)
    gap = periodic_gap(tr.T, tr.g, states[0], s, system.period)
    if until_periodic:
        _warn_if_not_settled(gap, stopped_by, rev)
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
        stopped_by=stopped_by,
        periodic_gap=gap,
    )
