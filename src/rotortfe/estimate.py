"""A posteriori error estimate of a discrete periodic response by hierarchical bubbles.

The discrete displacement q_h is, in every element, a polynomial of degree
NS-1.  Its error e = q - q_h satisfies, for every test function v that vanishes
at both ends of the element (so that the end momenta of Eq. 14 drop out),

    B(e, v) = R(v) = -int v^T F dpsi - B(q_h, v),                       (Eqs. 13, 14)

with B the bilinear form of Eq. (13).  Restricting e and v to the next
``extra`` hierarchical bubbles phi_m = P_m - P_(m-2), m = NS, ..., NS+extra-1
(P_m Legendre polynomials in the reference coordinate, phi_m(+-1) = 0), gives
one small dense system per element,

    sum_(m, b) B(phi_m e_b, phi_n e_a) c_(m, b) = R(phi_n e_a),

of size extra*ND: NT independent solves, batched.  The correction
e_b = sum c_(m, b) phi_m e_b is the part of the error that the next degrees
would remove; its values at the element nodes estimate the nodal error of q_h.
Nothing global is solved again, so the estimate costs O(NT (NS + extra) ND^2)
for the residual and O(NT (extra ND)^3) for the local systems, against the
O(NT (NS ND)^3) of the condensation it checks.

Measured (``rotortfe.adaptive``): on random 1-3 DOF systems, Eq. (49) and
blade_chain, for true errors between 1e-11 and 1e-3, with extra = 2 the
true error max_nodes |q_h - q| / max|q| is 0.83 to 2.7 times the estimate
``max_nodes |e_b| / max|q_h|`` in 98 % of the cases with NT = 1 and 0.91 to 1.4
times with NT = 2 (worst 4.8 and 3.0, coarse meshes).  One bubble (extra = 1)
spreads twice as wide; three or four change little.  It is an estimate, not a bound: like every
residual estimate it assumes the next degrees carry the error, which fails for
coefficients with a kink inside an element (see :mod:`rotortfe.adaptive`).
"""

import contextlib
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as npleg

from . import _validate
from ._blas import limit_blas
from .basis import gauss_points, shape_functions
from .basis import nodes as basis_nodes
from .basis import element_basis
from .element import check_counts, check_memory, coefficients_at, element_blocks, pattern_blocks, system_period
from .errors import AccuracyWarning
from .floquet import ROUNDOFF, ROUNDOFF_ABSOLUTE, FloquetResult, exponent_roundoff, floquet_decomposition
from .marching import _banded_pattern, _condense, _condense_banded, product
from .systems import inverse_mass

__all__ = ["ROUNDOFF", "ROUNDOFF_ABSOLUTE", "TransitionCorrection", "bubble_correction", "exponent_errors", "exponent_roundoff",
           "resonance_amplification", "transition_correction"]


@lru_cache(maxsize=64)
def _bubbles(ns, extra, nq):
    """phi_m = P_m - P_(m-2), m = ns..ns+extra-1, and d/dtau: at nq Gauss points and at the ns nodes.

    Returns (tau, w, phi, dphi, phi_nodes, H, dH): Gauss points and weights (nq,),
    bubbles and their tau-derivatives there (nq, extra), bubbles at the element
    nodes (ns, extra), and the element shape functions at the Gauss points (nq, ns).
    """
    tau, w = gauss_points(nq)
    top = ns + extra - 1
    eye = np.eye(top + 1)
    m = np.arange(ns, ns + extra)
    coef = eye[m] - eye[m - 2]  # (extra, top+1): Legendre series of each bubble
    phi = npleg.legval(tau, coef.T).T  # (nq, extra)
    dcoef = np.stack([npleg.legder(c) for c in coef], axis=0)
    dphi = npleg.legval(tau, dcoef.T).T
    phi_nodes = npleg.legval(basis_nodes(ns), coef.T).T
    H, dH = shape_functions(tau, ns)
    out = (tau, w, phi, dphi, phi_nodes, H, dH)
    for a in out:
        a.setflags(write=False)
    return out


