"""Synthetic periodic systems: a chain of coupled flapping blades (scale studies) and random ones.

Blade k (k = 0..ND-1) obeys the flapping equation of Eq. (49) at its own azimuth
psi + phi_k, phi_k = 2 pi k / ND (equally spaced blades), and is coupled to its
neighbours by springs of stiffness ``coupling`` (a free-free chain, e.g. an
interblade coupling of lag dampers or of a flexible hub):

    beta_k'' + (gamma/8)(1 + 4/3 mu sin psi_k) beta_k'
      + [1 + (gamma/8)(4/3 mu cos psi_k + mu^2 sin 2 psi_k)] beta_k
      + coupling (2 beta_k - beta_(k-1) - beta_(k+1)) = F(psi_k),        psi_k = psi + phi_k,

(end blades have one neighbour), F the forcing of Eq. (49).  M = I, C(psi) is
diagonal, K(psi) tridiagonal.  The coupling springs only add stiffness (a
positive semidefinite Laplacian) and the aerodynamic damping gamma/8 (1 - 4/3 mu)
stays positive for mu < 3/4, so the chain is damped and, for the default
parameters, stable (all Floquet exponents have Re eta < 0; tested).
"""

import numpy as np

from .. import _validate
from ..systems import LinearSystem
from .flapping import flapping

__all__ = ["blade_chain", "random_system"]


def blade_chain(nd=10, gamma=5.0, mu=0.2, coupling=0.2, theta=0.2, lambda_i=0.04, lambda_in=-0.03, nu_beta=1.15):
    """The chain of ``nd`` coupled flapping blades (module docstring) as a LinearSystem.

    Parameters
    ----------
    nd : int >= 1
        Number of blades = degrees of freedom ND.
    gamma : float, > 0
        Lock number.
    mu : float in [0, 0.75)
        Advance ratio (below 3/4 the damping of every blade stays positive).
    coupling : float, >= 0
        Interblade spring stiffness (nondimensional, per unit flap inertia).
    theta, lambda_i, lambda_in, nu_beta : float
        As in :func:`rotortfe.models.flapping` (pitch rad, inflow ratios, flap frequency).

    Returns
    -------
    LinearSystem
        ND = nd, period 2 pi; C(psi), K(psi) of shape (n, ND, ND), F(psi) (n, ND).
        For nd = 1 and coupling = 0 it is exactly Eq. (49).
    """
    nd = _validate.count(nd, "nd", minimum=1)
    mu = _validate.real(mu, "mu", minimum=0.0, maximum=0.75, strict_max=True)
    coupling = _validate.real(coupling, "coupling", minimum=0.0)
    blade = flapping(gamma=gamma, mu=mu, theta=theta, lambda_i=lambda_i, lambda_in=lambda_in, nu_beta=nu_beta)
    phase = 2.0 * np.pi * np.arange(nd) / nd
    laplacian = 2.0 * np.eye(nd) - np.eye(nd, k=1) - np.eye(nd, k=-1)
    laplacian[0, 0] = laplacian[-1, -1] = 1.0  # free ends: one neighbour
    if nd == 1:
        laplacian[:] = 0.0
    spring = coupling * laplacian
    diag = np.arange(nd)

    def per_blade(coefficient, psi):
        """Eq. (49)'s scalar coefficient at every blade's azimuth: (n, ND)."""
        a = np.asarray(psi, dtype=float)[:, None] + phase[None, :]
        return coefficient(a.reshape(-1)).reshape(a.shape)

    def damping(psi):
        c = per_blade(blade.damping, psi)
        out = np.zeros(c.shape + (nd,))
        out[:, diag, diag] = c
        return out

    def stiffness(psi):
        k = per_blade(blade.stiffness, psi)
        out = np.broadcast_to(spring, k.shape + (nd,)).copy()
        out[:, diag, diag] += k
        return out

    def forcing(psi):
        return per_blade(blade.forcing, psi)

    return LinearSystem(M=np.eye(nd), C=damping, K=stiffness, F=forcing, period=2 * np.pi)


def random_system(seed):
    """A random stable 1-3 DOF system M q'' + C(psi) q' + K(psi) q = F(psi), period 2 pi.

    The problems of the error-control studies (``benchmarks/error_control.py``,
    ``tests/test_adaptive.py``): ND in {1, 2, 3}; M = I + 0.2 A A^T; constant parts
    K0 = B B^T + (1 + U) ND I and C0 = 0.3 C C^T + (0.2 + 0.3 U') I (symmetric positive
    definite: damped and stiff enough to be stable); periodic parts sin(psi + phase) C1,
    cos(psi) K1 + sin(2 psi) K2 (entries 0.3 N(0, 1)); forcing F0 + cos(psi) F1 +
    sin(2 psi + phase) F2.  A, B, C, F0..F2 standard normal, U, U' uniform on [0, 1).

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same system.

    Returns
    -------
    LinearSystem
    """
    rng = np.random.default_rng(seed)
    nd = int(rng.integers(1, 4))
    a = rng.standard_normal((nd, nd))
    M = np.eye(nd) + 0.2 * (a @ a.T)
    b = rng.standard_normal((nd, nd))
    K0 = b @ b.T + (1.0 + rng.random()) * nd * np.eye(nd)
    c = rng.standard_normal((nd, nd))
    C0 = 0.3 * (c @ c.T) + (0.2 + 0.3 * rng.random()) * np.eye(nd)
    K1, K2, C1 = (0.3 * rng.standard_normal((nd, nd)) for _ in range(3))
    F0, F1, F2 = (rng.standard_normal(nd) for _ in range(3))
    phase = rng.random() * 2 * np.pi

    def C(p):
        return C0 + np.sin(p + phase)[:, None, None] * C1

    def K(p):
        return K0 + np.cos(p)[:, None, None] * K1 + np.sin(2 * p)[:, None, None] * K2

    def F(p):
        return F0 + np.cos(p)[:, None] * F1 + np.sin(2 * p + phase)[:, None] * F2

    return LinearSystem(M, C, K, F)
