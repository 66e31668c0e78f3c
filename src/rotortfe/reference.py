"""Independent references for linear periodic systems (no time finite elements here).

Two unrelated methods, so that each checks the other and both check the solvers:

* :func:`transition_matrix_ivp`, :func:`periodic_ivp`, :func:`floquet_ivp`: the
  state equation x' = A(psi) x + b(psi) of x = (q, q') integrated with
  ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-13), the periodic initial state
  from Eq. (50) as the paper does (its Ref. 7).
* :func:`fourier_periodic`: Fourier (harmonic-balance) collocation of
  M q'' + C q' + K q = F on an equispaced grid.  For smooth periodic
  coefficients it converges spectrally and is the "exact" periodic solution
  used below 1e-10 relative error.

All quantities are nondimensional; psi is the azimuth (rad), ' = d/dpsi.
"""

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
from scipy.integrate import solve_ivp

from . import _validate
from ._resources import physical_memory, require_size
from ._results import ReadOnlyArrays
from .errors import (
    ConvergenceError,
    InputError,
    InputTypeError,
    NoUniquePeriodicSolution,
    NumericalError,
)
from .floquet import FloquetModes, exponent_order, floquet_decomposition, periodicity_rcond
from .systems import LinearSystem, inverse_mass

__all__ = [
    "IVP_GROWTH_LIMIT",
    "IVP_SINGULARITY_FACTOR",
    "QDOT_FLOOR",
    "RCOND_THRESHOLD",
    "FourierPeriodicResult",
    "IVPFloquetResult",
    "IVPPeriodicResult",
    "exact_hover_exponents",
    "exponent_error",
    "floquet_ivp",
    "periodic_error",
    "fourier_periodic",
    "periodic_ivp",
    "transition_matrix_ivp",
]

#: Reciprocal condition number (1-norm) of the Fourier collocation matrix
#: below which fourier_periodic refuses to give a periodic solution (raises
#: NoUniquePeriodicSolution): at 1e-12 the roundoff of the solve alone is
#: already ~1e-4 relative, useless for a reference.
RCOND_THRESHOLD = 1e-12

#: periodic_ivp raises NoUniquePeriodicSolution when min_k |1 - Lambda_k| /
#: max(1, |Lambda_k|) < IVP_SINGULARITY_FACTOR * rtol: each multiplier is only
#: known to ~rtol of its size, so a smaller distance from 1 cannot be told from
#: zero (a scale-invariant rcond of I - Phi cannot see that: at an undamped
#: resonance I - Phi is pure integration noise, of any rcond).
IVP_SINGULARITY_FACTOR = 1e3

#: periodic_ivp raises NumericalError when a mode grows over the period (max|Lambda_k| > 1) and
#: max|Lambda_k| * rtol exceeds this: single shooting integrates the forced solution over the whole
#: period, so a mode that grows by max|Lambda| buries the others under rtol * max|Lambda| of
#: integration error (q'' + 0.05 q' - 49 q = 1, growth 1e19: q0 = -0.00255 where it is -1/49 =
#: -0.0204, returned without a word).  Below the limit the result is accurate to about that product.
IVP_GROWTH_LIMIT = 1e-3

# The doubling sequence tried by fourier_periodic(n_harmonics=None).
_HARMONICS = (8, 16, 32, 64, 128, 256)


def _check_system(system):
    if not isinstance(system, LinearSystem):
        raise InputTypeError(
            f"`system` must be a rotortfe.LinearSystem, got {type(system).__name__}."
        )
    system.check_periodic()
    return system


def _check_tolerances(rtol, atol):
    # solve_ivp raises rtol below 100 eps to that, with a UserWarning (rtol = 1e-20 passed it on)
    rtol = _validate.real(rtol, "rtol", minimum=RTOL_MIN, maximum=1.0, strict_max=True)
    atol = _validate.real(atol, "atol", minimum=0.0, strict_min=True)
    return rtol, atol


#: The least rtol of the solve_ivp references: DOP853's own floor (100 eps).
RTOL_MIN = 100 * np.finfo(float).eps