class _Bubbles:
    """The bubble problem of every element: quadrature, C and K at its points, and the matrix A.

    A[e, (n, a), (m, b)] = B(phi_m e_b, phi_n e_a) on element e (Eq. 13), shape (NT, k, k) with
    k = extra * ND; ``residual`` and ``adjoint_residual`` give the right-hand sides.
    """

    def __init__(self, system, nt, ns, extra):
        nd = system.nd
        self.nq = nq = ns + extra + 1  # exact for the polynomial part of every integrand
        tau, self.w, self.phi, self.dphi, self.phi_nodes, self.H, self.dH = _bubbles(ns, extra, nq)
        w, phi, dphi = self.w, self.phi, self.dphi
        h = system.period / nt
        self.jac = jac = 0.5 * h  # dpsi = jac dtau
        self.psi = (h * np.arange(nt)[:, None] + jac * (tau[None, :] + 1.0)).reshape(-1)
        self.C = system.damping(self.psi).reshape(nt, nq, nd, nd)
        self.K = system.stiffness(self.psi).reshape(nt, nq, nd, nd)
        self.M = system.M
        self.wphi = jac * w[:, None] * phi  # (nq, extra): weights of the integrals against phi_n
        self.wdphi = w[:, None] * dphi  # (the 1/jac of d/dpsi cancels the jac of dpsi)
        # two-operand contractions and batched matmuls only: a three-operand einsum runs one naive
        # loop over all indices (ND = 50: 56 ms for the product sum of Phi - Phi_h alone)
        wpd = self.wphi[:, :, None] * (dphi / jac)[:, None, :]  # (nq, n, m)
        wpp = self.wphi[:, :, None] * phi[:, None, :]
        wdd = self.wdphi[:, :, None] * (dphi / jac)[:, None, :]
        A = -np.einsum("gnm,egab->enamb", wpd, self.C) - np.einsum("gnm,egab->enamb", wpp, self.K)
        A += np.einsum("nm,ab->namb", wdd.sum(axis=0), self.M)[None]
        self.k = extra * nd
        self.A = A.reshape(nt, self.k, self.k)
        self.shape = (nt, extra, nd)

    def end_velocity(self, c):
        """M^-1 B(e, G_(NS-1)) for the bubble correction e of coefficients c (NT, extra, ND): (NT, ND).

        The end momentum comes from the equation of the end test function G_(NS-1) (Eq. 33);
        adding e to the discrete solution changes it by B(e, G_(NS-1)), the end velocity by
        M^-1 times that (Eq. 34).
        """
        e = self.phi @ c  # (NT, nq, ND); matmuls, not einsum: ND = 100 took 17 ms with einsum
        de = (self.dphi @ c) / self.jac
        load = (self.C @ de[..., None])[..., 0] + (self.K @ e[..., None])[..., 0]
        dP = (self.w * self.dH[:, -1]) @ (de @ self.M.T) - self.jac * ((self.w * self.H[:, -1]) @ load)
        return np.linalg.solve(self.M, dP.T).T

    def _values(self, element_nodes):
        """q and dq/dpsi at the Gauss points, (NT, nq, ND, ncol), from nodal values (NT, NS, ND, ncol)."""
        return (np.einsum("gj,ejdc->egdc", self.H, element_nodes),
                np.einsum("gj,ejdc->egdc", self.dH, element_nodes) / self.jac)

    def residual(self, element_nodes, forcing=None):
        """R(phi_n e_a) = -int phi_n F_a - B(q_h, phi_n e_a) per column: (NT, k, ncol)."""
        q, dq = self._values(element_nodes)
        load = self.C @ dq + self.K @ q  # (NT, nq, ND, ncol)
        if forcing is not None:
            load -= forcing[..., None]
        R = np.einsum("gn,egac->enac", self.wphi, load) - np.einsum("gn,egac->enac", self.wdphi, self.M @ dq)
        return R.reshape(R.shape[0], self.k, -1)

    def adjoint_residual(self, element_nodes):
        """R*(phi_m e_b) = -B(phi_m e_b, z_h) of discrete adjoints z_h per column: (NT, k, ncol)."""
        z, dz = self._values(element_nodes)
        CT, KT = np.swapaxes(self.C, -1, -2), np.swapaxes(self.K, -1, -2)
        R = np.einsum("gm,egbc->embc", self.wdphi, CT @ z - self.M.T @ dz) + np.einsum("gm,egbc->embc", self.wphi, KT @ z)
        return R.reshape(R.shape[0], self.k, -1)


