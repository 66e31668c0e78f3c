r"""Trim of the flap-lag rotor in steady level flight: controls, inflow and the periodic response.

Two methods (issue 4), both wrapped around a periodic solution of the nonlinear
flap-lag equations (:func:`rotortfe.models.flap_lag`):

``method='moment'`` (defined exactly so)
    C_T = sigma (C_T/sigma), sigma = 0.05, C_T/sigma = 0.1; the disk is tilted forward
    by tan(alpha) = (1/2)(f/A) mu^2 / C_T with f/A = 0.01; the uniform inflow solves
    lambda = mu tan(alpha) + C_T / (2 sqrt(mu^2 + lambda^2)); then theta0, theta1c,
    theta1s are found such that the periodic response has period-averaged
    blade-element C_T/sigma = 0.1 and beta1c = beta1s = 0.

``method='propulsive'`` (the paper's nine equations, after Panda & Chopra)
    Unknowns theta0, theta1c, theta1s, lambda, alpha (shaft tilt, forward positive),
    phi_s (shaft roll toward the advancing side, positive) and beta0, beta1c, beta1s.
    Equations, forces per rho pi R^2 (Omega R)^2, moments per rho pi R^3 (Omega R)^2,
    in hub (shaft) axes, D = (1/2)(f/A) mu^2 / cos^2(alpha) the fuselage drag -- the vertical,
    longitudinal and lateral forces, the pitch and roll moments about the c.g. and the momentum
    inflow:

    .. math::

        C_T - D\sin\alpha - C_W\cos\alpha\cos\phi_s &= 0, \\
        C_H + D\cos\alpha - C_W\sin\alpha\cos\phi_s &= 0, \\
        C_Y + C_W\sin\phi_s &= 0, \\
        h\,C_H + x_{cg} C_T + C_{My} &= 0, \\
        -y_{cg} C_T - h\,C_Y + C_{Mx} &= 0, \\
        \lambda - \mu\tan\alpha - C_T/(2\sqrt{\mu^2+\lambda^2}) &= 0

    and the three flapping equations: (beta0, beta1c, beta1s) are the harmonics of
    the periodic solution of Eq. (8) at these controls -- the periodic solver
    satisfies them exactly, so scipy.optimize.root works on the other six.
    C_T, C_H (aft), C_Y (advancing side) are sigma/2 times the period average of the
    span-integrated section force in hub axes; C_Mx, C_My are the hub moments of the
    root springs and dampers, (a sigma / gamma) < (omega_beta^2 beta + 2 zeta_beta nu_beta beta') e_beta
    + (nu_zeta^2 zeta + 2 zeta_zeta nu_zeta zeta') z1 >, with omega_beta^2 = nu_beta^2 - 1 and
    e_beta = (sin psi, -cos psi, 0) the flap-hinge axis.  Neglected: tail rotor,
    fuselage lift and moments, lateral flight-path components (the hub frame is
    rolled about the flight direction first, then pitched, so the air seen by the
    hub is exactly (mu, 0, -lambda)).

Helicopter data (not in the paper; standard values, all parameters):
solidity sigma = 0.05, weight coefficient C_W/sigma = 0.1 (= the paper's
C_T/sigma), equivalent flat-plate area f/A = 0.01, hub height above the c.g.
h = 0.2 R, c.g. on the shaft (x_cg = y_cg = 0).

Here mu is the advance ratio in the hub plane, mu = V cos(alpha) / (Omega R).
"""

import contextvars
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.optimize import brentq, root

from .. import _validate
from .._memo import last_psi
from .._results import ReadOnlyArrays
from ..errors import ConvergenceError, InputError, InputTypeError, NumericalError
from .aero import reverse_flow_radius, section_loads, section_velocities, span_rule
from .flaplag import flap_lag, flap_lag_model

__all__ = ["Trim", "harmonics", "moment_trim_inflow", "rotor_loads", "trim"]

_N_AVG = 64  # azimuth points of the period averages (see _azimuth_rule for the loads)


def harmonics(q_func, period=2 * np.pi, n=_N_AVG):
    """Mean and first harmonics of a periodic q(psi).

    Parameters
    ----------
    q_func : callable psi (n,) -> (n, ND)
    period : float, > 0
    n : int, >= 3
        Uniform sample points.  Harmonics of q above n - 2 alias onto the first (n = 2 doubled
        q1c; n = 0 gave NaN).

    Returns
    -------
    (q0, q1c, q1s) : tuple of ndarray, each (ND,)
        q = q0 + q1c cos(psi) + q1s sin(psi) + ... (psi scaled so that one period is 2 pi).
    """
    period = _validate.real(period, "period", minimum=0.0, strict_min=True)
    n = _validate.count(n, "n", minimum=3)
    if not callable(q_func):
        raise InputTypeError(f"`q_func` must be a callable psi (n,) -> (n, ND), got {type(q_func).__name__}.")
    psi = np.arange(n) * period / n
    w = 2 * np.pi * psi / period
    # (a 1-D q_func output broadcast against the (n, 1) weights into (n, n) garbage)
    q = _validate.array(q_func(psi), "q_func(psi)", shape=(n, None))
    return q.mean(axis=0), 2 * (q * np.cos(w)[:, None]).mean(axis=0), 2 * (q * np.sin(w)[:, None]).mean(axis=0)