def _state_rhs(system, forced):
    """Right-hand side of X' = A(psi) X + b(psi) e_forced^T for a (2ND, m) matrix X.

    ``forced`` is a boolean mask (m,) of the columns that carry the forcing;
    the others are homogeneous (columns of the transition matrix).  All m
    columns are integrated in one ODE, so one step-size sequence serves them.
    """
    nd = system.nd
    minv = inverse_mass(system.M)
    forced = np.asarray(forced, dtype=bool)
    m = forced.size

    def rhs(psi, y):
        x = y.reshape(2 * nd, m)
        p = np.array([psi])
        c = system.damping(p)[0]
        k = system.stiffness(p)[0]
        acc = -(c @ x[nd:] + k @ x[:nd])
        if forced.any():
            acc[:, forced] += system.forcing(p)[0][:, None]
        return np.concatenate([x[nd:], minv @ acc]).ravel()

    return rhs


def _integrate(system, x0, forced, rtol, atol, dense_output=False):
    """Integrate the columns of x0 (2ND, m) over one period with DOP853."""
    rhs = _state_rhs(system, forced)
    sol = solve_ivp(
        rhs,
        (0.0, system.period),
        np.asarray(x0, dtype=float).ravel(),
        method="DOP853",
        rtol=rtol,
        atol=atol,
        dense_output=dense_output,
    )
    if not sol.success:
        raise NumericalError(f"solve_ivp (DOP853) failed: {sol.message}")
    return sol


def transition_matrix_ivp(system, rtol=1e-13, atol=1e-15):
    """Transition matrix Phi(T, 0) of the homogeneous system, by solve_ivp (DOP853).

    Integrates Phi' = A(psi) Phi, Phi(0) = I, for the state x = (q, q'), all
    2ND columns at once in one ODE (one step-size sequence).  F is ignored.

    Parameters
    ----------
    system : LinearSystem
    rtol : float in [RTOL_MIN, 1) (RTOL_MIN = 100 eps = 2.2e-14, DOP853's floor)
        Relative tolerance of DOP853 (scipy raises it to 100*eps if smaller).
    atol : float, > 0
        Absolute tolerance.

    Returns
    -------
    ndarray, shape (2ND, 2ND)
        Phi(T, 0), rows/columns ordered (q_1..q_ND, q'_1..q'_ND).

    Notes
    -----
    Accuracy (measured): for constant-coefficient systems it equals
    ``scipy.linalg.expm(A T)`` to ~1e-12 relative (see the tests); in hover
    (Eq. 49, mu = 0) the exponents equal the analytic ones to ~1e-14; for
    Eq. (49) with the paper's values det(I - Phi) = 0.7539994430094857 changes
    by 2e-15 between rtol = 1e-12 and 1e-13.
    """
    _check_system(system)
    rtol, atol = _check_tolerances(rtol, atol)
    n = 2 * system.nd
    sol = _integrate(system, np.eye(n), np.zeros(n, dtype=bool), rtol, atol)
    return sol.y[:, -1].reshape(n, n)


def _rcond(a):
    """Reciprocal 1-norm condition number of a square matrix (LAPACK gecon)."""
    with warnings.catch_warnings():
        # an exactly singular matrix is reported by the rcond check of the caller
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu, piv = scipy.linalg.lu_factor(a, check_finite=False)
    gecon = scipy.linalg.get_lapack_funcs("gecon", (lu,))
    rcond, _ = gecon(lu, np.linalg.norm(a, 1), norm="1")
    return (lu, piv), float(rcond)


