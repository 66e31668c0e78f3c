"""Floquet stability of linear periodic systems (the paper's stability analysis, Ref. 7).

The transition matrix over one period, Phi_h(T, 0), is the ordered product of
the element transfer maps of the homogeneous system (each element is a linear
map of its start state (q, q'), :mod:`rotortfe.marching`), computed from one
batched condensation and a pairwise product.  Its eigenvalues are the Floquet
multipliers Lambda_k; the characteristic exponents are eta_k = ln(Lambda_k) / T
with the principal logarithm.  Re eta_k is the paper's lambda_k (instability
when Re eta_k > 0).  Im eta_k is defined only modulo 2 pi / T (modulo 1 for
T = 2 pi, i.e. the frequency in the rotating frame is ambiguous by integer
multiples of the rotor speed): use the eigenvectors to tell modes apart.
"""

import cmath
import math
import warnings
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from . import _validate
from ._results import ReadOnlyArrays
from .element import check_counts, check_memory
from .errors import AccuracyWarning, ConvergenceError, InputError, NumericalError
from .marching import _transfer_chunked, product
from .systems import LinearSystem, inverse_mass, system_memo

__all__ = ["STIFF_RESOLUTION", "FloquetResult", "StabilityBoundary", "check_damped_modes", "check_oscillation",
           "check_stiff_modes", "eigenvalue_bound",
           "exponents_from_multipliers", "floquet", "max_real_exponent", "stability_boundary", "state_eigenvalues"]


@dataclass(frozen=True, eq=False, repr=False)
class FloquetModes(ReadOnlyArrays):
    """Multipliers, exponents and modes of a transition matrix (any method).

    Attributes
    ----------
    transition_matrix : ndarray, shape (2ND, 2ND)
        Phi(T, 0) for the state (q, q').
    multipliers : ndarray, shape (2ND,), complex
        Eigenvalues Lambda_k of the transition matrix, in the order of ``exponents``.
    exponents : ndarray, shape (2ND,), complex
        eta_k = ln(Lambda_k)/T (principal log), per unit of psi: 1/rad for psi in radians of
        azimuth (divide Im eta by 1/rev = 1 for a frequency per rev when T = 2 pi); for psi in
        seconds, 1/s -- and ``tol`` of floquet(tol=) bounds them in that unit.  Sorted by descending
        real part (ties: ascending imaginary part).  Im eta_k is defined modulo 2 pi / T.
    eigenvectors : ndarray, shape (2ND, 2ND), complex
        Column k is the eigenvector of ``multipliers[k]`` (unit 2-norm): its
        first ND entries are the displacement part, the last ND the velocity.
    period : float
        T, the period of the system in psi (rad).
    """

    transition_matrix: np.ndarray
    multipliers: np.ndarray
    exponents: np.ndarray
    eigenvectors: np.ndarray
    period: float

    @property
    def max_real(self):
        """max_k Re eta_k: > 0 means unstable."""
        return float(self.exponents.real[0])

    @property
    def stable(self):
        """Asymptotic stability resolved beyond roundoff: |Lambda_k| + dLambda_k < 1 for every multiplier.

        dLambda_k = |Lambda_k| T r_k is the multiplier's roundoff, r_k the floor of
        :func:`rotortfe.estimate.exponent_roundoff` (~1e-14 for well-conditioned
        multipliers), i.e. Re eta_k + ln(1 + T r_k) / T < 0.  An undamped system (every
        multiplier on the unit circle, max Re eta zero up to noise of either sign) is not
        asymptotically stable and gives False on every mesh; ``max Re eta < 0`` alone flipped
        with the noise (q'' + 2q = 0: False, True, False on three meshes).  The test is on
        the multiplier, not on the exponent (Re eta_k + r_k < 0): a multiplier far below
        eps ||Phi|| has an exponent with no correct digit, yet lies inside the unit circle
        whatever its roundoff (q'' + 10 q' + q = 0 at (8, 12): 8.7e-19, floor 45 1/rad, was
        called unstable).
        """
        re = self.exponents.real
        T = self.period
        with np.errstate(invalid="ignore"):  # a zero multiplier: -inf + inf
            return bool(np.all(np.isneginf(re) | (re + np.log1p(T * exponent_roundoff(self)) / T < 0.0)))


@dataclass(frozen=True, eq=False, repr=False)
class FloquetResult(FloquetModes):
    """Floquet analysis of a linear periodic system by time finite elements.

    The fields of :class:`FloquetModes` (``transition_matrix``, ``multipliers``, ``exponents``
    in 1/rad, ``eigenvectors``, ``period``), plus the discretization ``nt``, ``ns``, ``nq``
    (int).  ``floquet(..., tol=)`` returns the subclass
    :class:`~rotortfe.adaptive.AdaptiveFloquetResult` (also ``tol``, ``error_estimate``,
    ``cost``, ``trials``).
    """

    nt: int
    ns: int
    nq: int


#: Relative roundoff of a multiplier assumed by :func:`exponent_roundoff` (about 500 eps).
ROUNDOFF = 1e-13
#: Absolute roundoff of a multiplier, relative to ||Phi||_F (:func:`exponent_roundoff`): 2 eps, which
#: the error control doubles as it doubles the rest of the estimate.  Measured (error of the smallest
#: multiplier / (kappa eps ||Phi||_F)): q'' + c q' + q = 0, c = 2.5 to 8, 0.01 to 0.065; 1-3 DOF random
#: systems with multipliers spread over 1e4 to 1e18, at most 0.3; q'' - 4 q = 0 (a growing and a
#: decaying mode, multipliers 2.9e5 and 3.5e-6) about 4, the worst seen.
ROUNDOFF_ABSOLUTE = 2 * float(np.finfo(float).eps)


