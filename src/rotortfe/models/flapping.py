"""Rigid flapping blade in forward flight, the paper's test problem (Eq. 49)."""

from dataclasses import astuple, dataclass

import numpy as np

from .. import _validate
from ..errors import InputError
from ..systems import LinearSystem

__all__ = ["flapping"]


@dataclass(frozen=True)
class _Eq49:
    """The coefficients of Eq. (49), multiplied out: C, K, F of psi as methods.

    A module-level class rather than closures, so that the system pickles: process pools and
    :func:`rotortfe.sweep` send systems to their workers and results back.  Nondimensional;
    psi (n,) in rad.
    """

    c0: float  # C = c0 + c1 sin psi
    c1: float
    k1: float  # K = 1 + k1 cos psi + k2 sin 2 psi
    k2: float
    f0: float  # F = f0 + (f1 + f2 sin psi) sin psi - f3 cos psi
    f1: float
    f2: float
    f3: float

    def damping(self, psi):
        """C(psi), shape (n, 1, 1)."""
        psi = np.asarray(psi, dtype=float)
        return (self.c0 + self.c1 * np.sin(psi))[:, None, None]

    def stiffness(self, psi):
        """K(psi), shape (n, 1, 1)."""
        psi = np.asarray(psi, dtype=float)
        return (1.0 + np.cos(psi) * (self.k1 + 2.0 * self.k2 * np.sin(psi)))[:, None, None]  # sin 2psi = 2 sin psi cos psi

    def forcing(self, psi):
        """F(psi), shape (n, 1)."""
        psi = np.asarray(psi, dtype=float)
        s = np.sin(psi)
        return (self.f0 + s * (self.f1 + self.f2 * s) - self.f3 * np.cos(psi))[:, None]


def flapping(gamma=5.0, mu=0.2, theta=0.2, lambda_i=0.04, lambda_in=-0.03, nu_beta=1.15):
    r"""Rigid-blade flapping equation of the paper, Eq. (49), as a 1-DOF LinearSystem.

    .. math::

        &\beta'' + \frac{\gamma}{8}\Big(1 + \frac{4}{3}\mu\sin\psi\Big)\beta' \\
        &\quad {} + \Big[1 + \frac{\gamma}{8}\Big(\frac{4}{3}\mu\cos\psi + \mu^2\sin 2\psi\Big)\Big]\beta \\
        &\quad = F(\psi),

        F(\psi) = \frac{\gamma}{8}\Big[&\theta\Big(1 + \frac{8}{3}\mu\sin\psi + 2\mu^2\sin^2\psi\Big) \\
        &{} + \frac{4}{3}\lambda_{in} - 1.46\sqrt{\nu_\beta}\,\lambda_i\cos\psi \\
        &{} + 2\mu\lambda_{in}\sin\psi\Big].

    Every forcing term sits inside the bracket multiplied by gamma/8; this is
    the reading of the OCR-damaged print that reproduces the paper's Table 2.
    The flap frequency ``nu_beta`` enters only the forcing (the inflow term),
    exactly as printed: the stiffness keeps the 1 of a hinged blade (nu_beta = 1).

    Parameters
    ----------
    gamma : float, > 0
        Lock number (nondimensional).  Paper: 5.00 (11.2 for the stability
        study of Fig. 4).
    mu : float, >= 0
        Advance ratio (nondimensional).  Paper: 0.20.
    theta : float
        Blade pitch, rad.  Paper: 0.20.
    lambda_i : float
        Induced-inflow ratio (nondimensional).  Paper: 0.04.
    lambda_in : float
        Inflow ratio (nondimensional).  Paper: -0.03 (sign as printed).
    nu_beta : float, > 0
        Rotating flap frequency / rotor speed (nondimensional), under the
        square root in the forcing.  Paper: 1.15.

    Returns
    -------
    LinearSystem
        ND = 1, period 2*pi in psi (azimuth, rad; ' = d/dpsi).  M = [[1]];
        C, K are callables psi (n,) -> (n, 1, 1); F psi (n,) -> (n, 1).
        The state q = beta is the flap angle in rad.

    Raises
    ------
    InputError, InputTypeError
        A non-finite or non-real argument, gamma <= 0, mu < 0 or nu_beta <= 0;
        the message names the argument.
    """
    gamma = _validate.real(gamma, "gamma", minimum=0.0, strict_min=True)
    mu = _validate.real(mu, "mu", minimum=0.0)
    theta = _validate.real(theta, "theta")
    lambda_i = _validate.real(lambda_i, "lambda_i")
    lambda_in = _validate.real(lambda_in, "lambda_in")
    nu_beta = _validate.real(nu_beta, "nu_beta", minimum=0.0, strict_min=True)
    try:
        eq49 = _coefficients(gamma, mu, theta, lambda_i, lambda_in, nu_beta)
    except OverflowError:  # (mu = 1e200: Python's float power raised it bare)
        eq49 = None
    if eq49 is None or not np.all(np.isfinite(astuple(eq49))):
        raise InputError(f"the coefficients of Eq. (49) overflow for gamma = {gamma:g}, mu = {mu:g}, theta = {theta:g}, "
                         f"lambda_i = {lambda_i:g}, lambda_in = {lambda_in:g}, nu_beta = {nu_beta:g}: give "
                         "physically sized values (mu is the advance ratio, order 1).")
    return LinearSystem(M=np.eye(1), C=eq49.damping, K=eq49.stiffness, F=eq49.forcing, period=2 * np.pi)


def _coefficients(gamma, mu, theta, lambda_i, lambda_in, nu_beta):
    g8 = gamma / 8.0
    inflow = 1.46 * np.sqrt(nu_beta) * lambda_i
    # the equation's Fourier coefficients, multiplied out once: F = f0 + (f1 + f2 sin psi) sin psi
    # - f3 cos psi evaluates in 8 array operations instead of 14 (C, K likewise; the solvers
    # call these on every solve, and at the paper's small meshes they are ~20 % of it)
    c0, c1 = g8, g8 * 4.0 / 3.0 * mu
    k1, k2 = g8 * 4.0 / 3.0 * mu, g8 * mu**2  # K = 1 + k1 cos psi + k2 sin 2 psi
    f0 = g8 * (theta + 4.0 / 3.0 * lambda_in)
    f1 = g8 * (8.0 / 3.0 * mu * theta + 2.0 * mu * lambda_in)
    f2 = g8 * 2.0 * mu**2 * theta
    f3 = float(g8 * inflow)
    return _Eq49(c0, c1, k1, k2, f0, f1, f2, f3)
