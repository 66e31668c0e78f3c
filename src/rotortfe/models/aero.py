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

    U_T &= r(\cos\beta + \zeta') \\
        &\quad {} + \mu(\sin\psi\cos\zeta + \cos\psi\cos\beta\sin\zeta) \\
        &\quad {} - \lambda\sin\beta\sin\zeta, \\
    U_P &= \lambda\cos\beta + \mu\sin\beta\cos\psi \\
        &\quad {} + r(\beta'\cos\zeta + \sin\beta\sin\zeta),

:math:`V = \sqrt{U_T^2 + U_P^2}`, :math:`\phi = \arctan(U_P/U_T)` (principal value),
:math:`\alpha = \theta - \phi`, :math:`C_L = c_0 + c_1\alpha`,
:math:`C_D = d_0 + d_1\alpha + d_2\alpha^2` (Eqs. 3-4; the paper omits d2).
The section force per unit span, divided by (1/2) rho c (Omega R)^2, is
F_n z1 + F_z y1 with

.. math::

    F_n &= V(C_L U_T - C_D U_P), \\
    F_z &= -V(C_L U_P + C_D U_T).

Reverse flow
------------
U_T is linear in r, U_T = A r + B, so it vanishes at r* = -B/A.  Where r* lies in
(0, 1) the principal-value arctan makes alpha jump by pi there; the span integrals
are therefore taken by Gauss-Legendre on [0, s] and [s, 1] with s = r* clipped to
[0, 1] (a zero-length piece contributes nothing, so the rule is continuous in the
states).  The split radius is taken from the real part of r* for the branch choice
and keeps the imaginary part of r*, so that a complex-step derivative also picks
up the Leibniz term of the moving jump.

Analytic Jacobian
-----------------
:func:`moment_integrals_jacobian` differentiates the discrete rule itself,
I_h = sum_i W_i(s) f(r_i(s), x) with r_i = s t_i, W_i = s w_i on [0, s] and
r_i = s + (1 - s) t_i, W_i = (1 - s) w_i on [s, 1]:

.. math::

    \frac{dI_h}{dx} &= \sum_i W_i \frac{\partial f}{\partial x}(r_i) \\
      &\quad {} + \frac{ds}{dx}\sum_i \Big(\frac{dW_i}{ds} f(r_i)
      + W_i \frac{dr_i}{ds}\frac{\partial f}{\partial r}(r_i)\Big), \\
    \frac{ds}{dx} &= -\frac{1}{A}\frac{\partial U_T}{\partial x}\Big|_{r=s},

ds/dx = 0 where r* is outside (0, 1).  The second sum is the Gauss rule of
d/dt[t f(s t)] on [0, 1] minus that of d/dt[(1 - t) f(s + (1 - s) t)], i.e. to
quadrature accuracy the Leibniz boundary term f(s-) - f(s+).  It does not vanish:
at U_T = 0 the principal-value arctan makes alpha jump by -pi sign(U_P), so
F_z = -V (C_L U_P + C_D U_T) jumps by c1 pi U_P^2 (and F_n by V U_P times the jump
of C_D when d1, d2 != 0); only a continuous integrand would make it vanish.
Differentiating the rule (not the exact integral) makes the result equal the
complex-step derivative of :func:`span_integrals` to roundoff.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import _validate

__all__ = [
    "BladeElement",
    "moment_integrals_jacobian",
    "reverse_flow_radius",
    "section_load_partials",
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
    c0 : float
        Lift coefficient C_L = c0 + c1 alpha (c1 per rad).
    c1 : float
        Lift coefficient C_L = c0 + c1 alpha (c1 per rad).
    d0 : float
        Drag coefficient C_D = d0 + d1 alpha + d2 alpha^2.
    d1 : float
        Drag coefficient C_D = d0 + d1 alpha + d2 alpha^2.
    d2 : float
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


def section_load_partials(u_t, u_p, theta, c0, c1, d0, d1, d2):
    """Partial derivatives of the section forces with respect to U_T and U_P.

    Real arguments broadcasting as in :func:`section_loads`.  Returns
    (F_n, F_z, dF_n/dU_T, dF_n/dU_P, dF_z/dU_T, dF_z/dU_P), on the smooth branch of
    the principal-value arctan (d alpha/dU_T = U_P/V^2, d alpha/dU_P = -U_T/V^2).
    """
    v2 = u_t * u_t + u_p * u_p
    v = np.sqrt(v2)
    # V = 0 only where U_T = U_P = 0 (zero-weight nodes of an empty piece): keep it finite
    v_safe = np.where(v == 0, 1.0, v)
    alpha = theta - np.arctan(u_p / np.where(u_t == 0, 1.0, u_t))
    c_l = c0 + c1 * alpha
    c_d = d0 + (d1 + d2 * alpha) * alpha
    dcd = d1 + 2.0 * d2 * alpha
    da_t = u_p / (v_safe * v_safe)
    da_p = -u_t / (v_safe * v_safe)
    x = c_l * u_t - c_d * u_p  # F_n = V x
    y = c_l * u_p + c_d * u_t  # F_z = -V y
    x_t = (c1 * u_t - dcd * u_p) * da_t + c_l
    x_p = (c1 * u_t - dcd * u_p) * da_p - c_d
    y_t = (c1 * u_p + dcd * u_t) * da_t + c_d
    y_p = (c1 * u_p + dcd * u_t) * da_p + c_l
    vt, vp = u_t / v_safe, u_p / v_safe
    return v * x, -v * y, vt * x + v * x_t, vp * x + v * x_p, -(vt * y + v * y_t), -(vp * y + v * y_p)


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
    wr = w * r
    return {
        "rFn": np.einsum("nm,nm->n", wr, f_n),
        "rFz": np.einsum("nm,nm->n", wr, f_z),
        "Fn": np.einsum("nm,nm->n", w, f_n),
        "Fz": np.einsum("nm,nm->n", w, f_z),
    }


def moment_integrals_jacobian(q, qdot, psi, theta, blade):
    """The moment integrals int r F_n dr, int r F_z dr and their state derivatives.

    Exact derivatives of the split Gauss rule of :func:`span_integrals` (module
    docstring, *Analytic Jacobian*), including the moving reverse-flow radius.

    Parameters
    ----------
    q, qdot : array_like, shape (n, 2)
        (beta, zeta) and their psi-derivatives, real.
    psi, theta : array_like, shape (n,)
        Azimuth and blade pitch, rad.
    blade : BladeElement

    Returns
    -------
    moments : ndarray, shape (n, 2)
        (int r F_n dr, int r F_z dr).
    jacobian : ndarray, shape (n, 2, 4)
        Their derivatives with respect to x = (beta, zeta, beta', zeta').
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    psi = np.asarray(psi, dtype=float)
    b, z, bd, zd = q[:, 0], q[:, 1], qdot[:, 0], qdot[:, 1]
    mu, lam = blade.mu, blade.inflow
    cb, sb, cz, sz, cp, sp = np.cos(b), np.sin(b), np.cos(z), np.sin(z), np.cos(psi), np.sin(psi)
    r_star = reverse_flow_radius(b, z, zd, psi, mu, lam)
    r, w = span_rule(r_star, blade.n_span)
    u_t, u_p = section_velocities(b[:, None], z[:, None], bd[:, None], zd[:, None], psi[:, None], r, mu, lam)
    f_n, f_z, fn_t, fn_p, fz_t, fz_p = section_load_partials(
        u_t, u_p, np.asarray(theta, dtype=float)[:, None], blade.c0, blade.c1, blade.d0, blade.d1, blade.d2)
    f = np.stack([f_n, f_z, fn_t, fz_t, fn_p, fz_p])  # (6, n, m)
    wr = w * r
    s0, s1 = np.einsum("knm,nm->kn", f, wr), np.einsum("knm,nm->kn", f, wr * r)  # (6, n): rules of r f, r^2 f
    # U_T = A r + B, U_P = C + D r; the x-derivatives that are not identically zero
    a_coef, d_coef = cb + zd, bd * cz + sb * sz
    b_b, b_z = -mu * cp * sb * sz - lam * cb * sz, mu * (cp * cb * cz - sp * sz) - lam * sb * cz
    c_b, d_z = mu * cb * cp - lam * sb, sb * cz - bd * sz
    t0, t1, p0, p1 = s0[2:4], s1[2:4], s0[4:6], s1[4:6]  # (2, n): forces n, z
    jac = np.empty((2, 4, b.size))
    jac[:, 0] = -sb * t1 + b_b * t0 + c_b * p0 + cb * sz * p1
    jac[:, 1] = b_z * t0 + d_z * p1
    jac[:, 2] = cz * p1
    jac[:, 3] = t1

    # the moving split: d/ds of the rule, times ds/dx = -(dU_T/dx at r = s) / A
    re = np.real(r_star)
    inside = (re > 0.0) & (re < 1.0)
    if np.any(inside):
        t, wg = _gauss01(blade.n_span)
        dw = np.concatenate([wg, -wg])  # dW_i/ds
        dr = np.concatenate([t, 1.0 - t])  # dr_i/ds
        f_r = f[:2] + r * (f[2:4] * a_coef[:, None] + f[4:6] * d_coef[:, None])  # d(r F)/dr
        e = np.einsum("knm,nm->kn", f[:2], dw * r) + np.einsum("knm,nm->kn", f_r, w * dr)  # (2, n)
        e = np.where(inside, e / np.where(inside, a_coef, 1.0), 0.0)
        s_in = np.where(inside, r_star, 0.0)
        jac[:, 0] -= e * (b_b - sb * s_in)
        jac[:, 1] -= e * b_z
        jac[:, 3] -= e * s_in
    moments = s0[:2].T
    return moments, np.transpose(jac, (2, 0, 1))


def check_blade(blade):
    """Validate a BladeElement's fields (InputError naming the bad one)."""
    _validate.real(blade.mu, "mu", minimum=0.0)
    _validate.real(blade.inflow, "inflow")
    for name in ("c0", "c1", "d1", "d2"):
        _validate.real(getattr(blade, name), name)
    _validate.real(blade.d0, "d0", minimum=0.0)  # profile drag at zero lift: a negative one is a thrust
    _validate.count(blade.n_span, "n_span", minimum=1)
    return blade