def rotor_loads(model, q_func, qdot_func, n=_N_AVG, breaks=None):
    """Period-averaged rotor force and hub-moment coefficients per solidity.

    Parameters
    ----------
    model : FlapLag or NonlinearSystem
        ``system.g.__self__`` of a flap-lag system, or that system.
    q_func, qdot_func : callable psi (n,) -> (n, 2)
        The periodic solution.
    n : int
        Azimuth points of the average (about; :func:`_azimuth_rule`).
    breaks : array_like, optional
        Azimuths (rad) where the solution is not smooth, e.g. the element ends of a
        finite-element solution (its q' jumps there); the average is split there too.
        Default: the ``psi_ends`` of the result ``q_func`` is a method of, if any
        (``rotor_loads(model, sol.q, sol.qdot)`` of a finite-element ``sol``).

    Returns
    -------
    dict of float
        ``CT``, ``CH``, ``CY`` (thrust up the shaft, drag force aft, side force to the
        advancing side) and ``CMx``, ``CMy`` (hub roll and pitch moments), all divided by
        sigma; C_T/sigma = (1/2) < int_0^1 (F_n cos beta - F_z sin beta sin zeta) dr >.
    """
    given, model = model, flap_lag_model(model)  # (a Trim's system too: its g is a method of the FlapLag)
    if model is None:
        raise InputTypeError(f"`model` must be a FlapLag model (``system.g.__self__`` of a flap-lag system, or the "
                             f"system itself), got {type(given).__name__}.")
    blade = model.blade
    if breaks is None:
        breaks = getattr(getattr(q_func, "__self__", None), "psi_ends", None)
    psi, weights = _azimuth_rule(blade, q_func, qdot_func, n, breaks)
    q, v = np.asarray(q_func(psi)), np.asarray(qdot_func(psi))
    b, z, bd, zd = q[:, 0], q[:, 1], v[:, 0], v[:, 1]
    r_star = reverse_flow_radius(b, z, zd, psi, blade.mu, blade.inflow)
    r, w = span_rule(r_star, blade.n_span)
    u_t, u_p = section_velocities(b[:, None], z[:, None], bd[:, None], zd[:, None], psi[:, None], r,
                                  blade.mu, blade.inflow)
    f_n, f_z, _ = section_loads(u_t, u_p, model.pitch(psi)[:, None], blade.c0, blade.c1, blade.d0, blade.d1, blade.d2)
    fn, fz = np.sum(w * f_n, axis=1), np.sum(w * f_z, axis=1)
    cb, sb, cz, sz, cp, sp = np.cos(b), np.sin(b), np.cos(z), np.sin(z), np.cos(psi), np.sin(psi)
    # section force F_n z1 + F_z y1 in hub axes; z1 = Rz(psi)(-sb, 0, cb), y1 = Rz(psi)(-cb sz, cz, -sb sz)
    ex, ey = -sb * fn - cb * sz * fz, cz * fz
    fx, fy, fzh = cp * ex - sp * ey, sp * ex + cp * ey, cb * fn - sb * sz * fz
    # root spring/damper moments on the hub, per I Omega^2
    mb = (model.nu_beta**2 - 1.0) * b + 2 * model.zeta_beta * model.nu_beta * bd
    mz = model.nu_zeta**2 * z + 2 * model.zeta_zeta * model.nu_zeta * zd
    mx = mb * sp + mz * (-sb * cp)
    my = -mb * cp + mz * (-sb * sp)
    k = model.a / model.gamma
    return {"CT": 0.5 * (weights @ fzh), "CH": 0.5 * (weights @ fx), "CY": 0.5 * (weights @ fy),
            "CMx": k * (weights @ mx), "CMy": k * (weights @ my)}


def _reverse_flow_radius_at(blade, q_func, qdot_func, psi):
    q, v = np.asarray(q_func(psi)), np.asarray(qdot_func(psi))
    return np.real(reverse_flow_radius(q[:, 0], q[:, 1], v[:, 1], psi, blade.mu, blade.inflow))


