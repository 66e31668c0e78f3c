"""The baselines of benchmarks/run.py: what a user would write today with scipy.

* Eq. (49) by shooting with solve_ivp (DOP853): the two homogeneous solutions and
  the particular one over a period, then the 2x2 solve of Eq. (50).  The
  right-hand side is plain scalar Python (math.sin/cos), the fastest one can
  hand to solve_ivp: no array allocation per call.
* Transition matrices of a LinearSystem with solve_ivp integrating all columns
  in one ODE (one step-size sequence), the state matrix evaluated per step.
* splu of the assembled global imposed-periodicity matrix (rotortfe.assemble).
"""

import math

import numpy as np
import scipy.sparse.linalg as spla
from scipy.integrate import solve_ivp

import rotortfe as rt

TWO_PI = 2.0 * math.pi


def eq49_rhs(gamma=5.0, mu=0.2, theta=0.2, lambda_i=0.04, lambda_in=-0.03, nu_beta=1.15):
    """(homogeneous rhs, forced rhs) of Eq. (49) as first-order systems, scalar math."""
    g8 = gamma / 8.0
    inflow = 1.46 * math.sqrt(nu_beta) * lambda_i
    c43 = 4.0 / 3.0 * mu

    def hom(t, y):
        s, c = math.sin(t), math.cos(t)
        return [y[1], -g8 * (1.0 + c43 * s) * y[1] - (1.0 + g8 * (c43 * c + 2.0 * mu * mu * s * c)) * y[0]]

    def forced(t, y):
        s, c = math.sin(t), math.cos(t)
        f = g8 * (theta * (1.0 + 2.0 * c43 * s + 2.0 * mu * mu * s * s) + 4.0 / 3.0 * lambda_in - inflow * c
                  + 2.0 * mu * lambda_in * s)
        return [y[1], f - g8 * (1.0 + c43 * s) * y[1] - (1.0 + g8 * (c43 * c + 2.0 * mu * mu * s * c)) * y[0]]

    return hom, forced


def _end(rhs, y0, rtol):
    sol = solve_ivp(rhs, (0.0, TWO_PI), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-3)
    return sol.y[:, -1]


def eq49_transition(rtol, rhs=None):
    """Phi(2 pi, 0) of Eq. (49): two integrations."""
    hom = rhs or eq49_rhs()[0]
    return np.column_stack([_end(hom, [1.0, 0.0], rtol), _end(hom, [0.0, 1.0], rtol)])


def eq49_shooting(rtol, rhs=None):
    """Periodic state (beta, beta') at psi = 0 of Eq. (49): three integrations + Eq. (50)."""
    hom, forced = rhs or eq49_rhs()
    Phi = np.column_stack([_end(hom, [1.0, 0.0], rtol), _end(hom, [0.0, 1.0], rtol)])
    particular = _end(forced, [0.0, 0.0], rtol)
    return np.linalg.solve(np.eye(2) - Phi, particular)


def transition_ivp(system, rtol):
    """Phi(T, 0) of a LinearSystem: all 2ND columns in one solve_ivp (DOP853) call."""
    n = 2 * system.nd
    minv = np.linalg.inv(system.M)

    def rhs(t, y):
        X = y.reshape(n, n)
        p = np.array([t])
        nd = n // 2
        acc = -minv @ (system.damping(p)[0] @ X[nd:] + system.stiffness(p)[0] @ X[:nd])
        return np.concatenate([X[nd:], acc]).ravel()

    sol = solve_ivp(rhs, (0.0, system.period), np.eye(n).ravel(), method="DOP853", rtol=rtol, atol=rtol * 1e-3)
    return sol.y[:, -1].reshape(n, n)


def splu_periodic(system, nt, ns, permc_spec="COLAMD"):
    """Imposed periodicity the generic way: assemble the global CSR matrix, splu, solve.

    Returns (x, seconds of the assembly, seconds of factorization + solve).
    """
    import time

    t0 = time.perf_counter()
    A, b = rt.assemble(system, nt, ns)
    A = A.tocsc()
    t1 = time.perf_counter()
    x = spla.splu(A, permc_spec=permc_spec).solve(b)
    return x, t1 - t0, time.perf_counter() - t1
