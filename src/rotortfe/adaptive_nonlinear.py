"""Error control for the periodic solution of a NonlinearSystem: ``periodic(system, tol=...)``.

The search is that of the linear case (:mod:`rotortfe.adaptive`: a pilot, a
prediction from its estimate, trials until an estimate meets tol); what is new
is the estimate of a nonlinear discrete solution q_h.

The error equation
------------------
Linearized about q_h, the error e = q - q_h of M q'' + g(q, q', psi) = 0 obeys

    M e'' + C e' + K e = -(M q_h'' + g(q_h, q_h', psi)),    C = dg/dq', K = dg/dq at q_h,

to first order in e.  Written for q = q_h + e, that is the *linear* system

    M q'' + C(psi) q' + K(psi) q = F(psi),    F = C q_h' + K q_h - g(q_h, q_h', psi),

(:func:`error_system`), whose weak residual at q_h is the nonlinear one on every
test function: the C q_h' and K q_h terms cancel, what is left is Hamilton's
law of the nonlinear system.  So q_h is the discrete solution of this linear
system on its own mesh (to the Newton tolerance), and the linear estimator --
the bubble correction of :func:`rotortfe.adaptive.periodic_estimate`, with its
end-velocity check, roundoff floor and near-resonance term (the multiplier of
the perturbation equations nearest 1, whose 1 / |1 - Lambda| amplifies the
error of the periodic solution as it does in the linear case) -- estimates the
error of q_h.  What it leaves out is second order in e.

Measured before this module was written, on a Duffing oscillator
(q'' + 0.1 q' + q + 0.5 q^3 = 0.4 cos psi) and the flap-lag blade at mu = 0.3,
7 meshes each from (1, 7) to (4, 12), against single shooting with DOP853 at
rtol 1e-13: true error / estimate 0.49 to 1.18 (the linear case: the estimate
is twice the raw bubble correction, so 0.5 is a raw ratio of 1), except 3.7 on
the Duffing's pilot (1, 7), a single element in the pre-asymptotic range (the
linear estimate's worst single-element cases are 4.8).

The quadrature check
--------------------
The bubble estimate sees the discretization error of q_h, not the error of the
Gauss rule that integrates g along it.  For a smooth g the two rules' moments
agree (Duffing, pendulum: no check was ever needed), but the flap-lag blade's
blade-element loads are not smooth in psi (reverse flow), and NQ = NS points
misintegrate them: at mu = 0.35, tol = 1e-9, the estimate alone accepted (2, 20)
with a true error of 1.3e-9.  So a trial whose estimate meets tol is first put to
the data test of the linear search (:func:`rotortfe.adaptive.data_error` of its
error system: the low moments of C, K and F by the trial's rule and by the finer
rule of :func:`rotortfe.adaptive.fine_rule`, sized for data with kinks (the error
system's always have them, at the element ends), against DATA_TRIGGER tol /
amplification); if that fails, the trial's mesh is solved again with that finer rule (at least 2 NQ points; from the trial: a
Newton iteration or two), and the trial is accepted only if 2 x the change meets tol
too.  Once a check has failed, the later trials integrate with twice the points
(``nq`` of the result says which rule it has), and the prediction of the next trial
goes on from the discretization estimate.  The check solves are counted in ``cost``
and listed in ``quadrature_checks``.

Limits (measured, not proven)
-----------------------------
* Features of g along the solution narrower than the elements: the search raises the
  Gauss points, not the number of elements, so the bubble estimate can stay in its
  pre-asymptotic range.  A stiffness pulse exp(-((psi - 2) / 0.03)^2) (20 q of it, with
  0.1 q^3) returned 3.7e-4 for tol 1e-4 at (3, 22) with 176 points (the LinearSystem
  without the cubic term, whose search requires elements that resolve the data, 5e-6 at
  (16, 18)); smoothed Coulomb friction 0.3 tanh(20 q') returned 2.5e-4, 1.1e-7 and 6.9e-10
  for tol 1e-4, 1e-7 and 1e-10 (estimates 9 to 25x low).  Both fail a quadrature check on
  the way, and every search with a failed check ends with an AccuracyWarning that says so
  (5 of the 40 cases below too, all of the flap-lag blade, whose results met tol).  The linear search's remedy, elements
  that resolve the data, would ask a data test of every candidate mesh against the error
  system of the last trial; not done.
* A linear g posed as a NonlinearSystem takes the LinearSystem's trials only where the
  linear search's resolution guard and data check do not act: the guard here always looks
  (the linearization is given by callables), so q'' + 0.1 q' + 1e6 q = cos psi at tol
  1e-8 cost 4207 against 82.

Trials and cost
---------------
Each trial is a nonlinear solve (:func:`rotortfe.nonlinear.periodic_nonlinear`);
every trial after the first starts from the last one's solution (interpolated:
fewer Newton iterations, and the same branch of solutions where there are
several).  ``cost`` counts NS ND NT unknowns per trial and check, as in the linear
case, not Newton iterations.  The search and its parameters are the linear ones
(:data:`rotortfe.adaptive.PERIODIC_SEARCH`, not retuned); the resolution guard
(elements must resolve the fastest lightly damped mode) looks at the system
linearized about q = 0.

Measured (``python benchmarks/error_control_nonlinear.py``, 10 problems x tol = 1e-4,
1e-7, 1e-9, 1e-11: Duffing oscillators, a pendulum, a forced van der Pol oscillator,
a 2-DOF system and the flap-lag blade at four (mu, nu_zeta); true errors against
single shooting, DOP853 at rtol 1e-13): the true error met tol in all 40 cases
(without the quadrature check, 5 flap-lag cases missed it, by up to 12x).  The
cost is not within the 2x of the linear search: median 2.25 times the cheapest fixed
(NT, NS) with NQ = NS that meets tol, 26 of 40 above 2x, worst 4.5x; the smooth
problems median 2.0 (the linear search's misses, see :mod:`rotortfe.adaptive`), the
flap-lag blade more, for the check solves and the finer rule they lead to.  On Eq. 49 and
random linear systems posed as NonlinearSystems the search takes the LinearSystem's trials
(tested; see Limits for where it does not).
"""

