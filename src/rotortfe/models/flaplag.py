r"""Rigid flap-lag blade in forward flight (Eqs. 1-8 of the paper), a NonlinearSystem.

The nondimensional equations of motion (Eq. 8; ' = d/dpsi, hinges at the centre,
nu_beta^2 = 1 + omega_beta^2, omega_zeta = nu_zeta):

.. math::

    &\beta'' + 2\zeta'\beta + 2\zeta_\beta\nu_\beta\beta' + \nu_\beta^2\beta = M_\beta, \\
    &\quad M_\beta = \frac{\gamma\cos\zeta}{2a}\int_0^1 r V (C_L U_T - C_D U_P)\,dr, \\
    &\zeta'' - 2\beta'\beta + 2\zeta_\zeta\nu_\zeta\zeta' + \nu_\zeta^2\zeta = M_\zeta, \\
    &\quad M_\zeta = -\frac{\gamma}{2a}\int_0^1 r V (C_L U_P + C_D U_T)\,dr .

Erratum: the paper prints ``- C_D V U_T`` in M_zeta; with zeta positive for lead the
drag must lag the blade back, so the sign is ``+`` (virtual work of the section
force F_z y1 on the lead displacement r y1 delta zeta; derived in the book chapter
*flap_lag_derivation*).  The velocities, loads and the reverse-flow split of the
span integral are in :mod:`rotortfe.models.aero`.

``inertia='full'`` keeps the complete Lagrange inertia terms of a uniform rigid
blade (kinetic energy 2T/I = 1 - sin^2 beta cos^2 zeta + cos^2 zeta beta'^2 + zeta'^2
+ 2 cos zeta sin beta sin zeta beta' + 2 cos beta zeta'):

.. math::

    &\cos^2\zeta\,\beta'' - 2\sin\zeta\cos\zeta\,\beta'\zeta' \\
    &\quad {} + 2\cos^2\zeta\sin\beta\,\zeta' + \sin\beta\cos\beta\cos^2\zeta \\
    &\quad {} + (\nu_\beta^2 - 1)\beta + 2\zeta_\beta\nu_\beta\beta' = M_\beta, \\
    &\zeta'' - \sin\beta\,\beta' - \sin^2\beta\sin\zeta\cos\zeta \\
    &\quad {} + \sin\zeta\cos\zeta\,\beta'^2 - \cos 2\zeta\sin\beta\,\beta' \\
    &\quad {} + \nu_\zeta^2\zeta + 2\zeta_\zeta\nu_\zeta\zeta' = M_\zeta ;

the flap equation is divided by cos^2 zeta so that the inertia matrix stays the
identity (M q'' + g = 0 with constant M).
"""

from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..systems import NonlinearSystem
from .aero import BladeElement, check_blade, moment_integrals_jacobian, span_integrals

__all__ = ["FlapLag", "flap_lag", "flap_lag_model"]