def _azimuth_rule(blade, q_func, qdot_func, n, breaks=None):
    """Nodes psi and weights (summing to 1) of the period averages of :func:`rotor_loads`.

    The loads are smooth in psi except where the reverse-flow radius r* crosses the
    blade root or tip: the span integral's reverse-flow piece starts there like a
    power of (psi - psi_0), a kink in a high derivative.  The uniform trapezoid rule
    (spectral for smooth periodic data) is only third order across it: with 64 points
    C_T/sigma was 2.6e-7 off at mu = 0.5, the trim controls 1e-7 to 1.3e-6 off while the
    trim equations met 1e-10.  So the crossings are located (sign changes of r* on n
    uniform points, refined by regula falsi on the solution, all crossings at once) and
    the period is split there into Gauss-Legendre pieces of about n points in all, and
    at ``breaks`` (where the solution itself has kinks); with neither (hover, or r*
    never on the blade, and a smooth solution) the uniform rule is kept.  The crossings
    need about 1e-6 rad: misplacing a kink of this order by d changes the average by ~d^3.
    """
    psi = np.arange(n) * 2 * np.pi / n
    r = _reverse_flow_radius_at(blade, q_func, qdot_func, psi)
    cuts = []
    for edge in (0.0, 1.0):
        side = r > edge
        i = np.flatnonzero(side != np.roll(side, -1))
        if i.size:
            cuts.extend(_refined_crossings(blade, q_func, qdot_func, edge, psi[i], psi[i] + 2 * np.pi / n,
                                           r[i] - edge, r[(i + 1) % n] - edge))
    if breaks is not None:
        cuts.extend(np.mod(np.asarray(breaks, dtype=float), 2 * np.pi))
    if not cuts:
        return psi, np.full(n, 1.0 / n)
    cuts = np.unique(np.round(cuts, 12))  # element ends 0 and 2 pi coincide
    ends = np.append(cuts, cuts[0] + 2 * np.pi)
    nodes, weights = [], []
    for lo, hi in zip(ends[:-1], ends[1:]):
        t, w = _gauss(max(8, int(round(n * (hi - lo) / (2 * np.pi)))))
        nodes.append(lo + 0.5 * (hi - lo) * (t + 1.0))
        weights.append(0.5 * (hi - lo) * w / (2 * np.pi))
    return np.concatenate(nodes) % (2 * np.pi), np.concatenate(weights)


def _refined_crossings(blade, q_func, qdot_func, edge, a, b, fa, fb, tol=1e-10, max_steps=8):
    """Roots of r*(psi) - edge bracketed by [a, b] (arrays), by Illinois regula falsi, vectorized.

    One evaluation of the solution per step for all brackets; r* is smooth there, so a
    few steps reach |r* - edge| <= tol (psi to ~tol / |dr*/dpsi|).  Not
    scipy.optimize.elementwise.find_root (same roots): its overhead is ~2.2 ms a call,
    and warm studies.flaplag.stability(0.3, 1.4) took 97-102 ms with it against 67-68 ms.
    """
    c = a
    for _ in range(max_steps):
        c = b - fb * (b - a) / (fb - fa)
        fc = _reverse_flow_radius_at(blade, q_func, qdot_func, c) - edge
        if np.max(np.abs(fc)) <= tol:
            break
        # the root stays bracketed by (a, b) <- (b, c) if f changed sign, else (a, c); Illinois
        # halves f(a) when a is kept, so that one end cannot stay for ever
        swap = np.sign(fc) != np.sign(fb)
        a, fa = np.where(swap, b, a), np.where(swap, fb, 0.5 * fa)
        b, fb = c, fc
    return list(np.mod(c, 2 * np.pi))


@lru_cache(maxsize=64)
def _gauss(m):
    return np.polynomial.legendre.leggauss(m)


def moment_trim_inflow(mu, ct, f_over_a):
    """(lambda, alpha) of the moment trim: tan alpha = f/A mu^2 / (2 C_T), lambda from momentum theory.

    mu >= 0 (advance ratio), ct > 0 (thrust coefficient C_T), f_over_a >= 0; lambda solves
    lambda = mu tan alpha + C_T / (2 sqrt(mu^2 + lambda^2)).
    """
    mu = _validate.real(mu, "mu", minimum=0.0)
    ct = _validate.real(ct, "ct", minimum=0.0, strict_min=True)
    f_over_a = _validate.real(f_over_a, "f_over_a", minimum=0.0)
    tan_a = 0.5 * f_over_a * mu**2 / ct
    f = lambda lam: lam - mu * tan_a - ct / (2 * np.sqrt(mu**2 + lam**2))
    # f < 0 at the lower end (C_T > 0), and f > 0 from mu tan alpha + 1 + C_T on (there the last
    # term is below C_T / 2; twice mu tan alpha, so that the 1 is not lost to rounding at mu = 1e6):
    # a fixed upper end of 10 lost the sign change from mu = 2.15 on (or for a small C_T, a large
    # f/A), and brentq's raw ValueError came out of trim()
    upper = max(10.0, 2.0 * mu * tan_a + 1.0 + ct)
    if not np.isfinite(upper):
        raise InputError(f"the moment trim's disk tilt overflows: tan(alpha) = f_over_a mu^2 / (2 C_T) = {tan_a:.3g} "
                         f"for mu = {mu:g}, C_T = {ct:g}, f_over_a = {f_over_a:g}.")
    lam = brentq(f, 1e-12, upper, xtol=1e-15, rtol=1e-15)
    return lam, float(np.arctan(tan_a))


class _Trimmed(Exception):
    """Raised inside the root finder's residual once it meets the trim tolerance."""

    def __init__(self, x, residual):
        super().__init__()
        self.x, self.residual = x, residual