import warnings
from dataclasses import dataclass, fields

import numpy as np

from . import _validate
from .adaptive import (DATA_SAMPLES_MAX, DATA_TRIGGER, PERIODIC_SEARCH, TrialFailed, _check_nq, _check_tol, _data_extent,
                       _error_fields, _periodic_amplification, _search, _result_change, _trial_estimate, data_error,
                       fine_rule)
from .errors import AccuracyWarning, ConvergenceError, InputTypeError, NoUniquePeriodicSolution
from .nonlinear import NonlinearPeriodicResult, _Perturbation, periodic_nonlinear
from .periodic import _METHODS, RCOND_MIN
from .systems import LinearSystem, NonlinearSystem

__all__ = ["AdaptiveNonlinearPeriodicResult", "error_system", "periodic_nonlinear_adaptive", "NONLINEAR_OPTIONS"]

#: A trial whose estimate meets tol is accepted only if this times the change of its solution with
#: twice the Gauss points meets tol too (module docstring).
_QUADRATURE_SAFETY = 2.0

#: The harmonics that size the finer rules of the data test and the check: the cap of
#: :func:`rotortfe.adaptive.data_harmonics`.  The error system's data are built from q_h, whose
#: derivative jumps at the element ends, so sampled over the period their spectrum never falls
#: off: data_harmonics returned this cap for the pilot of all 10 benchmark problems, and took
#: 8 ms (Duffing) to 85 ms (flap-lag) of searches of 22 ms and 167 ms.
_ERROR_SYSTEM_HARMONICS = DATA_SAMPLES_MAX // 2

#: Keyword arguments of periodic(NonlinearSystem, tol=...) besides nq and method.
NONLINEAR_OPTIONS = ("nt_max", "nt_multiple", "solver", "max_iterations", "newton_tol", "x0")


@dataclass(frozen=True, eq=False, repr=False)
class AdaptiveNonlinearPeriodicResult(NonlinearPeriodicResult):
    """A :class:`~rotortfe.nonlinear.NonlinearPeriodicResult` chosen by error control.

    Extra attributes as :class:`rotortfe.adaptive.AdaptivePeriodicResult`: ``tol``,
    ``error_estimate`` (of max_nodes |q_h - q| / max|q|, and of q' at the element ends),
    ``cost`` (NS ND NT unknowns over all trials and checks), ``trials`` ((NT, NS, estimate) each;
    estimate inf for a trial whose nonlinear solve failed, followed by one of twice its NT),
    and ``quadrature_checks``: (NT, NS, NQ, change) of every check of the Gauss rule (module
    docstring).  The solver's record (``iterations``, ``residual_history``, ``start``) is the
    returned trial's; its ``start`` is 'previous trial' where that trial started from the one
    before it ('x0' only for the caller's own guess).
    """

    tol: float = None
    error_estimate: float = None
    cost: int = None
    trials: tuple = ()
    quadrature_checks: tuple = ()


