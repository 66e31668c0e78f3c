"""Independent references for periodic solutions of a NonlinearSystem.

Nothing here uses the time finite elements; these are the yardsticks of the
finite-element results of issue 4 ("What it must show").

* :func:`periodic_shooting`: shooting with ``scipy.integrate.solve_ivp`` (DOP853,
  rtol ~ 1e-12) and Newton on the initial state, with the Jacobian of the flow map
  from the variational equations.  At convergence the monodromy matrix of the
  variational equations *is* the Floquet transition matrix of the system linearized
  about the orbit, so the result also carries the multipliers and exponents.
* :func:`periodic_fourier`: Fourier (trigonometric) collocation with Newton, fast and
  spectrally accurate for smooth solutions; used as the quick periodic solver inside
  the trim and as a starting guess.

State x = (q, q') of length 2 ND; exponents eta = ln(Lambda) / T (T the period in
psi), sorted by descending real part.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from . import _validate
from ._results import ReadOnlyArrays
from .errors import ConvergenceError, InputTypeError, OutsideModelDomain
from .floquet import floquet_decomposition
from .nonlinear import _check_period
from .systems import NonlinearSystem, inverse_mass

__all__ = [
    "FourierResult",
    "ShootingResult",
    "floquet_exponents",
    "periodic_fourier",
    "periodic_shooting",
    "transition_matrix_shooting",
]


def _check_system(system):
    if not isinstance(system, NonlinearSystem):
        raise InputTypeError(f"`system` must be a rotortfe.NonlinearSystem, got {type(system).__name__}.")
    system.check_periodic()
    return system


def floquet_exponents(transition_matrix, period):
    """Multipliers, exponents eta = ln(Lambda)/T and eigenvectors, sorted as rotortfe.floquet sorts them.

    Parameters
    ----------
    transition_matrix : array_like, shape (n, n)
        Real, finite (e.g. from :func:`transition_matrix_shooting`).
    period : float > 0
        T (rad).
    """
    Phi = _validate.array(transition_matrix, "transition_matrix", shape=(None, None))
    if Phi.shape[0] != Phi.shape[1] or Phi.size == 0:
        raise _validate.InputError(f"`transition_matrix` must be square and not empty, got shape {Phi.shape}.")
    period = _validate.real(period, "period", minimum=0.0, strict_min=True)
    return floquet_decomposition(Phi, period)


def _rhs(system, minv, variational):
    nd = system.nd

    def rhs(psi, y):
        q = y[:nd].reshape(1, nd)
        v = y[nd:2 * nd].reshape(1, nd)
        p = np.array([psi])
        acc = -minv @ system.residual(q, v, p)[0]
        if not variational:
            return np.concatenate([v[0], acc])
        jq, jv = system.jacobians(q, v, p)
        a = np.zeros((2 * nd, 2 * nd))
        a[:nd, nd:] = np.eye(nd)
        a[nd:, :nd] = -minv @ jq[0]
        a[nd:, nd:] = -minv @ jv[0]
        phi = y[2 * nd:].reshape(2 * nd, 2 * nd)
        return np.concatenate([v[0], acc, (a @ phi).ravel()])

    return rhs


def _flow(system, x0, rtol, atol, variational, dense=False):
    nd = system.nd
    minv = inverse_mass(system.M)
    y0 = np.asarray(x0, dtype=float)
    if variational:
        y0 = np.concatenate([y0, np.eye(2 * nd).ravel()])
    sol = solve_ivp(_rhs(system, minv, variational), (0.0, system.period), y0, method="DOP853",
                    rtol=rtol, atol=atol, dense_output=dense)
    if not sol.success:
        raise ConvergenceError(f"solve_ivp failed over one period: {sol.message}", residual=np.inf)
    end = sol.y[:, -1]
    phi = end[2 * nd:].reshape(2 * nd, 2 * nd) if variational else None
    return end[:2 * nd], phi, sol


@dataclass(frozen=True, eq=False, repr=False)
class ShootingResult(ReadOnlyArrays):
    """Periodic solution by shooting, with its Floquet data.

    Attributes
    ----------
    x0 : ndarray, shape (2 ND,)
        Periodic state (q, q') at psi = 0.
    transition_matrix : ndarray, shape (2 ND, 2 ND)
        Monodromy matrix of the linearized system about the orbit.
    multipliers : ndarray, shape (2 ND,), complex
        Eigenvalues Lambda of the transition matrix, in the order of ``exponents``.
    exponents : ndarray, shape (2 ND,), complex
        eta = ln(Lambda)/T, sorted by descending real part.
    eigenvectors : ndarray, shape (2 ND, 2 ND), complex
        Columns, in the order of ``exponents``.
    iterations : int
        Newton iterations.
    residual_history : tuple of float
        |x(T) - x(0)| before each Newton step and at the end.
    rtol : float
        Relative tolerance of the integration.
    """

    x0: np.ndarray
    transition_matrix: np.ndarray
    multipliers: np.ndarray
    exponents: np.ndarray
    eigenvectors: np.ndarray
    iterations: int
    residual_history: tuple
    rtol: float
    _sol: Any = None
    nd: int = 0

    def state(self, psi):
        """x(psi) = (q, q') on the orbit, shape (n, 2 ND); psi is taken modulo the period."""
        psi = _validate.azimuths(psi)  # (finite: psi = nan returned NaN)
        if psi.size == 0:  # (numpy's "need at least one array to concatenate" from the dense output)
            return np.empty((0, 2 * self.nd))
        period = self._sol.t[-1]
        return self._sol.sol(np.mod(psi, period))[: 2 * self.nd].T

    def q(self, psi):
        """q(psi), shape (n, ND)."""
        return self.state(psi)[:, : self.nd]

    def qdot(self, psi):
        """q'(psi), shape (n, ND)."""
        return self.state(psi)[:, self.nd:]


#: Halvings of the shooting Newton step before it gives up (a step of 2^-12 of Newton's)
SHOOTING_HALVINGS = 12


def periodic_shooting(system, guess=None, *, rtol=1e-12, atol=1e-13, tol=1e-10, max_iter=25):
    """Periodic solution of M q'' + g(q, q', psi) = 0 by shooting (solve_ivp DOP853 + Newton).

    Parameters
    ----------
    system : NonlinearSystem
    guess : array_like, shape (2 ND,), or a solution, optional
        Starting state (q, q') at psi = 0 (default zeros).
    rtol, atol : float
        Integration tolerances.
    tol : float
        Newton stops when |x(T) - x(0)| <= tol (infinity norm).
    max_iter : int
        Newton iterations allowed.

    Returns
    -------
    ShootingResult

    Raises
    ------
    ConvergenceError
        Newton did not reach ``tol`` (attribute ``residual`` = the last residual).
    """
    _check_system(system)
    nd = system.nd
    if guess is not None and callable(getattr(guess, "q", None)) and callable(getattr(guess, "qdot", None)):
        # a solution (periodic() accepts a shooting result as x0; now the other way round too)
        _check_period(guess, system, "guess")
        guess = np.concatenate([np.ravel(guess.q(np.zeros(1))), np.ravel(guess.qdot(np.zeros(1)))])
    x0 = np.zeros(2 * nd) if guess is None else _validate.array(guess, "guess", shape=(2 * nd,)).copy()
    rtol = _validate.real(rtol, "rtol", minimum=100 * np.finfo(float).eps)  # (solve_ivp's floor, with a warning)
    # (tol = -1 ran 25 iterations into a ConvergenceError, 'a' was a raw TypeError, atol = -1 scipy's ValueError)
    atol = _validate.real(atol, "atol", minimum=0.0, strict_min=True)
    tol = _validate.real(tol, "tol", minimum=0.0, strict_min=True)
    max_iter = _validate.count(max_iter, "max_iter")
    history = []
    x_end, phi, _ = _flow(system, x0, rtol, atol, variational=True)
    for it in range(max_iter + 1):
        res = x_end - x0
        norm = float(np.max(np.abs(res)))
        history.append(norm)
        if norm <= tol:
            break
        if it == max_iter:
            raise ConvergenceError(
                f"shooting Newton did not converge in {max_iter} iterations: |x(T) - x(0)| = {norm:.3e} > {tol:.1e}.",
                residual=norm,
            )
        step = np.linalg.solve(phi - np.eye(2 * nd), -res)
        # backtracking on the periodicity defect itself: the step was only capped at 10, and a forced
        # Duffing oscillator (q'' + 0.1 q' + q + 0.5 q^3 = 0.4 cos psi) diverged from rest to a defect
        # of 82 in 25 iterations
        t = 1.0
        for _ in range(SHOOTING_HALVINGS + 1):
            trial = x0 + t * step
            try:
                with np.errstate(all="ignore"):  # (a trial orbit that blows up fails solve_ivp: halved)
                    trial_end, trial_phi, _ = _flow(system, trial, rtol, atol, variational=True)
                trial_norm = float(np.max(np.abs(trial_end - trial)))
            except (ConvergenceError, OutsideModelDomain):
                trial_norm = np.inf
            if trial_norm <= (1.0 - 1e-4 * t) * norm:
                break
            t *= 0.5
        else:
            raise ConvergenceError(
                f"shooting Newton: no step along the Newton direction lowers |x(T) - x(0)| = {norm:.3e} (after "
                f"{it} iterations, halved to {2 * t:.1e}); start nearer the orbit (guess=, e.g. the result of "
                "rotortfe.periodic).", residual=norm)
        x0, x_end, phi = trial, trial_end, trial_phi
    # transition matrix and dense orbit at the converged state
    _, phi, sol = _flow(system, x0, rtol, atol, variational=True, dense=True)
    lam, eta, vec = floquet_exponents(phi, system.period)
    return ShootingResult(x0=x0, transition_matrix=phi, multipliers=lam, exponents=eta, eigenvectors=vec,
                          iterations=it, residual_history=tuple(history), rtol=rtol, _sol=sol, nd=nd)


def transition_matrix_shooting(system, x0, *, rtol=1e-12, atol=1e-13):
    """Transition matrix over one period of the system linearized about the orbit from x0.

    Returns ndarray (2 ND, 2 ND).  ``x0`` need not be periodic (then it is the
    Jacobian of the flow map at x0).
    """
    _check_system(system)
    x0 = _validate.array(x0, "x0", shape=(2 * system.nd,))
    return _flow(system, x0, rtol, atol, variational=True)[1]


def _diff_matrix(n, period):
    k = np.fft.fftfreq(n, 1.0 / n) * (2.0 * np.pi / period)
    return np.real(np.fft.ifft(1j * k[:, None] * np.fft.fft(np.eye(n), axis=0), axis=0))


@dataclass(frozen=True, eq=False, repr=False)
class FourierResult(ReadOnlyArrays):
    """Periodic solution by Fourier collocation.

    Attributes
    ----------
    psi : ndarray, shape (N,)
        Collocation points psi_k = k T / N.
    q_nodes : ndarray, shape (N, ND)
        Solution at the points.
    qdot_nodes : ndarray, shape (N, ND)
        Its derivative at the points.
    iterations : int
    residual_history : tuple of float
        Max-norm of the collocation residual before each Newton step and at the end.
    period : float
    """

    psi: np.ndarray
    q_nodes: np.ndarray
    qdot_nodes: np.ndarray
    iterations: int
    residual_history: tuple
    period: float

    def _interp(self, values, psi):
        n = self.psi.size
        c = np.fft.fft(values, axis=0) / n
        k = np.fft.fftfreq(n, 1.0 / n)
        w = 2.0 * np.pi / self.period
        psi = _validate.azimuths(psi)  # (psi = nan returned NaN, 'a' numpy's ValueError)
        e = np.exp(1j * w * np.outer(psi, k))
        return np.real(e @ c)

    def q(self, psi):
        """Trigonometric interpolant of q, shape (n, ND)."""
        return self._interp(self.q_nodes, psi)

    def qdot(self, psi):
        """Trigonometric interpolant of q', shape (n, ND)."""
        return self._interp(self.qdot_nodes, psi)

    @property
    def x0(self):
        """(q, q') at psi = 0, shape (2 ND,)."""
        return np.concatenate([self.q_nodes[0], self.qdot_nodes[0]])


def periodic_fourier(system, n_points=63, guess=None, *, tol=1e-11, max_iter=30):
    """Periodic solution by Fourier collocation and Newton.

    Parameters
    ----------
    system : NonlinearSystem
    n_points : int, >= 3
        Collocation points over the period; an even count is raised to the next odd one
        (an odd count avoids the Nyquist mode, whose derivative is ambiguous).
    guess : callable psi -> (n, ND), array (N, ND), or a solution, optional
        Starting q (default zeros); a solution object (with ``q(psi)``, e.g. a result of
        :func:`rotortfe.periodic` or :func:`periodic_shooting`) gives its q, as they take one.
    tol : float
        Stop when the max-norm of the Newton step is <= tol.
    max_iter : int

    Returns
    -------
    FourierResult

    Raises
    ------
    ConvergenceError
        Newton did not converge.
    """
    _check_system(system)
    n = _validate.count(n_points, "n_points", minimum=3)
    if n % 2 == 0:
        n += 1  # an odd count avoids the Nyquist mode, whose derivative is ambiguous
    nd = system.nd
    period = system.period
    psi = np.arange(n) * period / n
    d1 = _diff_matrix(n, period)
    d2 = d1 @ d1
    if guess is not None and callable(getattr(guess, "q", None)):
        # (a PeriodicResult was refused as "dtype object", while periodic_shooting and periodic(x0=) take one)
        _check_period(guess, system, "guess")
        guess = guess.q
    if guess is None:
        q = np.zeros((n, nd))
    elif callable(guess):
        q = _validate.array(guess(psi), "guess(psi)", shape=(n, nd)).copy()
    else:
        q = _validate.array(guess, "guess", shape=(n, nd)).copy()
    M = system.M
    big_m = np.kron(d2, M)
    history = []
    for it in range(max_iter + 1):
        v = d1 @ q
        res = (d2 @ q) @ M.T + system.residual(q, v, psi)
        history.append(float(np.max(np.abs(res))))
        jq, jv = system.jacobians(q, v, psi)
        # (j,a),(k,b) blocks: M D2_jk + Jv_j D1_jk + Jq_j delta_jk
        jac = big_m + (d1[:, None, :, None] * jv[:, :, None, :]).reshape(n * nd, n * nd)
        idx = np.arange(n)
        blocks = jac.reshape(n, nd, n, nd)
        blocks[idx, :, idx, :] += jq
        step = np.linalg.solve(blocks.reshape(n * nd, n * nd), -res.ravel()).reshape(n, nd)
        q = q + step
        if np.max(np.abs(step)) <= tol:
            v = d1 @ q
            res = (d2 @ q) @ M.T + system.residual(q, v, psi)
            history.append(float(np.max(np.abs(res))))
            break
        if it == max_iter:
            raise ConvergenceError(
                f"Fourier collocation Newton did not converge in {max_iter} iterations "
                f"(last step {np.max(np.abs(step)):.3e}).",
                residual=history[-1],
            )
    return FourierResult(psi=psi, q_nodes=q, qdot_nodes=d1 @ q, iterations=it + 1,
                         residual_history=tuple(history), period=period)