def bubble_correction(system, element_nodes, *, extra=2, forcing=True, end_velocities=False):
    """Hierarchical-bubble estimate of the error of a discrete solution, element by element.

    Parameters
    ----------
    system : LinearSystem
        The system the discrete solution belongs to (period T, NT uniform elements).
    element_nodes : ndarray, shape (NT, NS, ND)
        Nodal displacements of the discrete solution per element (node 0 = element start),
        e.g. ``PeriodicResult.element_nodes``.
    extra : int
        Number of bubbles (degrees NS .. NS+extra-1) per element; 2 by default.
    forcing : bool
        Include F(psi) in the residual (False for homogeneous solutions).
    end_velocities : bool
        Also return the change of every element's end velocity that the correction
        implies through the end momentum (Eq. 33 with the bubbles added, Eq. 34):
        M^-1 B(e_b, G_(NS-1)).

    Returns
    -------
    coefficients : ndarray, shape (NT, extra, ND)
        Bubble coefficients c_(m, d) of the correction per element.
    at_nodes : ndarray, shape (NT, NS, ND)
        The correction at the element nodes (zero at both ends), in the units of q.
    end_velocity : ndarray, shape (NT, ND)
        Only with ``end_velocities``: the change of q' at each element's end, in the units of q'.
    """
    period = system_period(system)  # InputTypeError unless a LinearSystem
    del period
    nd = system.nd
    element_nodes = _validate.array(element_nodes, "element_nodes", shape=(None, None, nd))
    nt, ns, _ = element_nodes.shape
    _validate.count(nt, "element_nodes.shape[0] (NT)", minimum=1)
    _validate.count(ns, "element_nodes.shape[1] (NS)", minimum=2)
    extra = _validate.count(extra, "extra", minimum=1, maximum=8)
    bub = _Bubbles(system, nt, ns, extra)
    F = system.forcing(bub.psi).reshape(nt, bub.nq, nd) if forcing and system.has_forcing else None
    R = bub.residual(element_nodes[..., None], F)
    c = np.linalg.solve(bub.A, R).reshape(bub.shape)
    at_nodes = np.einsum("jm,emd->ejd", bub.phi_nodes, c)
    if not end_velocities:
        return c, at_nodes
    return c, at_nodes, bub.end_velocity(c)


@dataclass(frozen=True)
class TransitionCorrection:
    """The transition matrix of :func:`rotortfe.floquet` with a dual-weighted estimate of its error.

    Attributes
    ----------
    transition_matrix : ndarray, shape (2ND, 2ND)
        Phi_h, the product of the element transfer matrices (identical to :func:`rotortfe.floquet`).
    correction : ndarray, shape (2ND, 2ND)
        Estimate of Phi - Phi_h (exact minus discrete), first order in the element errors.
        An estimate, not a corrector: adding it removed 33 % to 95 % of ||Phi - Phi_h||
        (Eq. 49 and blade_chain(2), errors 1e-11 to 5e-4).
    transfer : ndarray, shape (NT, 2ND, 2ND)
        The element transfer matrices T_e.
    element_corrections : ndarray, shape (NT, 2ND, 2ND)
        Estimates of T_e(exact) - T_e for an exact start state.
    nt : int
        Time elements per period.
    ns : int
        Shape functions (nodes) per element.
    nq : int
        Gauss points per element.
    """

    transition_matrix: np.ndarray
    correction: np.ndarray
    transfer: np.ndarray
    element_corrections: np.ndarray
    nt: int
    ns: int
    nq: int