def error_system(system, solution):
    """The linear system whose discrete solution on ``solution``'s mesh is ``solution`` (module docstring).

    M q'' + C q' + K q = F with C = dg/dq', K = dg/dq at the solution and
    F = C q_h' + K q_h - g(q_h, q_h', psi): its weak residual at q_h is that of the
    nonlinear system, so a linear a posteriori estimate of it estimates the error of q_h.

    Parameters
    ----------
    system : NonlinearSystem
    solution : NonlinearPeriodicResult
        A discrete periodic solution of ``system`` (its ``q``, ``qdot`` of psi, (n, ND)).

    Returns
    -------
    LinearSystem
    """
    if not isinstance(system, NonlinearSystem):
        raise InputTypeError(f"`system` must be a rotortfe.NonlinearSystem, got {type(system).__name__}.")
    if not isinstance(solution, NonlinearPeriodicResult):
        raise InputTypeError(f"`solution` must be a NonlinearPeriodicResult, got {type(solution).__name__}.")
    e = _Perturbation(system, solution, residual=True)
    return LinearSystem(system.M, e.damping, e.stiffness, e.forcing, system.period)


class _AtRest:
    """The state q = 0 as a solution (q, qdot of psi): for the linearization about rest."""

    def __init__(self, nd):
        self.nd = nd

    def q(self, psi):
        return np.zeros((np.size(psi), self.nd))

    def qdot(self, psi):
        return np.zeros((np.size(psi), self.nd))