@dataclass(frozen=True, eq=False, repr=False)
class Trim(ReadOnlyArrays):
    """A trimmed flap-lag rotor.

    Attributes
    ----------
    mu : float
        Advance ratio (hub plane).
    method : str
        'moment' or 'propulsive'.
    theta0 : float
        Controls, rad (theta = theta0 + theta1c cos psi + theta1s sin psi).
    theta1c : float
        Controls, rad (theta = theta0 + theta1c cos psi + theta1s sin psi).
    theta1s : float
        Controls, rad (theta = theta0 + theta1c cos psi + theta1s sin psi).
    inflow : float
        Inflow ratio lambda (positive down).
    alpha : float
        Shaft (disk) forward tilt, rad.
    phi_s : float
        Shaft roll toward the advancing side, rad (0 for the moment trim).
    beta0 : float
        Harmonics of the periodic response, rad.
    beta1c : float
        Harmonics of the periodic response, rad.
    beta1s : float
        Harmonics of the periodic response, rad.
    zeta0 : float
        Harmonics of the periodic response, rad.
    zeta1c : float
        Harmonics of the periodic response, rad.
    zeta1s : float
        Harmonics of the periodic response, rad.
    ct_sigma : float
        Rotor force coefficients over solidity at trim.
    ch_sigma : float
        Rotor force coefficients over solidity at trim.
    cy_sigma : float
        Rotor force coefficients over solidity at trim.
    system : NonlinearSystem
        The flap-lag system at the trimmed controls.
    solution : object
        Its periodic solution (``q(psi)``, ``qdot(psi)``), from ``backend``.
    backend : str
        Periodic solver used: 'tfe' (rotortfe.periodic), 'fourier' or 'shooting'.
    iterations : int
        Periodic solves of the trim (a residual evaluation at the controls and inflow
        just evaluated reuses that solve).  With the 'tfe' backend the derivative
        columns are first-order updates of the current solution
        (:func:`rotortfe.nonlinear.nearby_periodic`), not counted here; the other
        backends difference full solves, which are.
    residual : float
        Max-norm of the trim equations at the solution.
    """

    mu: float
    method: str
    theta0: float
    theta1c: float
    theta1s: float
    inflow: float
    alpha: float
    phi_s: float
    beta0: float
    beta1c: float
    beta1s: float
    zeta0: float
    zeta1c: float
    zeta1s: float
    ct_sigma: float
    ch_sigma: float
    cy_sigma: float
    system: Any
    solution: Any
    backend: str
    iterations: int
    residual: float

    @property
    def controls(self):
        """(theta0, theta1c, theta1s), rad."""
        return (self.theta0, self.theta1c, self.theta1s)


def _has_tfe():
    try:
        from .. import nonlinear  # noqa: F401
    except ImportError:
        return False
    return True


class _Periodic:
    """Periodic solver in the trim loop, warm-started from the previous solution.

    With the 'tfe' backend and the solution's sensitivities to the controls (from
    the trim's derivative columns, :meth:`set_sensitivities`), the Newton start is
    the first-order prediction last + sum_j (dx/dc_j) (c_j - c_j,last) instead of
    the last solution itself.
    """

    def __init__(self, backend, nt, ns, n_fourier):
        self.backend, self.nt, self.ns, self.n_fourier = backend, nt, ns, n_fourier
        self.last = None
        self.last_controls = None
        self.sensitivities = None  # (columns, d element_nodes / dc, d qdot_ends / dc)

    def set_sensitivities(self, base, nearby, columns, steps):
        """Store d(solution)/d(controls[columns]) from first-order solutions ``nearby`` of ``base``."""
        nodes = np.stack([(n.element_nodes - base.element_nodes) / h for n, h in zip(nearby, steps)])
        ends = np.stack([(n.qdot_ends - base.qdot_ends) / h for n, h in zip(nearby, steps)])
        self.sensitivities = (list(columns), nodes, ends)

    def _predicted(self, system, controls):
        from ..periodic import package

        last = self.last
        if self.sensitivities is None or self.last_controls is None or last.nt != self.nt or last.ns != self.ns:
            return last
        columns, nodes, ends = self.sensitivities
        dc = np.array([controls[j] - self.last_controls[j] for j in columns])
        element_nodes = last.element_nodes + np.tensordot(dc, nodes, axes=1)
        qdot_ends = last.qdot_ends + np.tensordot(dc, ends, axes=1)
        return package(system, last.nt, last.ns, last.nq, element_nodes[:, 1:], qdot_ends,
                       last.transition_matrix, last.rcond, last.method)

    def __call__(self, system, controls=None):
        from .. import reference_nonlinear as rn

        if self.backend == "tfe":
            from ..nonlinear import periodic_nonlinear

            guess = self.last if self.last is None or controls is None else self._predicted(system, controls)
            # (not rotortfe.periodic, whose mesh check costs about a Newton iteration: trim() checks its
            # final solution once)
            sol = periodic_nonlinear(system, self.nt, self.ns, x0=guess)
            self.last_controls = controls
        elif self.backend == "fourier":
            guess = None if self.last is None else self.last.q_nodes
            sol = rn.periodic_fourier(system, self.n_fourier, guess=guess)
        else:
            guess = None if self.last is None else self.last.x0
            sol = rn.periodic_shooting(system, guess=guess)
        self.last = sol
        return sol