@dataclass(frozen=True, eq=False, repr=False)
class IVPPeriodicResult(ReadOnlyArrays):
    """Periodic solution by Eq. (50) and solve_ivp, see :func:`periodic_ivp`.

    Attributes
    ----------
    q0 : ndarray, shape (ND,)
        Periodic displacement at psi = 0 (= psi = T).
    qdot0 : ndarray, shape (ND,)
        Periodic velocity at psi = 0 (= psi = T).
    transition_matrix : ndarray, shape (2ND, 2ND)
        Phi(T, 0) for the state (q, q').
    det_I_minus_Phi : float
        det(I - Phi(T, 0)); nonzero means a unique periodic solution.
    rcond : float
        min_k |1 - Lambda_k| / max(1, |Lambda_k|)
        (:func:`rotortfe.floquet.periodicity_rcond`): how far a multiplier is
        from 1 on the scale at which it is known.
    periodicity_residual : float
        max |x(T) - x(0)| of the final dense integration started from the
        periodic state (a direct check of the result, same units as q, q').
    rtol : float
        Tolerances of DOP853.
    atol : float
        Tolerances of DOP853.
    """

    q0: np.ndarray
    qdot0: np.ndarray
    transition_matrix: np.ndarray
    det_I_minus_Phi: float
    rcond: float
    periodicity_residual: float
    rtol: float
    atol: float
    _sol: Any
    _period: float

    def _state(self, psi):
        # (as the other results: [] gave numpy's "need at least one array to concatenate", [1j] a raw
        # TypeError, ['a'] a raw ValueError)
        psi = _validate.azimuths(psi)
        if psi.size == 0:
            return np.empty((0, 2 * self.q0.size))
        # the solution is periodic: fold psi into [0, T]
        x = self._sol(np.mod(psi, self._period))
        return x.reshape(-1, psi.size).T

    def q(self, psi):
        """q(psi), shape (n, ND), from the DOP853 dense output (psi taken modulo T)."""
        nd = self.q0.size
        return self._state(psi)[:, :nd]

    def qdot(self, psi):
        """q'(psi), shape (n, ND), from the DOP853 dense output (psi taken modulo T)."""
        nd = self.q0.size
        return self._state(psi)[:, nd:]