def periodic_nonlinear_adaptive(system, tol, *, nq=None, method="auto", rcond_min=RCOND_MIN, nt_max=4096, nt_multiple=1,
                                solver="newton", max_iterations=50, newton_tol=None, x0=None):
    """Periodic solution of a NonlinearSystem to a relative accuracy ``tol`` (NT, NS chosen; module docstring).

    Parameters
    ----------
    system : NonlinearSystem
    tol : float in [1e-11, 0.1]
        Bound on max over the nodes of |q_h - q| / max|q| and of |q'_h - q'| / max(max|q'|, 2 pi / T max|q|)
        at the element ends, as for a LinearSystem.
    nq, method, rcond_min
        As for :func:`rotortfe.periodic` (nq: Gauss points per element, default NS; method and
        rcond_min serve the linear solve of every Newton step).
    nt_max, nt_multiple : int
        As for :func:`rotortfe.adaptive.periodic_adaptive`.
    solver, max_iterations, newton_tol, x0
        Of :func:`rotortfe.nonlinear.periodic_nonlinear` (``newton_tol`` is its ``tol``; default
        min(1e-12, tol / 100), at most tol / 100).  ``x0`` is the first trial's initial guess; later
        trials start from the previous trial.

    Returns
    -------
    AdaptiveNonlinearPeriodicResult

    Raises
    ------
    ConvergenceError
        When no trial's estimate meets tol (the message lists the trials), or the nonlinear
        solves of MAX_FAILED_TRIALS (3) trials in a row do not converge, from the previous
        trial nor from the default start: a failed trial is followed by one of twice its NT (the
        pilot, one element, can be too coarse for Newton), and the message names the meshes.
    NoUniquePeriodicSolution
        As :func:`rotortfe.nonlinear.periodic_nonlinear`.
    """
    if not isinstance(system, NonlinearSystem):
        raise InputTypeError(f"`system` must be a rotortfe.NonlinearSystem, got {type(system).__name__}.")
    system.check_periodic()
    tol, nt_max, nt_multiple = _check_tol(tol, nt_max, nt_multiple)
    nq = _check_nq(nq)
    _validate.choice(method, "method", _METHODS)
    rcond_min = _validate.real(rcond_min, "rcond_min", minimum=0.0, maximum=1.0)
    if newton_tol is None:
        newton_tol = min(1e-12, 0.01 * tol)
    newton_tol = _validate.real(newton_tol, "newton_tol", minimum=0.0, strict_min=True, maximum=1.0)
    if newton_tol > 0.01 * tol:
        raise _validate.InputError(
            f"`newton_tol` ({newton_tol:.1e}) must be at most tol / 100 = {0.01 * tol:.1e}: the estimate "
            "is of the discretization error, which an unconverged Newton iteration would hide.")
    options = dict(solver=solver, method=method, tol=newton_tol, max_iterations=max_iterations, rcond_min=rcond_min)
    last = []  # the last trial: the start of the next
    notes = {}  # id(trial) -> (its AccuracyWarnings, re-issued for the returned trial only; its start)
    rule = [1]  # Gauss points per element = rule[0] * (nq or NS): raised when a check finds the rule too coarse
    checks = []  # (NT, NS, NQ, change) of every quadrature check: solves of the trial's size, counted in cost

    def points(ns):
        return None if rule[0] == 1 and nq is None else rule[0] * (nq or ns)

    def nonlinear_solve(nt, ns, nq_trial, start):
        previous = start is not None and start is not x0  # started from the trial before, not the caller's x0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AccuracyWarning)
            try:
                r = periodic_nonlinear(system, nt, ns, nq=nq_trial, x0=start, **options)
            except (ConvergenceError, NoUniquePeriodicSolution) as from_start:
                if start is None:
                    raise
                try:
                    r = periodic_nonlinear(system, nt, ns, nq=nq_trial, **options)  # the default starts, as a fixed mesh would
                except (ConvergenceError, NoUniquePeriodicSolution) as default:
                    # (the start's failure was lost: a user's x0 seemed never tried)
                    where = "the previous trial" if previous else "x0"
                    raise type(default)(f"{default}  (From {where} as the start: {from_start})",
                                        **_error_fields(default)) from default
        # ('x0' is the caller's guess: where none was given for this trial, its start is 'previous trial')
        notes[id(r)] = (caught, "previous trial" if previous and r.start == "x0" else r.start)
        return r

    def solve(nt, ns):
        try:
            r = nonlinear_solve(nt, ns, points(ns), last[-1] if last else x0)
        except (ConvergenceError, NoUniquePeriodicSolution) as exc:
            # (the pilot (1, 7) of a strongly forced van der Pol oscillator has no solution Newton
            # reaches, where (2, 8) and every finer mesh converge: the search refines)
            raise TrialFailed(exc) from exc
        last[:] = [r]
        return r

    estimated = []
    floor_nt = []

    def estimate(r):
        linear = error_system(system, r)
        extent = _data_extent(linear)
        est, sigma = _trial_estimate(linear, r, extent, tol, floor_nt, pilot=not estimated)
        accepted = est
        if 0.0 < est <= tol and not _rule_resolves(linear, r, extent, tol, _ERROR_SYSTEM_HARMONICS):
            accepted = max(est, _QUADRATURE_SAFETY * quadrature_change(r, fine_rule(r.nq, r.nt, _ERROR_SYSTEM_HARMONICS)))
        estimated.append(accepted)
        if est == 0.0:
            return est, None, 0.0
        # the prediction goes on from the discretization estimate: after a failed check the next trial
        # (with the finer rule) need not be much finer, and the check's change would mispredict it
        return accepted, (np.log(est), sigma, r.nt, r.ns, 1.0), np.log(tol)

    def quadrature_change(r, points):
        """The change of r on its mesh with a finer Gauss rule: the quadrature error of g (module docstring)."""
        fine = nonlinear_solve(r.nt, r.ns, max(points, 2 * r.nq), r)
        change = _result_change(fine, r, system.period)
        checks.append((r.nt, r.ns, r.nq, change))
        if _QUADRATURE_SAFETY * change > tol:
            rule[0] *= 2  # the later trials integrate g with the finer rule
        return change

    guard_system = _linearized_at_rest(system)
    r, est, cost, trials = _search(solve, estimate, tol, nt_max, guard_system, "periodic(NonlinearSystem, tol=...)",
                                   PERIODIC_SEARCH, nt_multiple=nt_multiple,
                                   least_nt=lambda: (lambda ns: floor_nt[0]) if floor_nt else None)
    caught, start = notes[id(r)]
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=3)
    failed = [c for c in checks if _QUADRATURE_SAFETY * c[3] > tol]
    if failed:
        nt, ns, nq_failed, change = failed[-1]
        warnings.warn(
            f"periodic(NonlinearSystem, tol={tol:.1e}): the Gauss rule missed features of g along the solution "
            f"(on (NT, NS) = ({nt}, {ns}) with {nq_failed} points a finer rule changed it by {change:.1e}); the "
            f"result (NT, NS, NQ) = ({r.nt}, {r.ns}, {r.nq}) passed its own check, but where g has features narrower "
            "than the elements (a pulse in psi, a steep dependence on the state) the estimate can be optimistic "
            "(module docstring, Limits): compare with a finer fixed mesh.", AccuracyWarning, stacklevel=3)
    cost += sum(nt * ns * system.nd for nt, ns, _, _ in checks)
    values = {f.name: getattr(r, f.name) for f in fields(NonlinearPeriodicResult)}
    values["start"] = start
    return AdaptiveNonlinearPeriodicResult(**values, tol=tol, error_estimate=float(est), cost=cost, trials=trials,
                                           quadrature_checks=tuple(checks))


def _rule_resolves(linear, r, extent, tol, harmonics):
    """True when r's Gauss rule integrates the data of its error system (g, dg/dq, dg/dq' along r)
    well enough that no check solve is needed: the low moments by that rule and by the finer rule of
    :func:`rotortfe.adaptive.fine_rule` (sized by the data's ``harmonics``) agree to DATA_TRIGGER
    tol / amplification, as the linear search asks of C, K and F."""
    amplification = _periodic_amplification(extent, r)
    return data_error(linear, r.nt, r.ns, r.nq, True, harmonics) <= DATA_TRIGGER * tol / max(1.0, amplification)


def _linearized_at_rest(system):
    """The system linearized about q = 0 (for the resolution guard, which needs a LinearSystem)."""
    p = _Perturbation(system, _AtRest(system.nd))
    return LinearSystem(system.M, p.damping, p.stiffness, None, system.period)
