"""Nonlinear time finite elements: M q'' + g(q, q', psi) = 0 in both modes.

The weak form of Eq. (11) with C q' + K q - F replaced by g(q, q', psi) gives,
for element e with nodal values p_0..p_(NS-1) and end momenta,

    R_i = int ( G_i' M q' - G_i g(q, q', psi) ) dpsi + delta_(i,0) P_start - delta_(i,NS-1) P_end = 0.

Its Jacobian with respect to the nodal values is the element matrix B of the
linear case (Eq. 13) with C = dg/dq' and K = dg/dq evaluated at the Gauss
points on the current iterate, so Newton's method reuses the linear machinery
(:func:`rotortfe.element.element_blocks`, :func:`rotortfe.periodic.solve_matrices`)
and converges quadratically.  The paper's method, Levenberg-Marquardt with a
finite-difference Jacobian (MINPACK through ``scipy.optimize.least_squares``),
is kept as ``solver='lm'``; both start from the paper's initial guess, the
solution of the problem linearized about q = 0 (which is the first Newton step
from zero).
"""

import math
import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from scipy.optimize import least_squares

from . import _validate
from ._memo import last_psi
from .basis import element_basis, nodes as _nodes
from .element import ElementMatrices, check_counts, check_march_memory, check_memory, element_blocks, element_grid
from .errors import (AccuracyWarning, ConvergenceError, InputError, InputTypeError, NoUniquePeriodicSolution, NumericalError,
                     OutsideModelDomain, SingularMatrixError)
from .marching import MarchResult, progress_bar
from .periodic import PeriodicResult, package, solve_matrices, RCOND_MIN
from .systems import LinearSystem, NonlinearSystem, _locked, _state_scales, inverse_mass

__all__ = [
    "periodic_nonlinear",
    "march_nonlinear",
    "linearize",
    "nearby_periodic",
    "resolution_estimate",
    "check_resolution",
    "RESOLUTION_WARN",
    "RESONANCE_BAND",
    "NonlinearPeriodicResult",
    "NonlinearMarchResult",
]

_SOLVERS = ("newton", "lm")


@dataclass(frozen=True, eq=False, repr=False)
class NonlinearPeriodicResult(PeriodicResult):
    """:class:`~rotortfe.periodic.PeriodicResult` of a nonlinear system, plus the iteration record.

    Extra attributes
    ----------------
    solver : str
        'newton' or 'lm'.
    iterations : int
        Newton iterations, or Levenberg-Marquardt residual evaluations (not
        counting those of the finite-difference Jacobian), of the start that
        converged (after a restart from the settled march, that one's only; after
        a continuation, those of its last step, at lambda = 1).
    residual_history : ndarray, shape (k,)
        Max-norm of the discrete residual at every iterate, the initial guess first
        (after a restart: of the restart's start).
    start : str
        Where the converged iteration started: 'x0' (the caller's guess), 'linearized'
        (the paper's guess), 'settled march' or 'continuation' (see ``x0`` of
        :func:`periodic_nonlinear`).  A continuation may end on an unstable orbit
        (no march settles onto one): :func:`linearize` and :func:`rotortfe.floquet` tell.

    ``transition_matrix`` and ``rcond`` are those of the discrete system linearized
    about the solution (the last Newton Jacobian).
    """

    solver: str
    iterations: int
    residual_history: np.ndarray
    start: str


@dataclass(frozen=True, eq=False, repr=False)
class NonlinearMarchResult(MarchResult):
    """:class:`~rotortfe.marching.MarchResult` plus, per element, the iteration record.

    Extra attributes
    ----------------
    solver : str
    iterations : ndarray of int, shape (NT*R,)
    residual_history : tuple of ndarray
        One array per element: residual max-norm at each iterate.
    """

    solver: str
    iterations: np.ndarray
    residual_history: tuple


class _Discrete:
    """The discrete residual and Jacobian of a NonlinearSystem on a uniform mesh."""

    def __init__(self, system, nt, ns, nq):
        self.system, self.nt, self.ns, self.nq, self.nd = system, nt, ns, nq, system.nd
        self.eb = element_basis(ns, nq)
        self.psi, self.h = element_grid(system.period, nt, self.eb.tau)  # (NT, NQ)
        jac = 0.5 * self.h
        self.w = self.eb.weights * jac
        self.G = self.eb.H
        self.dG = self.eb.dH / jac

    def at_gauss(self, nodes):
        """q, q' at the Gauss points, shape (..., NT, NQ, ND), from nodes (..., NT, NS, ND)."""
        q = np.einsum("qj,...ejd->...eqd", self.G, nodes)
        qd = np.einsum("qj,...ejd->...eqd", self.dG, nodes)
        return q, qd

    def g(self, q, qd):
        lead = q.shape[:-1]
        psi = np.broadcast_to(self.psi, lead).reshape(-1)
        out = self.system.residual(q.reshape(-1, self.nd), qd.reshape(-1, self.nd), psi)
        return out.reshape(lead + (self.nd,))

    def element_residual(self, nodes):
        """r_i = int G_i' M q' - G_i g dpsi, shape (..., NT, NS, ND)."""
        q, qd = self.at_gauss(nodes)
        return self._weighted(qd, self.g(q, qd))

    def _weighted(self, qd, g):
        """The element residual from q' and g at the Gauss points (..., NT, NQ, ND)."""
        Mqd = qd @ self.system.M.T
        return np.einsum("q,qi,...eqd->...eid", self.w, self.dG, Mqd) - np.einsum("q,qi,...eqd->...eid", self.w, self.G, g)

    def _blocks_from(self, jq, jv):
        shape = (self.nt, self.nq, self.nd, self.nd)
        return element_blocks(self.eb, self.h, self.system.M, jv.reshape(shape), jq.reshape(shape))

    def blocks(self, nodes):
        """Element Jacobians dr/dp (NT, NS*ND, NS*ND) at the nodes (NT, NS, ND)."""
        q, qd = self.at_gauss(nodes)
        return self._blocks_from(*self.system.jacobians(q.reshape(-1, self.nd), qd.reshape(-1, self.nd), self.psi.reshape(-1)))

    # --- imposed periodicity: unknowns x = (p^e_1..p^e_(NS-1), u^e) per element, shape (NT, NS, ND)
    def nodes_of(self, x):
        p = x[..., : self.ns - 1, :]
        prev_end = np.roll(p[..., -1, :], 1, axis=-2)
        return np.concatenate([prev_end[..., None, :], p], axis=-2)

    def periodic_residual(self, x):
        """Global residual R (..., NT, NS, ND) of the unknowns x (..., NT, NS, ND)."""
        return self._with_momenta(self.element_residual(self.nodes_of(x)), x)

    def periodic_residual_and_blocks(self, x):
        """R of :meth:`periodic_residual` and the element Jacobians of :meth:`blocks`, both at x (NT, NS, ND).

        One evaluation of g and its Jacobian at the Gauss points
        (``NonlinearSystem.residual_and_jacobians``), for Newton's iteration.
        """
        q, qd = self.at_gauss(self.nodes_of(x))
        lead = q.shape[:-1]
        g, jq, jv = self.system.residual_and_jacobians(q.reshape(-1, self.nd), qd.reshape(-1, self.nd), self.psi.reshape(-1))
        return self._with_momenta(self._weighted(qd, g.reshape(lead + (self.nd,))), x), self._blocks_from(jq, jv)

    def step(self, blocks, R, route, rcond_min):
        """The correction dx (NT, NS, ND) with J dx = -R for element Jacobians ``blocks``; also Phi_h, rcond
        and the route that solved it (:func:`rotortfe.periodic.solve_matrices`)."""
        em = ElementMatrices(blocks, R.reshape(self.nt, self.ns * self.nd), self.psi[:, 0], self.h,
                             self.nt, self.ns, self.nq, self.nd)
        p, u, Phi, rcond, used = solve_matrices(em, self.system.M, route, rcond_min)
        return np.concatenate([p, u[1:, None, :]], axis=1), Phi, rcond, used

    def package(self, x, Phi, rcond, route, **kw):
        """The PeriodicResult (``cls=`` in ``kw``) of the unknowns x (NT, NS, ND); inverse of :func:`_unknowns`."""
        u = np.concatenate([x[-1:, self.ns - 1], x[:, self.ns - 1]])
        return package(self.system, self.nt, self.ns, self.nq, x[:, : self.ns - 1], u, Phi, rcond, route, **kw)

    def _with_momenta(self, r, x):
        """r (..., NT, NS, ND) plus the end momenta of the unknowns x, in place."""
        u = x[..., self.ns - 1, :]
        Mu = u @ self.system.M.T
        r[..., 0, :] += np.roll(Mu, 1, axis=-2)  # + P_start = M u^(e-1)
        r[..., -1, :] -= Mu  # - P_end = -M u^e
        return r


