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

import threading
import weakref
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import _validate
from ._resources import FEWER_ELEMENTS, physical_memory, require_memory, require_size
from ._results import ReadOnlyArrays
from .basis import element_basis
from .systems import LinearSystem

__all__ = [
    "ElementMatrices",
    "check_counts",
    "check_march_memory",
    "check_memory",
    "coefficients_at",
    "coupling_pattern",
    "element_blocks",
    "element_forcing",
    "element_grid",
    "element_matrices",
    "pattern_blocks",
    "reference_tensors",
]


def check_counts(nt, ns, nq):
    """Validate the discretization counts NT >= 1, NS >= 2, NQ >= max(1, NS - 1) (None = NS).

    NQ Gauss points integrate degree 2 NQ - 1 exactly; the inertia term int v' M q'
    has degree 2 NS - 4, so fewer than NS - 1 points make the element matrices wrong or
    singular (flapping at (4, 8) with NQ = 4: q0 off by 4 %, with NQ = 2 singular).
    """
    nt = _validate.count(nt, "nt", minimum=1)
    ns = _validate.count(ns, "ns", minimum=2)
    if nq is None:
        _check_rule_memory(ns, ns, "ns")
        return nt, ns, ns
    nq = _validate.count(nq, "nq", minimum=-(2**62))  # the type here; the range, with its reason, below
    if nq < max(1, ns - 1):
        raise _validate.InputError(
            f"`nq` must be >= ns - 1 = {ns - 1} Gauss points, got {nq}: fewer under-integrate the "
            f"inertia term int v' M q' (polynomial degree 2 ns - 4 = {2 * ns - 4})."
        )
    _check_rule_memory(ns, nq, "nq")
    return nt, ns, nq


def _rule_bytes(ns, nq):
    # the weight table of the element GEMM (:func:`_build_weight_table`, 2 NQ NS^2 floats, filled in place),
    # and the eigenvalue problems of the companion matrices that give the Gauss points and the nodes
    # (NQ^2 and NS^2 each, with LAPACK's copies and workspace: nq = 40000 with 12.8 GB of matrix
    # was killed by the kernel on a 23.5 GiB machine).  Measured peaks (tracemalloc, NT = 1 or 4, NS = NQ =
    # 100 ... 400): 1.02-1.07 times this.  (When the table was built from temporaries and held in two caches
    # the peak was 6-12 times 8 NS^3, against the 3 counted here then: ns = 1000 passed this test and the
    # kernel killed the process.)
    return 8 * (2 * nq * ns * ns + 4 * nq * nq + 4 * ns * ns)


def _check_rule_memory(ns, nq, argument):
    """Refuse (NS, NQ) whose element tensors (:func:`reference_tensors`) cannot fit in RAM, whatever NT.

    (1, 3000) asked numpy for 201 GiB and died in its MemoryError; nq = 10^7 for 728 TiB.
    """
    memory = physical_memory()
    if memory is not None and _rule_bytes(ns, max(1, ns - 1)) > memory:  # the fewest Gauss points do not fit either
        argument = "ns"
    if argument == "ns":
        require_size(lambda x: _rule_bytes(x, x), ns, f"ns = {ns} shape functions (and as many Gauss points)",
                     "ns", memory, _RULE_HINT)
    else:
        require_size(lambda x: _rule_bytes(ns, x), nq, f"nq = {nq} Gauss points of ns = {ns} shape functions",
                     "nq", memory, _RULE_HINT)


_RULE_HINT = ("the Gauss rule and the element weights grow as nq^2 and nq ns^2; more elements (nt) of lower order "
              "cost far less")