def exponent_roundoff(floquet_result, absolute=True):
    """The roundoff floor of every exponent: kappa_k (ROUNDOFF + eps ||Phi||_F / |Lambda_k|) / T, 1/rad.

    kappa_k = ||y_k|| ||x_k|| / |y_k^H x_k| is the condition number of the
    multiplier (right and left eigenvectors from V and V^-1).  Two parts:

    * relative to |Lambda_k| (ROUNDOFF): for a double, defective multiplier
      (critical damping) the computed V is nearly singular and kappa ~ 1e7:
      q'' + 2 q' + q = 0 has floor 2e-7, and its exponents were measured 1.3e-7
      to 2.3e-7 off whatever the mesh; random stable systems have kappa of 1 to 3
      (floor ~5e-14);
    * relative to ||Phi|| (ROUNDOFF_ABSOLUTE): the eigenvalues of Phi are found
      to an absolute accuracy of about eps ||Phi||, so a multiplier many orders
      below the largest loses digits whatever the mesh: q'' + 6 q' + q = 0 has
      multipliers 0.34 and 1.3e-16, and its decaying exponent (-5.83) came out
      3e-4 to 2.5e-3 off on every mesh tried; its floor is now 0.02.

    Both are taken for Phi balanced as LAPACK's eigenvalue solver balances it
    (B = S^-1 Phi S, S diagonal, ``scipy.linalg.matrix_balance``): the multipliers are
    found to the accuracy of B, whose eigenvectors are S^-1 V.  Unbalanced, a change of
    units of the DOFs (M -> D M D, D = diag(1e-3, 0.1, 10, 100)) raised kappa to 2e5
    and the floor from 2e-14 to 2e-6, while the exponents agreed with the unscaled
    system's to 1e-14.

    Shape (2ND,), in the order of ``floquet_result.exponents``.  ``absolute=False`` leaves out
    the second part, which belongs to taking the multipliers from Phi's eigenvalues and not to
    the maps Phi is the product of (:func:`rotortfe.estimate.resonance_amplification`).
    """
    Phi = floquet_result.transition_matrix
    with np.errstate(all="ignore"):
        balanced, scale = sla.matrix_balance(Phi, permute=False, separate=True)
        scale = scale[0]  # (scaling, permutation)
        V = floquet_result.eigenvectors / scale[:, None]
        W = np.linalg.inv(V)
        kappa = np.linalg.norm(W, axis=1) * np.linalg.norm(V, axis=0)
        # ||B||_F scaled by its largest entry: squared, entries above ~1e154 overflowed, and every
        # exponent's floor came out inf (q'' - 60 q' + q on (128, 12), Phi ~ 5e163)
        big = np.abs(balanced).max()
        spread = big * np.linalg.norm(balanced / big) / np.abs(floquet_result.multipliers)
    kappa = np.nan_to_num(kappa, nan=np.inf, posinf=np.inf)
    spread = np.nan_to_num(spread, nan=np.inf, posinf=np.inf)
    return kappa * (ROUNDOFF + (ROUNDOFF_ABSOLUTE * spread if absolute else 0.0)) / floquet_result.period


def exponents_from_multipliers(multipliers, period):
    """eta = ln(Lambda)/T with the principal logarithm (complex), same shape; -inf for Lambda = 0."""
    lam = np.asarray(multipliers, dtype=complex)
    if np.any(lam == 0):
        # not log(0) / T: complex -inf / T is -inf + nan j
        with np.errstate(divide="ignore"):
            return np.where(lam == 0, -np.inf, np.log(np.where(lam == 0, 1.0, lam)) / period)
    return np.log(lam) / period


def exponent_order(eta):
    """Indices sorting exponents by descending real part, ties by ascending imaginary part.

    Rounding to 12 decimals makes the two members of a conjugate pair tie despite roundoff.
    """
    eta = np.asarray(eta)
    with np.errstate(over="ignore", invalid="ignore"):  # |eta| > 1e296 rounds to +-inf, still in order
        return np.lexsort((np.round(eta.imag, 12), -np.round(eta.real, 12)))


#: Below this mode-by-mode rcond the smallest singular value of I - Phi is taken as well
#: (:func:`periodicity_rcond`).  A defective multiplier at 1 perturbed by roundoff d splits by
#: about sqrt(d), so a numerically singular I - Phi (d ~ 1e-16) shows a mode-by-mode rcond of
#: 1e-8 .. 1e-7, far below this gate; well-separated multipliers never pay for the SVD.
DEFECTIVE_GATE = 1e-3


