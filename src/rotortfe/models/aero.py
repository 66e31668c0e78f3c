r"""Blade-element aerodynamics of a rigid flap-lag blade (Eqs. 2-4 of the paper).

Pure functions, vectorized over azimuth and span, shared by the flap-lag moments
(:mod:`rotortfe.models.flaplag`) and the rotor forces of the trim
(:mod:`rotortfe.models.trim`).

Conventions (nondimensional: lengths by R, velocities by Omega R, time psi = Omega t)
-------------------------------------------------------------------------------------
Hub frame x aft, y to the advancing side, z up the shaft; the rotor turns
counter-clockwise seen from above and psi = 0 points aft.  The air seen by the hub
is (mu, 0, -lambda), lambda = ``inflow`` positive down through the disk.  The blade
frame is C = Rz(psi) Ry(-beta) Rz(zeta): beta > 0 flaps up, zeta > 0 leads.  With
x1 along the blade, y1 toward the leading edge and z1 the blade normal, the air
velocity relative to the section at radius r is -U_T y1 - U_P z1 (plus a radial
part that does not load the section), exactly

.. math::

    U_T &= r(\cos\beta + \zeta') + \mu(\sin\psi\cos\zeta + \cos\psi\cos\beta\sin\zeta)
           - \lambda\sin\beta\sin\zeta, \\
    U_P &= \lambda\cos\beta + \mu\sin\beta\cos\psi + r(\beta'\cos\zeta + \sin\beta\sin\zeta),

:math:`V = \sqrt{U_T^2 + U_P^2}`, :math:`\phi = \arctan(U_P/U_T)` (principal value),
:math:`\alpha = \theta - \phi`, :math:`C_L = c_0 + c_1\alpha`,
:math:`C_D = d_0 + d_1\alpha + d_2\alpha^2` (Eqs. 3-4; the paper omits d2).
The section force per unit span, divided by (1/2) rho c (Omega R)^2, is
F_n z1 + F_z y1 with

.. math::

    F_n = V(C_L U_T - C_D U_P), \qquad F_z = -V(C_L U_P + C_D U_T).

Reverse flow
------------
U_T is linear in r, U_T = A r + B, so it vanishes at r* = -B/A.  Where r* lies in
(0, 1) the principal-value arctan makes alpha jump by pi there; the span integrals
are therefore taken by Gauss-Legendre on [0, s] and [s, 1] with s = r* clipped to
[0, 1] (a zero-length piece contributes nothing, so the rule is continuous in the
states).  The split radius is taken from the real part of r* for the branch choice
and keeps the imaginary part of r*, so that a complex-step derivative also picks
up the Leibniz term of the moving jump.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import _validate

__all__ = [
    "BladeElement",
    "reverse_flow_radius",
    "section_loads",
    "section_velocities",
    "span_integrals",
    "span_rule",
]


@dataclass(frozen=True)
class BladeElement:
    """Aerodynamic data of a blade section and the flight condition.

    Attributes
    ----------
    mu : float
        Advance ratio in the hub plane (nondimensional, >= 0).
    inflow : float
        Inflow ratio lambda through the disk, positive down (nondimensional).
    c0, c1 : float
        Lift coefficient C_L = c0 + c1 alpha (c1 per rad).
    d0, d1, d2 : float
        Drag coefficient C_D = d0 + d1 alpha + d2 alpha^2.
    n_span : int
        Gauss-Legendre points on each of the two span pieces.
    """

    mu: float
    inflow: float
    c0: float = 0.0
    c1: float = 5.7
    d0: float = 0.01
    d1: float = 0.0
    d2: float = 0.0
    n_span: int = 24


def section_velocities(beta, zeta, beta_dot, zeta_dot, psi, r, mu, inflow):
    """Tangential and perpendicular air velocities U_T, U_P at radius r (exact).

    All arguments broadcast against each other (e.g. states (n, 1), r (n, m)); complex
    states are allowed (complex step).  Returns (U_T, U_P) of the broadcast shape.
    """
    cb, sb = np.cos(beta), np.sin(beta)
    cz, sz = np.cos(zeta), np.sin(zeta)
    cp, sp = np.cos(psi), np.sin(psi)
    u_t = r * (cb + zeta_dot) + mu * (sp * cz + cp * cb * sz) - inflow * sb * sz
    u_p = inflow * cb + mu * sb * cp + r * (beta_dot * cz + sb * sz)
    return u_t, u_p


def section_loads(u_t, u_p, theta, c0, c1, d0, d1, d2):
    """Normal and lead-direction section forces (F_n, F_z) and the angle of attack.

    F_n = V (C_L U_T - C_D U_P) along the blade normal z1, F_z = -V (C_L U_P + C_D U_T)
    toward the leading edge y1, both per (1/2) rho c (Omega R)^2.  ``theta`` is the
    pitch (rad) broadcasting with U_T.  Returns (F_n, F_z, alpha).
    """
    v = np.sqrt(u_t * u_t + u_p * u_p)
    # U_T = 0 exactly only at r = 0 on a zero-length span piece (weight 0): keep it finite
    alpha = theta - np.arctan(u_p / np.where(u_t == 0, 1.0, u_t))
    c_l = c0 + c1 * alpha
    c_d = d0 + (d1 + d2 * alpha) * alpha
    f_n = v * (c_l * u_t - c_d * u_p)
    f_z = -v * (c_l * u_p + c_d * u_t)
    return f_n, f_z, alpha


def reverse_flow_radius(beta, zeta, zeta_dot, psi, mu, inflow):
    """Radius r* where U_T = A r + B vanishes: r* = -B / A (may lie outside [0, 1]).

    Complex in, complex out; a vanishing A (blade folded back, not physical) gives
    r* = +inf in the real part so that no split is made.
    """
    a = np.cos(beta) + zeta_dot
    b = mu * (np.sin(psi) * np.cos(zeta) + np.cos(psi) * np.cos(beta) * np.sin(zeta)) - inflow * np.sin(beta) * np.sin(zeta)
    a_safe = np.where(np.abs(np.real(a)) > 1e-300, a, 1e-300)
    return -b / a_safe


@lru_cache(maxsize=32)
def _gauss01(n):
    t, w = np.polynomial.legendre.leggauss(n)
    return (t + 1.0) / 2.0, w / 2.0


def span_rule(r_star, n_span):
    """Span nodes and weights split at the reverse-flow radius.

    Parameters
    ----------
    r_star : array_like, shape (n,)
        Radius where U_T = 0 (real or complex).
    n_span : int
        Gauss-Legendre points per piece.

    Returns
    -------
    r, w : ndarray, shape (n, 2 n_span)
        Nodes on [0, s] then [s, 1], s = r* if 0 < Re r* < 1 else clip(Re r*, 0, 1),
        and their weights (complex when r* is).
    """
    r_star = np.asarray(r_star)
    re = np.real(r_star)
    inside = (re > 0.0) & (re < 1.0)
    s = np.where(inside, r_star, np.clip(re, 0.0, 1.0))[:, None]
    t, w = _gauss01(n_span)
    r = np.concatenate([s * t, s + (1.0 - s) * t], axis=1)
    wt = np.concatenate([s * w, (1.0 - s) * w], axis=1)
    return r, wt


def span_integrals(q, qdot, psi, theta, blade):
    """Span integrals of the section forces, vectorized over psi.

    Parameters
    ----------
    q, qdot : array_like, shape (n, 2)
        (beta, zeta) and their psi-derivatives (rad, rad per rad); may be complex.
    psi : array_like, shape (n,)
        Azimuth, rad.
    theta : array_like, shape (n,)
        Blade pitch at psi, rad.
    blade : BladeElement

    Returns
    -------
    dict of ndarray, shape (n,)
        ``rFn`` = int_0^1 r F_n dr, ``rFz`` = int r F_z dr, ``Fn`` = int F_n dr,
        ``Fz`` = int F_z dr.
    """
    q = np.asarray(q)
    qdot = np.asarray(qdot)
    psi = np.asarray(psi, dtype=float)
    beta, zeta = q[:, 0:1], q[:, 1:2]
    beta_dot, zeta_dot = qdot[:, 0:1], qdot[:, 1:2]
    p = psi[:, None]
    r_star = reverse_flow_radius(beta[:, 0], zeta[:, 0], zeta_dot[:, 0], psi, blade.mu, blade.inflow)
    r, w = span_rule(r_star, blade.n_span)
    u_t, u_p = section_velocities(beta, zeta, beta_dot, zeta_dot, p, r, blade.mu, blade.inflow)
    f_n, f_z, _ = section_loads(u_t, u_p, np.asarray(theta)[:, None], blade.c0, blade.c1, blade.d0, blade.d1, blade.d2)
    return {
        "rFn": np.sum(w * r * f_n, axis=1),
        "rFz": np.sum(w * r * f_z, axis=1),
        "Fn": np.sum(w * f_n, axis=1),
        "Fz": np.sum(w * f_z, axis=1),
    }


def check_blade(blade):
    """Validate a BladeElement's fields (InputError naming the bad one)."""
    _validate.real(blade.mu, "mu", minimum=0.0)
    _validate.real(blade.inflow, "inflow")
    for name in ("c0", "c1", "d0", "d1", "d2"):
        _validate.real(getattr(blade, name), name)
    _validate.count(blade.n_span, "n_span", minimum=1)
    return blade
