"""Imposed-periodicity mode (Eqs. 35-43): the periodic response in one solve.

Every element e has the unknowns x_e = (p^e_1, ..., p^e_(NS-1), u^e): its nodal
displacements after the first node and its end velocity u^e (= M^-1 lambda,
Eq. 41).  Its first node is the end node of element e-1 (continuity) and its
start momentum M u^(e-1); element 0 starts where element NT-1 ends
(periodicity, the "upper right corner" of Eq. 43).  Each element contributes
NS*ND equations

    sum_j B^e_ij p^e_j + delta_(i,0) M u^(e-1) - delta_(i,NS-1) M u^e = -f^e_i,

so the global matrix (NS*ND*NT square) is block bidiagonal with one corner
block: a block-cyclic chain.  Three routes solve it:

* ``'dense'``: the assembled matrix as a dense array, LU (smallest problems);
* ``'sparse'``: the assembled CSR matrix, ``scipy.sparse.linalg.splu``;
* ``'structured'``: condense every element onto its end state in one batched
  solve (the element transfer maps s_e = T_e s_(e-1) + g_e of
  :mod:`rotortfe.marching`) and solve the cyclic chain of 2ND end states,
  (I - Phi_h) s_0 = sum_e T_(NT-1)...T_(e+1) g_e, checked by the closure of
  the chain and re-solved as a block-cyclic sparse LU of the 2ND NT end states
  when single shooting loses digits (:func:`solve_transfer`); when a single
  element multiplies a mode by more than ``ELEMENT_GROWTH`` (100: only strongly
  unstable systems), its map has lost the other modes to roundoff, and
  ``'auto'`` solves assembled (``'sparse'``) instead.  O(NT (NS ND)^3)
  work, O(NT NS ND^2) memory (condensed in chunks), never a global matrix;
  when M, C, K couple the DOFs in a narrow band (e.g. a blade chain) the
  condensation is banded instead, O(NT NS ND bw (bw + 2ND)) for bandwidth bw
  (chosen automatically, :func:`rotortfe.marching.transfer_chunked`).

Uniqueness: the discrete problem has a unique periodic solution iff I - Phi_h is
invertible, Phi_h being the discrete transition matrix over one period.  Every
route obtains I - Phi_h (the structured route directly; the assembled routes as
the Schur complement of the global matrix onto the periodic state, with 2ND
extra solves, see :func:`_schur_periodicity`) and raises
:class:`~rotortfe.errors.NoUniquePeriodicSolution` when its reciprocal condition
number, measured mode by mode in the eigenbasis of Phi_h
(:func:`rotortfe.floquet.periodicity_rcond`: the minimum over the multipliers of
|1 - Lambda_k| / max(1, |Lambda_k|)), is below ``rcond_min`` (default 1e-10).
Undamped resonance gives about 1e-13 at (NT, NS) = (4, 8) for q'' + 4q = cos 2 psi with its own
period pi (with period 2 pi, below, 4e-10: the mesh is twice as coarse per period); a lightly damped
oscillator (c = 1e-9) at resonance is still solved (3e-9).

Near resonance: a relative error e of a discrete multiplier moves the periodic
response by up to about e / |1 - Lambda| (the mode-by-mode solve above), an error
that is not local and that no local estimate sees.  A coarse mesh can even hide a
true resonance: q'' + 4q = cos 2 psi (undamped, forced at its natural frequency,
no periodic solution) gives rcond 4e-10 and q0 = -7e9 at (NT, NS) = (4, 8), 4e-6
and q0 = -7.5e3 at (2, 8), 1e-2 at (2, 6), and is raised (rcond 2e-14) at (8, 12) (period 2 pi).
So when rcond < ``RESONANCE_CHECK`` (0.1: a multiplier within about 0.1 of 1, rare
away from resonance) the error of the multipliers is estimated
(:func:`rotortfe.estimate.resonance_amplification`, about the cost of a second
condensation), and a response whose multiplier error exceeds
``RESONANCE_WARN`` (0.1) times |1 - Lambda| comes with an
:class:`~rotortfe.errors.AccuracyWarning`: all three meshes above warn (estimated
ratio 1.0).  The lightly damped q'' + 1e-9 q' + 4q = cos 2 psi (q = sin(2 psi) / 2e-9) warns
at (4, 8) (ratio 0.56: q0 = -2.3e9, q0' = 6.8e8 against 0 and 1e9) and no longer from (4, 10) on
(ratio 1.3e-4, q0' right to 5e-8; q0 = -2.6e5, 2.6e-4 of the amplitude), nor does Eq. (49)
(rcond 0.87, never checked).
Not caught here: a mesh so coarse that rcond itself is above 0.1 (the resonance above
at (1, 6): rcond 1.2, q0 = -0.27; :func:`check_data_resolution` warns there, the forcing's
harmonic 2 being more than one element of degree 5 can follow).  Not estimable: when another mode grows by many orders over the
period, Phi_h carries the multipliers near 1 only in its roundoff (or overflows); the
estimate then cannot be formed, and the warning says so instead (q'' - 200 q' + q = cos psi,
multipliers 0.97 and e^1256, is solved to 1e-13 all the same).
"""

import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import _validate
from ._results import ReadOnlyArrays
from .basis import node_fractions
from ._resources import physical_memory, require_memory
from .element import check_counts, check_memory, element_matrices
from .errors import AccuracyWarning, NoUniquePeriodicSolution, NumericalError
from .estimate import resonance_amplification
from .floquet import OSCILLATION_RESOLUTION, periodicity_rcond, pow2_scaled, times_pow2
from .marching import _dof_scales, _interpolate, _transfer_chunked, _velocity, affine_product, transfer_from_matrices
from .systems import LinearSystem, NonlinearSystem, system_memo

__all__ = ["RCOND_MIN", "RESONANCE_CHECK", "RESONANCE_WARN", "PeriodicResult", "assemble", "check_resonance", "periodic",
           "periodic_linear"]

#: Default threshold on the reciprocal condition number of I - Phi_h.
RCOND_MIN = 1e-10
#: Below this rcond the periodic response is checked for a resonance the mesh does not
#: resolve (module docstring, "Near resonance"; :func:`check_resonance`).
RESONANCE_CHECK = 0.1
#: ... and returned with an AccuracyWarning when the estimated error of a multiplier is more
#: than this times its distance from 1.
RESONANCE_WARN = 0.1