def periodic_ivp(system, rtol=1e-13, atol=1e-15):
    """Exact periodic solution of M q'' + C q' + K q = F by Eq. (50) and solve_ivp.

    Eq. (50), y(0) = (I - Phi)^-1 int_0^T Phi(T, s) b(s) ds, is evaluated as the
    paper's Ref. 7 does: the integral is the end state y_p(T) of the forced
    system started from rest, so y(0) = (I - Phi)^-1 y_p(T).  Phi and y_p are
    integrated together (2ND + 1 columns of one ODE, DOP853); then the forced
    system is integrated once more from y(0) with dense output, which gives
    q(psi), q'(psi) anywhere and the periodicity residual as a check.

    Parameters
    ----------
    system : LinearSystem
    rtol : float in [RTOL_MIN, 1) (RTOL_MIN = 100 eps = 2.2e-14, DOP853's floor)
        Relative tolerance of DOP853.
    atol : float, > 0
        Absolute tolerance.

    Returns
    -------
    IVPPeriodicResult

    Raises
    ------
    NoUniquePeriodicSolution
        When min_k |1 - Lambda_k| / max(1, |Lambda_k|) is below
        ``IVP_SINGULARITY_FACTOR * rtol`` (e.g. an undamped resonance).
    NumericalError
        When a mode grows (max_k |Lambda_k| > 1) and max_k |Lambda_k| * rtol exceeds
        ``IVP_GROWTH_LIMIT`` (1e-3): single shooting then cannot resolve the other modes
        under the growing one (strongly unstable systems; use :func:`fourier_periodic`).
        Below it the result is accurate to about rtol * max(1, max_k |Lambda_k|).

    Notes
    -----
    Accuracy (measured for Eq. (49) with the paper's values against
    :func:`fourier_periodic`, errors relative to max |q| = 0.234 and
    max |q'| = 0.140 over the period): q0 and qdot0 agree to 5e-15 and 1.5e-15;
    the dense output q(psi), q'(psi) inside the period to 1.4e-13 and 2.2e-13
    (DOP853's 7th-order interpolant is the limit, not the steps).  With
    rtol = 1e-12 the dense output error is ~1.6e-12, with 1e-10 ~2e-10.
    Cost: ~0.1 s for Eq. (49).

    det(I - Phi) for Eq. (49) with the paper's values is 0.7539994430094857
    here; the paper prints 0.754002004861831665, 3.4e-6 relative higher.
    That is ~1e9 times our integration error, so it is not an accuracy
    effect of this integration (see tests/test_reference.py).
    """
    _check_system(system)
    rtol, atol = _check_tolerances(rtol, atol)
    nd = system.nd
    n = 2 * nd
    x0 = np.zeros((n, n + 1))
    x0[:, :n] = np.eye(n)
    forced = np.zeros(n + 1, dtype=bool)
    forced[n] = True
    end = _integrate(system, x0, forced, rtol, atol).y[:, -1].reshape(n, n + 1)
    phi, yp = end[:, :n], end[:, n]
    growth = float(np.abs(np.linalg.eigvals(phi)).max()) if np.isfinite(phi).all() else np.inf
    lost = growth * max(rtol, np.finfo(float).eps)
    if (growth > 1.0 and not lost <= IVP_GROWTH_LIMIT) or not np.isfinite(yp).all():  # (not <=: also NaN)
        raise NumericalError(
            f"single shooting cannot give this periodic solution: the homogeneous solutions grow by "
            f"{growth:.1e} over one period, which amplifies the integration error (rtol = {rtol:.0e}) to "
            f"~{lost:.1e} of the periodic state (limit IVP_GROWTH_LIMIT = {IVP_GROWTH_LIMIT:.0e}). Use "
            "fourier_periodic or rotortfe.periodic, which do not march over the period."
        )
    i_phi = np.eye(n) - phi
    # mode by mode (rotortfe.floquet.periodicity_rcond): sigma_min / |Phi| would call a
    # strongly growing but non-resonant system singular
    rcond = periodicity_rcond(phi)
    threshold = IVP_SINGULARITY_FACTOR * max(rtol, np.finfo(float).eps)
    if rcond < threshold:
        raise NoUniquePeriodicSolution(
            f"I - Phi(T, 0) is singular within the integration accuracy (min |1 - Lambda| / max(1, |Lambda|) = "
            f"{rcond:.3g} < {threshold:.3g}): the system has no unique periodic solution.",
            rcond=rcond,
            threshold=threshold,
        )
    try:
        y0 = np.linalg.solve(i_phi, yp)
    except np.linalg.LinAlgError:  # exactly singular in floating point, whatever the threshold
        raise NoUniquePeriodicSolution(
            "I - Phi(T, 0) is exactly singular in floating point: the system has no unique periodic solution.",
            rcond=0.0, threshold=threshold) from None
    sol = _integrate(system, y0[:, None], np.ones(1, dtype=bool), rtol, atol, dense_output=True)
    residual = float(np.max(np.abs(sol.y[:, -1] - y0)))
    return IVPPeriodicResult(
        q0=y0[:nd].copy(),
        qdot0=y0[nd:].copy(),
        transition_matrix=phi,
        det_I_minus_Phi=float(np.linalg.det(i_phi)),
        rcond=rcond,
        periodicity_residual=residual,
        rtol=rtol,
        atol=atol,
        _sol=sol.sol,
        _period=system.period,
    )


@dataclass(frozen=True, eq=False, repr=False)
class IVPFloquetResult(FloquetModes):
    """Floquet analysis from the solve_ivp transition matrix, see :func:`floquet_ivp`.

    The fields of :class:`rotortfe.floquet.FloquetModes` (the same ordering of the
    exponents as :func:`rotortfe.floquet`), plus the DOP853 tolerances ``rtol``, ``atol``.
    """

    rtol: float
    atol: float


def floquet_ivp(system, rtol=1e-13, atol=1e-15):
    """Floquet multipliers and exponents of the homogeneous system from :func:`transition_matrix_ivp`.

    Parameters
    ----------
    system : LinearSystem
        F is ignored.
    rtol, atol : float
        DOP853 tolerances, as in :func:`transition_matrix_ivp`.

    Returns
    -------
    IVPFloquetResult
    """
    phi = transition_matrix_ivp(system, rtol=rtol, atol=atol)
    # eigen-decomposition and ordering only (no time finite elements): the package's convention
    lam, eta, vec = floquet_decomposition(phi, system.period)
    return IVPFloquetResult(phi, lam, eta, vec, system.period, rtol, atol)