def periodicity_rcond(Phi, inverse=None, period=None):
    """Reciprocal condition number of I - Phi, measured mode by mode: min_k |1 - Lambda_k| / max(1, |Lambda_k|).

    With Phi = V diag(Lambda) V^-1 the periodic state solves, mode by mode,
    (1 - Lambda_k) s_k = g_k.  Each mode is measured on its own scale,
    d_k = max(1, |Lambda_k|): a relative error e of Lambda_k changes s_k by
    about e |Lambda_k| / |1 - Lambda_k|, so the periodic state is determined to
    a relative accuracy of about e / rcond.  The value lies in [0, 2]; it is
    small exactly when a multiplier approaches 1 (resonance: a periodic
    solution of the homogeneous system) -- also when I - Phi = d I (undamped
    resonance, where the plain condition number of I - Phi is 1) -- and it is
    not fooled by modes that grow or decay by many orders over the period
    (where the plain condition number of I - Phi is huge although the solution
    is well determined).

    The eigenvalues alone miss a *defective* multiplier at 1: a DOF with neither
    stiffness nor damping (q'' = f, a free rigid-body mode) has Phi = [[1, T], [0, 1]],
    and roundoff splits its double multiplier into 1 +- 5e-7 i, which looks like a
    well-posed rcond of 1e-7 although I - Phi is singular to working precision.
    Below :data:`DEFECTIVE_GATE` the smallest singular value of I - Phi is
    therefore taken as well (the minimum of the two is returned), on the state
    (q, q' T / 2 pi) so that both halves have the units of q; for
    well-separated multipliers nothing changes.

    Parameters
    ----------
    Phi : ndarray, shape (n, n)
    inverse : ndarray, shape (n, n), optional
        (I - Phi)^-1 when it is at hand (the assembled routes get it directly).
        Its eigenvalues mu_k = 1 / (1 - Lambda_k) are then used instead: when
        modes grow by many orders, Phi's small multipliers drown in the
        roundoff of its large entries, while the inverse is O(1) and keeps the
        multipliers near 1 -- the ones that matter here -- accurate.
    period : float, optional
        The period T, for the scaling of q' in the singular-value check (none if omitted).

    Returns
    -------
    float
    """
    if inverse is not None:
        W = np.asarray(inverse)
        if not np.all(np.isfinite(W)):
            return 0.0
        mu = np.linalg.eigvals(W)
        mu = np.where(mu == 0, np.finfo(float).tiny, mu)
        d = np.abs(1.0 / mu)  # |1 - Lambda_k|
        lam = np.abs(1.0 - 1.0 / mu)
        rcond = float(np.min(d / np.maximum(1.0, lam)))
    else:
        Phi = np.asarray(Phi)
        if Phi.shape == (2, 2):
            rcond = _rcond_2x2(Phi)  # (0 for a non-finite Phi: tested below only then)
            if rcond == 0.0 and not np.isfinite(Phi).all():
                return 0.0
        elif not np.isfinite(Phi).all():
            return 0.0
        else:
            lam = np.linalg.eigvals(Phi)
            rcond = float(np.min(np.abs(1.0 - lam) / np.maximum(1.0, np.abs(lam))))
    if rcond < DEFECTIVE_GATE:
        rcond = min(rcond, _smallest_singular_value(Phi, inverse, period))
    return rcond


def _smallest_singular_value(Phi, inverse, period):
    """sigma_min of I - Phi on the state (q, q' T / 2 pi) (:func:`periodicity_rcond`).

    From the inverse when it is given (1 / sigma_max of it: accurate when modes grow
    by many orders, as for the eigenvalues above).
    """
    n = np.shape(Phi if inverse is None else inverse)[0]
    nd = n // 2
    s = np.ones(n)
    if period is not None:
        s[nd:] = period / (2 * np.pi)  # z = S x = (q, q' T / 2 pi): both halves in the units of q
    if inverse is not None:
        W = np.asarray(inverse) * (s[:, None] / s[None, :])  # S (I - Phi)^-1 S^-1, S = diag(s)
        big = float(np.linalg.svd(W, compute_uv=False)[0])
        return 1.0 / big if big > 0 else np.inf
    D = (np.eye(n) - np.asarray(Phi)) * (s[:, None] / s[None, :])  # S (I - Phi) S^-1
    return float(np.linalg.svd(D, compute_uv=False)[-1])


def pow2_scaled(*values):
    """(e, values / 2^e) with 2^e above the largest |value|: an exact scaling (finite values)."""
    e = math.frexp(max(map(abs, values)))[1]
    return e, tuple(math.ldexp(v, -e) for v in values)