_METHODS = ("auto", "dense", "sparse", "structured")
_NONLINEAR_OPTIONS = {"solver", "max_iterations", "x0", "newton_tol"}


def _coo(em, M):
    """Triplets (rows, cols, vals) and right-hand side of the global system."""
    nt, ns, nd = em.nt, em.ns, em.nd
    n = ns * nd  # unknowns and equations per element
    e = np.arange(nt)
    prev = (e - 1) % nt
    r = np.arange(n)
    rows, cols, vals = [], [], []
    # own unknowns p_1..p_(NS-1): columns 0..(NS-1)*ND-1 of the element block
    m = (ns - 1) * nd
    rows.append(np.broadcast_to(e[:, None, None] * n + r[None, :, None], (nt, n, m)))
    cols.append(np.broadcast_to(e[:, None, None] * n + np.arange(m)[None, None, :], (nt, n, m)))
    vals.append(em.B[:, :, nd:])
    # own end velocity u^e: -M in the rows of the last test function
    ri = (ns - 1) * nd + np.arange(nd)
    rows.append(np.broadcast_to(e[:, None, None] * n + ri[None, :, None], (nt, nd, nd)))
    cols.append(np.broadcast_to(e[:, None, None] * n + m + np.arange(nd)[None, None, :], (nt, nd, nd)))
    vals.append(np.broadcast_to(-M, (nt, nd, nd)))
    # previous element's end displacement p^(e-1)_(NS-1) = p^e_0
    rows.append(np.broadcast_to(e[:, None, None] * n + r[None, :, None], (nt, n, nd)))
    cols.append(np.broadcast_to(prev[:, None, None] * n + (m - nd) + np.arange(nd)[None, None, :], (nt, n, nd)))
    vals.append(em.B[:, :, :nd])
    # previous element's end velocity: +M in the rows of the first test function
    rows.append(np.broadcast_to(e[:, None, None] * n + np.arange(nd)[None, :, None], (nt, nd, nd)))
    cols.append(np.broadcast_to(prev[:, None, None] * n + m + np.arange(nd)[None, None, :], (nt, nd, nd)))
    vals.append(np.broadcast_to(M, (nt, nd, nd)))
    rows = np.concatenate([a.reshape(-1) for a in rows])
    cols = np.concatenate([a.reshape(-1) for a in cols])
    vals = np.concatenate([a.reshape(-1) for a in vals])
    return rows, cols, vals, -em.f.reshape(-1)


def _check_system(system):
    if not isinstance(system, LinearSystem):
        raise _validate.InputTypeError(
            f"`system` must be a rotortfe.LinearSystem, got {type(system).__name__}."
        )


def assemble(system, nt, ns, nq=None):
    """The global imposed-periodicity system (Eq. 43 generalized) as scipy.sparse CSR.

    Parameters
    ----------
    system : LinearSystem
    nt, ns, nq : int
        Elements, shape functions per element, Gauss points (default NS).

    Returns
    -------
    A : scipy.sparse.csr_matrix, shape (N, N), N = NS*ND*NT
        Unknowns ordered element by element as (p^e_1, ..., p^e_(NS-1), u^e),
        node-major within a node (see the module docstring).
    b : ndarray, shape (N,)
    """
    _check_system(system)
    system.check_periodic()
    em = element_matrices(system, *check_counts(nt, ns, nq))
    rows, cols, vals, b = _coo(em, system.M)
    N = em.nt * em.ns * em.nd
    return sp.csr_matrix((vals, (rows, cols)), shape=(N, N)), b


@dataclass(frozen=True, eq=False, repr=False)
class PeriodicResult(ReadOnlyArrays):
    """Periodic solution from :func:`periodic`.

    Attributes
    ----------
    q0 : ndarray, shape (ND,)
        Periodic displacement at psi = 0 = T.
    qdot0 : ndarray, shape (ND,)
        Periodic velocity at psi = 0 = T, from the end momentum (Eq. 41).
    psi_nodes : ndarray, shape (NT*(NS-1),)
        Nodal times in [0, T) (rad).
    q_nodes : ndarray, shape (NT*(NS-1), ND)
        Nodal displacements.
    psi_ends : ndarray, shape (NT+1,)
        Element ends 0, h, ..., T; ``qdot_ends`` (NT+1, ND) the end velocities.
    transition_matrix : ndarray, shape (2ND, 2ND)
        The discrete transition matrix Phi_h over one period (homogeneous part): the product
        of the element maps on the structured route (also when it falls back to the sparse
        one); recovered from (I - Phi_h)^-1 on the 'dense' and 'sparse' routes asked for by
        name, which loses the large entries of a strongly growing mode (q'' - 10 q' + q = 1
        on (20, 10): eigenvalues 1.9 and 2.3e14 against 1.03e27 and ~0).  In either case the
        multipliers of modes below ~1e-16 of the largest are lost to roundoff
        (:func:`rotortfe.floquet` warns about them).
    rcond : float
        How well I - Phi_h determines the periodic state, measured mode by mode:
        min_k |1 - Lambda_k| / max(1, |Lambda_k|) over the discrete multipliers, in [0, 2]
        (:func:`rotortfe.floquet.periodicity_rcond`; not the 1-norm condition number,
        which undamped resonance and strongly growing modes fool).  Small near resonance.
    det_I_minus_Phi : float
        det(I - Phi_h), from the entries of ``transition_matrix``: all cancellation once they
        pass ~1e8 (a growing mode: q'' - 20 q' + q = 1 gives 4e90 for -2.7e54), as is any
        function of the small multipliers of such a Phi_h; ``rcond`` stays meaningful.
    nt : int
        Time elements per period.
    ns : int
        Shape functions (nodes) per element.
    nq : int
        Gauss points per element.
    method : str
        The route that solved it: 'dense', 'sparse' or 'structured' ('lm' for a
        NonlinearSystem solved with ``solver='lm'``).
    period : float
        T, the period in psi (rad).
    element_nodes : ndarray, shape (NT, NS, ND)
        The nodal displacements element by element, both ends included (node NS - 1 of
        element e is node 0 of element e + 1); what :meth:`q` and :meth:`qdot`
        interpolate.
    """

    q0: np.ndarray
    qdot0: np.ndarray
    psi_nodes: np.ndarray
    q_nodes: np.ndarray
    psi_ends: np.ndarray
    qdot_ends: np.ndarray
    transition_matrix: np.ndarray
    rcond: float
    det_I_minus_Phi: float
    nt: int
    ns: int
    nq: int
    method: str
    period: float
    element_nodes: np.ndarray = field(repr=False)

    @property
    def nd(self):
        return self.q0.shape[0]

    def _locate(self, psi):
        psi = _validate.azimuths(psi)
        h = self.period / self.nt
        # reduced modulo the period, psi keeps ~eps |psi| / h of the element: past 1e-3 of it the
        # element end is not known (qdot(1e300) returned qdot(0), while q interpolated)
        far = np.abs(psi) > 1e-3 * h / np.finfo(float).eps
        if far.any():
            raise _validate.InputError(
                f"`psi` = {float(psi[far][0]):.3g} is too far from 0 for this mesh: reduced modulo the period it "
                f"keeps less than 1e-3 of an element; |psi| must be <= {1e-3 * h / np.finfo(float).eps:.3g} "
                "(reduce it modulo the period first, in higher precision if needed).")
        x = np.mod(psi, self.period) / h
        e = np.minimum(np.floor(x).astype(int), self.nt - 1)
        tau = 2.0 * (x - e) - 1.0
        return psi, e, np.clip(tau, -1.0, 1.0), h

    def q(self, psi):
        """Displacement at ``psi`` (any real values; periodic), shape (n, ND)."""
        psi, e, tau, h = self._locate(psi)
        return _interpolate(self.element_nodes, e, tau)

    def qdot(self, psi, end_tol=1e-12):
        """Velocity at ``psi``, shape (n, ND).

        Inside an element: the derivative of the shape functions; at element
        ends (|tau| = 1 within ``end_tol``): the end-momentum velocity (Eq. 41),
        which is far more accurate there.  The tolerance grows with |psi|: the
        reduction modulo the period leaves about eps |psi| / h of roundoff in tau
        (psi = 2 pi 1e6 missed the end by 1.4e-9).
        """
        end_tol = _validate.real(end_tol, "end_tol", minimum=0.0)
        psi, e, tau, h = self._locate(psi)
        return _velocity(self.element_nodes, self.qdot_ends, e, tau, h, psi, end_tol)