def exact_hover_exponents(gamma):
    """Analytic Floquet exponents of Eq. (49) in hover (mu = 0), F = 0.

    At mu = 0, Eq. (49) is beta'' + gamma/8 beta' + beta = 0, whose
    exponents are eta = -gamma/16 +/- i sqrt(1 - (gamma/16)^2) (real and
    distinct for gamma > 16).

    Parameters
    ----------
    gamma : float, > 0
        Lock number.

    Returns
    -------
    ndarray, shape (2,), complex
        Sorted by descending real part, then ascending imaginary part.  Im eta is the
        true frequency (per rev), not reduced modulo 2 pi / T as the principal logarithm of
        :func:`rotortfe.floquet` reduces it: compare with floquet's exponents (e.g. by
        :func:`exponent_error`) after ``exponents_from_multipliers(np.exp(2 * np.pi * eta), 2 * np.pi)``
        (:mod:`rotortfe.floquet`).
    """
    gamma = _validate.real(gamma, "gamma", minimum=0.0, strict_min=True)
    a = gamma / 16.0
    if a <= 1.0:
        root = 1j * np.sqrt((1.0 - a) * (1.0 + a))
        eta = np.array([-a + root, -a - root])
    else:
        # the product of the real roots is 1: the small one as 1 / the large one, since -a + sqrt(a^2 - 1)
        # cancelled (gamma = 1e10 gave 0, "marginally stable", for -8e-10) and a^2 overflowed (gamma = 1e300)
        large = a + a * np.sqrt((1.0 - 1.0 / a) * (1.0 + 1.0 / a))
        eta = np.array([-1.0 / large, -large], dtype=complex)
    return eta[exponent_order(eta)]


def _fourier_solve(system, n_harmonics):
    """Collocation solve with n_harmonics; returns (one-sided coefficients (H+1, ND), rcond).

    The unknowns are the complex Fourier coefficients c_k, k = -H..H, of the
    trigonometric interpolant of q on N = 2H + 1 equispaced points; the
    derivatives are exact (i k w c_k, spectral differentiation).  Collocating
    at the N points gives the dense system sum_l E_jl L_jl c_l = F_j with
    E_jl = exp(i k_l w psi_j), L_jl = -(k_l w)^2 M + i k_l w C(psi_j) + K(psi_j).
    It is solved for d_l = (1 + (k_l w)^2) c_l: that column scaling keeps the
    matrix entries O(1) for every H, so roundoff does not grow like H^2 as it
    does with a nodal differentiation matrix D^2 (measured: 1e-15 instead of
    1e-11 at H = 256).  Mathematically the solution is the same.
    """
    nd = system.nd
    n = 2 * n_harmonics + 1
    w = 2 * np.pi / system.period
    psi = system.period * np.arange(n) / n
    kw = w * np.arange(-n_harmonics, n_harmonics + 1)
    e = np.exp(1j * np.outer(psi, kw))
    c = system.damping(psi)
    k = system.stiffness(psi)
    f = system.forcing(psi)
    scale = 1.0 + kw**2
    # lhs[j, a, l, b]: row = equation a at psi_j, column = coefficient b of harmonic l
    op = (
        -(kw**2)[None, :, None, None] * system.M[None, None]
        + 1j * kw[None, :, None, None] * c[:, None]
        + k[:, None]
    ) / scale[None, :, None, None]  # (j, l, a, b)
    lhs = (e[:, :, None, None] * op).transpose(0, 2, 1, 3).reshape(n * nd, n * nd)
    lu, rcond = _rcond(lhs)
    if rcond < RCOND_THRESHOLD:
        raise NoUniquePeriodicSolution(
            f"the Fourier collocation matrix is singular to working precision (rcond = {rcond:.3g} < "
            f"{RCOND_THRESHOLD:g}): the system has no unique periodic solution.",
            rcond=rcond,
            threshold=RCOND_THRESHOLD,
        )
    coef = scipy.linalg.lu_solve(lu, f.reshape(-1).astype(complex)).reshape(n, nd) / scale[:, None]
    h = n_harmonics
    # one-sided: q = Re sum_k spec_k exp(i k w psi); merging c_k and c_-k keeps q exactly real
    spec = np.empty((h + 1, nd), dtype=complex)
    spec[0] = coef[h].real
    spec[1:] = coef[h + 1 :] + np.conj(coef[h - 1 :: -1])
    return spec, rcond


