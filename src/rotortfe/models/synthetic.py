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

from dataclasses import dataclass

import numpy as np

from .. import _validate
from .._resources import physical_memory, require_size
from ..systems import LinearSystem, _locked
from .flapping import flapping

__all__ = ["blade_chain", "random_system"]


# The coefficients are methods of module-level classes rather than closures, so that the systems
# pickle: process pools and rotortfe.sweep send systems to their workers and results back.


@dataclass(frozen=True, eq=False)
class _Chain:
    """C, K, F of the blade chain: Eq. (49) at every blade's azimuth, plus the coupling springs."""

    blade: LinearSystem  # Eq. (49), one blade
    phase: np.ndarray  # (ND,) azimuth offsets phi_k, rad
    spring: np.ndarray  # (ND, ND) coupling stiffness

    def _per_blade(self, coefficient, psi):
        """Eq. (49)'s scalar coefficient at every blade's azimuth: (n, ND)."""
        a = np.asarray(psi, dtype=float)[:, None] + self.phase[None, :]
        return coefficient(a.reshape(-1)).reshape(a.shape)

    def damping(self, psi):
        """C(psi), shape (n, ND, ND), diagonal."""
        c = self._per_blade(self.blade.damping, psi)
        nd = self.phase.size
        out = np.zeros(c.shape + (nd,))
        diag = np.arange(nd)
        out[:, diag, diag] = c
        return out

    def stiffness(self, psi):
        """K(psi), shape (n, ND, ND), tridiagonal."""
        k = self._per_blade(self.blade.stiffness, psi)
        nd = self.phase.size
        out = np.broadcast_to(self.spring, k.shape + (nd,)).copy()
        diag = np.arange(nd)
        out[:, diag, diag] += k
        return out

    def forcing(self, psi):
        """F(psi), shape (n, ND)."""
        return self._per_blade(self.blade.forcing, psi)


@dataclass(frozen=True, eq=False)
class _RandomCoefficients:
    """C, K, F of :func:`random_system` (its docstring names the parts)."""

    C0: np.ndarray
    C1: np.ndarray
    K0: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    F0: np.ndarray
    F1: np.ndarray
    F2: np.ndarray
    phase: float

    def C(self, p):
        """C(psi), shape (n, ND, ND)."""
        return self.C0 + np.sin(p + self.phase)[:, None, None] * self.C1

    def K(self, p):
        """K(psi), shape (n, ND, ND)."""
        return self.K0 + np.cos(p)[:, None, None] * self.K1 + np.sin(2 * p)[:, None, None] * self.K2

    def F(self, p):
        """F(psi), shape (n, ND)."""
        return self.F0 + np.cos(p)[:, None] * self.F1 + np.sin(2 * p + self.phase)[:, None] * self.F2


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
    # M, the Laplacian and the system's locked copy of it are dense (nd, nd): nd = 10^7 raised numpy's
    # MemoryError for 728 TiB.  (Any solve holds (NS ND)^2 per element, far more.)
    require_size(lambda n: 24 * n * n, nd, f"blade_chain(nd = {nd}): its three dense (nd, nd) matrices", "nd",
                 physical_memory(), hint="every element of a solve holds (ns nd)^2 numbers besides")
    mu = _validate.real(mu, "mu", minimum=0.0, maximum=0.75, strict_max=True)
    coupling = _validate.real(coupling, "coupling", minimum=0.0)
    blade = flapping(gamma=gamma, mu=mu, theta=theta, lambda_i=lambda_i, lambda_in=lambda_in, nu_beta=nu_beta)
    phase = 2.0 * np.pi * np.arange(nd) / nd
    laplacian = 2.0 * np.eye(nd) - np.eye(nd, k=1) - np.eye(nd, k=-1)
    laplacian[0, 0] = laplacian[-1, -1] = 1.0  # free ends: one neighbour
    if nd == 1:
        laplacian[:] = 0.0
    chain = _Chain(blade, phase, _locked(coupling * laplacian))
    return LinearSystem(M=np.eye(nd), C=chain.damping, K=chain.stiffness, F=chain.forcing, period=2 * np.pi)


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

    coefficients = _RandomCoefficients(*(_locked(x) for x in (C0, C1, K0, K1, K2, F0, F1, F2)), phase)
    return LinearSystem(M, coefficients.C, coefficients.K, coefficients.F)