def _schur_periodicity(solve, em, M, N):
    """I - Phi_h from a solver of the global matrix A (Woodbury, 2ND solves).

    A = A_open + U V^T where U V^T is element 0's coupling to the end state of
    element NT-1 (the periodicity corner) and A_open is the marching (open
    chain) matrix.  With X = V^T A_open^-1 U = -Phi_h, Woodbury gives
    Z = V^T A^-1 U = -Phi_h (I - Phi_h)^-1, i.e. (I - Phi_h)^-1 = I - Z.
    """
    nt, ns, nd = em.nt, em.ns, em.nd
    n = ns * nd
    U = np.zeros((N, 2 * nd))
    U[:n, :nd] = em.B[0, :, :nd]
    U[:nd, nd:] = M
    Z = solve(U)
    base = (nt - 1) * n
    idx = np.concatenate([base + (ns - 2) * nd + np.arange(nd), base + (ns - 1) * nd + np.arange(nd)])
    inv_I_minus_Phi = np.eye(2 * nd) - Z[idx]
    return inv_I_minus_Phi


def _uniqueness(Phi, rcond_min, inverse=None, period=None):
    """rcond of I - Phi_h (:func:`rotortfe.floquet.periodicity_rcond`); raise below ``rcond_min``.

    A relative error e in the multipliers changes the periodic state by about
    e / rcond relative; the plain condition number of I - Phi_h would be blind
    to undamped resonance (I - Phi_h = d I has condition 1) and alarmed by
    strongly growing modes (huge condition, well-determined solution).
    """
    rcond = periodicity_rcond(Phi, inverse, period)
    if rcond < rcond_min or rcond == 0.0:
        _no_unique_solution(rcond, rcond_min)
    return rcond


#: Harmonics of C, K, F above this fraction of the largest count for :func:`check_data_resolution`.
DATA_WARN_LEVEL = 1e-6

#: pi k / NT (the half angle of harmonic k over an element) above this times NS - 1 is not resolved
#: by the elements (:func:`check_data_resolution`): the threshold of an oscillation for floquet.
DATA_RESOLUTION = OSCILLATION_RESOLUTION


def check_data_resolution(system, nt, ns, stacklevel=3):
    """Warn (AccuracyWarning) when the elements cannot follow the harmonics of C, K or F.

    The response carries the data's harmonics; an element of degree NS - 1 follows cos(k 2 pi psi / T)
    only while its half angle over the element, a = pi k / NT, stays below about NS - 1.  An outside
    review's q'' + 0.1 q' + q = cos 8 psi on (2, 6) (a / (NS - 1) = 2.5) gave q0 = -0.783 for -0.0159,
    and on (1, 8) +0.462, without a word.  Measured on 7 systems (Eq. 49 at two (mu, gamma), the blade
    chain, forcings at 3, 5 and 8 /rev, a stiffness at 3 /rev) and 17 meshes each (NT 1 ... 8, NS 2 ... 16),
    max|q_h - q| / max|q| over the period (``benchmarks/mesh_checks.py`` reproduces it): the 64 cases above a / (NS - 1) = DATA_RESOLUTION had 4.2e-3
    to 5.8e2 (median 1.0), the 50 below it 1.9e-9 to 0.16 (median 1.3e-4), except the 5 below it of a
    lightly damped system forced at its resonance (q'' + 0.001 q' + 25 q = cos 5 psi: up to 1.3, the
    response amplifying every error by 1 / (2 zeta) = 100, which no data test sees and rcond = 0.8 does
    not flag either).  k is the highest harmonic above DATA_WARN_LEVEL of the largest
    (:func:`rotortfe.adaptive.data_harmonics`), computed once per system; data that is not smooth
    (a kink or a jump: the spectrum reaches the sampling limit) is not judged, since elements whose
    ends sit on the kinks resolve it.
    """
    k = system_memo(system, ("data harmonics", DATA_WARN_LEVEL), lambda: _smooth_data_harmonics(system))
    if k == 0:  # constant data, or not smooth
        return
    half_angle = math.pi * k / nt
    if half_angle > DATA_RESOLUTION * (ns - 1):
        need = math.ceil(math.pi * k / (DATA_RESOLUTION * (ns - 1)))
        warnings.warn(
            f"the mesh does not resolve the data: C, K or F carries harmonic {k} (cycles per period, above "
            f"{DATA_WARN_LEVEL:.0e} of the largest), whose half angle over an element, pi k / NT = {half_angle:.3g}, "
            f"is above {DATA_RESOLUTION:g} (NS - 1) = {DATA_RESOLUTION * (ns - 1):.3g} on (NT, NS) = ({nt}, {ns}): an "
            "element cannot follow it, and the response "
            f"can be far off (q'' + 0.1 q' + q = cos 8 psi on (2, 6): q0 49 times the exact one).  Refine (nt >= "
            f"{need} at this ns, or a larger ns), or use tol= for error control.", AccuracyWarning, stacklevel=stacklevel)