def _evaluate(spec, period, psi, derivative):
    w = 2 * np.pi / period
    k = np.arange(spec.shape[0])
    phase = np.exp(1j * w * np.outer(psi, k))
    if derivative:
        phase = phase * (1j * w * k)
    return np.real(phase @ spec)


@dataclass(frozen=True, eq=False, repr=False)
class FourierPeriodicResult(ReadOnlyArrays):
    """Periodic solution by Fourier collocation, see :func:`fourier_periodic`.

    Attributes
    ----------
    q0 : ndarray, shape (ND,)
        Periodic displacement at psi = 0 (= psi = T).
    qdot0 : ndarray, shape (ND,)
        Periodic velocity at psi = 0 (= psi = T).
    coefficients : ndarray, shape (H + 1, ND), complex
        One-sided Fourier coefficients c_k, k = 0..H:
        q(psi) = Re sum_k c_k exp(i k w psi), w = 2 pi / T; c_k = a_k - i b_k
        for q = a_0 + sum (a_k cos k w psi + b_k sin k w psi).
    n_harmonics : int
        H; the collocation grid has N = 2H + 1 points.
    error_estimate : float or None
        With automatic H: max change of (q, q') on the grid against the
        previous H, relative to max |q| resp. max |q'| (a bound on the error
        of the coarser one, hence conservative for this one).  None when H
        was given.
    rcond : float
        Reciprocal condition number of the collocation matrix.
    period : float
        T.
    """

    q0: np.ndarray
    qdot0: np.ndarray
    coefficients: np.ndarray
    n_harmonics: int
    error_estimate: Any
    rcond: float
    period: float

    def q(self, psi):
        """q(psi), shape (n, ND), for psi of shape (n,) (any real psi)."""
        psi = _validate.azimuths(psi)
        return _evaluate(self.coefficients, self.period, psi, derivative=False)

    def qdot(self, psi):
        """q'(psi), shape (n, ND), the exact derivative of the trigonometric solution."""
        psi = _validate.azimuths(psi)
        return _evaluate(self.coefficients, self.period, psi, derivative=True)


#: q' is measured relative to max(max|q'|, QDOT_FLOOR (2 pi / T) max|q|), the derivative scale of a
#: response of size max|q| at one cycle per period: for a (nearly) constant
#: response max|q'| is roundoff, and a change relative to it would be meaningless.
QDOT_FLOOR = 1.0


def _qdot_scale(qdot, q, period):
    return max(float(np.max(np.abs(qdot))), QDOT_FLOOR * 2.0 * np.pi / period * float(np.max(np.abs(q))))


def _relative_change(new, old, period):
    """Max change of (q, q') on the grid of ``new``, relative to max |q| and to the q' scale (QDOT_FLOOR)."""
    n = 2 * (new.shape[0] - 1) + 1
    psi = period * np.arange(n) / n
    q = _evaluate(new, period, psi, False)
    worst = 0.0
    for derivative in (False, True):
        a = q if not derivative else _evaluate(new, period, psi, True)
        b = _evaluate(old, period, psi, derivative)
        scale = _qdot_scale(a, q, period) if derivative else np.max(np.abs(a))
        if scale > 0:
            worst = max(worst, float(np.max(np.abs(a - b)) / scale))
    return worst