#: Element size NS*ND up to which :func:`transition_correction` runs BLAS on one thread.
SMALL_ELEMENT = 256


def _one_blas_thread(size):
    """One BLAS thread for small elements (else no change).

    numpy and scipy ship separate OpenBLAS builds; alternating small calls into
    the two (matmul, then scipy's batched lu_solve) with both pools at 2 threads
    made transition_correction 13x slower on this 2-core machine (7.8 against
    0.6 ms for blade_chain(5), (NT, NS) = (1, 24)).
    """
    if size > SMALL_ELEMENT:
        return contextlib.nullcontext()
    return limit_blas(1)


def transition_correction(system, nt, ns, nq=None, *, extra=2, banded=None):
    """Phi_h of (NT, NS) and a dual-weighted residual estimate of its error (no extra global solve).

    The end-state error of one element, started from an exact state s, in the
    direction w (a row vector on (q, q')) is the residual of the discrete solution
    applied to the part of the local adjoint z that the element cannot represent:
    w^T (T_e - T_e,h) s = R(z - z_h).  Both factors come from bubbles
    (module docstring): the primal residual R(phi_n e_a) of the 2ND local solutions,
    and the bubble correction zeta of the *discrete* adjoints z_h, which solve
    S^T z = b with the interior matrix S of the condensation (Eq. 32) -- the LU
    factors of the trial are reused (dense getrf, or banded gbtrf when the DOF
    coupling is narrow, as in :func:`rotortfe.marching.transfer_chunked`), so the
    adjoint is two triangular solves per element, not a second factorization.  Then

        T_e - T_e,h ~ Z_e^T Rb_e,   Phi - Phi_h ~ sum_e (T_(NT-1) ... T_(e+1)) (T_e - T_e,h) (T_(e-1) ... T_0).

    Parameters
    ----------
    system : LinearSystem
    nt, ns : int
        Elements and nodes per element (NS >= 2).
    nq : int, optional
        Gauss points of the element matrices (default NS).
    extra : int
        Bubbles per element (default 2).
    banded : bool or None
        Banded condensation: None when it pays (:func:`rotortfe.marching.banded_pays`),
        True always, False never (the same numbers to roundoff).

    Returns
    -------
    TransitionCorrection
    """
    system_period(system)
    nt, ns, nq = check_counts(nt, ns, nq)
    check_memory(nt, ns, system.nd, (2 * system.nd) ** 2)  # the transfer matrices T_e
    extra = _validate.count(extra, "extra", minimum=1, maximum=8)
    if banded is not None and not isinstance(banded, (bool, np.bool_)):
        raise _validate.InputTypeError(f"`banded` must be None, True or False, got {banded!r}.")
    with _one_blas_thread(ns * system.nd):
        return _transition_correction(system, nt, ns, nq, extra, banded)


