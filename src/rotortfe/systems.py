"""Dynamic systems in the form the time finite elements discretize.

* :class:`LinearSystem`:    M q'' + C(psi) q' + K(psi) q = F(psi)       (Eq. 9, 35)
* :class:`NonlinearSystem`: M q'' + g(q, q', psi) = 0                   (Eq. 8 written so)

psi is the nondimensional time (azimuth, rad); ' is d/dpsi.  Both classes are
immutable; they evaluate their coefficients on arrays of psi in one call so that
the element matrices can be built for all quadrature points at once.
"""

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _validate
from .errors import AccuracyWarning, InputError, InputTypeError, OutsideModelDomain

__all__ = ["LinearSystem", "NonlinearSystem"]


def _mass(M):
    M = _validate.array(M, "M")
    if M.ndim == 0:
        M = M.reshape(1, 1)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        # (an empty M raised numpy's "cond is not defined on empty arrays")
        raise InputError(f"`M` must be a square (ND, ND) array with ND >= 1, got shape {M.shape}.")
    cond = _scaled_condition(M)
    if not np.isfinite(cond) or cond > 1e12:
        raise InputError(
            f"`M` must be invertible (the end velocity is M^-1 times the end momentum, Eq. 34); "
            f"its condition number (after scaling its diagonal to 1) is {cond:.3g} (> 1e12)."
        )
    if cond > MASS_CONDITION_WARN:
        warnings.warn(
            f"`M` is ill-conditioned: its condition number after scaling its diagonal to 1 is {cond:.3g} "
            f"(> {MASS_CONDITION_WARN:.0e}).  The end velocities are M^-1 times the end momentum (Eq. 34), and "
            "its roundoff is amplified: with M = [[1, 1 - e], [1 - e, 1]] q' came out 1e-7, 1e-5 and 1 (relative) "
            "off for cond 2e7, 2e9 and 2e11, on any mesh.  Eliminate the nearly rigid combination of DOFs, "
            "or check the results against a reference (rotortfe.reference).", AccuracyWarning, stacklevel=4)
    return _locked(M)


#: A mass matrix whose condition number (DOFs scaled to a unit diagonal) exceeds this gets an
#: AccuracyWarning when a system is built (the velocities lose digits, :func:`_mass`); above 1e12 it is refused.
MASS_CONDITION_WARN = 1e8


def _scaled_condition(M):
    """cond(D M D), D = diag(|M_ii|)^(-1/2) (where the diagonal is nonzero): invariant to units.

    A change of units of the DOFs (q = D p) scales M as D M D; the raw cond(M) then
    refused diag(1e-7, 1e6) while it accepted diag(1e-6, 1e6), though both are as
    invertible as the identity.
    """
    d = np.abs(np.diag(M))
    if np.all(np.isfinite(d)) and np.all(d > 0):
        s = 1.0 / np.sqrt(d)
        M = s[:, None] * M * s[None, :]
    with np.errstate(all="ignore"):
        return np.linalg.cond(M)