#: The advice that ends Newton's failure message (callers with another start argument, like the
#: trim's ``start=``, replace it: :func:`rotortfe.models.trim.trim`).
NEARBY_START_HINT = "Start from a solution at nearby parameters (`x0`)."


def _check(system, nt, ns, nq, solver):
    if not isinstance(system, NonlinearSystem):
        raise InputTypeError(f"`system` must be a rotortfe.NonlinearSystem, got {type(system).__name__}.")
    nt, ns, nq = check_counts(nt, ns, nq)
    check_memory(nt, ns, system.nd, (ns * system.nd) ** 2)  # the Jacobian blocks of every element
    _validate.choice(solver, "solver", _SOLVERS)
    return nt, ns, nq


def _fd_jacobian(fun, x, nd, batch=64):
    """Forward-difference Jacobian of a vectorized fun: (k, N) -> (k, N), in batches of columns.

    ``x`` holds nodal values, DOF-minor (index mod ``nd`` = the DOF).  The step of an unknown
    is relative to max(|x_i|, its DOF's scale over x) (:func:`rotortfe.systems._state_scales`):
    with the former floor of 1, LM on a DOF in units 1e-9 perturbed each unknown by 15 times
    its size and returned a solution 1.2 (73x) off.
    """
    f0 = fun(x[None])[0]
    N = x.size
    J = np.empty((f0.size, N))
    scales = np.tile(_state_scales(x.reshape(-1, nd)), N // nd)
    step = np.sqrt(np.finfo(float).eps) * np.maximum(scales, np.abs(x))
    for start in range(0, N, batch):  # batches bound memory; each batch is one vectorized call
        cols = np.arange(start, min(N, start + batch))
        X = np.repeat(x[None], cols.size, axis=0)
        X[np.arange(cols.size), cols] += step[cols]
        J[:, cols] = ((fun(X) - f0) / step[cols, None]).T
    return J


#: Newton's backtracking line search: a step t dx is accepted when the max-norm or the 2-norm of
#: the residual falls to at most (1 - ARMIJO t) times its value; t halves down to 2^-MAX_HALVINGS.
ARMIJO = 1e-4
MAX_HALVINGS = 12


def _unit_scale(residual, x, r_x, sigma):
    """min(1, max|R(x + s) - R(x)|) over s = 1 and s = ``sigma``: the residual scale of a unit state and
    of a change of the state by its own size (sigma (ND,), its scale per DOF, :func:`rotortfe.systems._state_scales`).

    ``r_x`` = R(x), already at hand.

    For :func:`_newton`.  The residual carries the units of M q' (and of g), the state those of
    q: with the literal 1 of the tests, M and g both scaled by 1e-9 (the same physics) took the
    linearized guess (4 % off) for converged; with the unit state alone, one DOF in units 1e-6
    (a unit change of it is 1e6 of its size) stopped 1.2e-5 off, and a state of 2e-6 whose
    equations are scaled by 1e-13 was 130 % off.  Never above 1, so systems of ordinary scale
    are tested as before, and a far-off start (states of 1e16) cannot loosen the test.
    """
    sizes = []
    for s in (1.0, sigma):
        try:
            sizes.append(float(np.abs(np.ravel(residual(x + s)) - np.ravel(r_x)).max()))
        except OutsideModelDomain:
            # (a probe, not a state of the solve: a spring 2q / (1 - q^2) raised at q = 1 whatever the orbit)
            continue
    return min([1.0, *(z for z in sizes if np.isfinite(z) and z > 0.0)])


def _terms_scale(residual, x):
    """max|R(2x) - R(x)|: the size of the terms of R at x (inertia included), for Newton's roundoff test.

    0 where 2x is outside the model's domain (no roundoff allowance: the test stays strict)."""
    try:
        return float(np.abs(residual(2.0 * x) - residual(x)).max())
    except OutsideModelDomain:
        return 0.0


def _newton(evaluate, x, tol, max_iterations, where, hint, floor_scale=None, unit=1.0, terms=None):
    """Newton's iteration shared by both modes, with a backtracking line search.

    ``evaluate(x) -> (max-norm of the residual, step, extra, 2-norm of the residual)``:
    ``step()`` returns the Newton correction (computed only when needed), ``extra``
    is passed back from the last evaluation.  Stops when the max-norm is below
    tol * max(u, initial max-norm) (``unit`` below) or a full step below tol * max|x|.

    The full step is tried first and kept whenever it lowers either norm by the
    Armijo factor, so near the solution this is plain Newton (quadratic, no extra
    evaluation: the accepted trial's evaluation serves the next step, and the
    flap-lag trims are bit-identical to plain Newton).  Otherwise the step is
    halved until it does.  The Newton direction is a descent direction of both
    norms (R(x + t dx) = (1 - t) R(x) to first order), so the halving ends unless
    the Jacobian is wrong or singular there: then ConvergenceError.  Either norm
    may accept because each alone stalled at local minima where the other did not.
    On the 40 forced problems of ``benchmarks/nonlinear_starts.py`` (Duffing, pendulum,
    van der Pol, softening spring at 5 amplitudes, meshes (8, 12) and (16, 10), from
    the linearized guess) all 40 converge and agree with shooting; measured once when
    this was written, plain Newton converged in 36 (diverging to residuals of 1e9 ...
    1e12 or stalling at 3e-5) and the max-norm test alone in 38.

    ``floor_scale``: optional callable giving a residual scale independent of the start
    (e.g. max|R(0)|, the forcing): the residual must then also be below tol * max(u,
    floor_scale()), so that a start far off (a huge initial residual) does not loosen the
    test -- a start near a resonance of the linearized problem had residuals of 1e16, and an
    iterate with residual 5e4 was taken for converged.  Called only when needed.  The step
    test counts only full steps (a step cut by the line search is not a sign of convergence).

    ``unit`` (or a callable giving it, called once): the residual scale of a unit state and
    of a change of the state by its own size, at most 1 (:func:`_unit_scale`).

    ``terms``: optional callable, the size of the terms of R at an iterate
    (:func:`_terms_scale`).  When no step lowers the residual, or the iterations run out,
    and it is already below tol times that, the iterate is converged to roundoff and is
    returned: in units of 1e-3 with the equations times 1e6, an element of a march stalled
    at residual 1.7e-8 against a test of 1e-12 (inertia terms of ~4e8) and raised "the
    Jacobian is singular or wrong".

    ``where`` and ``hint`` complete the error messages.  Returns (x, residual history, extra).
    """
    history = []
    res, step, extra, res2 = evaluate(x)
    u = unit() if callable(unit) else unit
    for it in range(max_iterations + 1):
        history.append(res)
        scale = max(u, history[0])
        if res <= tol * scale and floor_scale is not None and res > tol * u:  # (floor_scale only when it matters)
            scale = min(scale, max(u, floor_scale()))
        if res <= tol * scale:
            break
        if it == max_iterations:
            if terms is not None and res <= tol * terms(x):
                break  # converged to the roundoff of the residual's terms
            raise ConvergenceError(
                f"Newton did not converge{where} in {max_iterations} iterations: residual max-norm {res:.3e} "
                f"(tolerance {tol * scale:.1e}).",
                residual=res,
            )
        dx = step()
        t = 1.0
        for _ in range(MAX_HALVINGS + 1):
            try:
                trial = evaluate(x + t * dx)
            except (OutsideModelDomain, NoUniquePeriodicSolution, SingularMatrixError):
                # a trial state where g is not defined, or where the linearization is singular (its own
                # step undefined), cannot be the next iterate: halved, as a step that does not lower the
                # residual.  (Each ended the solve: a forced van der Pol oscillator on (16, 10) raised
                # NoUniquePeriodicSolution, rcond 8e-15, from a trial state, where (8, 12) converges; the
                # spring e^q - 1 forced by 0.5 cos psi raised SingularMatrixError on (2, 8), (2, 16) and
                # (8, 20) -- a full step reached q = 414, where e^q ~ 1e180 swamps the element
                # equations -- and so did periodic(tol=) at every tol, where (4, 16) converged.)
                t *= 0.5
                continue
            # (both False for a non-finite residual: the step is halved)
            if trial[0] <= (1.0 - ARMIJO * t) * res or trial[3] <= (1.0 - ARMIJO * t) * res2:
                break
            t *= 0.5
        else:
            if terms is not None and res <= tol * terms(x):
                break  # converged to the roundoff of the residual's terms
            raise ConvergenceError(
                f"Newton did not converge{where}: no step along the Newton direction lowers the residual max-norm "
                f"{res:.3e} (after {it} iterations, halved to {2 * t:.1e}); the Jacobian is singular or wrong there "
                f"(e.g. near a fold of the solution branch).  {hint}",
                residual=res,
            )
        x = x + t * dx
        res, step, extra, res2 = trial
        # (relative to the state: with max(1, max|x|) a state of 2e-12 stopped at steps of 5 % of it)
        if t == 1.0 and np.abs(dx).max() <= tol * np.abs(x).max():
            history.append(res)
            break
    return x, history, extra


def periodic_nonlinear(
    system, nt, ns, *, nq=None, solver="newton", method="auto", tol=1e-12, max_iterations=50, rcond_min=RCOND_MIN, x0=None
):
    """Periodic solution of M q'' + g(q, q', psi) = 0 by imposed periodicity (Eq. 43, nonlinear).

    Parameters
    ----------
    system : NonlinearSystem
    nt, ns, nq : int
        Elements per period, shape functions per element, Gauss points (default NS).
    solver : {'newton', 'lm'}
        Newton with the assembled Jacobian (quadratic convergence), or the paper's
        Levenberg-Marquardt with a finite-difference Jacobian.
    method : str
        Linear-solve route for Newton ('auto', 'dense', 'sparse', 'structured').
    tol : float
        Convergence when max|R| <= tol * max(u, min(max|R(initial guess)|, max|R(0)|))
        (R(0): the residual of the zero state, the size of the forcing; a start far
        off does not loosen the test; u = min(1, max|R(1) - R(0)|, max|R(sigma) - R(0)|),
        sigma the size of each DOF over the initial guess: the residual scale of a unit
        state and of a change of the state by its own size, so that the test depends
        neither on the units of the state nor on those of the equations, :func:`_unit_scale`)
        or a full Newton step is below tol * max|x| (:func:`_newton`).
    max_iterations : int
        Newton iterations from each start; for ``solver='lm'`` the budget is
        100 * max_iterations residual evaluations (MINPACK's ``max_nfev``).
    x0 : PeriodicResult, optional
        Initial guess (e.g. a solution at nearby parameters, on any mesh): a
        :class:`~rotortfe.periodic.PeriodicResult`, or any object with callables
        ``q(psi)`` and ``qdot(psi)`` returning shape (n, ND) (e.g. the result of
        :func:`rotortfe.reference_nonlinear.periodic_shooting`), interpolated at
        the new nodes.  Default the paper's, the solution of the problem
        linearized about q = 0; if Newton (or Levenberg-Marquardt) fails from it,
        the marching mode runs from its start state until the orbit settles (at
        most 200 revolutions) and the solver restarts from the last revolution
        (:func:`_settled_guess`); if that fails too (an unstable orbit, which no march
        settles onto), Newton switches the nonlinear part on by continuation from the
        linearized problem (:func:`_continued`; not 'lm').  Where the linearized problem has no
        periodic solution (resonant, or without linear stiffness), the march starts
        from rest instead.

    Returns
    -------
    NonlinearPeriodicResult

    Raises
    ------
    ConvergenceError
        With the final residual norm, when the iteration does not converge.
    InputTypeError, InputError
        ``x0`` has no q(psi), qdot(psi), or they give the wrong ND or non-finite values.
    """
    nt, ns, nq = _check(system, nt, ns, nq, solver)
    system.check_periodic()
    tol = _validate.real(tol, "tol", minimum=0.0, strict_min=True, maximum=1.0)
    max_iterations = _validate.count(max_iterations, "max_iterations", minimum=1)
    d = _Discrete(system, nt, ns, nq)
    nd = system.nd
    route = "structured" if method == "auto" else _validate.choice(method, "method", ("dense", "sparse", "structured"))

    def newton_step(x):
        R, blocks = d.periodic_residual_and_blocks(x)
        return (R, *d.step(blocks, R, route, rcond_min))

    zero = np.zeros((nt, ns, nd))
    at_zero = []  # R(0): the residual of the zero state, the forcing, independent of the start

    def residual_at_zero():
        if not at_zero:
            at_zero.append(d.periodic_residual(zero[None])[0])
        return at_zero[0]

    def forcing_scale():
        return float(np.abs(residual_at_zero()).max())

    linear = None  # the linearized problem's solution, where the continuation starts
    if x0 is None:
        try:
            R, dx, _, _, _ = newton_step(zero)  # the paper's initial guess: the linearized problem
        except NoUniquePeriodicSolution as exc:
            message = (
                f"the default initial guess, the periodic solution of the problem linearized about q = 0, does "
                f"not exist: {exc}  The nonlinear problem may still have one (e.g. with damping that vanishes "
                "at q' = 0, as 0.3 q'^3, or no linear stiffness, as q^3)")
            try:
                # a dissipative system's attracting orbit is where a march from rest goes (q'' + 0.2 q' + q^3
                # = cos psi, the Ueda oscillator, raised here)
                x = _settled_guess(system, nt, ns, nq, zero, ConvergenceError(f"{message}.", residual=None),
                                   "from rest")
            except ConvergenceError as failed:
                raise NoUniquePeriodicSolution(
                    f"{failed}  Give an initial guess `x0` (a solution at nearby parameters, or of "
                    "rotortfe.reference_nonlinear.periodic_shooting).", rcond=exc.rcond, threshold=exc.threshold,
                ) from None
            start = "settled march"
        else:
            at_zero.append(R)
            x = linear = zero + dx
            start = "linearized"
    else:
        x = _guess_from(x0, d)
        start = "x0"
    history = []
    units = []

    sigma = _state_scales(np.reshape(x, (-1, nd)))  # (ND,): the size of the start iterate, per DOF

    def unit():  # (two residual evaluations, once)
        if not units:
            units.append(_unit_scale(lambda y: d.periodic_residual(y[None])[0], zero, residual_at_zero(), sigma))
        return units[0]

    def terms(x):  # the roundoff scale of the residual at x (_newton)
        return _terms_scale(lambda y: d.periodic_residual(y[None])[0], x)

    if solver == "newton":
        def evaluate(x):
            R, dx, Phi, rcond, used = newton_step(x)
            return float(np.abs(R).max()), lambda: dx, (Phi, rcond, used), float(np.linalg.norm(R))

        hint = NEARBY_START_HINT

        def solve(start, where=""):
            return _newton(evaluate, start, tol, max_iterations, where, hint, forcing_scale, unit, terms)
    else:
        def fun(v):
            v = np.asarray(v)
            single = v.ndim == 1
            r = d.periodic_residual(v.reshape((-1, nt, ns, nd))).reshape(-1, nt * ns * nd)
            if single:
                history.append(float(np.abs(r).max()))
                return r[0]
            return r

        jac = lambda v: _fd_jacobian(fun, np.asarray(v), nd)  # noqa: E731 - the paper's FD Jacobian

        def levenberg_marquardt(start, where):
            history.clear()
            sol = least_squares(fun, start.reshape(-1), jac=jac, method="lm", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                max_nfev=100 * max_iterations)
            x = sol.x.reshape(nt, ns, nd)
            R, _, Phi, rcond, _ = newton_step(x)
            res = float(np.abs(R).max())
            scale = max(unit(), min(history[0], forcing_scale()))  # (as Newton's test: see _newton)
            if res > 1e3 * tol * scale:
                raise ConvergenceError(
                    f"Levenberg-Marquardt did not converge{where} ({sol.message}): residual max-norm {res:.3e}.",
                    residual=res)
            return x, Phi, rcond, sol.nfev, list(history)

        solve = levenberg_marquardt
    try:
        out = solve(x, "" if start != "settled march" else " (from the march settled from rest)")
    except (ConvergenceError, OutsideModelDomain) as failed:
        if linear is None:  # (x0, or the settled march from rest: no other start)
            raise
        march_from, origin = x, "from the linearized guess"
        if isinstance(failed, OutsideModelDomain):
            # the linearized guess itself lies outside g's domain (|q| ~ 5 near a linear resonance for a
            # g defined at |q| < 1.5): march from rest instead, which may settle inside it
            failed = ConvergenceError(f"Newton could not start from the linearized guess: {failed}", residual=None)
            march_from, origin = zero, "from rest"
        try:
            # from the linearized guess: let the marching mode settle onto an attracting orbit first (LM as
            # Newton: a forced Duffing oscillator stalled at residual 0.03-0.12 from the linearized guess on
            # (2, 8), (4, 10) and (8, 12))
            start = "settled march"
            out = solve(_settled_guess(system, nt, ns, nq, march_from, failed, origin), " (from the settled march)")
        except ConvergenceError as second:
            if solver != "newton":
                # (LM, the paper's solver, with its finite-difference Jacobian: a failing continuation
                # took 67 s on (64, 12) where Newton's takes 5 s; Newton's is the one to try)
                raise ConvergenceError(f"{second}  solver='newton' tries a continuation from the linearized "
                                       "problem as well.", residual=second.residual) from None
            # an orbit no march settles onto (unstable, or none attracting): continuation from the linear problem
            start = "continuation"
            out = _continued(d, linear, solve, second)
    if solver == "newton":
        # route: that of the last linear solve, whose Phi_h and rcond the result reports (until 2026-12 it
        # read 'structured' also when that solve had given way to the sparse route)
        x, history, (Phi, rcond, route) = out
        iterations = len(history) - 1
    else:
        x, Phi, rcond, iterations, history = out
        route = "lm"
    return d.package(x, Phi, rcond, route, cls=NonlinearPeriodicResult,
                     solver=solver, iterations=iterations, residual_history=np.array(history), start=start)


#: Estimated relative error (:func:`resolution_estimate`) of a fixed-mesh periodic solution above which
#: :func:`rotortfe.periodic` and :func:`rotortfe.models.trim.trim` warn (:func:`check_resolution`).
#: Measured by ``python benchmarks/mesh_checks.py --nonlinear`` (the flap-lag blade at six (mu, nu_zeta),
#: two Duffing oscillators and a pendulum; NT 1 ... 8, NS 2 ... 10; 377 solves; the true error over 400
#: azimuths against (32, 14)): :func:`check_resolution` warned for 70 of the 70 solves more than 10 % off,
#: 44 of 49 at 3 ... 10 %, 20 of 27 at 1 ... 3 %, and for none within 3.3e-3 (9 of 231 within 1e-2).  The
#: five 3 ... 6 % off without a word are all on NS = 3 (quadratic elements, where the bubble estimate is 5 to
#: 10x low).  The local estimate over the true error: median 1.02, 5 ... 95 % 0.12 ... 7.8.  On six systems made
#: afterwards (249 solves: a forced van der Pol oscillator, a softening Duffing, 2 DOFs, a parametric
#: pendulum, a smoothed quadratic damping, T = 1): 30 of 30 more than 10 % off warned, 20 of 23 at 3 ... 10 %
#: (the three without a word NS = 3 again), and 4 of 155 within 3.3e-3, all of the quadratic damping, whose
#: rcond 0.06 brings in the near-resonance part (amplification 0.16 ... 0.25 for errors 2e-4 ... 2.5e-3).
RESOLUTION_WARN = 1e-2

#: A local estimate within this factor below RESOLUTION_WARN is checked for near-resonant
#: amplification too (:func:`check_resolution`).
RESONANCE_BAND = 30.0


class _MarchedStates:
    """A march's q(psi) and q'(psi) (:meth:`MarchResult.q_at`, ``qdot_at``) under the names _Perturbation calls."""

    def __init__(self, march):
        self.march = march

    def q(self, psi):
        return self.march.q_at(psi)

    def qdot(self, psi):
        return self.march.qdot_at(psi)


def _check_estimated(system, solution):
    """InputTypeError / InputError unless ``solution`` is a periodic solution or march of ``system``'s size."""
    if not isinstance(system, NonlinearSystem):
        raise InputTypeError(f"`system` must be a rotortfe.NonlinearSystem, got {type(system).__name__}.")
    if not isinstance(solution, (NonlinearPeriodicResult, MarchResult)):
        raise InputTypeError("`solution` must be a NonlinearPeriodicResult (rotortfe.periodic) or a march "
                             f"(rotortfe.march), got {type(solution).__name__}.")
    if solution.element_nodes.shape[-1] != system.nd:
        raise InputError(f"`solution` has {solution.element_nodes.shape[-1]} DOFs, `system` {system.nd}.")


def _local_estimate(system, solution):
    """(the error system, the local estimate of :func:`resolution_estimate`), of a checked ``solution``."""
    from .adaptive import _periodic_estimate  # (adaptive_nonlinear imports this module)
    from .adaptive_nonlinear import error_system

    if isinstance(solution, MarchResult):
        # the error equation along the march, over all its R T: its elements are the march's (h = T / NT),
        # and the bubble problems are local, so that the system is not periodic over that span does not matter
        e = _Perturbation(system, _MarchedStates(solution), residual=True)
        linear = LinearSystem(system.M, e.damping, e.stiffness, e.forcing, float(solution.psi_ends[-1]))
        view = SimpleNamespace(q_nodes=solution.q, element_nodes=solution.element_nodes,
                               qdot_ends=solution.qdot_ends)
    else:
        linear, view = error_system(system, solution), solution
    # without the end velocities' roundoff floor (~1e-14; 1e-6 for a DOF of mass 1e-8 on one element),
    # which needs C, K, F sampled over the period: a third of the cost, for a term below any warning
    estimate, _, _ = _periodic_estimate(linear, view, None)
    return linear, estimate


def resolution_estimate(system, solution):
    """The local a posteriori estimate of a nonlinear periodic solution's (or march's) error, relative, on its own mesh.

    The estimate of the trials of ``periodic(system, tol=...)`` (:mod:`rotortfe.adaptive_nonlinear`):
    hierarchical bubbles (:func:`rotortfe.adaptive.periodic_estimate`) on the error system linearized
    about the solution (:func:`rotortfe.adaptive_nonlinear.error_system`), of max over the nodes
    |q_h - q| / max|q| and of the end velocities' relative error, whichever is larger.  Without the
    search's quadrature check and roundoff floor, and without the near-resonance term, the error of
    the multipliers amplified by 1 / |1 - Lambda| (:func:`check_resolution` adds it where it can
    matter).  About one Newton iteration's cost: one evaluation of g and its Jacobian at the NS + 3
    Gauss points of each element.

    For a march (a :class:`NonlinearMarchResult`) the same bubble problems along the marched solution,
    element by element: the error each element adds.  Errors accumulate along a march (and grow with
    an unstable solution), so the march's error can be larger: a damped Duffing oscillator and a
    pendulum marched 1 and 10 revolutions on 7 meshes (1, 3) ... (8, 8) (``benchmarks/mesh_checks.py
    --nonlinear``) had estimates 0.005 to 2.5 times the true error (0.005: the Duffing oscillator 122
    times its size off after 10 revolutions on (1, 3), estimated at 0.59), and 0.85 to 1.45 times on the
    15 marches within 1e-2.

    Parameters
    ----------
    system : NonlinearSystem
    solution : NonlinearPeriodicResult or NonlinearMarchResult
        A discrete periodic solution of ``system``, e.g. of ``rotortfe.periodic(system, nt, ns)``, or a
        march, of ``rotortfe.march(system, q0, qdot0, nt, ns)``.

    Returns
    -------
    float
        The estimate (dimensionless; 0 for q_h = 0).
    """
    _check_estimated(system, solution)
    return _local_estimate(system, solution)[1]


def check_resolution(system, solution, stacklevel=3, what=None, advice=None):
    """Warn (AccuracyWarning) when a fixed-mesh periodic solution's (or march's) estimated error is large.

    A coarse mesh gave a converged Newton iteration far from the periodic solution without a word:
    ``trim(0.3, nt=1, ns=3)`` of the flap-lag rotor returned theta0 = 0.330 for 0.191 (its solution's
    estimate: 6e1).  The linear checks (:func:`rotortfe.periodic.check_data_resolution`) judge the data
    C, K, F; a NonlinearSystem has none apart from its solution, so the solution's own a posteriori
    estimate decides:

    * the local estimate (:func:`resolution_estimate`) above :data:`RESOLUTION_WARN`;
    * or, where rcond(I - Phi_h) < :data:`rotortfe.periodic.RESONANCE_CHECK` or the local estimate
      lies within :data:`RESONANCE_BAND` below RESOLUTION_WARN, the multipliers' estimated error
      amplified by 1 / |1 - Lambda| (:func:`rotortfe.estimate.resonance_amplification` of the error
      system, all multipliers unless rcond says one is near 1; about the cost of one more solve)
      above :data:`rotortfe.periodic.RESONANCE_WARN`, as for a LinearSystem.  A lightly damped
      Duffing oscillator near its 1/3 superharmonic resonance (q'' + 0.05 q' + 9 q + 2 q^3 = cos psi)
      was 5.0 to 5.9 % off at the nodes on (2, 5), (4, 4) and (8, 3) with local estimates of 1.0e-3
      to 3.5e-3, and rcond 0.26 to 1.3: the coarse meshes' multipliers are too far off for rcond to
      show it (tests/test_nonlinear.py).

    A march (a :class:`NonlinearMarchResult`, from :func:`rotortfe.march`) is judged by its local
    estimate alone: marched 10 revolutions on (1, 3), a damped Duffing oscillator came out 122 times
    its size off, without a word.

    ``what`` names the result in the message (default 'the periodic solution' or 'the marched
    solution'), ``advice`` replaces its last sentence; ``stacklevel`` as for ``warnings.warn``.  An
    estimate that cannot be formed (g fails between the nodes, where Newton never looked) is reported too.
    """
    from .estimate import resonance_amplification
    from .periodic import RESONANCE_CHECK, RESONANCE_WARN

    _check_estimated(system, solution)
    march = isinstance(solution, MarchResult)
    if what is None:
        what = "the marched solution" if march else "the periodic solution"
    mesh = f"(NT, NS) = ({solution.nt}, {solution.ns})"
    if advice is None:
        advice = ("Refine (a larger ns or nt)." if march
                  else "Refine (a larger ns or nt), or use periodic(system, tol=...), which chooses the mesh for a "
                       "given accuracy.")
    try:
        linear, estimate = _local_estimate(system, solution)
    except (OutsideModelDomain, NumericalError) as exc:  # g fails between the nodes
        warnings.warn(f"the error of {what} on {mesh} cannot be estimated: {exc}  Compare with a finer mesh, or "
                      "use tol= for error control.", AccuracyWarning, stacklevel=stacklevel)
        return
    if not estimate <= RESOLUTION_WARN:
        if march:
            detail = (f"the error its elements add is estimated at {estimate:.1e} of max|q| (above "
                      f"{RESOLUTION_WARN:.0e}; rotortfe.nonlinear.resolution_estimate), and errors add up along a "
                      "march")
        else:
            detail = (f"its estimated error is {estimate:.1e} of max|q| (above {RESOLUTION_WARN:.0e}; the a posteriori "
                      "estimate of periodic(system, tol=...), rotortfe.nonlinear.resolution_estimate)")
        warnings.warn(f"the mesh {mesh} does not resolve {what}: {detail}, so it can be that far off or farther.  "
                      f"{advice}", AccuracyWarning, stacklevel=stacklevel)
        return
    if march:  # (no periodicity condition, no multipliers to be near 1)
        return
    rcond = solution.rcond
    if not (rcond < RESONANCE_CHECK or estimate > RESOLUTION_WARN / RESONANCE_BAND):
        return
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            amplified, _ = resonance_amplification(linear, solution.nt, solution.ns, solution.nq,
                                                   near=RESONANCE_CHECK if rcond < RESONANCE_CHECK else None,
                                                   rcond=rcond)
    except NumericalError:  # Phi_h overflows: a mode growing by many orders, which says nothing of the mesh
        return
    if math.isfinite(amplified) and amplified > RESONANCE_WARN:
        warnings.warn(
            f"the mesh {mesh} may not resolve {what}: the estimated error of a Floquet multiplier of its "
            f"perturbations is {amplified:.1e} times that multiplier's distance from 1 (above {RESONANCE_WARN:g}; "
            f"rcond(I - Phi_h) = {rcond:.1e}), and the response is that sensitive to it, so it can be off by about "
            f"that relative amount, though the local estimate is {estimate:.1e}.  {advice}",
            AccuracyWarning, stacklevel=stacklevel)


def nearby_periodic(system, solution, systems, *, rcond_min=RCOND_MIN):
    """First-order periodic solutions of systems near ``system``, one linear solve each.

    With x the unknowns of ``solution`` (a converged solution of ``system``), R its
    discrete residual and J = dR/dx at x, each system S_j of ``systems`` (the same
    model at slightly changed parameters, on the same mesh) gets

        x_j = x - J^(-1) (R_j(x) - R(x)),

    its periodic solution to first order in the parameter change: the error is
    O(|x_j - x|^2).  Subtracting R(x) removes the Newton residual left in
    ``solution``, so finite differences (x_j - x) / h are the parameter
    sensitivities of the solution to roundoff rather than to the Newton
    tolerance.  This is how the trim takes the derivatives of its equations
    (:func:`rotortfe.models.trim.trim`): one residual and one solve per column
    instead of a Newton solve.

    Parameters
    ----------
    system : NonlinearSystem
    solution : NonlinearPeriodicResult
        A converged imposed-periodicity solution of ``system`` (its mesh NT, NS, NQ
        is used for every S_j).
    systems : sequence of NonlinearSystem
        The nearby systems, with ``system``'s ND and period.
    rcond_min : float
        As in :func:`periodic_nonlinear`.

    Returns
    -------
    list of PeriodicResult
        One per system; ``transition_matrix`` and ``rcond`` are those of J (at
        ``solution``), ``method`` the linear-solve route.

    Raises
    ------
    InputTypeError
        ``solution`` is not a finite-element periodic solution, or a system is
        not a NonlinearSystem.
    InputError
        A system differs from ``system`` in M or period.
    """
    if not isinstance(solution, PeriodicResult) or not hasattr(solution, "element_nodes"):
        raise InputTypeError(f"`solution` must be a periodic result of rotortfe.periodic, got {type(solution).__name__}.")
    nt, ns, nq = _check(system, solution.nt, solution.ns, solution.nq, "newton")
    nd = system.nd
    systems = list(systems)
    for k, other in enumerate(systems):
        if not isinstance(other, NonlinearSystem):
            raise InputTypeError(f"`systems[{k}]` must be a rotortfe.NonlinearSystem, got {type(other).__name__}.")
        if other.nd != nd or other.period != system.period or not np.array_equal(other.M, system.M):
            raise InputError(f"`systems[{k}]` must have the M (ND = {nd}) and the period ({system.period:g}) of "
                             f"`system`, got ND = {other.nd}, period {other.period:g}.")
    if solution.element_nodes.shape != (nt, ns, nd):
        raise InputError(f"`solution` has nodes of shape {solution.element_nodes.shape}; `system` needs ({nt}, {ns}, {nd}).")
    x = _unknowns(solution)
    d = _Discrete(system, nt, ns, nq)
    R, blocks = d.periodic_residual_and_blocks(x)
    out = []
    for other in systems:
        d.system = other  # same mesh and quadrature; only g differs
        dx, Phi, rcond, used = d.step(blocks, d.periodic_residual(x) - R, "structured", rcond_min)
        out.append(d.package(x + dx, Phi, rcond, used))
    return out


def _unknowns(solution):
    """The unknowns x (NT, NS, ND) of a periodic result: nodes 1..NS-1 and the end velocity of every element."""
    ns = solution.ns
    x = np.empty(solution.element_nodes.shape)
    x[:, : ns - 1] = solution.element_nodes[:, 1:]
    x[:, ns - 1] = solution.qdot_ends[1:]
    return x


#: The fallback start of periodic Newton (:func:`_settled_guess`): march in chunks of this many
#: revolutions, at most SETTLE_MAX_REVOLUTIONS, until the state at psi = 0 changes by less than
#: SETTLE_TOL (relative) over a revolution.
SETTLE_CHUNK = 4
SETTLE_MAX_REVOLUTIONS = 200
SETTLE_TOL = 1e-3


def _settled_guess(system, nt, ns, nq, x, failed, origin="from the linearized guess"):
    """Unknowns x (NT, NS, ND) of the last revolution of a march that has settled, for Newton's restart.

    Newton from the paper's linearized guess fails where the periodic solution lies on a
    branch the linearized problem does not lead to (the jump of a hardening Duffing
    oscillator, q'' + 0.1 q' + q + 0.5 q^3 = 0.3 cos 1.2 psi; a pendulum).  A damped
    system's attracting orbit is what the marching mode (Eqs. 32-34) reaches from the
    linearized guess's start state, so the last revolution of a settled march is a start
    inside Newton's basin.  Raises ``failed`` (the first error, with a note) when the march
    does not settle (an unstable orbit, or none) or fails itself; ``origin`` names the march's
    start in that note.
    """
    nd = system.nd
    q, v = x[-1, ns - 2], x[-1, ns - 1]  # the guess's state at psi = T (= at 0): end node, end velocity
    marched = 0
    with np.errstate(all="ignore"):  # a diverging march overflows: reported below, not as numpy warnings
        try:
            while marched < SETTLE_MAX_REVOLUTIONS:
                run = march_nonlinear(system, q, v, nt, ns, nq=nq, revolutions=SETTLE_CHUNK)
                marched += SETTLE_CHUNK
                ends = run.end_history  # (R, 2ND): the state at the end of every revolution
                scale = max(1.0, float(np.abs(ends[-1]).max()))
                q, v = run.q_end, run.qdot_end
                if float(np.abs(ends[-1] - ends[-2]).max()) <= SETTLE_TOL * scale:
                    last = run.q[-(nt * (ns - 1)):].reshape(nt, ns - 1, nd)
                    guess = np.empty((nt, ns, nd))
                    guess[:, : ns - 1] = last
                    guess[:, ns - 1] = run.qdot_ends[-nt:]
                    return guess
        except (ConvergenceError, NumericalError, InputError):  # (InputError: g overflowed on a diverging march)
            pass
    raise ConvergenceError(
        f"{failed}  The marching mode {origin} did not settle onto a periodic orbit either "
        f"({marched} revolutions marched; it diverged, failed, or the orbit is not attracting).",
        residual=failed.residual,
    ) from None


#: First step in lambda of :func:`_continued`, and the step below which it gives up.
CONTINUATION_STEP = 0.125
CONTINUATION_MIN_STEP = 1.0 / 1024


class _Homotopy:
    """g_lambda = g_lin + lambda (g - g_lin) of a NonlinearSystem, g_lin its linearization about q = q' = 0.

    The system seen by :class:`_Discrete` (the methods it calls) while :func:`_continued` moves
    lambda from 0, where the periodic solution is the paper's linearized guess, to 1, where
    g_lambda is g itself (``lam == 1`` calls the system's own methods: the last solve is the
    real one, bit for bit).
    """

    def __init__(self, system):
        self.system, self.M, self.period, self.lam = system, system.M, system.period, 0.0
        self.nd = system.nd

        def at_zero(psi):
            zero = np.zeros((psi.size, self.nd))
            return self.system.residual_and_jacobians(zero, zero, psi)

        self._at_zero = last_psi(at_zero)  # (the Gauss points do not change between the calls)

    def _g(self, g, q, qdot, psi):
        """g_lambda from the system's g at (q, qdot, psi)."""
        g0, jq0, jv0 = self._at_zero(psi)
        g_lin = g0 + (jq0 @ q[:, :, None])[:, :, 0] + (jv0 @ qdot[:, :, None])[:, :, 0]
        return self.lam * g + (1.0 - self.lam) * g_lin

    def _jacobians(self, jq, jv, psi):
        """The Jacobians of g_lambda from the system's."""
        _, jq0, jv0 = self._at_zero(psi)
        return self.lam * jq + (1.0 - self.lam) * jq0, self.lam * jv + (1.0 - self.lam) * jv0

    # (each evaluates only what the caller asks for: the residual alone took the Jacobians too)
    def residual(self, q, qdot, psi):
        g = self.system.residual(q, qdot, psi)
        return g if self.lam == 1.0 else self._g(g, q, qdot, np.asarray(psi, dtype=float).reshape(-1))

    def jacobians(self, q, qdot, psi):
        jq, jv = self.system.jacobians(q, qdot, psi)
        return (jq, jv) if self.lam == 1.0 else self._jacobians(jq, jv, np.asarray(psi, dtype=float).reshape(-1))

    def residual_and_jacobians(self, q, qdot, psi):
        g, jq, jv = self.system.residual_and_jacobians(q, qdot, psi)
        if self.lam == 1.0:
            return g, jq, jv
        psi = np.asarray(psi, dtype=float).reshape(-1)
        return (self._g(g, q, qdot, psi), *self._jacobians(jq, jv, psi))


def _continued(d, linear, solve, failed):
    """``solve``'s result at lambda = 1, reached by continuation in lambda from the linearized guess.

    The third start of :func:`periodic_nonlinear`, after the linearized guess and the settled
    march: where the periodic solution is unstable (negative damping) no march settles onto it,
    and Newton from the linearized guess may stall far from it (q'' - 0.2 q' + q + q^3 = 2 cos psi:
    the linearized amplitude 10, the solution's 1.4).  ``g_lambda`` (:class:`_Homotopy`) carries the
    linearized solution (lambda = 0, which ``linear`` solves exactly) to the solution; each step
    starts from the secant prediction of the last two, doubles after a success and is cut by 4 after
    a failure.  ``solve(start, where)`` runs the solver on ``d`` (whose system this swaps) and
    returns a tuple whose first entry is the unknowns.  Raises ``failed`` with a note when the step
    falls below CONTINUATION_MIN_STEP (a fold of the branch in lambda, or no solution).
    """
    system = d.system
    blend = _Homotopy(system)
    lam, x, previous, step, last_error = 0.0, linear, None, CONTINUATION_STEP, None
    try:
        d.system = blend
        while True:
            trial = min(1.0, lam + step)
            start = x if previous is None else x + (trial - lam) / (lam - previous[0]) * (x - previous[1])
            blend.lam = trial
            try:
                out = solve(start, f" (continuation at lambda = {trial:.4g})")
            except (ConvergenceError, NoUniquePeriodicSolution, InputError) as exc:
                last_error = exc
                step *= 0.25
                if step < CONTINUATION_MIN_STEP:
                    break
                continue
            if trial == 1.0:
                return out
            previous, x, lam, step = (lam, x), out[0], trial, 2.0 * step
    finally:
        d.system = system
    raise ConvergenceError(
        f"{failed}  Continuation from the linearized problem (g_lin + lambda (g - g_lin), lambda from 0 to 1) "
        f"stalled at lambda = {lam:.4g} (steps below {CONTINUATION_MIN_STEP:.1e}: a fold of the branch, or no "
        f"periodic solution it leads to; last: {str(last_error).replace(NEARBY_START_HINT, '').strip()})  "
        f"{NEARBY_START_HINT}",
        residual=failed.residual,
    ) from None


def _check_period(solution, system, name):
    """Refuse a solution (with a ``period``) of another period than the system's (InputError naming ``name``)."""
    period = getattr(solution, "period", None)
    if period is not None and np.ndim(period) == 0 and np.isrealobj(period):  # (numpy scalars too)
        if not math.isclose(float(period), system.period, rel_tol=1e-6):
            raise InputError(f"`{name}` has period {float(period):g}; `system` has {system.period:g}.")


def _guess_from(sol, d):
    """Unknowns x (NT, NS, ND) of mesh ``d`` interpolated from ``x0`` = sol, checked, with q(psi), qdot(psi)."""
    if not (callable(getattr(sol, "q", None)) and callable(getattr(sol, "qdot", None))):
        hint = ""
        if isinstance(sol, MarchResult):  # (a march is the natural start to try: say how to use one)
            hint = (" (a march has no periodic q(psi): its q_at covers the marched interval only; without x0, "
                    "periodic() itself falls back on a march that has settled onto the orbit)")
        raise InputTypeError(
            f"`x0` must be None or a periodic solution with callables q(psi) and qdot(psi) returning shape "
            f"(n, {d.nd}) (e.g. a previous result of rotortfe.periodic), got {type(sol).__name__}{hint}."
        )
    # (x0 of the same oscillator forced at 1/rev, for one forced at 1.2/rev, ran Newton to its
    # iteration limit: "did not converge in 50 iterations", where no x0 converges)
    _check_period(sol, d.system, "x0")
    tau = _nodes(d.ns)[1:]
    psi = (d.h * np.arange(d.nt)[:, None] + 0.5 * d.h * (tau[None, :] + 1.0)).reshape(-1)
    ends = d.h * np.arange(1, d.nt + 1)
    x = np.empty((d.nt, d.ns, d.nd))
    x[:, : d.ns - 1] = _guess_values(sol.q(psi), psi.size, d.nd, "q").reshape(d.nt, d.ns - 1, d.nd)
    x[:, d.ns - 1] = _guess_values(sol.qdot(ends), d.nt, d.nd, "qdot")
    return x


def _guess_values(out, n, nd, name, what="`x0`"):
    """x0.q(psi) or x0.qdot(psi) (``what`` names the object), checked: shape (n, ND) for the system's ND, finite."""
    out = np.asarray(out, dtype=float)
    if out.shape != (n, nd):
        raise InputError(f"{what}.{name}(psi) must return shape ({n}, {nd}) for {n} points (ND = {nd} of `system`), "
                         f"got {out.shape}.")
    if not np.isfinite(out).all():
        raise InputError(f"{what}.{name}(psi) returned non-finite values (NaN or inf).")
    return out


def march_nonlinear(system, q0, qdot0, nt, ns, *, nq=None, revolutions=1, solver="newton", tol=1e-12, max_iterations=50,
                    progress=None):
    """March M q'' + g(q, q', psi) = 0 from (q0, qdot0) (Eqs. 32-34, nonlinear).

    In every element the equations of the test functions vanishing at its end
    are solved for the nodal values (Newton with the element Jacobian, or the
    paper's Levenberg-Marquardt), starting from the Taylor extrapolation of the
    start state; the end momentum then follows explicitly (Eq. 33).  ``progress``: a progress bar
    over the elements, as for :func:`rotortfe.march`.

    Returns
    -------
    NonlinearMarchResult
    """
    nt, ns, nq = _check(system, nt, ns, nq, solver)
    revolutions = _validate.count(revolutions, "revolutions", minimum=1)
    # (as periodic_nonlinear: tol = 'a' was a raw TypeError, tol = -1 a false ConvergenceError)
    tol = _validate.real(tol, "tol", minimum=0.0, strict_min=True, maximum=1.0)
    max_iterations = _validate.count(max_iterations, "max_iterations", minimum=1)
    if progress is not None:
        _validate.flag(progress, "progress")
    if revolutions > 1:  # g is evaluated at psi % T (march of a LinearSystem: the same reason)
        system.check_periodic()
    nd = system.nd
    # nodal values held twice (a list of row views of 112 bytes = 14 floats each, then an array), psi,
    # the end velocities (list and array) and the residual histories (an array each)
    check_march_memory(nt, ns, nd, revolutions, (ns - 1) * (2 * nd + 15) + 2 * nd + 29)
    q = _validate.array(np.atleast_1d(q0), "q0", shape=(nd,))
    v = _validate.array(np.atleast_1d(qdot0), "qdot0", shape=(nd,))
    d1 = _Discrete(system, 1, ns, nq)  # one element; shifted in psi below
    T, h = system.period, system.period / nt
    tau = _nodes(ns)
    m = (ns - 1) * nd
    minv = inverse_mass(system.M)
    all_nodes, ends_v, iters, hist = [q.copy()], [v.copy()], [], []
    with progress_bar(progress, nt * revolutions, nt, "nonlinear", "element") as bar:
        for k in range(nt * revolutions):  # sequential: each element starts where the last ended
            d1.psi = (k * h + 0.5 * h * (d1.eb.tau + 1.0))[None] % T + 0 * d1.psi
            d1.h = h
            d1.w = d1.eb.weights * 0.5 * h
            d1.dG = d1.eb.dH / (0.5 * h)
            Pstart = system.M @ v

            def res(y):
                nodes = np.concatenate([np.broadcast_to(q, y.shape[:-2] + (1, nd)), y], axis=-2)
                r = d1.element_residual(nodes[..., None, :, :])[..., 0, :, :]
                r[..., 0, :] += Pstart
                return r

            y = q + np.outer(0.5 * h * (tau[1:] + 1.0), v)  # (NS-1, ND)
            h_el = []
            if k == 0:  # (the elements share h and M: one scale serves them all)
                unit = _unit_scale(lambda z: res(z)[:-1], y, res(y)[:-1], _state_scales(np.vstack([q[None], y])))
            if solver == "newton":
                def evaluate(y):
                    r = res(y)

                    def step():
                        J = d1.blocks(np.concatenate([q[None], y])[None])[0][:m, nd:]
                        return np.linalg.solve(J, -r[:-1].reshape(-1)).reshape(ns - 1, nd)

                    return float(np.abs(r[:-1]).max()), step, None, float(np.linalg.norm(r[:-1]))

                y, h_el, _ = _newton(evaluate, y, tol, max_iterations, f" in element {k}", "Use shorter elements (larger nt).",
                                     unit=unit, terms=lambda y: _terms_scale(lambda z: res(z)[..., :-1, :], y))
            else:
                def fun(z):
                    r = res(np.asarray(z).reshape(-1, ns - 1, nd))[..., :-1, :].reshape(-1, m)
                    if np.ndim(z) == 1:
                        h_el.append(float(np.abs(r).max()))
                        return r[0]
                    return r

                sol = least_squares(fun, y.reshape(-1), jac=lambda z: _fd_jacobian(fun, np.asarray(z), nd), method="lm", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)
                y = sol.x.reshape(ns - 1, nd)
                if h_el[-1] > 1e3 * tol * max(unit, h_el[0]):
                    raise ConvergenceError(f"Levenberg-Marquardt did not converge in element {k}: residual {h_el[-1]:.3e}.", residual=h_el[-1])
            Pend = res(y)[-1]  # R_end = r_end - P_end = 0  (Eq. 33)
            q, v = y[-1].copy(), minv @ Pend
            all_nodes.extend(y)
            ends_v.append(v.copy())
            iters.append(len(h_el) - 1)
            hist.append(np.array(h_el))
            bar.update()
    e0 = h * np.arange(nt * revolutions)
    psi = np.concatenate([[0.0], (e0[:, None] + 0.5 * h * (tau[None, 1:] + 1.0)).reshape(-1)])
    ends_v = np.array(ends_v)
    end_history = np.array([np.concatenate([np.array(all_nodes)[(r + 1) * nt * (ns - 1)], ends_v[(r + 1) * nt]]) for r in range(revolutions)])
    return NonlinearMarchResult(
        q_end=q, qdot_end=v, psi=psi, q=np.array(all_nodes), psi_ends=h * np.arange(nt * revolutions + 1),
        qdot_ends=ends_v, revolutions=revolutions, end_history=end_history, nt=nt, ns=ns, nq=nq,
        stopped_by="revolutions", periodic_gap=None, solver=solver, iterations=np.array(iters),
        residual_history=tuple(_locked(h) for h in hist),  # (read-only copies: the tuple's arrays too)
    )


def linearize(system, solution):
    """The LinearSystem of the perturbation equations about a periodic solution.

    M dq'' + C(psi) dq' + K(psi) dq = 0 with C = dg/dq' and K = dg/dq evaluated on
    ``solution`` (the paper's "perturbed and linearized about the steady-state
    position"), ready for :func:`rotortfe.floquet`.

    Parameters
    ----------
    system : NonlinearSystem
    solution : object with ``q(psi)`` and ``qdot(psi)``, shapes (n, ND)
        E.g. the :class:`NonlinearPeriodicResult` of :func:`rotortfe.periodic`.

    Returns
    -------
    LinearSystem
        F = None (homogeneous).
    """
    if not isinstance(system, NonlinearSystem):
        raise InputTypeError(f"`system` must be a rotortfe.NonlinearSystem, got {type(system).__name__}.")
    if not (callable(getattr(solution, "q", None)) and callable(getattr(solution, "qdot", None))):
        raise InputTypeError("`solution` must have callables q(psi) and qdot(psi) (e.g. a PeriodicResult).")
    # checked here, not at the first floquet call: a 2-DOF solution of a 1-DOF system was taken, and
    # floquet then blamed `C`(psi) for returning the wrong shape
    probe = np.array([0.0, 0.5 * system.period])
    for name in ("q", "qdot"):
        _guess_values(getattr(solution, name)(probe), probe.size, system.nd, name, what="`solution`")
    _check_period(solution, system, "solution")

    perturbation = _Perturbation(system, solution)
    return LinearSystem(system.M, perturbation.damping, perturbation.stiffness, None, system.period)


class _Perturbation:
    """C = dg/dq' and K = dg/dq on a periodic solution, as methods of psi (n,) -> (n, ND, ND).

    With ``residual``, also the forcing C q' + K q - g(q, q', psi) of the error equation
    (:func:`rotortfe.adaptive_nonlinear.error_system`), from one evaluation of g and its Jacobian.
    A class rather than closures, so that the system it makes pickles (process pools, sweep)
    when its NonlinearSystem and solution do.
    """

    def __init__(self, system, solution, residual=False):
        self.system, self.solution, self.residual = system, solution, residual
        self._at = last_psi(self._evaluate)  # C, K (and F) are evaluated at the same points: one evaluation

    def __reduce__(self):
        return (type(self), (self.system, self.solution, self.residual))  # (the one-entry cache is not sent)

    def _evaluate(self, psi):
        psi = np.asarray(psi, dtype=float).reshape(-1)
        solution = self.solution
        q = solution.q(psi)
        qdot = solution.qdot(psi, end_tol=0.0) if _takes_end_tol(solution) else solution.qdot(psi)
        if not self.residual:
            return (*self.system.jacobians(q, qdot, psi), None)
        g, dg_dq, dg_dqdot = self.system.residual_and_jacobians(q, qdot, psi)
        return dg_dq, dg_dqdot, np.einsum("nij,nj->ni", dg_dqdot, qdot) + np.einsum("nij,nj->ni", dg_dq, q) - g

    def damping(self, psi):
        return self._at(psi)[1]

    def stiffness(self, psi):
        return self._at(psi)[0]

    def forcing(self, psi):
        return self._at(psi)[2]


def _takes_end_tol(solution):
    # the element-end momentum velocity is a point value; inside the quadrature the
    # polynomial derivative is the consistent one
    return isinstance(solution, PeriodicResult)