def _local_solutions(system, nt, ns, nq, banded):
    """T (NT, 2ND, 2ND), the nodal displacements of the 2ND local homogeneous solutions
    (NT, NS, ND, 2ND) and the discrete adjoints for unit weights w = e_j (NT, NS, ND, 2ND).

    The adjoint of weight w = (w_q, w_v) has z(end) = -beta, beta = M^-T w_v, and its
    other nodal values solve S^T z = alpha e_end - B_end^T z(end), alpha = w_q: with the
    LU factors of the condensation itself.
    """
    nd = system.nd
    n2 = 2 * nd
    m = (ns - 1) * nd
    M = system.M
    minv = inverse_mass(M)
    alpha = np.eye(n2)[:nd]  # w_q
    beta = minv.T @ np.eye(n2)[nd:]  # M^-T w_v
    eb = element_basis(ns, nq)
    h = system.period / nt
    C, K, f = coefficients_at(system, eb, h, np.arange(nt), forcing=False)
    pattern = _banded_pattern(system, eb, C, K, banded)
    unit = np.broadcast_to(np.eye(n2)[:nd], (nt, 1, nd, n2))
    if pattern is not None:
        V, *sums = pattern_blocks(eb, h, M, C, K, *pattern, sums=True)
        T, _, Y, band = _condense_banded(V, f, M, minv, *pattern, nodal=True, factors=True, sums=sums)
        # A = [[S, 0], [B_end, -I]] (unknowns p_1..p_(NS-1), P_end): A^T (z, y) = (alpha e_end, beta)
        # gives y = -beta = z(end) and S^T z = alpha e_end - B_end^T z(end)
        c = np.zeros((nt, nd, ns, n2))
        c[:, :, ns - 2, :] = alpha
        c[:, :, ns - 1, :] = beta
        z_nodes = band.solve_transposed(c).transpose(0, 2, 1, 3)  # (NT, NS, ND, 2ND)
    else:
        B, *sums = element_blocks(eb, h, M, C, K, sums=True)
        T, _, Y, lu = _condense(B, f, M, minv, factors=True, sums=sums)
        b = np.swapaxes(B[:, m:, nd:], 1, 2) @ beta  # -B_end^T z(end), z(end) = -beta
        b[:, m - nd :] += alpha
        Z = lu.solve_transposed(b)  # (NT, m, 2ND)
        z_nodes = np.concatenate([Z.reshape(nt, ns - 1, nd, n2), np.broadcast_to(-beta, (nt, 1, nd, n2))], axis=1)
    q_nodes = np.concatenate([unit, Y[:, :, :n2].reshape(nt, ns - 1, nd, n2)], axis=1)
    return T, q_nodes, z_nodes


def _transition_correction(system, nt, ns, nq, extra, banded):
    n2 = 2 * system.nd
    T, q_nodes, z_nodes = _local_solutions(system, nt, ns, nq, banded)
    bub = _Bubbles(system, nt, ns, extra)
    Rb = bub.residual(q_nodes)  # (NT, k, 2ND) per unit start state
    zeta = np.linalg.solve(np.swapaxes(bub.A, 1, 2), bub.adjoint_residual(z_nodes))  # (NT, k, 2ND) per unit w
    dT = np.swapaxes(zeta, 1, 2) @ Rb
    # prefix products Phi(psi_e, 0) and suffix products Phi(T, psi_(e+1)): sequential by nature
    prefix = np.empty((nt, n2, n2))
    suffix = np.empty((nt, n2, n2))
    p = np.eye(n2)
    for e in range(nt):
        prefix[e] = p
        p = T[e] @ p
    p = np.eye(n2)
    for e in range(nt - 1, -1, -1):
        suffix[e] = p
        p = p @ T[e]
    Phi = product(T)
    dPhi = np.sum(suffix @ dT @ prefix, axis=0)
    return TransitionCorrection(Phi, dPhi, T, dT, nt, ns, nq)


def exponent_errors(floquet_result, correction, *, roundoff=True):
    """Estimated |eta_h - eta| of every exponent of a FloquetResult from a TransitionCorrection.

    First-order perturbation of the multipliers, d Lambda_k = (V^-1 dPhi V)_kk, and
    the distance to the nearest exponent of Phi_h + dPhi (which also covers
    clustered multipliers); the larger of the two, and (``roundoff=True``) at
    least the roundoff floor of :func:`exponent_roundoff`, in 1/rad.

    Returns
    -------
    ndarray, shape (2ND,)
        In the order of ``floquet_result.exponents``.
    """
    lam = floquet_result.multipliers.astype(complex)
    V = floquet_result.eigenvectors
    T = floquet_result.period
    dPhi = correction.correction
    with np.errstate(all="ignore"):
        first = np.abs(np.diag(np.linalg.solve(V, dPhi @ V)) / lam) / T
        shifted = np.linalg.eigvals(floquet_result.transition_matrix + dPhi).astype(complex)
        dist = np.abs(np.log(shifted[None, :] / lam[:, None])).min(axis=1) / T
    est = np.maximum(np.nan_to_num(first, nan=np.inf), dist)
    return np.maximum(est, exponent_roundoff(floquet_result)) if roundoff else est