def _as_trim_advice(exc):
    """The periodic solver's message without its advice (trim() takes ``start=``, not ``x0``; see _hint)."""
    from ..nonlinear import NEARBY_START_HINT

    return str(exc).replace(NEARBY_START_HINT, "").strip()


def _hint(nu_zeta):
    hint = " Continue from a trim at nearby parameters (`start=`, e.g. stepping mu or nu_zeta towards this point)"
    if abs(nu_zeta - 1.0) < 0.05:
        # the 1/rev blade loads drive the lag mode near its resonance: large, sensitive responses
        hint += f"; nu_zeta = {nu_zeta:g} is near the 1/rev lag resonance, where continuation in nu_zeta helps"
    return hint + "."


#: Whether :func:`trim` checks its final periodic solution's mesh (:func:`rotortfe.nonlinear.check_resolution`):
#: off for the moment trim that starts a propulsive one (a context variable: thread- and task-safe).
_CHECK_MESH = contextvars.ContextVar("rotortfe_trim_check_mesh", default=True)

#: rcond(I - Phi) of the trim's periodic solutions below which a failed trim names a multiplier near 1.
NEAR_MULTIPLIER_ONE = 0.05


def _near_one(rcond):
    """The note of a failed trim whose periodic solutions had a Floquet multiplier near 1, else ''."""
    if not rcond < NEAR_MULTIPLIER_ONE:
        return ""
    # nu_zeta = 0.3, moment trim: a real multiplier crosses 1 between mu = 0.59 (0.991, rcond 0.009) and
    # 0.593 (1.063); trims at 0.591 and 0.592 failed (their solves that converged reached rcond 0.024),
    # and the message blamed the start and the branch
    return (f"  Its periodic solutions reached rcond(I - Phi) = {rcond:.2g}: a Floquet multiplier of the blade is "
            "near 1 here, so the periodic response at fixed controls is nearly non-unique and Newton's steps are "
            "ill-conditioned; the blade's stability changes nearby (a real exponent crosses zero).  A trim a little "
            "farther on may converge from this start (a step past the crossing).")


#: Largest ``tol`` of :func:`trim`: the trim equations are of the size of C_T/sigma (0.1), so a tol
#: near it accepts the start
TRIM_TOL_MAX = 1e-3