@dataclass(frozen=True)
class FlapLag:
    """Parameters of the flap-lag blade; ``g`` is the residual of Eq. (8).

    Attributes
    ----------
    blade : BladeElement
        Flight condition (mu, inflow) and section aerodynamics.
    theta0 : float
        Pitch theta(psi) = theta0 + theta1c cos psi + theta1s sin psi, rad.
    theta1c : float
        Pitch theta(psi) = theta0 + theta1c cos psi + theta1s sin psi, rad.
    theta1s : float
        Pitch theta(psi) = theta0 + theta1c cos psi + theta1s sin psi, rad.
    nu_beta : float
        Rotating flap frequency per rev.
    nu_zeta : float
        Rotating lag frequency per rev.
    gamma : float
        Lock number.
    a : float
        Lift-curve slope in the Lock number (gamma / 2a scales the moments).
    zeta_beta : float
        Structural damping ratio of the flap mode (fraction of critical).
    zeta_zeta : float
        Structural damping ratio of the lag mode (fraction of critical).
    inertia : {'truncated', 'full'}
        Second-order inertia terms of Eq. (8), or the complete Lagrange terms.
    """

    blade: BladeElement
    theta0: float
    theta1c: float
    theta1s: float
    nu_beta: float
    nu_zeta: float
    gamma: float
    a: float
    zeta_beta: float
    zeta_zeta: float
    inertia: str

    def pitch(self, psi):
        """theta(psi), rad, shape of psi."""
        psi = np.asarray(psi, dtype=float)
        return self.theta0 + self.theta1c * np.cos(psi) + self.theta1s * np.sin(psi)

    def moments(self, q, qdot, psi):
        """Aerodynamic moments (M_beta, M_zeta) of Eq. (8), shape (n, 2)."""
        loads = span_integrals(q, qdot, psi, self.pitch(psi), self.blade)
        scale = self.gamma / (2.0 * self.a)
        zeta = np.asarray(q)[:, 1]
        return np.stack([scale * np.cos(zeta) * loads["rFn"], scale * loads["rFz"]], axis=1)

    def g(self, q, qdot, psi):
        """Residual g(q, q', psi) of M q'' + g = 0, shape (n, 2); complex-step safe."""
        q = np.asarray(q)
        qdot = np.asarray(qdot)
        psi = np.asarray(psi, dtype=float).reshape(-1)
        return self._g(q, qdot, self.moments(q, qdot, psi))

    def _g(self, q, qdot, m):
        """g from the states and the aerodynamic moments m (n, 2) of :meth:`moments`."""
        b, z = q[:, 0], q[:, 1]
        bd, zd = qdot[:, 0], qdot[:, 1]
        damp_b = 2.0 * self.zeta_beta * self.nu_beta * bd
        damp_z = 2.0 * self.zeta_zeta * self.nu_zeta * zd
        if self.inertia == "truncated":
            g_b = 2.0 * zd * b + damp_b + self.nu_beta**2 * b - m[:, 0]
            g_z = -2.0 * bd * b + damp_z + self.nu_zeta**2 * z - m[:, 1]
        else:
            sb, cb, sz, cz = np.sin(b), np.cos(b), np.sin(z), np.cos(z)
            c2 = cz * cz
            g_b = (
                -2.0 * sz * cz * bd * zd + 2.0 * c2 * sb * zd + sb * cb * c2
                + (self.nu_beta**2 - 1.0) * b + damp_b - m[:, 0]
            ) / c2
            g_z = (
                -sb * bd - sb * sb * sz * cz + sz * cz * bd * bd - (c2 - sz * sz) * sb * bd
                + self.nu_zeta**2 * z + damp_z - m[:, 1]
            )
        return np.stack([g_b, g_z], axis=1)

    def jacobian(self, q, qdot, psi):
        """Analytic (dg/dq, dg/dq') of :meth:`g`, each (n, 2, 2), [:, i, k] = dg_i/dx_k.

        Exact derivatives of the discrete span rule, moving reverse-flow radius
        included (:func:`rotortfe.models.aero.moment_integrals_jacobian`); equal to
        the complex-step Jacobian of :meth:`g` to roundoff.
        """
        return self._moments_and_jacobian(q, qdot, psi)[1:]

    def g_and_jacobian(self, q, qdot, psi):
        """(g, dg/dq, dg/dq') at once, shapes (n, 2), (n, 2, 2), (n, 2, 2); real states.

        The span integrals of the moments are computed once for both: g costs almost
        nothing beside the Jacobian (Newton needs both at every iterate).
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        m, jq, jv = self._moments_and_jacobian(q, qdot, psi)
        return self._g(q, qdot, m), jq, jv

    def _moments_and_jacobian(self, q, qdot, psi):
        """The aerodynamic moments (M_beta, M_zeta) (n, 2) and (dg/dq, dg/dq') from one span integration."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        psi = np.asarray(psi, dtype=float).reshape(-1)
        b, z = q[:, 0], q[:, 1]
        bd, zd = qdot[:, 0], qdot[:, 1]
        moments, dmom = moment_integrals_jacobian(q, qdot, psi, self.pitch(psi), self.blade)
        i_n, d_n, d_z = moments[:, 0], dmom[:, 0].T, dmom[:, 1].T  # (n,), (4, n), (4, n)
        scale = self.gamma / (2.0 * self.a)
        cz, sz = np.cos(z), np.sin(z)
        m = np.stack([scale * cz * i_n, scale * moments[:, 1]], axis=1)
        cdb = 2.0 * self.zeta_beta * self.nu_beta
        cdz = 2.0 * self.zeta_zeta * self.nu_zeta
        zero = np.zeros_like(b)
        # j[i, k] = d g_i / d x_k, x = (beta, zeta, beta', zeta'), each (n,)
        if self.inertia == "truncated":
            # M_beta = scale cos(zeta) I_n, M_zeta = scale I_z
            m_b = scale * cz * d_n
            m_b[1] -= scale * sz * i_n
            row_b = [2.0 * zd + self.nu_beta**2, zero, cdb + zero, 2.0 * b]
            row_z = [-2.0 * bd, self.nu_zeta**2 + zero, -2.0 * b, cdz + zero]
        else:
            sb, cb = np.sin(b), np.cos(b)
            c2, s2z, c2z = cz * cz, 2.0 * sz * cz, cz * cz - sz * sz
            lin = (self.nu_beta**2 - 1.0) * b + cdb * bd
            # g_beta = N / cos^2 zeta - scale I_n / cos zeta
            m_b = scale * d_n / cz
            m_b[1] += scale * i_n * sz / c2
            row_b = [2.0 * cb * zd + (cb * cb - sb * sb) + (self.nu_beta**2 - 1.0) / c2,
                     -2.0 * bd * zd / c2 + 2.0 * lin * sz / (c2 * cz),
                     -2.0 * sz / cz * zd + cdb / c2,
                     -2.0 * sz / cz * bd + 2.0 * sb]
            row_z = [-cb * bd - s2z * sb * cb - c2z * cb * bd,
                     -sb * sb * c2z + c2z * bd * bd + 2.0 * s2z * sb * bd + self.nu_zeta**2,
                     -sb + s2z * bd - c2z * sb,
                     cdz + zero]
        jb = np.stack(row_b) - m_b  # (4, n)
        jz = np.stack(row_z) - scale * d_z
        jac = np.stack([jb, jz], axis=1)  # (4, 2, n): [k, i]
        return m, np.transpose(jac[:2], (2, 1, 0)), np.transpose(jac[2:], (2, 1, 0))


def flap_lag_model(system):
    """The :class:`FlapLag` parameters of a flap-lag ``system`` (its ``g`` is their method), or None.

    ``system`` may be the FlapLag itself; anything else (another NonlinearSystem, a Trim, None)
    gives None.
    """
    if isinstance(system, FlapLag):
        return system
    model = getattr(getattr(system, "g", None), "__self__", None)
    return model if isinstance(model, FlapLag) else None


def flap_lag(mu, inflow, theta0, theta1c=0.0, theta1s=0.0, nu_beta=1.15, nu_zeta=1.4, gamma=5.0,
             a=5.7, c0=0.0, c1=5.7, d0=0.01, d1=0.0, d2=0.0, zeta_beta=0.0, zeta_zeta=0.0,
             n_span=24, inertia="truncated", jacobian="analytic"):
    r"""The rigid flap-lag blade of Eq. (8) as a NonlinearSystem for q = (beta, zeta).

    Parameters
    ----------
    mu : float, >= 0
        Advance ratio in the hub plane.
    inflow : float
        Inflow ratio lambda, positive down through the disk.
    theta0, theta1c, theta1s : float
        Collective and cyclic pitch, rad: theta = theta0 + theta1c cos psi + theta1s sin psi.
    nu_beta : float, >= 1
        Rotating flap frequency per rev (paper: 1.15; 1 for an articulated blade without
        hinge offset; below 1 the flap spring would be negative).
    nu_zeta : float, > 0
        Rotating lag frequency per rev (paper: 0.7 soft, 1.4 stiff in-plane).  0 (no lag
        stiffness) is refused: the mean lag angle would be free, the periodic solution not unique.
    gamma : float, > 0
        Lock number (paper: 5.0).
    a : float, > 0
        Lift-curve slope used in the Lock number (paper: 5.7).
    c0, c1 : float
        C_L = c0 + c1 alpha (paper: 0.0, 5.7).
    d0, d1, d2 : float
        C_D = d0 + d1 alpha + d2 alpha^2 (paper: 0.01, 0.0; d2 is not in the paper, default 0);
        d0 >= 0.
    zeta_beta, zeta_zeta : float, >= 0
        Structural damping ratios (default 0).
    n_span : int, >= 1
        Gauss-Legendre points on each side of the reverse-flow radius.
    inertia : {'truncated', 'full'}
        Second-order inertia terms as in Eq. (8), or the complete Lagrange terms.
    jacobian : {'analytic', 'complex-step'}
        dg/dq, dg/dq' from :meth:`FlapLag.jacobian` (default; about 4x faster), or by
        complex step through ``g`` (kept for checking); both include the moving
        reverse-flow jump and agree to roundoff.

    Returns
    -------
    NonlinearSystem
        ND = 2, M = I, period 2 pi; ``g(q, qdot, psi)`` with q, qdot (n, 2), psi (n,)
        returns (n, 2) and accepts complex states.  The parameters are
        ``system.g.__self__`` (a :class:`FlapLag`).

    Raises
    ------
    InputError
        Non-finite or out-of-range arguments (gamma <= 0, a <= 0, nu_beta < 1, nu_zeta < 0,
        mu < 0, d0 < 0, damping < 0, n_span < 1, unknown inertia or jacobian).
    """
    mu = _validate.real(mu, "mu", minimum=0.0)
    inflow = _validate.real(inflow, "inflow")
    theta0 = _validate.real(theta0, "theta0")
    theta1c = _validate.real(theta1c, "theta1c")
    theta1s = _validate.real(theta1s, "theta1s")
    # a rotating blade's flap frequency is at least 1/rev (nu_beta^2 = 1 + offset and spring terms):
    # below 1 the flap spring is negative (nu_beta = 0.5 gave a coning of 0.285 rad without complaint)
    nu_beta = _validate.real(nu_beta, "nu_beta", minimum=1.0)
    # (nu_zeta = 0: no lag stiffness, the mean lag angle is free; periodic() returned zeta0 = 18.5 rad at
    # mu = 0.2 and the hover trim failed after 15 s with a generic message)
    nu_zeta = _validate.real(nu_zeta, "nu_zeta", minimum=0.0, strict_min=True)
    gamma = _validate.real(gamma, "gamma", minimum=0.0, strict_min=True)
    a = _validate.real(a, "a", minimum=0.0, strict_min=True)
    zeta_beta = _validate.real(zeta_beta, "zeta_beta", minimum=0.0)
    zeta_zeta = _validate.real(zeta_zeta, "zeta_zeta", minimum=0.0)
    _validate.choice(inertia, "inertia", ("truncated", "full"))
    _validate.choice(jacobian, "jacobian", ("analytic", "complex-step"))
    blade = check_blade(BladeElement(mu=mu, inflow=inflow, c0=c0, c1=c1, d0=d0, d1=d1, d2=d2, n_span=n_span))
    blade = BladeElement(mu=mu, inflow=inflow, c0=float(c0), c1=float(c1), d0=float(d0), d1=float(d1),
                         d2=float(d2), n_span=int(n_span))
    model = FlapLag(blade=blade, theta0=theta0, theta1c=theta1c, theta1s=theta1s, nu_beta=nu_beta,
                    nu_zeta=nu_zeta, gamma=gamma, a=a, zeta_beta=zeta_beta, zeta_zeta=zeta_zeta,
                    inertia=inertia)
    if jacobian == "analytic":
        # (its Jacobian is tested against complex step in tests/test_flaplag.py; the trim builds many systems)
        return NonlinearSystem(np.eye(2), model.g, model.jacobian, g_and_jacobian=model.g_and_jacobian,
                               check_jacobian=False)
    return NonlinearSystem(np.eye(2), model.g)