def times_pow2(x, e):
    """x * 2^e (real or complex), in two factors: 2^e itself overflows for e = 1024."""
    return x * math.ldexp(1.0, e // 2) * math.ldexp(1.0, e - e // 2)


def _rcond_2x2(Phi):
    """:func:`periodicity_rcond` of one DOF in closed form (1.5 against 7 us for LAPACK's eigvals).

    Works on D = I - Phi, whose eigenvalues mu_k = 1 - Lambda_k are what is measured:
    near resonance D is small and its trace and determinant carry the mu_k to the
    accuracy of D itself.  The larger root comes from the quadratic formula without
    cancellation, the smaller as det / larger (not from Phi's eigenvalues: those lose
    sqrt(eps) at a double multiplier, which undamped resonance is).
    """
    (p00, p01), (p10, p11) = Phi.tolist()  # Python floats: numpy scalar arithmetic costs ~4 us here
    if not (math.isfinite(p00) and math.isfinite(p01) and math.isfinite(p10) and math.isfinite(p11)):
        return 0.0
    a, b, c, d = 1.0 - p00, -p01, -p10, 1.0 - p11
    # Phi of a strongly growing mode reaches 1e287 (q'' = 1e4 q on 64 elements): half^2 and a d
    # overflow and the roots came out NaN.  The roots scale with D, so they are found on D / 2^e
    # (exact) and scaled back; only for such entries, so that other systems keep their bits.
    e = 0
    if max(abs(a), abs(b), abs(c), abs(d)) > 1e150:
        e, (a, b, c, d) = pow2_scaled(a, b, c, d)
    half = 0.5 * (a + d)
    det = a * d - b * c
    root = cmath.sqrt(half * half - det)
    big = half + root if abs(half + root) >= abs(half - root) else half - root
    if big == 0:
        return 0.0
    small = det / big
    if e:
        big, small = times_pow2(big, e), times_pow2(small, e)
    return float(min(abs(big) / max(1.0, abs(1.0 - big)), abs(small) / max(1.0, abs(1.0 - small))))


#: A multiplier below this times max|B_ij| (about 4.5 eps; B = Phi balanced) has few or no correct digits
#: left: eig finds the multipliers to an absolute accuracy of about eps max|B_ij| (measured 0.01 to
#: 4 eps, :data:`rotortfe.estimate.ROUNDOFF_ABSOLUTE`); :func:`floquet_decomposition` warns.
UNRESOLVED = 1e-15


def floquet_decomposition(Phi, period):
    """Multipliers, exponents and eigenvectors of a transition matrix, in the package's order.

    Parameters
    ----------
    Phi : ndarray, shape (n, n)
        Transition matrix over one period.
    period : float

    Returns
    -------
    multipliers, exponents : ndarray, shape (n,), complex
    eigenvectors : ndarray, shape (n, n), complex (columns)
    """
    if not np.isfinite(Phi).all():
        raise NumericalError(
            "the transition matrix is not finite: the homogeneous solutions grow beyond the range of "
            "double precision within one period (multipliers above ~1e308); the exponents cannot be computed."
        )
    lam, vec = np.linalg.eig(Phi)
    # (eig returns float64 when every eigenvalue is real: the documented dtype must not depend on the data)
    lam, vec = lam.astype(complex, copy=False), vec.astype(complex, copy=False)
    eta = exponents_from_multipliers(lam, period)
    order = exponent_order(eta)
    lam, eta, vec = lam[order], eta[order], vec[:, order]
    scale = np.abs(Phi).max()
    small = np.abs(lam) < UNRESOLVED * scale
    if small.any():
        # eig finds the multipliers to the accuracy of Phi balanced as LAPACK balances it
        # (exponent_roundoff): entries of q' against q scale like 1/T, and unbalanced, a change of time
        # unit alone (q'' + 0.1 w q' + w^2 q = w^2, w = 2 pi / T, T = 1e-20 or 1e20) flagged both
        # multipliers 0.73 as roundoff.  (Balanced only here: it costs ~20 us on a 2 x 2 Phi.)
        with np.errstate(all="ignore"):
            scale = np.abs(sla.matrix_balance(Phi, permute=False)[0]).max()
        small = np.abs(lam) < UNRESOLVED * scale
    if small.any():
        warnings.warn(
            f"{int(small.sum())} of {lam.size} Floquet multipliers lie at roundoff level (|Lambda| below "
            f"{UNRESOLVED:.0e} max|B_ij|, B the transition matrix balanced as eig balances it, i.e. below "
            f"{UNRESOLVED * scale:.1e} with max|B_ij| = {scale:.1e}; "
            f"smallest {np.abs(lam).min():.1e}): "
            "the exponents of these strongly decaying modes have few or no correct digits (an exactly zero "
            "multiplier gives -inf); this roundoff does not affect the other exponents, nor the stability "
            "(the largest real part).",
            AccuracyWarning,
            stacklevel=3,
        )
    return lam, eta, vec


def floquet(system, nt=None, ns=None, *, nq=None, tol=None, **adaptive):
    """Transition matrix, multipliers and exponents of the homogeneous system.

    F is not used, but like C and K it must have period ``system.period``: the check of
    :meth:`rotortfe.systems.LinearSystem.check_periodic` covers the whole system (use
    ``system.homogeneous()`` for a system whose forcing has another period).

    Parameters
    ----------
    system : LinearSystem
    nt, ns : int
        Time elements per period and shape functions per element.
    nq : int, optional
        Gauss points per element (default NS).
    tol : float, optional
        Error control instead of fixed (nt, ns) (:mod:`rotortfe.adaptive`).
    **adaptive
        With ``tol`` only: ``nt_max``, ``nt_multiple`` and ``bound`` ('all' exponents, the
        default, or 'max_real': the stability margin alone) of
        :func:`rotortfe.adaptive.floquet_adaptive`.

    Returns
    -------
    FloquetResult
        With ``tol``: an :class:`~rotortfe.adaptive.AdaptiveFloquetResult`.

    Warns
    -----
    AccuracyWarning
        Multipliers so far below the largest that their exponents have no correct digit
        (:func:`floquet_decomposition`); and a multiplier outside the unit circle on a mesh
        that does not resolve a strongly damped mode or the fastest oscillation
        (:func:`check_stiff_modes`: possibly a spurious instability).
    """
    if adaptive and tol is None:
        raise _validate.InputTypeError(f"{sorted(adaptive)} only go with `tol` (error control).")
    if tol is not None:
        if nt is not None or ns is not None:
            raise _validate.InputError("give either `tol` (error control) or `nt` and `ns`, not both.")
        from .adaptive import FLOQUET_OPTIONS, floquet_adaptive

        unknown = sorted(set(adaptive) - set(FLOQUET_OPTIONS))
        if unknown:  # (Python's own TypeError named the internal floquet_adaptive)
            raise _validate.InputTypeError(
                f"unexpected keyword argument(s) {unknown} with `tol`; allowed: {list(FLOQUET_OPTIONS)}.")
        return floquet_adaptive(system, tol, nq=nq, **adaptive)
    if nt is None or ns is None:
        raise _validate.InputError("`nt` and `ns` are required (or give `tol` for error control).")
    if not isinstance(system, LinearSystem):
        raise _validate.InputTypeError(
            f"`system` must be a rotortfe.LinearSystem (use rotortfe.linearize for a NonlinearSystem), "
            f"got {type(system).__name__}."
        )
    nt, ns, nq = check_counts(nt, ns, nq)
    check_memory(nt, ns, system.nd, (2 * system.nd) ** 2)  # the transfer matrices T_e
    system.check_periodic()
    # banded condensation when M, C, K are narrow-banded (e.g. a blade chain), dense otherwise
    tr = _transfer_chunked(system, nt, ns, nq, forcing=False, nodal=False)
    Phi = product(tr.T)
    lam, eta, vec = floquet_decomposition(Phi, system.period)
    if np.abs(lam).max() > 1.0:  # claimed unstable: is it a mode the elements cannot follow?
        check_stiff_modes(system, nt, ns=ns)
    elif _h_bound_exceeds(system, nt, min(OSCILLATION_RESOLUTION * 2.0 * (ns - 1), DAMPED_RESOLUTION * ns)):
        # stable: are the exponents of an oscillation, or of a damped mode, the elements cannot follow wrong?
        # (one bound test for both first: on the paper's meshes neither needs more, ~2 us a call)
        check_oscillation(system, nt, ns)
        check_damped_modes(system, nt, ns)
    return FloquetResult(Phi, lam, eta, vec, system.period, nt, ns, nq)


#: h |Re lambda| above which a decaying mode counts as unresolved by :func:`check_stiff_modes`.
#: Measured on one element, m q'' + c q' + k q = 0 overdamped: the computed multiplier exceeds
#: 1 (while the exact one is below) from h c / m ~ 1e3 on (NS = 8 ... 16; ~1e2 for NS = 4) once
#: h k / c ~ 1 or more; below 1e2 it stays below 1.
STIFF_RESOLUTION = 50.0

#: omega h / (2 (NS - 1)) above which an oscillation counts as unresolved by
#: :func:`check_stiff_modes` (spurious instabilities were seen from 0.98 on).
OSCILLATION_RESOLUTION = 0.8

#: Re(lambda) h / (2 (NS - 1)) above which a growing mode counts as unresolved by
#: :func:`check_stiff_modes`: an element of degree NS - 1 cannot follow e^(lambda psi) there and
#: its multiplier saturates.  Measured on q'' + c q' + q = 0, c = -2 ... -40, 96 meshes (NT 1 ... 32,
#: NS 4 ... 16): the largest exponent was at most 1.4 % low below 0.5, up to 26 % low from 0.5 to
#: 0.75, and 60 - 100 % low above 1 (q'' - 40 q' = 0 on (8, 8): 4.47 against 40).
GROWTH_RESOLUTION = 0.5


def eigenvalue_bound(system, points=8):
    """An upper bound of |lambda| of the state matrix A(psi) over the period: max sqrt(||A||_1 ||A||_inf), 1/rad.

    At ``points`` azimuths; O(ND^2) each against O(ND^3) for the eigenvalues (ND = 100: 8
    eigenvalue problems take ~0.16 s).  It is 1.7x (Eq. 49, blade_chain) to 3x (gyroscopic
    random systems) the largest |lambda|.
    """
    psi = np.linspace(0.0, system.period, points, endpoint=False)
    # the norms of A = [[0, I], [-M^-1 K, -M^-1 C]] from its two blocks, without forming A: the same
    # numbers in 105 us instead of 165 (Eq. 49; every fixed-mesh floquet pays it once per system)
    minv = inverse_mass(system.M)
    k, c = np.abs(minv @ system.stiffness(psi)), np.abs(minv @ system.damping(psi))
    rows = np.maximum((k + c).sum(axis=2).max(axis=1), 1.0)  # ||A||_inf: the identity's rows sum to 1
    cols = np.maximum(k.sum(axis=1).max(axis=1), 1.0 + c.sum(axis=1).max(axis=1))  # ||A||_1
    return float(np.sqrt(rows * cols).max())


def state_eigenvalues(system, points=8):
    """The eigenvalues of the state matrix A(psi) at ``points`` azimuths of the period, flattened (1/rad)."""
    psi = np.linspace(0.0, system.period, points, endpoint=False)
    return np.linalg.eigvals(system.state_matrix(psi)).reshape(-1)


def check_stiff_modes(system, nt, points=8, stacklevel=3, ns=None):
    """Warn (AccuracyWarning) when the elements do not resolve a strongly damped mode or an oscillation.

    The time elements are not A-stable for strongly damped modes: a light, damped DOF
    (M = diag(1, 1e-6), lambda ~ -1e5) gave max |Lambda| = 186 on 16 elements where the
    exact multipliers are at most 0.711, a spurious instability (128 elements were right).
    Nor can an element of degree NS - 1 follow an oscillation exp(i omega psi) with
    omega h / 2 well above NS - 1 (its Legendre coefficients only start to fall off there):
    q'' + 0.01 q' + 100 q = 0 on (2, 8) gave max Re eta = +0.35, a real pair of multipliers
    e^(+-lambda T), where the exact exponents are -0.005 +- 10i.  Scanned over k = 25 ... 1e4,
    NT = 1 ... 128, NS = 2 ... 24, the spurious instabilities began at omega h / (2 (NS - 1)) =
    0.98, and Re eta was more than 1e-3 off from there on; so with ``ns`` given, a ratio above
    OSCILLATION_RESOLUTION is reported too.
    :func:`floquet` calls this only for a result with a multiplier outside the unit circle.
    A cheap bound decides first (:func:`eigenvalue_bound`); only when it is not met are the
    eigenvalues computed.
    ``stacklevel`` as for ``warnings.warn`` (the default points at the caller of :func:`floquet`).
    """
    h = system.period / nt
    bound = h * eigenvalue_bound(system, points)
    resolved = None if ns is None else OSCILLATION_RESOLUTION * 2.0 * (ns - 1)  # the largest omega h resolved
    growth_resolved = None if ns is None else GROWTH_RESOLUTION * 2.0 * (ns - 1)  # the largest Re(lambda) h
    if bound <= STIFF_RESOLUTION and (resolved is None or bound <= min(resolved, growth_resolved)):
        return
    lam = state_eigenvalues(system, points)
    decay = float(np.max(-lam.real))
    if h * decay > STIFF_RESOLUTION:
        need = int(np.ceil(system.period * decay / STIFF_RESOLUTION))
        warnings.warn(
            f"a multiplier lies outside the unit circle, but the mesh does not resolve a strongly damped mode "
            f"(decay rate {decay:.3g} 1/rad, h |Re lambda| = {h * decay:.3g} on {nt} elements): the time elements "
            "are not A-stable for such modes and can show a spurious instability there.  Check with a finer "
            f"mesh before trusting the instability (nt >= {need} resolves the mode; fewer often suffice).",
            AccuracyWarning, stacklevel=stacklevel)
        return
    growth = float(np.max(lam.real))
    if growth_resolved is not None and h * growth > growth_resolved:
        need = int(np.ceil(system.period * growth / growth_resolved))
        warnings.warn(
            f"the mesh does not resolve the fastest growing mode (growth rate Re lambda = {growth:.3g} per rad, "
            f"Re lambda h / 2 = {h * growth / 2:.3g} on {nt} elements of degree NS - 1 = {ns - 1}): an element "
            "cannot follow it, and the computed growth falls short, by up to 100 % (max Re eta, and a march's "
            f"growth).  Refine before trusting the rate (nt >= {need} at this ns, or a larger ns).",
            AccuracyWarning, stacklevel=stacklevel)
        return
    omega = float(np.max(np.abs(lam.imag)))
    if resolved is not None and h * omega > resolved:
        need = int(np.ceil(system.period * omega / resolved))
        warnings.warn(
            f"a multiplier lies outside the unit circle, but the mesh does not resolve the fastest oscillation "
            f"(omega = {omega:.3g} per rad, omega h / 2 = {h * omega / 2:.3g} on {nt} elements of degree "
            f"NS - 1 = {ns - 1}): an element cannot follow it, and the instability can be spurious.  Check with a "
            f"finer mesh before trusting it (nt >= {need} at this ns, or a larger ns).",
            AccuracyWarning, stacklevel=stacklevel)


def _h_bound_exceeds(system, nt, limit, points=8):
    """Whether h times :func:`eigenvalue_bound` (computed once per system) exceeds ``limit``."""
    bound = system_memo(system, ("eigenvalue bound", points), lambda: eigenvalue_bound(system, points))
    return system.period / nt * bound > limit


def _rate_beyond(system, nt, limit, name, rate, points):
    """(rate, h, the least NT that brings h rate to ``limit``) when h = T / nt times ``rate(lambda)`` (per rad)
    of the state matrix's eigenvalues at ``points`` azimuths exceeds ``limit``, else None.  The cheap bound
    (:func:`eigenvalue_bound`) decides first; it and the rate are computed once per system
    (:func:`rotortfe.systems.system_memo`)."""
    if not _h_bound_exceeds(system, nt, limit, points):
        return None
    h = system.period / nt
    value = system_memo(system, (name, points), lambda: float(rate(state_eigenvalues(system, points))))
    if h * value <= limit:
        return None
    return value, h, int(np.ceil(system.period * value / limit))


def check_oscillation(system, nt, ns, points=8, stacklevel=3):
    """Warn (AccuracyWarning) when a stable result's elements cannot follow the fastest oscillation.

    :func:`check_stiff_modes` asks this of a result with a multiplier outside the unit circle; a
    stable result can be as wrong: q'' + 0.01 q' + (400 + 6 cos 2 psi) q = 0 (T = pi) on (4, 8),
    omega h / (2 (NS - 1)) = 1.12, gave Re eta -3.0e-3 and Im eta +-0.819 for -5.0e-3 and
    +-2.8e-4 (exact, solve_ivp), without a word; (8, 12), at 0.36, is right to 1.4e-8.  So the same
    test (omega h / 2 against OSCILLATION_RESOLUTION (NS - 1), omega the largest |Im lambda| of the
    state matrix at ``points`` azimuths) is made for every result.  The cheap bound
    (:func:`eigenvalue_bound`) decides first and, like the eigenvalues, is computed once per system.
    """
    found = _rate_beyond(system, nt, OSCILLATION_RESOLUTION * 2.0 * (ns - 1), "oscillation",
                         lambda lam: np.max(np.abs(lam.imag)), points)
    if found is not None:
        omega, h, need = found
        warnings.warn(
            f"the mesh does not resolve the fastest oscillation (omega = {omega:.3g} per rad, omega h / 2 = "
            f"{h * omega / 2:.3g} on {nt} elements of degree NS - 1 = {ns - 1}): an element cannot follow it, "
            "so that mode's exponents (their imaginary parts most) and a march's response in it can be far "
            "off, and with them the stability margin if it is the least damped mode.  Refine before trusting "
            f"them (nt >= {need} at this ns, or a larger ns).", AccuracyWarning, stacklevel=stacklevel)


#: h |Re lambda| / NS above which a stable result's strongly damped mode counts as unresolved by
#: :func:`check_damped_modes`.  Measured on M = I, C = diag(0.1, 300), K = I (decay 300 per rad), NS = 4,
#: 8, 16, NT = 4 ... 128: its exponent came out -0.03 ... -2.6 (a multiplier e^(-0.2 ... -16) where the
#: exact one is e^(-1885), below roundoff) for h |Re lambda| / NS >= 14.7, and at roundoff level (as
#: solve_ivp's) for <= 7.4 (``benchmarks/mesh_checks.py`` prints the table).
DAMPED_RESOLUTION = 12.0


def check_damped_modes(system, nt, ns, points=8, stacklevel=3):
    """Warn (AccuracyWarning) when a stable result's mesh cannot resolve a strongly damped mode.

    The element maps are not L-stable: for h |Re lambda| large against NS the multiplier of a mode
    that decays in a fraction of an element comes out far above its exact value (which is at or below
    roundoff): an outside review's M = I, C = diag(0.1, 300), K = I on (4, 8) returned the exponent
    -0.151 for -300, without a word (:func:`check_stiff_modes` speaks only when such a multiplier
    crosses the unit circle; on a mesh that resolves the mode, the multiplier is at roundoff level and
    :func:`floquet_decomposition` says so).  The decay rate is the largest -Re lambda of the state
    matrix at ``points`` azimuths; the bound and the eigenvalues are computed once per system.
    """
    found = _rate_beyond(system, nt, DAMPED_RESOLUTION * ns, "decay", lambda lam: np.max(-lam.real), points)
    if found is not None:
        decay, h, need = found
        warnings.warn(
            f"the mesh does not resolve the exponent of a fast-decaying mode (decay rate {decay:.3g} per rad, h |Re lambda| = "
            f"{h * decay:.3g} on {nt} elements of NS = {ns}): the element maps are not L-stable, and its multiplier "
            "comes out far above its exact value (near 0), so its exponent is wrong -- and so is the stability "
            "margin if that mode comes out as the least damped one.  The other exponents are not affected.  Refine "
            f"(nt >= {need} at this ns) if that exponent matters.", AccuracyWarning, stacklevel=stacklevel)


def max_real_exponent(system, nt, ns, *, nq=None):
    """max_k Re eta_k of :func:`floquet` (1/rad; > 0: unstable), for stability scans.

    Without the :class:`~rotortfe.errors.AccuracyWarning` of multipliers at roundoff
    level: those are the most strongly decaying modes, never the largest exponent.
    """
    return _quiet_floquet(system, nt, ns, nq).max_real


_ROUNDOFF_LEVEL = r"\d+ of \d+ Floquet multipliers lie at roundoff level"


@contextmanager
def recorded_accuracy_warnings():
    """Collect the AccuracyWarnings raised inside into the list it yields (of warnings.WarningMessage).

    Except the one of roundoff-level multipliers (the most strongly decaying modes, never the
    largest exponent), which is dropped; warnings of other categories pass as if not caught.
    For scans that report once for many analyses.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccuracyWarning)
        warnings.filterwarnings("ignore", message=_ROUNDOFF_LEVEL, category=AccuracyWarning)
        into = []
        yield into
    for w in caught:
        if issubclass(w.category, AccuracyWarning):
            into.append(w)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _quiet_floquet(system, nt, ns, nq):
    """:func:`floquet` without the AccuracyWarning of roundoff-level multipliers (for stability scans).

    The other AccuracyWarnings (a growth or an oscillation the mesh does not resolve) pass: they
    are the scan's business.  (All were silenced: stability_boundary on a mesh of one element of
    NS = 3 returned 0.885 for 1.404 without a word.)
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_ROUNDOFF_LEVEL, category=AccuracyWarning)
        return floquet(system, nt, ns, nq=nq)