def trim(mu, nu_zeta=1.4, method="propulsive", *, nu_beta=1.15, gamma=5.0, a=5.7, c0=0.0, c1=5.7, d0=0.01,
         d1=0.0, d2=0.0, zeta_beta=0.0, zeta_zeta=0.0, solidity=0.05, ct_sigma=0.1, f_over_a=0.01,
         hub_height=0.2, x_cg=0.0, y_cg=0.0, n_span=24, inertia="truncated", backend="auto", nt=8, ns=8,
         n_fourier=63, tol=1e-10, max_iter=60, start=None):
    """Trim the flap-lag rotor at advance ratio ``mu`` (module docstring for the equations).

    Parameters
    ----------
    mu : float, >= 0
        Advance ratio in the hub plane.
    nu_zeta : float, > 0
        Rotating lag frequency per rev (0.7 soft, 1.4 stiff in-plane).
    method : {'propulsive', 'moment'}
        The paper's propulsive trim (default) or the moment trim (module docstring).
    nu_beta, gamma, a, c0, c1, d0, d1, d2, zeta_beta, zeta_zeta, n_span, inertia
        Blade data, as in :func:`rotortfe.models.flap_lag` (paper values by default).
    solidity : float, in (0, 1]
        sigma = N c / (pi R) (default 0.05).
    ct_sigma : float, > 0
        C_T/sigma (moment trim) = C_W/sigma (propulsive trim), default 0.1.
    f_over_a : float, >= 0
        Fuselage equivalent flat-plate area over disk area (default 0.01).
    hub_height, x_cg, y_cg : float
        Propulsive trim only (other values with ``method='moment'`` are refused): hub above
        the c.g. and c.g. aft of / to the advancing side of the shaft, per R (defaults 0.2, 0, 0).
    backend : {'auto', 'tfe', 'fourier', 'shooting'}
        Periodic solver: the time finite elements (``rotortfe.periodic(system, nt, ns)``),
        Fourier collocation with ``n_fourier`` points, or solve_ivp shooting; 'auto' is
        'tfe' when the nonlinear finite-element solver is available, else 'fourier'.
    nt, ns : int
        Time elements and shape functions of the 'tfe' backend.
    n_fourier : int
        Collocation points of the 'fourier' backend.
    tol : float, in (0, 1e-3]
        Required max-norm of the trim equations (per solidity; rad for the flapping);
        the iteration stops at the first evaluation that meets it.
    max_iter : int
        Residual evaluations allowed to scipy.optimize.root.
    start : Trim, optional
        A trim at nearby parameters (the previous point of a sweep): its controls,
        inflow, tilt and roll start the iteration, and its periodic solution the
        first Newton solve (when it has the same backend).  Without it the moment
        trim starts from linear theory and the propulsive trim from the moment trim.

    Returns
    -------
    Trim

    Raises
    ------
    InputError
        Bad arguments (named).
    ConvergenceError
        The trim equations were not solved to ``tol``; ``residual`` holds the norm, the
        message the advance ratio.

    Warns
    -----
    AccuracyWarning
        With the 'tfe' backend, when the final periodic solution's estimated error is large
        (:func:`rotortfe.nonlinear.check_resolution`): ``nt=1, ns=3`` at mu = 0.3 gave theta0 =
        0.330 for 0.191.  The defaults (8, 8) resolve the paper's blades to about 1e-8.
    """
    mu = _validate.real(mu, "mu", minimum=0.0)
    _validate.choice(method, "method", ("moment", "propulsive"))
    _validate.choice(backend, "backend", ("auto", "tfe", "fourier", "shooting"))
    # sigma = N c / (pi R): blades that fill the disk have sigma = 1
    solidity = _validate.real(solidity, "solidity", minimum=0.0, strict_min=True, maximum=1.0)
    ct_sigma = _validate.real(ct_sigma, "ct_sigma", minimum=0.0, strict_min=True)
    f_over_a = _validate.real(f_over_a, "f_over_a", minimum=0.0)
    hub_height = _validate.real(hub_height, "hub_height")
    x_cg = _validate.real(x_cg, "x_cg")
    y_cg = _validate.real(y_cg, "y_cg")
    if method == "moment" and (hub_height, x_cg, y_cg) != (0.2, 0.0, 0.0):
        # (they were ignored without a word: the moment trim sets the hub moments to zero)
        raise InputError(f"`hub_height`, `x_cg` and `y_cg` apply to the propulsive trim only (the moment trim sets "
                         f"the hub moments to zero); got {hub_height:g}, {x_cg:g}, {y_cg:g} with method='moment'.")
    # (tol = 1 returned the start, 0 iterations, with C_T/sigma = 0.061 for the target 0.1)
    tol = _validate.real(tol, "tol", minimum=0.0, strict_min=True, maximum=TRIM_TOL_MAX)
    max_iter = _validate.count(max_iter, "max_iter")
    nt = _validate.count(nt, "nt")
    ns = _validate.count(ns, "ns", minimum=2)
    n_fourier = _validate.count(n_fourier, "n_fourier", minimum=3)  # (was reported as `n_points`)
    if backend == "auto":
        backend = "tfe" if _has_tfe() else "fourier"
    if backend == "tfe" and not _has_tfe():
        raise InputError("`backend`='tfe' needs rotortfe.nonlinear (the nonlinear finite-element solver).")
    blade_kw = dict(nu_beta=nu_beta, nu_zeta=nu_zeta, gamma=gamma, a=a, c0=c0, c1=c1, d0=d0, d1=d1, d2=d2,
                    zeta_beta=zeta_beta, zeta_zeta=zeta_zeta, n_span=n_span, inertia=inertia)
    if start is not None and not isinstance(start, Trim):
        raise InputTypeError(f"`start` must be a Trim (the result of trim()) or None, got {type(start).__name__}.")
    ct = solidity * ct_sigma
    solve = _Periodic(backend, nt, ns, n_fourier)
    if start is not None and start.backend == backend:
        solve.last = start.solution
    lam_m, alpha_m = moment_trim_inflow(mu, ct, f_over_a)
    flap_lag(mu, lam_m, 0.0, **blade_kw)  # validate the blade data once, before iterating
    if not c1 > 0:
        raise InputError(f"`c1` (the lift-curve slope) must be > 0 for a trim: without lift there is no "
                         f"thrust to trim; got {c1!r}.")

    # linear-theory start (uniform inflow, hinged blade): thrust and zero first harmonics
    th0 = (2 * ct_sigma / c1 + lam_m / 2) * 3 / (1 + 1.5 * mu**2)
    th1s = -(8.0 / 3.0 * mu * th0 - 2 * mu * lam_m) / (1 + 1.5 * mu**2)
    state = {"count": 0, "last": None, "key": None, "good": None, "failed": 0, "failure": None, "penalized": False,
             "least_rcond": np.inf}

    def loads_of(system, sol):
        # one-entry cache: harmonics and the crossing search of rotor_loads sample q on the same
        # uniform grid; harmonics first, as rotor_loads then moves on to its Gauss nodes
        q = last_psi(sol.q)
        flapping = harmonics(q)
        return (rotor_loads(system.g.__self__, q, sol.qdot, breaks=getattr(sol, "psi_ends", None)), *flapping)

    def evaluate(controls):
        key = tuple(float(c) for c in controls)
        # root() asks twice at its start and once more at the end (below) for the values
        # it has just evaluated; a new solve would start from that very solution and take
        # no Newton step, so it is reused.  Earlier solves are not: they converged from
        # other starts and differ within the Newton tolerance.
        if key != state["key"]:
            system = flap_lag(mu, key[3], *key[:3], **blade_kw)
            sol = solve(system, key)
            state["last"], state["key"] = (system, sol, *loads_of(system, sol)), key
            state["count"] += 1
            rcond = getattr(sol, "rcond", None)
            if rcond is not None and not rcond >= state["least_rcond"]:
                state["least_rcond"] = float(rcond)
        return state["last"][2:]

    if method == "moment":
        n_solve = 3  # unknowns that change the periodic solution: theta0, theta1c, theta1s

        def controls_of(x):
            return (x[0], x[1], x[2], lam_m)

        def equations(x, loads, h0, hc, hs):
            return np.array([loads["CT"] - ct_sigma, hc[0], hs[0]])

        x0 = np.array([th0, 0.0, th1s] if start is None else start.controls)
    else:
        cw = ct
        n_solve = 4  # theta0, theta1c, theta1s, lambda; alpha and phi_s enter the equations only

        def controls_of(x):
            return tuple(x[:4])

        def equations(x, loads, h0, hc, hs):
            theta0, theta1c, theta1s, lam, alpha, phi = x
            c_t, c_h, c_y = (solidity * loads[k] for k in ("CT", "CH", "CY"))
            c_mx, c_my = solidity * loads["CMx"], solidity * loads["CMy"]
            drag = 0.5 * f_over_a * mu**2 / np.cos(alpha) ** 2
            return np.array([
                c_t - drag * np.sin(alpha) - cw * np.cos(alpha) * np.cos(phi),
                c_h + drag * np.cos(alpha) - cw * np.sin(alpha) * np.cos(phi),
                c_y + cw * np.sin(phi),
                hub_height * c_h + x_cg * c_t + c_my,
                -y_cg * c_t - hub_height * c_y + c_mx,
                lam - mu * np.tan(alpha) - c_t / (2 * np.sqrt(mu**2 + lam**2)),
            ]) / solidity

    if method == "propulsive" and start is not None:
        x0 = np.array([*start.controls, start.inflow, start.alpha, start.phi_s])
    elif method == "propulsive":
        # start from the moment trim's controls and inflow.  It is only a start: with the
        # finite elements' first-order derivative columns, solving it to 1e-4 (below the gap
        # between the two trims, 1e-3 at mu = 0.3) saves 18 % of the Newton steps of 28
        # propulsive trims (mu 0-0.5, 4 rotors) against 1e-8.  The other backends difference
        # full solves, whose Newton noise (1e-12) enters every further iteration: there a
        # close start keeps, e.g., the hover trim axisymmetric to 1e-12.
        start_tol = 1e-4 if backend == "tfe" else 1e-8
        try:
            token = _CHECK_MESH.set(False)  # (this trim's own solution is checked at its end)
            try:
                start = trim(mu, method="moment", solidity=solidity, ct_sigma=ct_sigma, f_over_a=f_over_a,
                             backend=backend, nt=nt, ns=ns, n_fourier=n_fourier, tol=max(tol, start_tol),
                             max_iter=max_iter, **blade_kw)
            finally:
                _CHECK_MESH.reset(token)
        except ConvergenceError as exc:
            # (the message named the moment trim and its loosened tolerance only, as if that had been asked for)
            raise ConvergenceError(
                f"propulsive trim at mu = {mu:g}: its start, the moment trim (solved to {max(tol, start_tol):.0e}), "
                f"failed: {exc}", residual=exc.residual) from None
        x0 = np.array([start.theta0, start.theta1c, start.theta1s, lam_m, alpha_m, 0.0])
        # x0's controls and inflow are the moment trim's last solve: reuse it, and start
        # the Newton iterations of the next solves from it
        state["last"] = (start.system, start.solution, *loads_of(start.system, start.solution))
        state["key"] = tuple(float(c) for c in controls_of(x0))
        solve.last, solve.last_controls = start.solution, state["key"]

    def residual(x):
        try:
            r = equations(x, *evaluate(controls_of(x)))
        except NumericalError as exc:
            if state["good"] is None:
                raise  # the start itself: nothing to step back to
            # No periodic solution found at these trial controls (hybr's first steps from linear
            # theory can jump far: theta0 0.22 -> 0.44 rad at mu = 0.5, gamma = 15, where Newton
            # and the settling march both fail).  A residual larger than the last good one makes
            # hybr's trust region reject the step and halve it, instead of ending the trim.
            state["failed"] += 1
            state["failure"] = exc
            state["penalized"] = True
            return np.full_like(state["good"], 10.0 * max(1.0, float(np.max(np.abs(state["good"])))))
        state["good"] = r
        state["penalized"] = False
        return r

    jacobians = {}

    def jacobian(x):
        """Forward differences of the trim equations along the periodic solution.

        The solutions at the perturbed controls are first-order updates of the one
        at x (:func:`rotortfe.nonlinear.nearby_periodic`: one residual and one
        linear solve each, instead of a Newton solve), so the columns are free of
        the Newton tolerance's noise.
        """
        from ..nonlinear import nearby_periodic

        x = np.asarray(x, dtype=float)
        key = tuple(x)
        if key in jacobians:  # root() checks the shape with a call of its own at x0 first
            return jacobians[key].copy()
        f0 = residual(x)
        system, sol, *base = state["last"]
        steps = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))
        shifted = [x + step * e for step, e in zip(steps, np.eye(x.size))]
        systems = [flap_lag(mu, c[3], *c[:3], **blade_kw) for c in map(controls_of, shifted[:n_solve])]
        nearby = nearby_periodic(system, sol, systems)
        solve.set_sensitivities(sol, nearby, range(n_solve), steps[:n_solve])
        loads = [loads_of(s, near) for s, near in zip(systems, nearby)]
        loads += [base] * (x.size - n_solve)
        jac = np.stack([(equations(xj, *lj) - f0) / step for xj, lj, step in zip(shifted, loads, steps)], axis=1)
        jacobians.clear()
        jacobians[key] = jac
        return jac.copy()

    def stopping_residual(x):
        r = residual(x)
        if np.max(np.abs(r)) <= tol:
            raise _Trimmed(np.array(x, dtype=float), r)
        return r

    try:
        sol = root(stopping_residual, x0, method="hybr", jac=jacobian if backend == "tfe" else None,
                   options={"xtol": 1e-13, "maxfev": max_iter})
        x = sol.x
        res = residual(x)  # re-evaluate at x so that the stored solution is the trimmed one
    except _Trimmed as done:
        # hybr's own test is on the step (xtol); once the residual is below tol the
        # periodic solves' Newton noise (~1e-13) only makes it wander: at mu = 0.3 it
        # used to take 30 more solves after meeting tol, 54 in all at mu = 0.
        x, res, sol = done.x, done.residual, None
    except NumericalError as exc:  # the periodic solve at the start failed
        raise ConvergenceError(f"trim at mu = {mu:g} failed at its start: {_as_trim_advice(exc)}{_hint(nu_zeta)}",
                               residual=getattr(exc, "residual", None)) from exc
    if state["penalized"]:  # the re-solve at hybr's final controls failed (from another Newton start)
        raise ConvergenceError(
            f"{method} trim did not converge at mu = {mu:g}: no periodic solution was found at the controls "
            f"where scipy's hybr stopped ({sol.message.strip()}; {state['failed']} trial controls failed so): "
            f"{_as_trim_advice(state['failure'])}{_hint(nu_zeta)}{_near_one(state['least_rcond'])}",
            residual=getattr(state["failure"], "residual", None))
    norm = float(np.max(np.abs(res)))
    if not np.isfinite(norm) or norm > tol:
        failed = ""
        if state["failed"]:
            failed = (f"; {state['failed']} trial controls had no periodic solution found, the last: "
                      f"{_as_trim_advice(state['failure'])}")
        if sol.success and np.isfinite(norm):  # hybr's step test met: the residual cannot fall further
            advice = (" The trim is as converged as the periodic solves' own accuracy allows: "
                      "ask for a larger `tol`.")
        else:
            advice = _hint(nu_zeta)
        raise ConvergenceError(
            f"{method} trim did not converge at mu = {mu:g}: max residual {norm:.3e} > tol = {tol:.1e} "
            f"after {state['count']} periodic solves (scipy's hybr stopped: {sol.message.strip()}){failed}"
            f"{advice}{_near_one(state['least_rcond'])}",
            residual=norm,
        )
    system, psol, loads, h0, hc, hs = state["last"]
    if backend == "tfe" and _CHECK_MESH.get():
        from ..nonlinear import check_resolution

        check_resolution(system, psol, what=f"the blade's periodic solution of the {method} trim at mu = {mu:g}",
                         advice="The controls, harmonics and rotor loads computed from it can be as far off.  "
                                "Refine `nt` or `ns` (the default (8, 8) resolves the paper's blades to about 1e-8), "
                                "or use the 'fourier' backend.")
    if method == "moment":
        theta0, theta1c, theta1s = x
        lam, alpha, phi = lam_m, alpha_m, 0.0
    else:
        theta0, theta1c, theta1s, lam, alpha, phi = x
    return Trim(mu=mu, method=method, theta0=float(theta0), theta1c=float(theta1c), theta1s=float(theta1s),
                inflow=float(lam), alpha=float(alpha), phi_s=float(phi), beta0=float(h0[0]), beta1c=float(hc[0]),
                beta1s=float(hs[0]), zeta0=float(h0[1]), zeta1c=float(hc[1]), zeta1s=float(hs[1]),
                ct_sigma=float(loads["CT"]), ch_sigma=float(loads["CH"]), cy_sigma=float(loads["CY"]),
                system=system, solution=psol, backend=backend, iterations=state["count"], residual=norm)