def _locked(a):
    """A read-only copy: a system must not change when the caller's array does (systems are frozen)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _period(period):
    return _validate.real(period, "period", minimum=0.0, strict_min=True)


#: Relative mismatch between psi and psi + T above which a coefficient is not periodic
#: (:meth:`LinearSystem.check_periodic`), and the points psi / T compared.
PERIODICITY_TOL = 1e-8
PERIODICITY_POINTS = (0.2113, 0.5, 0.7887)


def _periodicity_error(name, where, values, period):
    """InputError when ``values`` (2n, ...) differ between its halves (psi and psi + T), else None."""
    values = np.asarray(values, dtype=float)
    half = len(values) // 2  # (slicing: np.split cost 16 of the check's 29 us per coefficient)
    at_psi, shifted = values[:half], values[half:]
    scale = float(np.abs(values).max(initial=0.0))
    gap = float(np.abs(at_psi - shifted).max(initial=0.0))
    if gap > PERIODICITY_TOL * scale:
        return InputError(
            f"`{name}` is not periodic with period T = {period:.6g}: its values{where} at psi and psi + T differ by "
            f"{gap:.3e} (largest entry {scale:.3e}); imposed periodicity and Floquet analysis need coefficients "
            "of period T.  Set the system's `period` to that of its coefficients (e.g. 2 pi / omega for a "
            "forcing cos(omega psi)); if a callable is defined on [0, T] only, evaluate it at psi % T.  "
            "march() over one revolution does not need periodicity (several revolutions do: each repeats "
            "the coefficients of psi in [0, T])."
        )
    return None


def _beyond_the_period(evaluate, psi):
    """evaluate(psi), or None when it fails: a callable may be defined on [0, T] only (then unchecked)."""
    try:
        return evaluate(psi)
    except Exception:  # noqa: BLE001 - user code: any failure beyond T means "cannot check", not an error
        return None


def _shifted_points(period):
    """psi and psi + T at the points of PERIODICITY_POINTS: shape (6,)."""
    psi = np.array(PERIODICITY_POINTS) * period
    return np.concatenate([psi, psi + period])


def _check_periodic(system, functions):
    """Shared body of the systems' ``check_periodic``: ``functions`` are (name, where, f(psi)), checked once.

    Raises the InputError of the first function whose values differ between psi and psi + T;
    a function that fails beyond T is left unchecked.  The result is cached on the system.
    """
    if system.__dict__.get("_periodic_checked"):
        return
    psi = _shifted_points(system.period)
    for name, where, function in functions:
        values = _beyond_the_period(function, psi)
        error = None if values is None else _periodicity_error(name, where, values, system.period)
        if error is not None:
            raise error
    object.__setattr__(system, "_periodic_checked", True)


def _first_nonfinite(jq, jv):
    """Index of the first point whose Jacobians (n, ND, ND) are not finite, or None."""
    if np.isfinite(jq).all() and np.isfinite(jv).all():  # (the method: ~1 us less than np.all)
        return None
    return int(np.flatnonzero(~(np.isfinite(jq).all(axis=(1, 2)) & np.isfinite(jv).all(axis=(1, 2))))[0])


_FLOAT64 = np.dtype(np.float64)


class _Coefficient:
    """A constant array or a callable of psi, evaluated with shape checks.

    ``trailing`` is the shape of one value, e.g. (nd, nd) for C and K, (nd,) for F.
    """

    def __init__(self, value, name, trailing):
        self.name = name
        self.trailing = tuple(trailing)
        if value is None:
            self.const = np.zeros(self.trailing)
            self.func = None
        elif callable(value):
            self.const = None
            self.func = value
        else:
            arr = _validate.array(value, name)
            if arr.ndim == 0 and self.trailing == (1, 1):
                arr = arr.reshape(1, 1)
            elif arr.ndim == 0 and self.trailing == (1,):
                arr = arr.reshape(1)
            if arr.shape != self.trailing:
                raise InputError(f"`{name}` must have shape {self.trailing} (to match M), got {arr.shape}.")
            self.const = _locked(arr)
            self.func = None

    @property
    def is_constant(self):
        return self.func is None

    def __call__(self, psi):
        psi = np.asarray(psi, dtype=float)
        n = psi.size
        if self.func is None:
            return np.broadcast_to(self.const, (n,) + self.trailing)
        # a read-only view: the same azimuths go to C, K and F, and a callable that scaled its argument in
        # place (p *= 2) changed the psi the next one saw (q0 -0.495 for 0.990, without a word)
        arg = psi if psi.ndim == 1 else psi.reshape(-1)
        if arg.flags.writeable:  # (the solvers' grids come read-only: 0.2 us here instead of 0.8)
            arg = arg.view()
            arg.setflags(write=False)
        try:
            out = self.func(arg)
            if type(out) is not np.ndarray or out.dtype != _FLOAT64:  # (the common case skips ~1 us of casts)
                out = np.asarray(out)
                if out.dtype.kind == "c":  # (a cast to float would drop the imaginary part with a ComplexWarning)
                    raise TypeError(f"it returned complex values (dtype {out.dtype}); C, K, F must be real")
                if out.dtype == bool:  # (as for constant arrays: booleans are a slip, not coefficients)
                    raise TypeError("it returned booleans (dtype bool); C, K, F must be real numbers")
                out = out.astype(float, copy=False)
        except (TypeError, ValueError) as exc:
            hint = " (psi is read-only: it is shared by C, K and F; copy it to change it)" if "read-only" in str(exc) else ""
            raise InputTypeError(
                f"`{self.name}` must be a callable of psi (array of shape (n,)) returning an array "
                f"of shape (n, {', '.join(map(str, self.trailing))}); calling it failed: {exc}{hint}"
            ) from exc
        want = (n,) + self.trailing
        if out.shape != want:
            if out.shape == self.trailing and n == 1:  # (the same numbers)
                out = out.reshape(want)
            elif out.shape == self.trailing:
                # one value for all n azimuths was taken as a constant, and lambda p: [[2 + cos(p[0])]]
                # became K = 3 everywhere (q0 0.333 for a periodic response), without a word
                raise InputError(
                    f"`{self.name}`(psi) returned one value of shape {out.shape} for {n} azimuths psi; it must "
                    f"return shape {want}, one value per azimuth: vectorize it over psi (for a constant "
                    f"`{self.name}`, pass the array itself, not a callable)."
                )
            else:
                raise InputError(
                    f"`{self.name}`(psi) must return shape {want} for psi of shape ({n},), got {out.shape}; "
                    "vectorize it over psi."
                )
        # a finite sum means finite entries (inf and NaN propagate); only when the sum is not finite (or
        # overflows) the entries are tested: ~2 us less on each of the three coefficient calls of a solve
        if not math.isfinite(np.add.reduce(out, axis=None)) and not np.isfinite(out).all():
            bad = psi.reshape(-1)[~np.all(np.isfinite(out.reshape(n, -1)), axis=1)]
            raise InputError(f"`{self.name}`(psi) returned non-finite values, first at psi = {float(bad[0])!r}.")
        return out


def system_memo(system, key, compute):
    """``compute()`` once per system, then its stored value (systems are frozen: their data cannot change).

    For the accuracy checks of fixed-mesh solves (the oscillation bound of :func:`rotortfe.floquet.check_oscillation`,
    the data harmonics of :func:`rotortfe.periodic.check_data_resolution`): a study that solves one system on many
    meshes pays them once.  Not pickled (a copy is rebuilt from the fields, :meth:`LinearSystem.__reduce__`).
    """
    memo = system.__dict__.setdefault("_memo", {})
    if key not in memo:
        memo[key] = compute()
    return memo[key]


#: Spread max/min of |diag M| above which DOF units count as differing: the condensation is then
#: equilibrated (:func:`rotortfe.marching._dof_scales`) and M inverted equilibrated (:func:`inverse_mass`).
SCALE_SPREAD = 100.0


def _dof_scales(M):
    """Symmetric scaling 1/sqrt|M_ii| of the DOFs when their units differ, else None.

    A change of units q = D p scales M, C, K as D M D and leaves the physics alone, but the
    element matrices then mix magnitudes: the LU of the interior system pivots by those
    magnitudes, and a 4-DOF system with D = diag(1e-3, 1e-1, 10, 100) came out 6e-9 off
    against 3e-13 unscaled (periodic at (8, 16)).  Scaling the rows and columns of every
    DOF by 1/sqrt|M_ii| (Jacobi) undoes the units.  Only when the diagonal spreads by more
    than SCALE_SPREAD (systems of like DOFs are solved exactly as before), and only where
    every M_ii is nonzero.
    """
    if M.shape[0] == 1:
        return None
    d = np.abs(np.diag(M))
    if not np.all(d > 0) or d.max() <= SCALE_SPREAD * d.min():
        return None
    return 1.0 / np.sqrt(d)


def inverse_mass(M):
    """M^-1 (ND, ND), equilibrated when the DOFs' units differ: W (W M W)^-1 W, W = diag(1 / sqrt|M_dd|).

    LU with partial pivoting picks its pivots by the units: a tridiagonal M in units spread
    from 1e-6 to 1e6 (8 DOFs) came out 9.7e-9 off in its own units, and the element maps of the
    structured route with it 1e-8 (the assembled routes, which do not invert M, 2e-12); equilibrated,
    2.6e-16.  W from :func:`_dof_scales` (None: like DOFs, inverted as before).
    """
    M = np.asarray(M, dtype=float)
    if M.shape[0] == 1:
        return 1.0 / M
    w = _dof_scales(M)
    if w is None:
        return np.linalg.inv(M)
    return w[:, None] * np.linalg.inv(w[:, None] * M * w[None, :]) * w[None, :]


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """Linear periodic system M q'' + C(psi) q' + K(psi) q = F(psi)  (Eq. 9).

    Parameters
    ----------
    M : array_like, shape (ND, ND)
        Constant, invertible inertia matrix.
    C, K : array_like, shape (ND, ND), or callable
        Damping and stiffness.  A callable takes psi, shape (n,), and returns
        shape (n, ND, ND).  Periodic with ``period`` (:meth:`check_periodic`).
    F : array_like, shape (ND,), callable, or None
        Forcing; a callable returns shape (n, ND).  None means F = 0.
    period : float
        Period T of the coefficients in psi (default 2*pi, one revolution).

    A scalar M, C, K, F gives a 1-DOF system.
    """

    M: Any
    C: Any
    K: Any
    F: Any = None
    period: float = 2 * np.pi
    _c: Any = field(init=False, repr=False)
    _k: Any = field(init=False, repr=False)
    _f: Any = field(init=False, repr=False)

    def __post_init__(self):
        M = _mass(self.M)
        nd = M.shape[0]
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "period", _period(self.period))
        for name, attr, shape in (("C", "_c", (nd, nd)), ("K", "_k", (nd, nd)), ("F", "_f", (nd,))):
            coefficient = _Coefficient(getattr(self, name), name, shape)
            object.__setattr__(self, attr, coefficient)
            if coefficient.const is not None and getattr(self, name) is not None:
                # the field holds the system's own read-only copy, not the caller's array
                object.__setattr__(self, name, coefficient.const)

    def __reduce__(self):
        # pickling (process pools, rotortfe.sweep) and deepcopy rebuild the system from its fields,
        # so that the copy is validated and its arrays are read-only again (a plain unpickle
        # bypasses __post_init__ and leaves them writable)
        return (type(self), (self.M, self.C, self.K, self.F, self.period))

    @property
    def nd(self):
        """Number of degrees of freedom ND."""
        return self.M.shape[0]

    @property
    def is_constant(self):
        """True when C and K do not depend on psi."""
        return self._c.is_constant and self._k.is_constant

    @property
    def has_forcing(self):
        return self.F is not None

    def damping(self, psi):
        """C(psi), shape (n, ND, ND) for psi of shape (n,)."""
        return self._c(psi)

    def stiffness(self, psi):
        """K(psi), shape (n, ND, ND)."""
        return self._k(psi)

    def forcing(self, psi):
        """F(psi), shape (n, ND) (zeros when F is None)."""
        return self._f(psi)

    def homogeneous(self):
        """The same system with F = 0 (for Floquet analysis)."""
        return LinearSystem(self.M, self.C, self.K, None, self.period)

    def check_periodic(self):
        """Raise InputError unless C, K and F agree at psi and psi + T (to PERIODICITY_TOL).

        At three interior points psi (a jump at psi = 0, as in a square wave, is periodic):
        a necessary condition, not a proof of periodicity.  It catches the common slip of a
        forcing cos(omega psi) left at the default period 2 pi.  :func:`rotortfe.periodic`,
        :func:`rotortfe.floquet` and the references call it; the result is cached on the
        system.
        """
        if self.__dict__.get("_periodic_checked"):  # (before building the list: ~2 us a call)
            return
        _check_periodic(self, [(name, "", coefficient) for name, coefficient, fixed in (
            ("C", self.damping, self._c.is_constant), ("K", self.stiffness, self._k.is_constant),
            ("F", self.forcing, self._f.is_constant)) if not fixed])  # a constant is periodic

    def state_matrix(self, psi):
        """First-order state matrix A(psi) of x = (q, q'), shape (n, 2ND, 2ND)."""
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        nd = self.nd
        minv = inverse_mass(self.M)
        a = np.zeros((psi.size, 2 * nd, 2 * nd))
        a[:, :nd, nd:] = np.eye(nd)
        a[:, nd:, :nd] = -minv @ self.stiffness(psi)
        a[:, nd:, nd:] = -minv @ self.damping(psi)
        return a


def _as_array(g):
    """g returning an ndarray (a g that returns nested lists is accepted, as by NonlinearSystem.residual)."""
    return lambda q, qdot, psi: np.asarray(g(q, qdot, psi))


def _complex_step_jacobians(g, q, qdot, psi):
    """(dg/dq, dg/dqdot) by complex step, each (n, ND, ND); exact to roundoff for a complex-analytic g."""
    g = _as_array(g)
    n, nd = q.shape
    jq = np.empty((n, nd, nd))
    jv = np.empty((n, nd, nd))
    h = 1e-30
    for k in range(nd):  # loop over the ND directions, vectorized over psi
        dq = np.zeros((n, nd), complex)
        dq[:, k] = 1j * h
        jq[:, :, k] = np.imag(g(q + dq, qdot.astype(complex), psi)) / h
        jv[:, :, k] = np.imag(g(q.astype(complex), qdot + dq, psi)) / h
    return jq, jv


#: Central-difference step, relative to the state's scale: eps^(1/3) balances the truncation
#: error (~step^2) against roundoff (~eps / step).
FD_STEP = float(np.finfo(float).eps ** (1.0 / 3.0))


def _state_scales(x):
    """Per DOF, max over the points of |x[:, k]| (1 where that is 0 or not finite): shape (ND,)."""
    s = np.abs(x).max(axis=0) if x.size else np.ones(x.shape[1:])
    return np.where(np.isfinite(s) & (s > 0.0), s, 1.0)


def _fd_jacobians(g, q, qdot, psi, unit_floor=False):
    """(dg/dq, dg/dqdot) by central differences, each (n, ND, ND); error ~1e-10 relative.

    The step of DOF k is FD_STEP * max(|x_k|, s_k), s_k the scale of x_k over the points of the
    call (:func:`_state_scales`): with the former floor s_k = 1 a DOF in units 1e-3 was perturbed
    by 1e-3 of itself, and the Floquet multipliers of a non-analytic g came out 5.6e-7 off
    (1e-11 unscaled).  ``unit_floor``: s_k = 1 (the complex-step probe, whose states are fixed).
    """
    g = _as_array(g)
    n, nd = q.shape
    jq = np.empty((n, nd, nd))
    jv = np.empty((n, nd, nd))
    sq, sv = (np.ones(nd), np.ones(nd)) if unit_floor else (_state_scales(q), _state_scales(qdot))
    for k in range(nd):
        hq = FD_STEP * np.maximum(sq[k], np.abs(q[:, k]))
        hv = FD_STEP * np.maximum(sv[k], np.abs(qdot[:, k]))
        e = np.zeros((n, nd))
        e[:, k] = hq
        jq[:, :, k] = (g(q + e, qdot, psi) - g(q - e, qdot, psi)) / (2 * hq[:, None])
        e[:, k] = hv
        jv[:, :, k] = (g(q, qdot + e, psi) - g(q, qdot - e, psi)) / (2 * hv[:, None])
    return jq, jv


# Probe of the complex-step Jacobian: fixed pseudo-random states of both signs (np.maximum or
# np.where can be right on one side of 0 only), every DOF perturbed, magnitudes spread over
# _PROBE_DECADES (a freeplay spring acting beyond |q| = 0.8 passed 4 probes in [-1, 1], and its
# complex-step dg/dq was 1.96 for 6 at q = 1.3: a wrong stability verdict).
_PROBE_POINTS = 12
_PROBE_DECADES = (-2.0, 1.0)
_PROBE_SEED = 20240607
_PROBE_RTOL = 1e-5  # central differences are good to ~1e-10 relative: 1e-5 leaves a wide margin
_PROBE_GTOL = 1e-8  # floor relative to |g|: FD roundoff is ~eps |g| / h = 2e-10 |g|


def _probe_states(nd, period):
    """The fixed probe states q, qdot (_PROBE_POINTS, ND) and psi (_PROBE_POINTS,) of the Jacobian checks."""
    rng = np.random.default_rng(_PROBE_SEED)
    shape = (_PROBE_POINTS, nd)
    q = rng.choice([-1.0, 1.0], shape) * 10.0 ** rng.uniform(*_PROBE_DECADES, shape)
    qdot = rng.choice([-1.0, 1.0], shape) * 10.0 ** rng.uniform(*_PROBE_DECADES, shape)
    return q, qdot, rng.uniform(0.0, period, _PROBE_POINTS)


def _probe(g, candidate, nd, period, rtol):
    """Compare ``candidate(q, qdot, psi) -> (dg_dq, dg_dqdot)`` with central differences of g at fixed probe states.

    The states: _PROBE_POINTS pseudo-random (q, qdot) of both signs and magnitudes over
    _PROBE_DECADES, psi in [0, period).  Returns (excess, given, fd, tol, states), excess
    (n, ND, 2 ND) = |given - fd| / tol with tol (ND,) = rtol times that equation's largest |fd|
    plus _PROBE_GTOL times its largest |g|; or None if g or the candidate fails (raises,
    returns a wrong shape or non-finite values) there: then nothing can be said.
    """
    shape = (_PROBE_POINTS, nd)
    q, qdot, psi = _probe_states(nd, period)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")  # e.g. the ComplexWarning of a cast to float: caught below
            g0 = np.asarray(g(q, qdot, psi), dtype=float)
            jq, jv = candidate(q, qdot, psi)
            # (complex kept: cast to float, the imaginary part of a wrong complex Jacobian passed the check)
            given = np.concatenate([np.asarray(jq), np.asarray(jv)], axis=2)
            given = given if given.dtype.kind == "c" else given.astype(float)
            fd = np.concatenate(_fd_jacobians(g, q, qdot, psi, unit_floor=True), axis=2)
    except Exception:  # noqa: BLE001 - any failure: cannot be checked here
        return None
    if g0.shape != shape or given.shape != (*shape, 2 * nd) or not (np.isfinite(given).all() and np.isfinite(fd).all()):
        return None
    tol = rtol * np.abs(fd).max(axis=(0, 2)) + _PROBE_GTOL * np.abs(g0).max(axis=0)  # (ND,) per equation
    excess = np.abs(given - fd) / np.maximum(tol, np.finfo(float).tiny)[None, :, None]
    return excess, given, fd, tol, (q, qdot, psi)


def _complex_step_ok(g, nd, period):
    """Is the complex-step Jacobian of g right, i.e. is g complex-analytic?

    Propagating an imaginary part is not enough: np.abs, np.maximum, np.where or a
    cast to float keep (or drop) it with the wrong derivative.  So compare with
    central differences at the probe states (:func:`_probe`), per equation, against a
    tolerance relative to that equation's Jacobian and g.  A g that fails or is not finite
    at the probe states cannot be checked: finite differences then, which need no
    analyticity.
    """
    probe = _probe(g, lambda q, v, p: _complex_step_jacobians(g, q, v, p), nd, period, _PROBE_RTOL)
    return probe is not None and bool((probe[0] <= 1.0).all())


_JACOBIAN_RTOL = 1e-4  # a user's analytic Jacobian against central differences (~1e-10): wrong, not inexact


def _check_analytic_jacobian(g, jacobian, nd, period):
    """Raise InputError if ``jacobian`` disagrees with central differences of g at the probe states.

    As :func:`_complex_step_ok` (:func:`_probe`), with the relative tolerance _JACOBIAN_RTOL.  A
    g or jacobian that fails at the probe states cannot be checked there, and is left to the
    calls of the solvers, which check shapes and finiteness.
    """
    probe = _probe(g, jacobian, nd, period, _JACOBIAN_RTOL)
    if probe is None:
        return
    excess, given, fd, tol, (q, qdot, psi) = probe
    k, i, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
    if excess[k, i, j] <= 1.0:
        return
    wrt = f"q[{j}]" if j < nd else f"q'[{j - nd}]"
    raise InputError(
        f"`jacobian` disagrees with central differences of `g`: dg[{i}]/d{wrt} = {given[k, i, j]:.6g} against "
        f"{fd[k, i, j]:.6g} at psi = {psi[k]:.4g}, q = {np.round(q[k], 4).tolist()}, q' = {np.round(qdot[k], 4).tolist()} "
        f"(tolerance {tol[i]:.1e} for equation {i}).  Newton would converge slowly with it, and linearize/floquet "
        "take it as exact.  Correct it (order: dg_dq[:, i, k] = dg_i/dq_k), or leave `jacobian` out (complex step or "
        "finite differences), or pass check_jacobian=False if it is right where the solution goes."
    )


#: Relative disagreement of ``g_and_jacobian`` with ``g`` and ``jacobian`` at the probe states above
#: which :class:`NonlinearSystem` refuses it (they are meant to be the same formulas: roundoff only).
_SAME_TOL = 1e-8


def _check_g_and_jacobian(g, jacobian, g_and_jacobian, nd, period):
    """Raise InputError if ``g_and_jacobian`` disagrees with ``g`` or ``jacobian`` at the probe states.

    Newton calls ``g_and_jacobian`` and the march's residuals call ``g``: a g_and_jacobian
    returning 2 g (a right Jacobian beside it) gave the periodic solution of q'' + 2 g = 0
    without a word (q0 = 0.636 for 0.869).  Per output and equation, relative to the largest
    |value| there; left unchecked where any of the three fails at the probe states.
    """
    q, qdot, psi = _probe_states(nd, period)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            separate = [np.asarray(g(q, qdot, psi), dtype=float), *(np.asarray(j, dtype=float) for j in jacobian(q, qdot, psi))]
            together = [np.asarray(x, dtype=float) for x in g_and_jacobian(q, qdot, psi)]
    except Exception:  # noqa: BLE001 - any failure: cannot be checked here
        return
    if len(together) != 3 or any(a.shape != b.shape or not np.isfinite(a).all() or not np.isfinite(b).all()
                                 for a, b in zip(separate, together)):
        return
    for name, a, b in zip(("g", "dg_dq", "dg_dqdot"), separate, together):
        scale = np.abs(a).reshape(_PROBE_POINTS, nd, -1).max(axis=(0, 2))  # (ND,): per equation
        diff = np.abs(a - b).reshape(_PROBE_POINTS, nd, -1)
        excess = diff / np.maximum(_SAME_TOL * scale, np.finfo(float).tiny)[None, :, None]
        if excess.max() > 1.0:
            k, i, _ = np.unravel_index(int(np.argmax(excess)), excess.shape)
            raise InputError(
                f"`g_and_jacobian` disagrees with `{'g' if name == 'g' else 'jacobian'}`: its {name} of equation {i} "
                f"differs by {diff[k, i].max():.3g} (relative "
                f"{excess.max() * _SAME_TOL:.1e}) at psi = {psi[k]:.4g}, q = {np.round(q[k], 4).tolist()}, "
                f"q' = {np.round(qdot[k], 4).tolist()}.  Both must be the same functions (Newton calls "
                "g_and_jacobian, the residuals g); or pass check_jacobian=False if they agree where the solution goes."
            )


def _describe(value):
    """'ndarray of shape (3, 3)', 'tuple of length 3', 'NoneType': what a callable returned."""
    if isinstance(value, np.ndarray):
        return f"ndarray of shape {value.shape}"
    if isinstance(value, (tuple, list)):
        return f"{type(value).__name__} of length {len(value)}"
    return type(value).__name__


def _checked_jacobians(out, n, nd, name, psi):
    """The pair (dg/dq, dg/dqdot) returned by a user's ``name``, checked: each (n, ND, ND) and finite.

    Cheap (Newton's hot path): an unpacking, two shape comparisons and np.isfinite.
    """
    want = (n, nd, nd)
    try:
        jq, jv = out
        jq, jv = np.asarray(jq), np.asarray(jv)
        if jq.dtype.kind == "c" or jv.dtype.kind == "c":
            # (dtype=float dropped the imaginary part with only numpy's ComplexWarning, and the
            # constructor's check, which silences warnings, passed it)
            if np.any(jq.imag != 0) or np.any(jv.imag != 0):
                raise InputTypeError(f"`{name}` returned complex values for real q, q', psi: the Jacobian of a "
                                     "real g must be real.")
            jq, jv = jq.real, jv.real
        jq = np.asarray(jq, dtype=float)
        jv = np.asarray(jv, dtype=float)
    except InputTypeError:
        raise
    except (TypeError, ValueError):
        raise InputError(
            f"`{name}` must return a pair (dg_dq, dg_dqdot) of arrays of shape {want}, got {_describe(out)}."
        ) from None
    if jq.shape != want or jv.shape != want:
        raise InputError(
            f"`{name}` must return dg_dq and dg_dqdot of shape {want} (n, ND, ND) for {n} points, "
            f"got {jq.shape} and {jv.shape}."
        )
    k = _first_nonfinite(jq, jv)
    if k is not None:
        raise OutsideModelDomain(f"`{name}` returned non-finite values (NaN or inf), first at psi = {float(psi[k])!r}.")
    return jq, jv


@dataclass(frozen=True, eq=False)
class NonlinearSystem:
    """Nonlinear system M q'' + g(q, q', psi) = 0 with ND degrees of freedom.

    Parameters
    ----------
    M : array_like, shape (ND, ND)
        Constant, invertible inertia matrix.
    g : callable
        ``g(q, qdot, psi)`` with q, qdot of shape (n, ND) and psi of shape (n,),
        returning shape (n, ND).  Periodic in psi with ``period`` (:meth:`check_periodic`).
    jacobian : callable or None
        ``jacobian(q, qdot, psi) -> (dg_dq, dg_dqdot)``, each (n, ND, ND)
        (``[:, i, k] = dg_i/dx_k``); checked for shape and finiteness at every
        call.  When None the Jacobian is taken by complex step (exact to
        roundoff) if g is complex-analytic, else by central finite differences
        (~1e-10 relative; the step of each DOF relative to its scale over the
        points of the call).  Complex step needs g complex-analytic in q and
        qdot: ``np.abs``, ``np.maximum``/``np.minimum``, ``np.where`` or other
        comparisons on the states and casts to real (``np.asarray(q,
        dtype=float)``, ``np.real``) generally give a wrong complex-step
        derivative.  The constructor checks it: it compares the complex-step
        Jacobian with central differences at 12 fixed probe states (q, qdot of
        both signs and magnitudes 0.01 to 10, psi in [0, period)) and uses finite
        differences if they disagree or g cannot be evaluated there.  It cannot
        see a non-analytic term inactive at all of those states, nor one small
        against the other terms of its equation (a DOF in much smaller units):
        give ``jacobian`` for such a g.
    period : float
        Period T in psi (default 2*pi).
    g_and_jacobian : callable or None
        Optional ``g_and_jacobian(q, qdot, psi) -> (g, dg_dq, dg_dqdot)``, shapes
        (n, ND), (n, ND, ND), (n, ND, ND): both at once, for models whose residual
        and Jacobian share most of their work (the flap-lag blade's span
        integrals).  Newton's iteration calls it where it needs both at one point.
        It must agree with ``g`` and ``jacobian``; needs ``jacobian``.
    check_jacobian : bool
        Compare a given ``jacobian`` with central differences of ``g`` at the probe states
        above (default True) and raise InputError naming the worst entry if they disagree
        by more than 1e-4 of that equation's Jacobian: Newton would only converge slower,
        but :func:`rotortfe.linearize` and so the Floquet exponents take it as exact.  A given
        ``g_and_jacobian`` is compared there with ``g`` and ``jacobian`` too (to 1e-8 relative).  A g
        or jacobian that fails at the probe states is not checked.  The package's flap-lag
        blade passes False (its Jacobian is tested against complex step in the test suite,
        and the trim builds many systems).

    Attributes
    ----------
    jacobian_method : {'analytic', 'complex-step', 'finite-difference'}
        How :meth:`jacobians` differentiates g (see ``jacobian``).
    """

    M: Any
    g: Callable
    jacobian: Callable | None = None
    period: float = 2 * np.pi
    g_and_jacobian: Callable | None = None
    check_jacobian: bool = True
    jacobian_method: str = field(init=False)

    def __post_init__(self):
        M = _mass(self.M)
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "period", _period(self.period))
        if not callable(self.g):
            raise InputTypeError("`g` must be a callable g(q, qdot, psi) returning shape (n, ND).")
        if self.jacobian is not None and not callable(self.jacobian):
            raise InputTypeError("`jacobian` must be None or a callable returning (dg_dq, dg_dqdot).")
        if self.g_and_jacobian is not None and not callable(self.g_and_jacobian):
            raise InputTypeError("`g_and_jacobian` must be None or a callable returning (g, dg_dq, dg_dqdot).")
        if self.g_and_jacobian is not None and self.jacobian is None:
            raise InputError("`g_and_jacobian` needs `jacobian` too: the two must be the same analytic Jacobian.")
        if not isinstance(self.check_jacobian, (bool, np.bool_)):
            raise InputTypeError(f"`check_jacobian` must be True or False, got {self.check_jacobian!r}.")
        if self.jacobian is not None:
            method = "analytic"
            if self.check_jacobian:
                _check_analytic_jacobian(self.g, self.jacobian, M.shape[0], self.period)
                if self.g_and_jacobian is not None:
                    _check_g_and_jacobian(self.g, self.jacobian, self.g_and_jacobian, M.shape[0], self.period)
        elif _complex_step_ok(self.g, M.shape[0], self.period):
            method = "complex-step"
        else:
            method = "finite-difference"
        object.__setattr__(self, "jacobian_method", method)

    def __setstate__(self, state):
        # unpickling and deepcopy bypass __post_init__ (whose Jacobian checks are not repeated):
        # restore the fields and make M read-only again
        for name, value in state.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "M", _locked(self.M))

    @property
    def nd(self):
        return self.M.shape[0]

    def check_periodic(self):
        """Raise InputError unless g agrees at psi and psi + T, at the states 0 and 0.1 (cached).

        As :meth:`LinearSystem.check_periodic`: a necessary condition only.
        """
        def at_state(x):
            return lambda psi: self.residual(np.full((psi.size, self.nd), x), np.full((psi.size, self.nd), x), psi)

        _check_periodic(self, [("g", f" at q = q' = {x:g}", at_state(x)) for x in (0.0, 0.1)])

    def residual(self, q, qdot, psi):
        """g(q, qdot, psi), shape (n, ND), checked for shape and finiteness."""
        psi = np.asarray(psi, dtype=float).reshape(-1)
        return self._checked(self.g(q, qdot, psi), np.size(psi), "g", "", (q, qdot, psi))

    def _checked(self, out, n, name, what, at=None):
        out = np.asarray(out)
        if out.dtype.kind not in "fciub":
            # (an object array died in numpy's "ufunc 'isfinite' not supported"; converted here, the
            # Newton solve then failed with a misleading NoUniquePeriodicSolution)
            raise InputTypeError(f"`{name}` must return an array of real numbers (float64), got dtype {out.dtype}.")
        if out.dtype.kind == "c":
            # (a forcing written A exp(1j w psi) without .real: periodic() died in a raw numpy casting
            # error, march() returned a complex q_end)
            if np.any(out.imag != 0):
                raise InputTypeError(f"`{name}` returned complex values (dtype {out.dtype}) for real q, q', psi: "
                                     "g must be real (take the real part of a complex forcing).")
            out = out.real
        if out.dtype.kind == "f" and out.dtype.itemsize < 8:
            # (a float32 g left Newton stalled at residual 5e-10 with a message blaming the Jacobian and a fold)
            raise InputTypeError(f"`{name}` returned {out.dtype} values: the periodic and marching solvers need g "
                                 "in double precision (its roundoff sets the residual Newton can reach); return float64.")
        if out.shape != (n, self.nd):
            raise InputError(f"`{name}` must return {what}shape ({n}, {self.nd}), got {out.shape}.")
        if not np.all(np.isfinite(out)):
            where = ""
            if at is not None:  # (the Jacobian's message named the state; g's named nothing)
                k = int(np.flatnonzero(~np.all(np.isfinite(out), axis=1))[0])
                q, qdot, psi = (np.asarray(a, dtype=float) for a in at)
                where = f" at psi = {float(psi[k])!r}, q = {q[k].tolist()}, q' = {qdot[k].tolist()}"
            raise OutsideModelDomain(f"`{name}` returned non-finite values (NaN or inf){where}.")
        return out

    def residual_and_jacobians(self, q, qdot, psi):
        """(g, dg/dq, dg/dqdot) at the same points: shapes (n, ND), (n, ND, ND), (n, ND, ND).

        One call of ``g_and_jacobian`` when the system has it, else :meth:`residual`
        and :meth:`jacobians`.
        """
        if self.g_and_jacobian is None:
            return (self.residual(q, qdot, psi), *self.jacobians(q, qdot, psi))
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        psi = np.asarray(psi, dtype=float).reshape(-1)
        out = self.g_and_jacobian(q, qdot, psi)
        n, nd = psi.size, self.nd
        try:
            g, jq, jv = out
        except (TypeError, ValueError):
            raise InputError(
                f"`g_and_jacobian` must return a triple (g, dg_dq, dg_dqdot) of shapes ({n}, {nd}), "
                f"({n}, {nd}, {nd}), ({n}, {nd}, {nd}), got {_describe(out)}."
            ) from None
        return (self._checked(g, n, "g_and_jacobian", "g of ", (q, qdot, psi)),
                *_checked_jacobians((jq, jv), n, nd, "g_and_jacobian", psi))

    def jacobians(self, q, qdot, psi):
        """(dg/dq, dg/dqdot), each of shape (n, ND, ND)."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        psi = np.asarray(psi, dtype=float).reshape(-1)
        if self.jacobian_method == "analytic":
            return _checked_jacobians(self.jacobian(q, qdot, psi), q.shape[0], self.nd, "jacobian", psi)
        if self.jacobian_method == "complex-step":
            jq, jv = _complex_step_jacobians(self.g, q, qdot, psi)
        else:
            jq, jv = _fd_jacobians(self.g, q, qdot, psi)
        k = _first_nonfinite(jq, jv)
        if k is not None:
            # g not differentiable there (sqrt(q) at q <= 0, ...): a NaN Jacobian made Newton's
            # linear solve report a resonance (rcond 0)
            raise OutsideModelDomain(
                f"the {self.jacobian_method} Jacobian of `g` is not finite at psi = {float(psi[k])!r}, "
                f"q = {q[k].tolist()}, q' = {qdot[k].tolist()}: g is not differentiable there (or not defined "
                "nearby).  Give g a form that is smooth at the states Newton visits, or an analytic `jacobian`."
            )
        return jq, jv