@dataclass(frozen=True)
class StabilityBoundary:
    """Where max Re eta crosses zero.

    Attributes
    ----------
    value : float
        The parameter at the crossing.
    bracket : tuple of float
        The bracket searched.
    max_real_at_bracket : tuple of float
        max Re eta at the two ends.  The search is on max Re eta less its roundoff floor
        (:func:`stability_boundary`), which has opposite signs there; max Re eta itself can
        be +-1e-15 on the stable side of an undamped system.
    iterations : int
        Iterations of Brent's method.
    function_calls : int
        Floquet analyses, the two at the bracket ends included.
    """

    value: float
    bracket: tuple
    max_real_at_bracket: tuple
    iterations: int
    function_calls: int

    def __float__(self):
        return self.value


def stability_boundary(make_system, bracket, *, nt, ns, nq=None, xtol=1e-12, rtol=1e-12, maxiter=200):
    """Parameter value at which max Re eta_k crosses zero, by Brent's bracketing method.

    The function searched is max_k (Re eta_k - r_k), r_k the roundoff floor of each
    exponent (:func:`rotortfe.estimate.exponent_roundoff`, ~1e-14 for well-conditioned
    multipliers): where a system is marginally stable (undamped, every multiplier on the
    unit circle) max Re eta is zero up to roundoff noise of either sign, and Brent's method
    on it returned a sign change of the noise.  The floor moves a crossing with slope s
    by r / s (~1e-13 for Eq. 49) and the boundary of an undamped system, where max Re eta
    grows like the square root of the distance, by ~(r / s)^2.

    Parameters
    ----------
    make_system : callable
        ``make_system(x) -> LinearSystem`` for a scalar parameter x (e.g.
        ``lambda mu: rotortfe.models.flapping(gamma=11.2, mu=mu)``).
    bracket : (float, float)
        Interval on whose ends max Re eta (less its roundoff floor) has opposite signs.
    nt, ns, nq : int
        Discretization of :func:`floquet`.
    xtol, rtol : float
        Tolerances of :func:`scipy.optimize.brentq`.
    maxiter : int
        Iteration limit of Brent's method.

    Returns
    -------
    StabilityBoundary

    Raises
    ------
    InputError
        (a ValueError) If max Re eta has the same sign at both ends of the bracket.
    ConvergenceError
        If Brent's method has not converged in ``maxiter`` iterations.
    """
    if not callable(make_system):
        raise _validate.InputTypeError("`make_system` must be a callable x -> LinearSystem.")
    try:
        a, b = bracket
    except (TypeError, ValueError):
        raise _validate.InputTypeError(f"`bracket` must be a pair of numbers (a, b), got {bracket!r}.") from None
    # (float() took the strings ('1', '2') that every other real argument refuses)
    a, b = _validate.real(a, "bracket[0]"), _validate.real(b, "bracket[1]")
    if not (np.isfinite(a) and np.isfinite(b)) or a >= b:
        raise InputError(f"`bracket` must be finite with a < b, got ({a}, {b}).")
    nt, ns, nq = check_counts(nt, ns, nq)
    # brentq's own limits, checked before any solve (it refuses xtol <= 0 and rtol < 4 eps)
    xtol = _validate.real(xtol, "xtol", minimum=0.0, strict_min=True)
    rtol = _validate.real(rtol, "rtol", minimum=4 * np.finfo(float).eps)
    maxiter = _validate.count(maxiter, "maxiter", minimum=1)

    evaluated = []  # (x, its AccuracyWarnings) of every Floquet analysis

    def growth(x):
        """(max Re eta, max_k (Re eta_k - its roundoff floor)): the second is > 0 only where growth is resolved."""
        with recorded_accuracy_warnings() as caught:
            r = floquet(make_system(x), nt, ns, nq=nq)
        evaluated.append((float(x), caught))
        return r.max_real, float(np.max(r.exponents.real - exponent_roundoff(r)))

    def doubt(near=None):
        """The note on the analyses that warned: all of them, or (``near``) the closest on each side of it.

        The root rests on the analyses that bracket it last; one far away (a bracket end deep in the
        unstable range, growth 18.6 / rad at mu = 10) says nothing about it, and warned falsely."""
        if near is None:
            relevant = evaluated
        else:
            below = [e for e in evaluated if e[0] <= near]
            above = [e for e in evaluated if e[0] >= near]
            relevant = [min(side, key=lambda e: abs(e[0] - near)) for side in (below, above) if side]
        warned = [(x, w[-1]) for x, w in relevant if w]
        if not warned:
            return ""
        x, w = warned[-1]
        return (f"  The Floquet analyses warned at {len({x for x, _ in warned})} of the parameter values that decide "
                f"it (at {x:.6g}: {w.message})")

    (fa, ga), (fb, gb) = growth(a), growth(b)
    if np.sign(ga) == np.sign(gb):
        marginal = [f"{x}" for x, fx, gx in ((a, fa, ga), (b, fb, gb)) if abs(fx) <= fx - gx]
        note = (f"; at {' and '.join(marginal)} it is zero to roundoff (marginally stable: all multipliers on the "
                "unit circle, e.g. an undamped system)") if marginal else ""
        raise InputError(
            f"max Re eta does not change sign on `bracket` ({a}, {b}): {fa:.3e} and {fb:.3e}{note}; widen it.{doubt()}"
        )
    # the root of max Re eta minus its roundoff floor: for an undamped system (max Re eta = 0 to
    # roundoff on the stable side) the root of max Re eta itself would be any sign change of the noise
    x, info = brentq(lambda x: growth(x)[1], a, b, xtol=xtol, rtol=rtol, maxiter=maxiter, full_output=True,
                     disp=False)
    if not info.converged:  # (disp=True raised scipy's bare RuntimeError)
        raise ConvergenceError(
            f"the stability boundary did not converge in maxiter = {maxiter} iterations of Brent's method "
            f"(last value {float(x)!r} after {info.function_calls + 2} Floquet analyses); raise `maxiter` or "
            "loosen `xtol`, `rtol`."
        )
    note = doubt(near=float(x))
    if note:
        # once, after the search (each analysis would warn with its own numbers)
        warnings.warn(f"the stability boundary {float(x):.6g} may be an artefact of the mesh (NT, NS) = ({nt}, {ns}):"
                      f"{note}", AccuracyWarning, stacklevel=2)
    return StabilityBoundary(float(x), (a, b), (fa, fb), info.iterations, info.function_calls + 2)