def _require_units(count, bytes_each, what, argument, hint=FEWER_ELEMENTS):
    """:func:`rotortfe._resources.require_memory` for ``count`` units of ``bytes_each``; names the largest count."""
    memory = physical_memory()
    if memory is not None:
        require_memory(count * bytes_each, what, argument, largest=memory // bytes_each, memory=memory, hint=hint)


def _mesh(nt, ns, nd):
    """'nt = 4 elements (ns = 8, 1 DOF)': the mesh, in the memory guards' messages."""
    return f"nt = {nt} elements (ns = {ns}, {nd} {'DOF' if nd == 1 else 'DOFs'})"


def check_memory(nt, ns, nd, floats_per_element):
    """Refuse NT elements that cannot fit in RAM before anything is allocated (InputError).

    ``floats_per_element``: a lower bound of the float64 values per element that the
    caller's route holds at once (e.g. (2ND)^2 for the transfer matrices of
    :func:`rotortfe.floquet`), so that a mesh that fits is never refused.  Without
    this test NT = 10^9 died in numpy's MemoryError deep in the solve, and NT = 10^8
    allocated for minutes before the kernel was killed.
    """
    _require_units(nt, 8 * floats_per_element, _mesh(nt, ns, nd), "nt")


def check_march_memory(nt, ns, nd, revolutions, floats_per_element):
    """Refuse a march whose stored history cannot fit in RAM, before marching (InputError).

    A march keeps the nodal values of every element of every revolution, so its memory grows
    with ``nt * revolutions``; ``floats_per_element`` is a lower bound of the float64 values it
    holds per marched element.  Without this test ``march(..., revolutions=10**12)`` marched
    for hours toward a MemoryError, and is now refused at once (Eq. 49 on (4, 8): at most
    1.25e7 revolutions on 23.5 GiB, which would take about 10 minutes).
    """
    _require_units(revolutions, 8 * floats_per_element * nt, f"the history of {revolutions} revolutions of "
                   f"{_mesh(nt, ns, nd)}", "revolutions",
                   hint="march fewer revolutions at a time, each from the last one's q_end and qdot_end; for the "
                        "periodic state use rotortfe.periodic")


def element_grid(period, nt, tau):
    """psi at reference points ``tau`` of every element: shape (NT, len(tau)); and h = T/NT."""
    h = period / nt
    start = h * np.arange(nt)
    return start[:, None] + 0.5 * h * (np.asarray(tau)[None, :] + 1.0), h


@dataclass(frozen=True, eq=False, repr=False)
class ElementMatrices(ReadOnlyArrays):
    """The discrete bilinear and linear forms of every element (arrays read-only, as every result's).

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
    nt : int
        Time elements per period.
    ns : int
        Shape functions (nodes) per element.
    nq : int
        Gauss points per element.
    nd : int
        Degrees of freedom ND.
    """

    B: np.ndarray
    f: np.ndarray
    psi_start: np.ndarray
    h: float
    nt: int
    ns: int
    nq: int
    nd: int


def reference_tensors(ns, nq):
    """h-independent quadrature tensors of one element (views of a table cached per (NS, NQ)).

    With w, H, dH the Gauss weights and shape functions on [-1, 1] and
    jac = h/2 (dpsi = jac dtau, d/dpsi = d/dtau / jac):

    * ``S``  (NS, NS):       sum_q w dH_i dH_j          -> inertia block  S / jac
    * ``W``  (2 NQ, NS*NS):  rows q: w H_i dH_j (damping, factor 1),
      rows NQ + q: w H_i H_j (stiffness, factor jac)
    * ``Wf`` (NS, NQ):       w H_i                      -> forcing, factor jac

    so that every element block is one GEMM of ``W`` with C, K at the Gauss
    points (no einsum path search, no per-element Python work).  All three are read-only.
    """
    table = _weight_table(ns, nq)
    return table[2 * nq, : ns * ns].reshape(ns, ns), table[: 2 * nq, : ns * ns], _forcing_weights(ns, nq)


@lru_cache(maxsize=256)
def _forcing_weights(ns, nq):
    """Wf of :func:`reference_tensors`, (NS, NQ): w H_i (element_forcing needs no more of the table)."""
    eb = element_basis(ns, nq)
    Wf = (eb.weights[:, None] * eb.H).T.copy()
    Wf.setflags(write=False)
    return Wf


#: Weight tables above this many bytes are kept only while in use: the table grows as 16 NQ NS^2
#: (NS = NQ = 400: 2 GB, which the cache held for the rest of the process); below it (NS = NQ <= 128)
#: they are cached, as every mesh of the error control (NS <= 24) and the book's are.
TABLE_CACHE_BYTES = 64 * 2**20
_large_tables = weakref.WeakValueDictionary()  # (ns, nq) -> table, while some caller holds it
_large_tables_lock = threading.Lock()


def _table_bytes(ns, nq):
    return 8 * (2 * nq + 1) * (ns * ns + 2 * ns)


def _weight_table(ns, nq):
    """The table of :func:`_gemm_weights` with sums (its columns also hold W and S), cached if small."""
    if _table_bytes(ns, nq) <= TABLE_CACHE_BYTES:
        return _cached_weight_table(ns, nq)
    # one table however many condensation threads ask for it at once (each built its own: the peak doubled)
    with _large_tables_lock:
        table = _large_tables.get((ns, nq))
        if table is None:
            table = _large_tables[(ns, nq)] = _build_weight_table(ns, nq)
        return table


def _build_weight_table(ns, nq):
    """(2 NQ + 1, NS*NS + 2 NS), filled in place: no (NQ, NS, NS) temporaries (there were four, and four
    more copies in the two caches: 6 x 8 NQ NS^2 bytes at the peak, 3 GB for NS = NQ = 400)."""
    eb = element_basis(ns, nq)
    w, H, dH = eb.weights, eb.H, eb.dH
    n2 = ns * ns
    table = np.zeros((2 * nq + 1, n2 + 2 * ns))
    wH = w[:, None] * H
    for rows, right in ((slice(0, nq), dH), (slice(nq, 2 * nq), H)):  # w H_i dH_j, then w H_i H_j
        block = table[rows, :n2].reshape(nq, ns, ns)
        assert np.shares_memory(block, table)  # (reshape of a column slice: a view, or out= would be lost)
        np.multiply(wH[:, :, None], right[:, None, :], out=block)
    table[2 * nq, :n2] = ((w[:, None] * dH).T @ dH).reshape(n2)  # S, the inertia
    # the sums of each block over its nodes (w H_i in the K rows: M and C drop out exactly, their weights
    # sum to 0) and over its test functions (w dH_j, then w H_j; no inertia: the sum of the dH_i is 0)
    table[nq : 2 * nq, n2 : n2 + ns] = wH
    table[:nq, n2 + ns :] = w[:, None] * dH
    table[nq : 2 * nq, n2 + ns :] = wH
    table.setflags(write=False)
    return table


_cached_weight_table = lru_cache(maxsize=256)(_build_weight_table)


def _gemm_weights(ns, nq, sums):
    """The weights of the one GEMM that forms the element blocks: shape (2 NQ + 1, NS*NS [+ 2 NS]).

    Rows 0 .. NQ-1 multiply -C (w H_i dH_j), rows NQ .. 2NQ-1 multiply -jac K (w H_i H_j), and the
    last row multiplies M / jac (S_ij, the inertia): B = W^T (-C; -jac K; M / jac) with no separate
    sign or inertia pass (each was a full pass over B; at the paper's one-element meshes together
    ~7 of the ~40 us of the blocks).  With ``sums`` 2 NS more columns: the sums of each block over
    its nodes and over its test functions (:func:`_build_weight_table`).  Without, a view of the
    first NS*NS columns (BLAS takes its row stride as it is).
    """
    if sums:
        return _weight_table(ns, nq)
    if _table_bytes(ns, nq) <= TABLE_CACHE_BYTES:
        return _cached_plain_weights(ns, nq)
    return _weight_table(ns, nq)[:, : ns * ns]


@lru_cache(maxsize=256)
def _cached_plain_weights(ns, nq):
    # column-major, as the GEMM had it before the table was shared (W came out of np.concatenate in
    # Fortran order): BLAS sums another layout in another order, and the last bits moved -- enough to turn
    # a Newton iteration that stalled at a residual of 7e-12 on the resonant q'' + q = cos psi into one
    # that converged, and to change which trial meshes a test's failed search named
    plain = np.asfortranarray(_weight_table(ns, nq)[:, : ns * ns])
    plain.setflags(write=False)
    return plain


def _gemm_operand(h, M, C, K, rows=None, cols=None):
    """(-C; -jac K; M / jac) at the Gauss points, shape (2 NQ + 1, NT * ND*ND) (or NT * npat at the
    pattern entries ``rows``, ``cols``): the right operand of :func:`_gemm_weights`."""
    nt, nq = C.shape[:2]
    jac = 0.5 * h  # dpsi = (h/2) dtau
    if rows is None:
        width = C.shape[2] * C.shape[3]
        c, k, m = C.reshape(nt, nq, width), K.reshape(nt, nq, width), M.reshape(width)
    else:
        width = len(rows)
        c, k, m = C[:, :, rows, cols], K[:, :, rows, cols], M[rows, cols]
    CK = np.empty((2 * nq + 1, nt, width))
    # (np.multiply by -1, not np.negative(out=): see marching._condense)
    np.multiply(c.transpose(1, 0, 2), -1.0, out=CK[:nq])
    np.multiply(k.transpose(1, 0, 2), -jac, out=CK[nq : 2 * nq])
    np.multiply(m, 1.0 / jac, out=CK[2 * nq])  # (broadcast over the elements)
    return CK.reshape(2 * nq + 1, nt * width)


def element_blocks(eb, h, M, C, K, sums=False):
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

    sums : bool
        Also the sums of B over its nodes and over its test functions, formed from C and K
        (not by summing B): ``shift`` (NT, NS*ND, ND), sum_j B_ij = -int K G_i dpsi, the
        response to a uniform shift of the element's displacements (the shape functions sum
        to 1, their derivatives to 0: M and C drop out exactly), and ``balance`` (NT, ND,
        NS*ND), sum_i B_ij = -int (C G_j' + K G_j) dpsi, the element's momentum balance
        P_end - P_start (the test functions sum to 1: the inertia part drops out).  Summing
        B would cancel that inertia part, ~NS^2 / h times the result; the condensation uses
        them to keep it out of its arithmetic (:func:`rotortfe.marching._condense`).

    Returns
    -------
    ndarray, shape (NT, NS*ND, NS*ND), node-major; with ``sums``, (B, shift, balance).
    """
    nt, nq, nd, _ = C.shape
    ns = eb.ns
    # one GEMM for all elements: (NS*NS [+ 2 NS], 2NQ+1) @ (2NQ+1, NT*ND*ND).  (In this orientation
    # the element count is the GEMM's N: OpenBLAS then sums every entry in the same order however
    # many elements a chunk holds, and the chunked condensation stays bit-identical; with the
    # elements as M it did not.)
    X = (_gemm_weights(ns, nq, bool(sums)).T @ _gemm_operand(h, M, C, K)).reshape(-1, nt, nd, nd)
    B = X[: ns * ns].reshape(ns, ns, nt, nd, nd).transpose(2, 0, 3, 1, 4).reshape(nt, ns * nd, ns * nd)
    if not sums:
        return B
    shift = X[ns * ns : ns * ns + ns].transpose(1, 0, 2, 3).reshape(nt, ns * nd, nd)
    balance = X[ns * ns + ns :].transpose(1, 2, 0, 3).reshape(nt, nd, ns * nd)
    return B, shift, balance


def coupling_pattern(M, C, K):
    """Which DOF pairs (d, d') couple: M[d, d'], C or K at any of the given points nonzero.

    Parameters
    ----------
    M : ndarray, shape (ND, ND)
    C, K : ndarray, shape (n, ND, ND)
        Damping and stiffness at the Gauss points of the elements condensed.

    Returns
    -------
    rows, cols : ndarray of int, shape (npat,)
        The nonzero pattern (row-major order) of every element block B_ij (Eq. 13).
    """
    mask = (M != 0) | np.any(C != 0, axis=0) | np.any(K != 0, axis=0)
    return np.nonzero(mask)


def pattern_blocks(eb, h, M, C, K, rows, cols, sums=False):
    """The entries (d, d') = (rows[p], cols[p]) of every element block B_ij (Eq. 13).

    Same arithmetic as :func:`element_blocks` restricted to a sparsity pattern
    (:func:`coupling_pattern`): O(NT NS^2 npat) instead of O(NT (NS ND)^2).

    Parameters
    ----------
    eb : ElementBasis
    h : float
    M : ndarray, shape (ND, ND)
    C, K : ndarray, shape (NT, NQ, ND, ND)
    rows, cols : ndarray of int, shape (npat,)

    sums : bool
        Also the two sums of :func:`element_blocks` at the pattern entries, each (NS, NT, npat).

    Returns
    -------
    ndarray, shape (NS, NS, NT, npat)
        V[i, j, e, p] = B_e[i*ND + rows[p], j*ND + cols[p]]; with ``sums``, (V, shift, balance).
    """
    nt, nq = C.shape[:2]
    ns = eb.ns
    npat = len(rows)
    CK = _gemm_operand(h, M, C, K, rows, cols)
    Vall = (_gemm_weights(ns, nq, bool(sums)).T @ CK).reshape(-1, nt, npat)  # (signs and inertia as in element_blocks)
    V = Vall[: ns * ns].reshape(ns, ns, nt, npat)
    if not sums:
        return V
    return V, Vall[ns * ns : ns * ns + ns], Vall[ns * ns + ns :]


def element_forcing(eb, h, F):
    """f_i = int G_i F dpsi of every element from F at its Gauss points (NT, NQ, ND) -> (NT, NS*ND)."""
    nt, nq, nd = F.shape
    return (0.5 * h * (_forcing_weights(eb.ns, nq) @ F)).reshape(nt, eb.ns * nd)


def system_period(system):
    """The period of a LinearSystem (raises InputTypeError for anything else)."""
    if not isinstance(system, LinearSystem):
        raise _validate.InputTypeError(
            f"`system` must be a rotortfe.LinearSystem, got {type(system).__name__}."
        )
    return system.period


def blocks_at(system, eb, h, elements, forcing=True):
    """B (n, NS*ND, NS*ND) and f (n, NS*ND) of the elements with indices ``elements`` (n,), length h."""
    C, K, f = coefficients_at(system, eb, h, elements, forcing)
    return element_blocks(eb, h, system.M, C, K), f


def coefficients_at(system, eb, h, elements, forcing=True):
    """C, K (n, NQ, ND, ND) at the Gauss points of the elements ``elements`` (n,), and f (n, NS*ND)."""
    n, nq, nd = len(elements), eb.nq, system.nd
    psi = (h * (np.asarray(elements, dtype=float)[:, None] + eb.fractions)).reshape(-1)
    psi.setflags(write=False)  # (shared by C, K and F: LinearSystem hands it on as it is, without a view each)
    C = system.damping(psi).reshape(n, nq, nd, nd)
    K = system.stiffness(psi).reshape(n, nq, nd, nd)
    if forcing and system.has_forcing:
        f = element_forcing(eb, h, system.forcing(psi).reshape(n, nq, nd))
    else:
        f = np.zeros((n, eb.ns * nd))
    return C, K, f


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
    nt, ns, nq = check_counts(nt, ns, nq)
    h = system_period(system) / nt
    check_memory(nt, ns, system.nd, (ns * system.nd) ** 2 + ns * system.nd)  # B and f
    eb = element_basis(ns, nq)
    B, f = blocks_at(system, eb, h, np.arange(nt), forcing)
    nd = system.nd
    return ElementMatrices(B, f, h * np.arange(nt), h, nt, ns, nq, nd)