def _check_collocation_memory(n_harmonics, nd):
    """Refuse an H whose dense complex collocation matrix ((2H + 1) ND)^2, with its LU copy, cannot fit in RAM.

    (n_harmonics = 10^6 ran into numpy's MemoryError, or, allocated lazily, toward the kernel's OOM killer.)
    """
    n = (2 * n_harmonics + 1) * nd
    require_size(lambda h: 48 * ((2 * h + 1) * nd) ** 2, n_harmonics,
                 f"n_harmonics = {n_harmonics} ({n} complex unknowns, a dense matrix)", "n_harmonics",
                 physical_memory(), "the collocation is dense; a few tens of harmonics reach roundoff for smooth data")


def fourier_periodic(system, n_harmonics=None, tol=1e-14):
    """Periodic solution of M q'' + C(psi) q' + K(psi) q = F(psi) by Fourier collocation.

    The unknown q is a trigonometric polynomial of degree H (its 2H + 1
    complex Fourier coefficients per DOF); q' and q'' are its exact
    derivatives (spectral differentiation: i k w and -(k w)^2 on the
    coefficients).  Collocating the equation at the N = 2H + 1 equispaced
    points psi_j = j T / N gives one dense linear system of size N ND, solved
    by LU.  For odd N this is the same solution as collocation with the
    nodal Fourier differentiation matrix D (q'' = D^2 q), only with less
    roundoff.  Nothing of the time finite elements or of an ODE integrator
    is used.

    Parameters
    ----------
    system : LinearSystem
    n_harmonics : int >= 1 or None
        H.  None: H = 8, 16, 32, ... 256 until the solution changes by less
        than ``tol`` relative to its maximum (q and q' separately).
    tol : float in (0, 1)
        Convergence tolerance of the automatic choice.

    Returns
    -------
    FourierPeriodicResult

    Raises
    ------
    ConvergenceError
        When H = 256 is reached without meeting ``tol`` (non-smooth or very
        lightly damped systems); ``residual`` holds the last change.
    NoUniquePeriodicSolution
        When the collocation matrix is singular to working precision.

    Notes
    -----
    For analytic coefficients and forcing the error decays geometrically in H.
    Measured for Eq. (49) with the paper's values: max error over the period
    against H = 64, relative to max |q| and max |q'|:

    ====  =========  =========
    H     q          q'
    ====  =========  =========
    2     3.0e-03    1.2e-02
    4     2.2e-06    1.6e-05
    6     9.6e-10    1.0e-08
    8     2.4e-13    3.4e-12
    >=10  ~5e-16     ~1e-15   (roundoff)
    ====  =========  =========

    i.e. about three decades per two harmonics.  Thanks to the scaled unknowns
    (see ``_fourier_solve``) the roundoff floor stays ~1e-15 up to H = 256.
    The automatic choice stops at H = 32 (change 5e-16 from H = 16), in
    ~2 ms; the result is the exact periodic solution to roundoff.
    """
    _check_system(system)
    tol = _validate.real(tol, "tol", minimum=0.0, maximum=1.0, strict_min=True, strict_max=True)
    if n_harmonics is not None:
        n_harmonics = _validate.count(n_harmonics, "n_harmonics", minimum=1)
        _check_collocation_memory(n_harmonics, system.nd)
        spec, rcond = _fourier_solve(system, n_harmonics)
        estimate = None
    else:
        prev = None
        for h in _HARMONICS:
            spec, rcond = _fourier_solve(system, h)
            if prev is not None:
                estimate = _relative_change(spec, prev, system.period)
                if estimate < tol:
                    n_harmonics = h
                    break
            prev = spec
        else:
            raise ConvergenceError(
                f"fourier_periodic did not converge: the relative change from H = {_HARMONICS[-2]} "
                f"to H = {_HARMONICS[-1]} harmonics is {estimate:.3g} >= tol = {tol:g}.",
                residual=estimate,
            )
    zero = np.zeros(1)
    return FourierPeriodicResult(
        q0=_evaluate(spec, system.period, zero, False)[0],
        qdot0=_evaluate(spec, system.period, zero, True)[0],
        coefficients=spec,
        n_harmonics=n_harmonics,
        error_estimate=estimate,
        rcond=rcond,
        period=system.period,
    )