def _smooth_data_harmonics(system):
    """The highest harmonic of C, K, F above DATA_WARN_LEVEL of the largest; 0 for constant data or data
    that is not smooth (the spectrum reaches the sampling limit of rotortfe.adaptive.data_harmonics)."""
    from .adaptive import DATA_SAMPLES_MAX, data_harmonics  # (adaptive imports this module)

    k = data_harmonics(system, level=DATA_WARN_LEVEL, samples=64)
    return 0 if k >= 0.4 * (DATA_SAMPLES_MAX // 2) else k


def check_resonance(system, nt, ns, nq, rcond, stacklevel=3):
    """Warn when a multiplier lies near 1 and the mesh does not resolve its distance from 1.

    Only when ``rcond`` (of I - Phi_h, from the solve) < :data:`RESONANCE_CHECK`: then the
    estimated multiplier error over |1 - Lambda|
    (:func:`rotortfe.estimate.resonance_amplification`, about one more condensation) above
    :data:`RESONANCE_WARN` gives an :class:`~rotortfe.errors.AccuracyWarning`
    (module docstring, "Near resonance").  ``stacklevel`` as for ``warnings.warn``.
    """
    if rcond >= RESONANCE_CHECK:
        return
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            ratio = max(resonance_amplification(system, nt, ns, nq, near=RESONANCE_CHECK, rcond=rcond))
    except NumericalError:  # Phi_h overflows (q'' - 200 q' + q: e^1256); the solve itself did not need it
        ratio = np.inf
    if not np.isfinite(ratio):
        # the estimate works on Phi_h, where a mode growing by many orders buries the multipliers
        # near 1 in its roundoff (or overflows): it cannot be formed, which says nothing about the
        # mesh (q'' - 200 q' + q = cos psi is exact to 1e-13 on (16, 12)); it was reported as an
        # unresolved resonance, and on (64, 12) as a NumericalError of a well-posed problem
        warnings.warn(
            f"a Floquet multiplier lies near 1 (rcond(I - Phi_h) = {rcond:.1e}), but whether the mesh (NT, NS) = "
            f"({nt}, {ns}) resolves its distance from 1 cannot be estimated: another mode grows so much over the "
            "period that Phi_h carries the multipliers near 1 only in its roundoff.  The response itself does not "
            "depend on Phi_h; to be sure of it, compare with a finer mesh.",
            AccuracyWarning,
            stacklevel=stacklevel,
        )
    elif ratio > RESONANCE_WARN:
        warnings.warn(
            f"the mesh (NT, NS) = ({nt}, {ns}) does not resolve how near the system is to resonance: a discrete "
            f"Floquet multiplier lies near 1 (rcond(I - Phi_h) = {rcond:.1e}) and its estimated error is {ratio:.1e} "
            "times its distance from 1, so the periodic response can be off by that relative amount or more (at a "
            "true resonance there is no periodic solution).  Refine the mesh: at resonance periodic() raises "
            "NoUniquePeriodicSolution.",
            AccuracyWarning,
            stacklevel=stacklevel,
        )


def _no_unique_solution(rcond, rcond_min):
    raise NoUniquePeriodicSolution(
        f"no unique periodic solution: the reciprocal condition number of I - Phi_h is {rcond:.3e} "
        f"(< rcond_min = {rcond_min:.3g}); a Floquet multiplier is (nearly) 1, so the homogeneous "
        "system has (nearly) a periodic solution of its own: resonance, or a DOF with neither stiffness "
        "nor damping (its displacement is free: a double multiplier at 1).",
        rcond=rcond,
        threshold=rcond_min,
    )


def _choose(method, N):
    # Measured on 2 cores (Eq. 49, median of 15): the structured route is the fastest at
    # every size tried, 16 to 10^3 unknowns: (NT, NS) = (2, 8): dense 0.44 ms,
    # sparse 0.65 ms, structured 0.42 ms; (32, 16): 13.9 / 1.5 / 0.7 ms.  The
    # assembled routes stay available for checks and as baselines.
    return "structured" if method == "auto" else method


def periodic(system, nt=None, ns=None, *, nq=None, method="auto", rcond_min=RCOND_MIN, tol=None, **kwargs):
    """Periodic response by imposed periodicity (Eqs. 35-43).

    "The module docstring" below is that of the module rotortfe.periodic (the book's API
    page; ``help(importlib.import_module("rotortfe.periodic"))``: ``rotortfe.periodic``
    itself is this function).

    Parameters
    ----------
    system : LinearSystem or NonlinearSystem
        Its coefficients and forcing must have period ``system.period``.
    nt, ns : int
        Time elements per period (>= 1) and shape functions per element (>= 2).
    nq : int, optional
        Gauss points per element (default NS).
    method : {'auto', 'dense', 'sparse', 'structured'}
        Solution route (module docstring).  'auto' takes 'structured', measured the fastest
        at every size (with the assembled 'sparse' route as its fallback when single
        shooting cannot decide, module docstring); 'dense' and 'sparse' assemble the
        global matrix, for checks and as baselines.
    rcond_min : float
        Threshold of the uniqueness test on I - Phi_h (module docstring).
    tol : float, optional
        Error control instead of fixed (nt, ns): choose them from an a
        posteriori error estimate (:mod:`rotortfe.adaptive`; for a NonlinearSystem
        :mod:`rotortfe.adaptive_nonlinear`).  It bounds the error at the nodes (q) and at
        the element ends (q', Eq. 41), relative.  Between the nodes ``q(psi)`` stayed within
        2x of that, but ``qdot(psi)`` inside an element (the derivative of the shape
        functions) is less accurate: 10-40x the node error, above tol in 2 of 9 cases
        measured (Eq. 49, mu = 1, gamma = 11.2: 1.8e-4 for tol 1e-4, 1.1e-5 for 1e-6).
        For velocities between the ends, ask for a smaller tol.
    **kwargs
        For a NonlinearSystem: ``solver``, ``max_iterations``, ``x0`` of
        :func:`rotortfe.nonlinear.periodic_nonlinear`, and ``newton_tol``, its
        ``tol`` (the Newton residual test; ``tol`` here means error control).

    Returns
    -------
    PeriodicResult
        With ``tol``: an :class:`~rotortfe.adaptive.AdaptivePeriodicResult` (also ``tol``,
        ``error_estimate``, ``cost``, ``trials``); for a NonlinearSystem a
        :class:`~rotortfe.nonlinear.NonlinearPeriodicResult` (also the solver's record), with
        ``tol`` an :class:`~rotortfe.adaptive_nonlinear.AdaptiveNonlinearPeriodicResult`.

    Raises
    ------
    NoUniquePeriodicSolution
        When rcond(I - Phi_h) < rcond_min.
    InputError
        Also when the coefficients do not have period ``system.period``
        (:meth:`rotortfe.systems.LinearSystem.check_periodic`).

    Warns
    -----
    AccuracyWarning
        When a multiplier lies near 1 and the mesh does not resolve its distance
        from 1 (module docstring, "Near resonance"); when the elements cannot follow
        the harmonics of C, K or F (:func:`check_data_resolution`); for a NonlinearSystem,
        when the solution's a posteriori error estimate is above 1e-2
        (:func:`rotortfe.nonlinear.check_resolution`; it costs 10 to 27 % of a solve,
        measured on (8, 8) ... (64, 12); loops that judge their meshes themselves can call
        the bare solver, :func:`rotortfe.nonlinear.periodic_nonlinear`).
    """
    if tol is not None:
        if nt is not None or ns is not None:
            hint = (" (Newton's tolerance of a NonlinearSystem is `newton_tol`)"
                    if isinstance(system, NonlinearSystem) else "")
            raise _validate.InputError(f"give either `tol` (error control) or `nt` and `ns`, not both{hint}.")
        from .adaptive import SEARCH_OPTIONS, periodic_adaptive
        from .adaptive_nonlinear import NONLINEAR_OPTIONS, periodic_nonlinear_adaptive

        nonlinear = isinstance(system, NonlinearSystem)
        allowed = NONLINEAR_OPTIONS if nonlinear else SEARCH_OPTIONS
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:  # (Python's own TypeError named the internal periodic_adaptive)
            raise _validate.InputTypeError(
                f"unexpected keyword argument(s) {unknown} with `tol`; allowed: {list(allowed)}.")
        if nonlinear:
            return periodic_nonlinear_adaptive(system, tol, nq=nq, method=method, rcond_min=rcond_min, **kwargs)
        return periodic_adaptive(system, tol, nq=nq, method=method, rcond_min=rcond_min, **kwargs)
    if nt is None or ns is None:
        raise _validate.InputError("`nt` and `ns` are required (or give `tol` for error control).")
    if not isinstance(system, (LinearSystem, NonlinearSystem)):
        raise _validate.InputTypeError(
            f"`system` must be a rotortfe.LinearSystem or NonlinearSystem, got {type(system).__name__}."
        )
    _validate.choice(method, "method", _METHODS)
    rcond_min = _validate.real(rcond_min, "rcond_min", minimum=0.0, maximum=1.0)
    if isinstance(system, NonlinearSystem):
        from .nonlinear import check_resolution, periodic_nonlinear

        unknown = sorted(set(kwargs) - _NONLINEAR_OPTIONS)
        if unknown:
            raise _validate.InputTypeError(
                f"unexpected keyword argument(s) {unknown} for a NonlinearSystem; "
                f"allowed: {sorted(_NONLINEAR_OPTIONS)}."
            )
        if "newton_tol" in kwargs:  # checked under its own name (it was reported as `tol`)
            kwargs["tol"] = _validate.real(kwargs.pop("newton_tol"), "newton_tol", minimum=0.0, strict_min=True,
                                           maximum=1.0)
        # method and rcond_min serve the linear solve of every Newton step
        result = periodic_nonlinear(system, nt, ns, nq=nq, method=method, rcond_min=rcond_min, **kwargs)
        check_resolution(system, result)  # (a NonlinearSystem has no data for the linear checks below)
        return result
    if kwargs:
        from .adaptive import SEARCH_OPTIONS

        search = sorted(set(kwargs) & set(SEARCH_OPTIONS))  # (as floquet says it)
        raise _validate.InputTypeError(f"{search} only go with `tol` (error control)." if search else
                                       f"unexpected keyword argument(s) {sorted(kwargs)} for a LinearSystem.")
    _check_system(system)
    system.check_periodic()
    result = periodic_linear(system, nt, ns, nq, method, rcond_min)
    check_resonance(system, result.nt, result.ns, result.nq, result.rcond)
    check_data_resolution(system, result.nt, result.ns)
    return result


def periodic_linear(system, nt, ns, nq, method, rcond_min):
    """:func:`periodic` of a LinearSystem on a fixed mesh, without the resonance check.

    ``system``, ``method`` and ``rcond_min`` validated by the caller (the counts are checked here).
    """
    nt, ns, nq = check_counts(nt, ns, nq)
    nd = system.nd
    route = _choose(method, nt * ns * nd)
    m = (ns - 1) * nd
    # held at once: T, g, Y and the nodal values (structured), or the element matrices B
    check_memory(nt, ns, nd, 4 * nd * nd + 2 * nd + m * (2 * nd + 2) if route == "structured" else (ns * nd) ** 2 + ns * nd)
    memory = physical_memory() if route == "dense" else None
    if memory is not None:
        N = nt * ns * nd
        require_memory(8 * N * N, f"the dense route's global matrix of {N} unknowns would", "nt",
                       largest=int(np.sqrt(memory / 8.0)) // (ns * nd), memory=memory,
                       hint="method='structured' (the default) needs memory linear in nt")
    product_Phi = None
    if route == "structured":  # chunked condensation: never all element matrices at once
        try:
            p, u, Phi, rcond = solve_transfer(_transfer_chunked(system, nt, ns, nq), rcond_min, system.period,
                                                      system.M)
        except _ShootingFailed as exc:
            route, product_Phi = "sparse", exc.Phi
    if route != "structured":
        em = element_matrices(system, nt, ns, nq)
        p, u, Phi, rcond, route = solve_matrices(em, system.M, route, rcond_min)
        if product_Phi is not None and np.isfinite(product_Phi).all():
            # the assembled route recovers Phi_h from (I - Phi_h)^-1, which loses its large entries
            # when a mode grows (q'' - 10 q' + q = 1: eig 1.9 and 2.3e14 against 1e27 and ~0)
            Phi = product_Phi
    # (the structured route's end states, hence u, passed the closure test's finiteness check)
    if not np.isfinite(p).all() or (route != "structured" and not np.isfinite(u).all()):
        # (K = 1e-10 with F = 1e300: the response 1e310 overflows; q0 came back inf, q_nodes NaN)
        raise NumericalError(
            "the periodic response is not finite: it (or an intermediate of the solve) overflows double "
            "precision (about 1e308); "
            "rescale the equations (units of q, F)."
        )
    return package(system, nt, ns, nq, p, u, Phi, rcond, route)



#: Closure mismatch |s_NT - s_0| (relative to the largest end state, both in the units of
#: :func:`_end_state_units`) above which the structured route re-solves the cyclic chain by sparse
#: LU instead of single shooting.  Measured: stable and mildly unstable systems close to
#: 1e-16 .. 3e-14 (Eq. 49, a 10-blade chain, 2-DOF systems growing 18x a period); one growing
#: 1.5e4x a period closed to 7e-12 .. 3e-11, and its shooting was 2e-12 .. 1e-11 off, the
#: chain LU 3e-13 .. 1e-12.  (At 1e-9, the value until 2026-12, such errors went through.)
CLOSURE_TOL = 1e-12

#: Spectral radius of one element's transfer map above which the structured route gives way
#: to the assembled one.  A map that multiplies one mode by g carries the others with an
#: absolute roundoff of eps g or more, which no solve of the chain recovers: 2-DOF systems with
#: g = 123, 2.4e3, 5.5e6, 9.6e8 per element came out 2.8e-12, 5e-13, 6e-9, 3e-6 off by the chain
#: LU (and 2.6e-3 by shooting, at g = 2.8e13), the assembled route 2e-14 .. 4e-13 off on the same
#: meshes.  Stable systems have g <= 1; only strongly unstable ones pay the assembled route.
ELEMENT_GROWTH = 100.0


def _affine_march(T, g, s0):
    """States s_0, s_1 = T_0 s_0 + g_0, ..., s_NT: shape (NT+1, 2ND)."""
    nt = T.shape[0]
    out = np.empty((nt + 1, T.shape[1]))
    out[0] = s0
    x = out[0]
    for e in range(nt):  # sequential by nature; 2ND x 2ND matvecs
        x = T[e] @ x + g[e]
        out[e + 1] = x
    return out


def _end_state_units(M, period):
    """Scales z = S s of the end state s = (q, q') that undo the units of the DOFs, shape (2ND,).

    sqrt|M_dd| for q_d (a change of units q = D p scales M_dd by 1 / D_d^2) and that times
    T / 2 pi for q'_d (both halves then in one unit, as in
    :func:`rotortfe.floquet.periodicity_rcond`).  None when M is None or all scales are equal:
    a uniform scale changes neither the relative tests nor the pivoting that use them.
    """
    if M is None:
        return None
    tau = 1.0 if period is None else period / (2 * np.pi)
    if M.shape == (1, 1):  # (Python floats: the paper's 1-DOF solves pay ~1 us, not ~8)
        d = math.sqrt(abs(float(M[0, 0]))) or 1.0
        return None if tau == 1.0 else np.array([d, d * tau])
    d = np.sqrt(np.abs(np.diag(M)))
    d = np.where(d > 0, d, 1.0)
    if tau == 1.0 and d.min() == d.max():
        return None
    return np.concatenate([d, d * tau])


def _chain_lu(T, g, scales=None):
    """The cyclic chain s_(e+1) = T_e s_e + g_e, s_NT = s_0, by sparse LU of its (2ND NT) matrix.

    Block rows e = 0..NT-1: -T_e s_e + s_(e+1) = g_e (s_NT = s_0: the corner block).
    Partial pivoting across elements keeps it accurate where single shooting
    loses digits (states growing by many orders within the period).  Solved for
    z = S s with ``scales`` S (:func:`_end_state_units`), so that pivoting does not depend on
    the units: a 2-DOF system in units 1e-6 and 1e6 came out 3.9e-11 off unscaled, 1.1e-12
    scaled (5e-13 in its own units).

    Returns the states (NT+1, 2ND) and (I - Phi_h)^-1 (2ND, 2ND), from the same LU with 2ND
    more right-hand sides (g = 0 but g_(NT-1) = e_k gives s_0 = (I - Phi_h)^-1 e_k), for the
    uniqueness test: Phi_h's own multipliers near 1 drown under a growing mode (a resonance
    behind a mode growing 1e29 a period read rcond 1.0), as in the assembled routes.  Raises
    :class:`_ShootingFailed` when the chain's matrix is exactly singular.
    """
    if scales is not None:
        z, inverse = _chain_lu(scales[None, :, None] * T / scales[None, None, :], scales[None, :] * g)
        return z / scales[None, :], inverse * (scales[None, :] / scales[:, None])  # S^-1 W' S
    nt, n, _ = T.shape
    e = np.arange(nt)
    r = np.arange(n)
    rows_t = np.broadcast_to(e[:, None, None] * n + r[None, :, None], (nt, n, n))
    cols_t = np.broadcast_to(e[:, None, None] * n + r[None, None, :], (nt, n, n))
    rows_i = e[:, None] * n + r[None, :]
    cols_i = ((e[:, None] + 1) % nt) * n + r[None, :]
    rows = np.concatenate([rows_t.reshape(-1), rows_i.reshape(-1)])
    cols = np.concatenate([cols_t.reshape(-1), cols_i.reshape(-1)])
    vals = np.concatenate([-T.reshape(-1), np.ones(nt * n)])
    A = sp.csc_matrix((vals, (rows, cols)), shape=(nt * n, nt * n))
    rhs = np.zeros((nt * n, n + 1))
    rhs[:, 0] = g.reshape(-1)
    rhs[(nt - 1) * n :, 1:] = np.eye(n)
    try:
        x = spla.splu(A).solve(rhs)
    except RuntimeError:  # "Factor is exactly singular": the assembled route decides
        raise _ShootingFailed() from None
    z = x[:, 0].reshape(nt, n)
    return np.concatenate([z, z[:1]]), x[:n, 1:]


class _ShootingFailed(Exception):
    """Single shooting cannot decide the structured route; periodic() re-solves it assembled.

    ``Phi``: the product of the element maps (accurate entry by entry, also where its small
    multipliers are lost), which the result keeps as its transition matrix when finite.
    """

    def __init__(self, Phi=None):
        super().__init__()
        self.Phi = Phi


def _I_minus_2x2(Phi):
    """Entries a, b, c, d of D = I - Phi for one DOF, and det D, as Python floats.

    On Python floats the closed forms below cost ~2 us against ~30 us for
    numpy's eye, subtraction and LAPACK call on this machine.
    """
    (p00, p01), (p10, p11) = Phi.tolist()
    a, b, c, d = 1.0 - p00, -p01, -p10, 1.0 - p11
    det = a * d - b * c
    if math.isnan(det) and all(map(math.isfinite, (a, b, c, d))):
        # a d and b c overflowed (entries ~1e287 of a strongly growing mode: inf - inf); on the
        # entries scaled by 2^-e the determinant is finite, and scaled back it is +-inf or finite
        e, (a2, b2, c2, d2) = pow2_scaled(a, b, c, d)
        det = times_pow2(times_pow2(a2 * d2 - b2 * c2, e), e)
    return a, b, c, d, det


def _solve_I_minus_2x2(Phi, x):
    """(I - Phi)^-1 x for one DOF by Cramer's rule (None when det(I - Phi) is 0 or not finite).

    Cramer's rule is forward stable for 2 x 2 systems (Higham, Accuracy and
    Stability of Numerical Algorithms, 2nd ed., sec. 1.10.1).  A non-finite Phi (an
    overflowed product) or solution is None as well: the caller then solves assembled.
    """
    a, b, c, d, det = _I_minus_2x2(Phi)
    if det == 0.0 or not math.isfinite(det):
        return None
    x0, x1 = x.tolist()
    s0, s1 = (d * x0 - b * x1) / det, (a * x1 - c * x0) / det
    if not (math.isfinite(s0) and math.isfinite(s1)):
        return None
    return np.array([s0, s1])


def _det_I_minus(Phi):
    """det(I - Phi) (closed form for one DOF)."""
    if Phi.shape == (2, 2):
        return _I_minus_2x2(Phi)[4]
    return float(np.linalg.det(np.eye(Phi.shape[0]) - Phi))


def _check_element_growth(T, scales, Phi):
    """Raise :class:`_ShootingFailed` (with ``Phi``) when an element map has a multiplier above ``ELEMENT_GROWTH``.

    The spectral radius is at most the scaled infinity norm ||S T_e S^-1||, itself at most 2ND
    times the largest scaled entry: one cheap pass over the maps decides nearly always.  Only the
    elements above the gate by the norm have their eigenvalues computed (a stiff oscillator's map
    has a large norm and multipliers of modulus 1).
    """
    absT = np.abs(T) if scales is None else np.abs(T) * (scales[:, None] / scales[None, :])
    if not absT.max() * T.shape[1] > ELEMENT_GROWTH:  # (also for NaN: a non-finite map is decided later)
        return
    flagged = T[absT.sum(axis=2).max(axis=1) > ELEMENT_GROWTH]
    if len(flagged) and (not np.isfinite(flagged).all()
                         or np.abs(np.linalg.eigvals(flagged)).max() > ELEMENT_GROWTH):
        raise _ShootingFailed(Phi)


def solve_transfer(tr, rcond_min, period=None, M=None):
    """The structured route: the cyclic chain of the 2ND end states from the element maps.

    Single shooting first: Phi_h = T_(NT-1) ... T_0 and the affine part
    sum_e T_(NT-1)...T_(e+1) g_e from one pairwise product of the augmented
    (2ND+1)-square maps, (I - Phi_h) s_0 = that sum, then march the states from
    s_0.  That is O(NT (2ND)^3) on top of the condensation and the fastest
    measured at every size (module docstring), and exact for stable and mildly
    unstable systems.  Its weakness is growth: when homogeneous solutions grow
    by many orders within the period, the re-marched states lose digits and the
    chain no longer closes.  The closure mismatch |s_NT - s_0| is therefore
    checked, and above ``CLOSURE_TOL`` (relative) the chain of 2ND NT end
    states is re-solved as one block-cyclic sparse system (:func:`_chain_lu`,
    LU with pivoting across elements), which does not march.  Neither can
    recover what an element's map itself lost: when one element multiplies a mode
    by more than ``ELEMENT_GROWTH``, the assembled route solves instead
    (:class:`_ShootingFailed`).

    Returns (p, u, Phi, rcond) as :func:`solve_matrices` (without the route); ``period`` scales q' in the
    uniqueness test (:func:`rotortfe.floquet.periodicity_rcond`) and, with ``M`` (ND, ND),
    the state in the closure and growth tests and in the chain LU (:func:`_end_state_units`).
    """
    T, g = tr.T, tr.g
    nt, n, _ = T.shape
    nd = n // 2
    scales = _end_state_units(M, period)
    Phi, x = affine_product(T, g)  # (an overflowed Phi_h is handled below)
    _check_element_growth(T, scales, Phi)
    if n == 2:
        s = _solve_I_minus_2x2(Phi, x)
    else:
        try:
            s = np.linalg.solve(np.eye(n) - Phi, x)
        except np.linalg.LinAlgError:
            s = None
    # I - Phi_h exactly singular in floating point (a true resonance, or modes growing so much that
    # Phi_h's product lost its small multipliers), or Phi_h overflowed (q'' = 3e4 q on 128 elements,
    # Phi_h ~ e^1088): no shooting; the chain LU decides, with its rcond from (I - Phi_h)^-1.  (The
    # assembled route decided before: for a DOF with damping 1e-6 next to one with K = -49 on (64, 12)
    # it was 8.6e-7 off, its absolute displacements' roundoff; the chain LU 2.6e-9.)
    shot = s is not None and (n == 2 or np.isfinite(Phi).all())  # (the 2x2 solve checks its own)
    if shot:
        starts = _affine_march(T, g, s)
        z = starts if scales is None else starts * scales
        scale = np.abs(z).max()  # (methods, not np.max: ~1 us less dispatch each at small sizes)
        shot = np.isfinite(scale) and np.abs(z[-1] - z[0]).max() <= CLOSURE_TOL * max(scale, 1e-300)
    if shot:
        rcond = _uniqueness(Phi, rcond_min, period=period)
    else:
        if nt == 1:
            # one element's map T holds the growing mode only (q'' - 6 q' + q = cos psi + 0.5 on
            # (1, 30): |T| ~ 1e16 buries the other mode, q0 = 0.617 where it is 0.5), and the
            # chain of one end state is that same system: the assembled route solves all nodes
            raise _ShootingFailed(Phi)
        try:
            starts, inverse = _chain_lu(T, g, scales)
        except _ShootingFailed:  # (exactly singular: the assembled route raises NoUniquePeriodicSolution)
            raise _ShootingFailed(Phi) from None
        # (not from Phi_h: the chain did not close, so Phi_h's small multipliers are not to be trusted)
        rcond = _uniqueness(Phi, rcond_min, inverse=inverse, period=period)
    ns1 = tr.Y.shape[1] // nd
    with np.errstate(over="ignore", invalid="ignore"):  # (an overflowed response: periodic() raises NumericalError)
        p = (tr.Y[:, :, :n] @ starts[:-1, :, None])[:, :, 0] + tr.Y[:, :, n]
    p = p.reshape(nt, ns1, nd)
    u = starts[:, nd:].copy()
    u[-1] = u[0]  # the chain closes; use the solved value at both ends
    return p, u, Phi, rcond


def solve_matrices(em, M, route, rcond_min):
    """Solve the global periodic system given element matrices (routes of the module docstring).

    Returns nodal displacements p (NT, NS-1, ND) of nodes 1..NS-1 of every element,
    end velocities u (NT+1, ND) at psi = 0, h, ..., T, the discrete transition
    matrix Phi_h (2ND, 2ND), rcond of I - Phi_h and the route that solved it ('sparse'
    when the structured one gave way, :class:`_ShootingFailed`).
    """
    nt, ns, nd = em.nt, em.ns, em.nd
    N = nt * ns * nd
    period = em.h * nt
    if route == "structured":
        try:
            return (*solve_transfer(transfer_from_matrices(em, M), rcond_min, period, M), route)
        except _ShootingFailed:
            route = "sparse"  # and solved assembled below
    rows, cols, vals, b = _coo(em, M)
    w = _dof_scales(M)
    if w is not None:
        # DOFs in units that differ: solve W A W (W^-1 x) = W b, W the DOF scales (as the
        # condensation does); unscaled, a 2-DOF system in units 1e-6 and 1e6 came out 7e-4 off
        # by the sparse route (the structured route's fallback), 5e-14 by the structured one
        w = np.tile(w, nt * ns)  # every unknown and equation of DOF d (the index mod ND) gets w_d
        vals = vals * w[rows] * w[cols]
    if route == "dense":
        A = np.zeros((N, N))
        np.add.at(A, (rows, cols), vals)
        try:
            with warnings.catch_warnings():  # a zero pivot is handled below: no warning on top of the error
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                lu = sla.lu_factor(A, check_finite=False)
        except (np.linalg.LinAlgError, ValueError):
            lu = None
        if lu is not None and np.any(np.diag(lu[0]) == 0):
            lu = None
        solve = None if lu is None else (lambda rhs: sla.lu_solve(lu, rhs, check_finite=False))
    else:
        A = sp.csc_matrix((vals, (rows, cols)), shape=(N, N))
        try:
            lu = spla.splu(A)
            solve = lu.solve
        except RuntimeError:  # "Factor is exactly singular"
            solve = None
    if solve is None:
        _no_unique_solution(0.0, rcond_min)  # exactly singular, whatever the threshold
    if w is not None:
        solve_scaled = solve

        def solve(rhs):  # A^-1 = W (W A W)^-1 W
            ws = w if rhs.ndim == 1 else w[:, None]
            return ws * solve_scaled(ws * rhs)

    inv = _schur_periodicity(solve, em, M, N)
    try:
        I_minus_Phi = np.linalg.inv(inv)
    except np.linalg.LinAlgError:
        I_minus_Phi = np.zeros_like(inv)
    Phi = np.eye(2 * nd) - I_minus_Phi
    rcond = _uniqueness(Phi, rcond_min, inverse=inv, period=period)
    xsol = solve(b).reshape(nt, ns, nd)
    p = xsol[:, : ns - 1]
    u = np.concatenate([xsol[-1:, ns - 1], xsol[:, ns - 1]])
    return p, u, Phi, rcond, route


@lru_cache(maxsize=64)
def _mesh_times(period, nt, ns):
    """psi of the nodes (NT*(NS-1),) and of the element ends (NT+1,) of a mesh, read-only (cached).

    Every result gets views of them (a view of a read-only array cannot be made writable): the
    paper's small solves repeat the same mesh, and these were ~4 us of each.
    """
    h = period / nt
    psi_nodes = (h * (np.arange(nt)[:, None] + node_fractions(ns)[None, :])).reshape(-1)
    psi_ends = h * np.arange(nt + 1)
    for a in (psi_nodes, psi_ends):
        a.setflags(write=False)
    return psi_nodes, psi_ends


def package(system, nt, ns, nq, p, u, Phi, rcond, route, cls=PeriodicResult, **extra):
    """Build the result from nodal values p (NT, NS-1, ND) and end velocities u (NT+1, ND)."""
    nd = system.nd
    element_nodes = np.empty((nt, ns, nd))  # node 0 of element e is node NS-1 of element e-1
    element_nodes[:, 1:] = p
    element_nodes[1:, 0] = p[:-1, -1]
    element_nodes[0, 0] = p[-1, -1]
    q0, qdot0, qdot_ends = element_nodes[0, 0].copy(), u[-1].copy(), np.array(u)
    for a in (element_nodes, q0, qdot0, qdot_ends):
        # the result's own arrays, locked in place: ReadOnlyArrays then has no view to make of them.
        # (With the two concatenations that built element_nodes, packaging took 0.135 M of the
        # 0.92 M instructions of periodic() on Eq. 49 at (1, 24); now 0.108 M, callgrind.)
        a.setflags(write=False)
    psi_nodes, psi_ends = (a.view() for a in _mesh_times(system.period, nt, ns))
    return cls(
        q0=q0,
        qdot0=qdot0,
        psi_nodes=psi_nodes,
        q_nodes=element_nodes[:, :-1].reshape(-1, nd),
        psi_ends=psi_ends,
        qdot_ends=qdot_ends,
        transition_matrix=Phi,
        rcond=float(rcond),
        det_I_minus_Phi=_det_I_minus(Phi),
        nt=nt,
        ns=ns,
        nq=nq,
        method=route,
        period=system.period,
        element_nodes=element_nodes,
        **extra,
    )