def resonance_amplification(system, nt, ns, nq=None, near=None, rcond=None):
    """Estimated relative error of a periodic response from the multipliers' distance to 1.

    The periodic state solves (I - Phi_h) s_0 = x mode by mode, (1 - Lambda_k) s_k = x_k
    (:func:`rotortfe.floquet.periodicity_rcond`), so an error d Lambda_k of a multiplier
    moves s_k by the relative amount |d Lambda_k| / |1 - Lambda_k|.  Near resonance this
    is the non-local part of the error that no local estimate sees.  d Lambda_k =
    |Lambda_k| T d eta_k from the dual-weighted exponent errors of :func:`exponent_errors`:
    one :func:`transition_correction`, about the cost of a second condensation (1 ms for
    Eq. 49 at (1, 14)).

    With ``near``, only the multipliers near 1, |1 - Lambda_k| / max(1, |Lambda_k|) < ``near``
    (:func:`rotortfe.periodic.check_resonance` asks only when rcond(I - Phi_h) is below that):
    the others are amplified by less than 1 / near, as in any well-posed system, and counting
    them let a far mode's ill-conditioned multiplier (a defective pair growing 535x a period)
    stand for a "roundoff floor" of 2.6e-6 of a response that is right to 1e-11.  When none is
    near 1 although the solve's ``rcond`` (from (I - Phi_h)^-1) says one is, the transition
    matrix carries it only in its roundoff (a mode growing by many orders over the period):
    both values are then inf.  Without ``near`` all multipliers count (a coarse pilot mesh,
    whose multipliers may be too far off to show a resonance).

    Returns
    -------
    (discretization, roundoff) : float, float
        max_k |d Lambda_k| / |1 - Lambda_k| with d Lambda_k from the discretization
        estimate, and the same with the roundoff floor of :func:`exponent_roundoff`.
        The first is about 1 or more when the mesh cannot tell whether a multiplier is 1
        (the system may be at resonance); the second bounds what any mesh can reach
        (measured on oscillators with damping 1e-9 to 1e-2 at resonance: the true error
        of the converged response 2 to 20 times below it).
    """
    tc = transition_correction(system, nt, ns, nq)
    with warnings.catch_warnings():  # multipliers at roundoff level are far from 1: not the ones that matter
        warnings.simplefilter("ignore", AccuracyWarning)
        lam, eta, vec = floquet_decomposition(tc.transition_matrix, system.period)
    fr = FloquetResult(tc.transition_matrix, lam, eta, vec, system.period, tc.nt, tc.ns, tc.nq)
    scale = np.abs(lam) * system.period
    with np.errstate(divide="ignore", invalid="ignore"):
        distance = np.abs(1.0 - lam)
        mask = np.ones(lam.shape, bool) if near is None else distance / np.maximum(1.0, np.abs(lam)) < near
        if not mask.any():
            return (np.inf, np.inf) if rcond is not None and rcond < near else (0.0, 0.0)
        # the roundoff part without eps ||Phi|| (exponent_roundoff's absolute part): that is the accuracy
        # of Phi's eigenvalues, which the periodic solve does not take (it solves the chain of the maps,
        # whose single shooting is checked by the chain's closure).  With a mode growing 8e15 a period it
        # claimed a floor of 48 - 400 for responses right to 3e-13 .. 2e-11; where ||Phi|| ~ 1 it is
        # 500x below the relative part and changes nothing
        parts = (scale * exponent_errors(fr, tc, roundoff=False) / distance,
                 scale * exponent_roundoff(fr, absolute=False) / distance)
    return tuple(float(np.max(np.nan_to_num(x[mask], nan=np.inf))) for x in parts)