def periodic_error(result, reference):
    """The error that ``periodic(system, tol=...)`` bounds, measured against a reference.

    max over the nodes of |q_h - q| / max|q|, and max over the element ends of
    |q'_h - q'| / max|q'| (q' from the end momenta, Eq. 41; max|q'| floored at
    QDOT_FLOOR (2 pi / T) max|q| for a nearly constant response); the larger of the two.
    A zero reference response is measured absolutely.

    Parameters
    ----------
    result : PeriodicResult
    reference : FourierPeriodicResult or IVPPeriodicResult
        Anything with ``q(psi)`` and ``qdot(psi)`` returning (n, ND), of the same ND and period.
    """
    for name, obj, attrs in (("result", result, ("psi_nodes", "q_nodes", "psi_ends", "qdot_ends", "period")),
                             ("reference", reference, ("q", "qdot"))):
        missing = [a for a in attrs if not hasattr(obj, a)]
        if missing:  # (an int raised AttributeError: 'int' object has no attribute 'q')
            raise InputTypeError(f"`{name}` must be a periodic result with {', '.join(attrs)}; "
                                 f"{type(obj).__name__} has no {', '.join(missing)}.")
    q = reference.q(result.psi_nodes)
    if np.shape(q) != np.shape(result.q_nodes):
        # (a 1-DOF result against a 2-DOF reference broadcast to an "error" of 1.11)
        raise InputError(f"`result` and `reference` must be of the same system: q at the nodes has shape "
                         f"{np.shape(result.q_nodes)} against the reference's {np.shape(q)}.")
    ref_period = getattr(reference, "period", None)
    if ref_period is not None and not np.isclose(ref_period, result.period, rtol=1e-12, atol=0.0):
        raise InputError(f"`result` and `reference` must have the same period, got {result.period!r} "
                         f"and {ref_period!r}.")
    qmax = np.max(np.abs(q))
    eq = np.max(np.abs(result.q_nodes - q)) / qmax if qmax > 0 else np.max(np.abs(result.q_nodes))
    v = reference.qdot(result.psi_ends)
    scale = _qdot_scale(v, q, result.period) if qmax > 0 else np.max(np.abs(v))
    ev = np.max(np.abs(result.qdot_ends - v)) / scale if scale > 0 else np.max(np.abs(result.qdot_ends))
    return float(max(eq, ev))


def exponent_error(exponents, reference_exponents):
    """max_k |eta_h,k - eta_k| (1/rad) over the pairing of the two sets that makes it smallest.

    Both sets must come from principal logarithms (as :func:`rotortfe.floquet` and
    ``np.log(eigvals) / T`` give them); the error that ``floquet(system, tol=...)`` bounds.

    Parameters
    ----------
    exponents, reference_exponents : array_like, shape (n,), complex
        The characteristic exponents (1/rad), in any order.
    """
    a = _validate.array(exponents, "exponents", shape=(None,), allow_complex=True)
    b = _validate.array(reference_exponents, "reference_exponents", shape=(None,), allow_complex=True)
    if a.shape != b.shape or a.size == 0:
        raise InputError(
            f"`exponents` and `reference_exponents` must be non-empty and of equal length, "
            f"got {a.size} and {b.size}."
        )
    # Pair by distance, not by sorting: sorting by real part first swaps the members of
    # repeated or conjugate exponents whose real parts differ only by roundoff.  The
    # bottleneck pairing (smallest max distance) is found by bisection on the distances:
    # a pairing within t exists iff the assignment on the cost [d > t] costs nothing.
    d = np.abs(a[:, None] - b[None, :])
    candidates = np.unique(d)
    lo, hi = 0, candidates.size - 1
    while lo < hi:
        mid = (lo + hi) // 2
        too_far = d > candidates[mid]
        rows, cols = scipy.optimize.linear_sum_assignment(too_far)
        if too_far[rows, cols].any():
            lo = mid + 1
        else:
            hi = mid
    return float(candidates[lo])
