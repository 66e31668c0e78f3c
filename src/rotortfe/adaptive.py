"""Error control: choose (NT, NS) from an a posteriori error estimate.

``rotortfe.periodic(system, tol=...)`` and ``rotortfe.floquet(system, tol=...)``
land here.  Both solve a cheap pilot discretization, estimate its error from the
solution itself, predict the cheapest (NT, NS) whose estimate meets ``tol``,
solve that, and repeat until the estimate of the last solve meets ``tol``.

The estimator (one solve, no reference)
---------------------------------------
Inside element e the discrete displacement is a polynomial of degree NS-1 in the
reference coordinate; expand it in Legendre polynomials, q_h = sum_k a_(e,k) P_k.
For smooth (analytic) coefficients the a_(e,k) decay geometrically once the
element resolves the solution, and the first neglected coefficient bounds the
truncation error.  The *tail*

    t(NT, NS) = max_e max(|a_(e,NS-1)|, |a_(e,NS-2)|) / max |q_h|

(max over elements and DOFs; the two last coefficients because odd and even
ones decay in steps) times exp(sigma), the fitted decay of the coefficients per
degree (i.e. the predicted first neglected coefficient), is the estimate of the
periodic error: it bounds max_nodes |q_h - q| / max|q| (measured: by a factor
10 to 1000 on the test problems).  q' is measured at the element ends (the
end-momentum velocity, Eq. 41), where it is superconvergent; its estimate is
t scaled to the velocity, t * max|q_h| / max|q'_h| (far on the safe side).

For Floquet the tail is taken of the 2ND homogeneous solutions (the columns of
the transition matrix, each relative to its own maximum over the period), t_F.
The element-end states converge about twice as fast as the interior
(superconvergence of the bilinear form), so the relative error of Phi_h is of
order t_F^2; with the eigenvalue condition numbers kappa_k (left/right
eigenvectors) the exponent estimate is

    |eta_h - eta|_k  <~  10 * t_F^2 * kappa_k * ||Phi_h||_2 / (|Lambda_k| T).

Prediction: for an analytic solution a_k on an element of length h scales like
h^k, and the last coefficients decay like exp(sigma k) with sigma fitted from the
coefficients of the last solve (clamped to a decay of at least 0.7 per degree, i.e.
about a factor 2 per degree: a pilot on a coarse mesh often shows no decay yet).
This predicts t(NT', NS') for every candidate; the cheapest (NT' * NS' unknowns
per DOF) predicted to meet tol / 2 is solved next.  The pilot is (NT, NS) =
(2, 5).  ``cost`` counts the unknowns NS*ND*NT of every trial solve.

Limits (documented, tested on fresh random problems, not proven)
------------------------------------------------------------------
* The tail is an estimate of the local truncation error.  Errors that are not
  local are not seen: near resonance (small rcond of I - Phi_h, see
  :mod:`rotortfe.periodic`) the periodic solution amplifies local errors by
  about 1/rcond, and the estimate is then optimistic by that factor.
* Smoothness is assumed: for coefficients with kinks or steps the Legendre
  tail decays slowly, the prediction is pessimistic and the cost grows.
* On very coarse meshes (estimate > 1e-2) the tail can under-estimate the
  error by a small factor (pre-asymptotic); this only matters for tol > 1e-3.
* Roundoff is not in the estimate: the true error has a floor of ~1e-13
  relative for the periodic response (~1e-12 for NT > 30) and ~1e-12 for the
  exponents, below which the estimate keeps falling while the error does not.
  Hence tol below 1e-11 raises :class:`~rotortfe.errors.InputError`.
* NS is kept in [4, 16] (the range where the element matrices stay well
  conditioned) and NT <= ``nt_max``; if no candidate meets tol a
  :class:`~rotortfe.errors.ConvergenceError` is raised.
"""

from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
from numpy.polynomial import legendre as npleg

from . import _validate
from .basis import nodes as _nodes
from .errors import ConvergenceError, InputTypeError
from .floquet import FloquetResult, floquet
from .marching import element_transfer
from .periodic import RCOND_MIN, PeriodicResult, periodic
from .systems import LinearSystem

__all__ = [
    "NS_RANGE",
    "PILOT",
    "AdaptiveFloquetResult",
    "AdaptivePeriodicResult",
    "floquet_adaptive",
    "periodic_adaptive",
    "periodic_tail",
]

#: Allowed shape-function counts (inclusive).
NS_RANGE = (4, 16)
#: The first trial discretization (NT, NS).
PILOT = (2, 5)
#: Single-element meshes are not used: there the tail is not a safe estimate.
NT_MIN = 2
_SAFETY = 0.5  # aim the prediction at tol * _SAFETY
_MIN_DECAY = 0.7  # the least decay per degree assumed in a prediction (log units)
_FLOQUET_FACTOR = 1.0
_MAX_TRIALS = 10


@dataclass(frozen=True, eq=False)
class AdaptivePeriodicResult(PeriodicResult):
    """A :class:`~rotortfe.periodic.PeriodicResult` chosen by error control.

    Extra attributes
    ----------------
    tol : float
        The requested bound on max_nodes |q_h - q| / max|q| (and q' at the ends).
    error_estimate : float
        The a posteriori estimate of that error for this solution (module docstring).
    cost : int
        Total unknowns NS*ND*NT over all trial solves, this one included.
    trials : tuple of (int, int, float)
        (NT, NS, estimate) of every trial, in order.
    """

    tol: float = None
    error_estimate: float = None
    cost: int = None
    trials: tuple = ()


@dataclass(frozen=True, eq=False)
class AdaptiveFloquetResult(FloquetResult):
    """A :class:`~rotortfe.floquet.FloquetResult` chosen by error control.

    Extra attributes as :class:`AdaptivePeriodicResult`; ``error_estimate``
    bounds max_k |eta_h,k - eta_k| (absolute, 1/rad).
    """

    tol: float = None
    error_estimate: float = None
    cost: int = None
    trials: tuple = ()


@lru_cache(maxsize=64)
def _to_legendre(ns):
    """Matrix taking nodal values (NS,) to Legendre coefficients (NS,)."""
    return np.linalg.inv(npleg.legvander(_nodes(ns), ns - 1))


def _coefficients(element_nodes):
    """|Legendre coefficients| per element and degree, max over trailing axes: (NT, NS)."""
    ns = element_nodes.shape[1]
    a = np.einsum("kj,ej...->ek...", _to_legendre(ns), element_nodes)
    return np.abs(a).reshape(a.shape[0], ns, -1)


def _tail_model(c, scale):
    """From coefficients c (NT, NS, m) and scales (m,): tail t and fitted decay per degree.

    Returns (t, log t, sigma): t the largest relative tail over the m columns
    and sigma <= -0.7 the decay of the pair maxima per degree (log units),
    the slowest over the columns, so that log t(NS') ~ log t + sigma (NS' - NS).
    """
    c = c / np.where(scale > 0, scale, 1.0)
    pair = np.maximum(c[:, 1:], c[:, :-1]).max(axis=0)  # (NS-1, m): pair[k-1] = max(|a_k|, |a_(k-1)|)
    last = pair[-1]
    tiny = 1e-300
    if c.shape[1] >= 5:
        sigma = 0.5 * (np.log(np.maximum(last, tiny)) - np.log(np.maximum(pair[-3], tiny)))
    else:
        sigma = np.full_like(last, -_MIN_DECAY)
    sigma = float(min(np.max(sigma), -_MIN_DECAY))
    t = float(last.max())
    return t, (np.log(t) if t > 0 else -np.inf), sigma


def periodic_tail(result):
    """The tail estimate t of a :class:`PeriodicResult` and its error estimate (module docstring).

    Returns
    -------
    (estimate, t_q, model) : float, float, tuple or None
        ``estimate`` bounds the relative error of q at the nodes and of q' at
        the ends; ``t_q`` is the displacement tail; ``model`` = (log t_q, sigma,
        NT, NS) with sigma the fitted decay of the Legendre coefficients per
        degree (log units, <= -0.7); None if q = 0.
    """
    c = _coefficients(result.element_nodes)  # (NT, NS, ND)
    qmax = np.max(np.abs(result.q_nodes))
    vmax = np.max(np.abs(result.qdot_ends))
    if qmax == 0.0:
        return 0.0, 0.0, None
    c = c.max(axis=2, keepdims=True)
    t, log_t, sigma = _tail_model(c, np.array([qmax]))
    velocity = t * qmax / vmax if vmax > 0 else t
    # the error is that of the first neglected coefficient: one more degree of decay
    return float(max(t, velocity) * np.exp(sigma)), t, (log_t, sigma, result.nt, result.ns)


def _next_discretization(log_target, model, nt_max, tried):
    """The cheapest (NT', NS') not tried yet whose predicted tail is below log_target.

    Prediction from the fit (log t, sigma) at (NT, NS): the coefficients decay
    by sigma per degree and scale like h^k with the element length h, so
    log t(NT', NS') = log t + sigma (NS' - NS) + (NS' - 2) log(NT / NT').
    """
    log_t, sigma, nt, ns = model
    best = None
    ns_lo, ns_hi = NS_RANGE
    for ns_new in range(ns_lo, ns_hi + 1):
        need = log_t + sigma * (ns_new - ns) + (ns_new - 2) * np.log(nt) - log_target
        nt_new = max(NT_MIN, int(np.ceil(np.exp(need / (ns_new - 2)) - 1e-9)))
        if nt_new > nt_max:
            continue
        while (nt_new, ns_new) in tried:
            nt_new += 1
        key = (nt_new * ns_new, -ns_new)
        if best is None or key < best[0]:
            best = (key, nt_new, ns_new)
    if best is None:
        return None
    return best[1], best[2]


def _fallback(nt, ns, tried, nt_max):
    """When prediction fails: refine the last trial (NS + 2 if allowed, else double NT)."""
    if ns + 2 <= NS_RANGE[1] and (nt, ns + 2) not in tried:
        return nt, ns + 2
    if 2 * nt <= nt_max:
        return 2 * nt, ns
    return None


def _check(system, tol, nt_max):
    if not isinstance(system, LinearSystem):
        raise InputTypeError(
            f"error control (`tol`) supports a rotortfe.LinearSystem, got {type(system).__name__}; "
            "give nt and ns instead."
        )
    tol = _validate.real(tol, "tol", minimum=1e-11, maximum=0.1)
    nt_max = _validate.count(nt_max, "nt_max", minimum=PILOT[0])
    return tol, nt_max


def _search(solve, estimate, tol, nt_max, system, what):
    """The trial loop shared by periodic and floquet."""
    nt, ns = PILOT
    tried = {}
    trials = []
    cost = 0
    for _ in range(_MAX_TRIALS):
        result = solve(nt, ns)
        cost += nt * ns * system.nd
        est, model, log_target = estimate(result)
        tried[(nt, ns)] = est
        trials.append((nt, ns, float(est)))
        if est <= tol:
            return result, est, cost, tuple(trials)
        nxt = None
        if model is not None:
            nxt = _next_discretization(log_target, model, nt_max, tried)
        if nxt is None or nxt[0] * nxt[1] <= nt * ns:
            nxt = _fallback(nt, ns, tried, nt_max)
        if nxt is None:
            break
        nt, ns = nxt
    raise ConvergenceError(
        f"{what}: no discretization with NS in {NS_RANGE} and NT <= {nt_max} met tol = {tol:.1e}; "
        f"trials (NT, NS, estimate): {trials}.",
        residual=trials[-1][2],
    )


def periodic_adaptive(system, tol, *, nq=None, method="auto", rcond_min=RCOND_MIN, nt_max=4096):
    """Periodic response to a relative accuracy ``tol`` (NT, NS chosen; module docstring).

    Parameters
    ----------
    system : LinearSystem
    tol : float in [1e-11, 0.1]
        Bound on max over the nodes of |q_h - q| / max|q| and of |q'_h - q'| / max|q'|
        at the element ends.
    nq, method, rcond_min
        As for :func:`rotortfe.periodic`.
    nt_max : int
        Largest NT tried.

    Returns
    -------
    AdaptivePeriodicResult
        A PeriodicResult with ``tol``, ``error_estimate``, ``cost``, ``trials``.
    """
    tol, nt_max = _check(system, tol, nt_max)

    def solve(nt, ns):
        return periodic(system, nt, ns, nq=nq, method=method, rcond_min=rcond_min)

    def estimate(r):
        est, t, model = periodic_tail(r)
        # the prediction works on t; the velocity estimate is t times a fixed ratio
        ratio = est / t if t > 0 else 1.0
        return est, model, np.log(_SAFETY * tol / ratio)

    r, est, cost, trials = _search(solve, estimate, tol, nt_max, system, "periodic(tol=...)")
    values = {f.name: getattr(r, f.name) for f in fields(PeriodicResult)}
    return AdaptivePeriodicResult(**values, tol=tol, error_estimate=float(est), cost=cost, trials=trials)


def _floquet_estimate(system, r):
    """(estimate, log t_F, sigma, amplification) of a FloquetResult (module docstring)."""
    nd = system.nd
    tr = element_transfer(system, r.nt, r.ns, r.nq, forcing=False)
    n = 2 * nd
    starts = np.empty((r.nt, n, n))
    s = np.eye(n)
    for e in range(r.nt):  # sequential: the start of element e is the end of e-1
        starts[e] = s
        s = tr.T[e] @ s
    p = np.einsum("eij,ejk->eik", tr.Y[:, :, :n], starts).reshape(r.nt, r.ns - 1, nd, n)
    element_nodes = np.concatenate([starts[:, None, :nd, :], p], axis=1)  # (NT, NS, ND, 2ND)
    c = _coefficients(element_nodes).reshape(r.nt, r.ns, nd, n).max(axis=2)  # (NT, NS, 2ND)
    scale = np.abs(element_nodes).max(axis=(0, 1, 2))
    t, log_t, sigma = _tail_model(c, scale)
    lam, vl, vr = sla.eig(r.transition_matrix, left=True, right=True)
    kappa = 1.0 / np.maximum(np.abs(np.sum(np.conj(vl) * vr, axis=0)), 1e-16)
    amp = float(np.max(kappa * np.linalg.norm(r.transition_matrix, 2) / np.maximum(np.abs(lam), 1e-300)))
    amp *= _FLOQUET_FACTOR / system.period
    return amp * t * t, (log_t, sigma, r.nt, r.ns), amp


def floquet_adaptive(system, tol, *, nq=None, nt_max=4096):
    """Floquet exponents to an absolute accuracy ``tol`` (NT, NS chosen; module docstring).

    Parameters
    ----------
    system : LinearSystem
    tol : float in [1e-11, 0.1]
        Bound on max_k |eta_h,k - eta_k| (1/rad).
    nq : int, optional
    nt_max : int

    Returns
    -------
    AdaptiveFloquetResult
        A FloquetResult with ``tol``, ``error_estimate``, ``cost``, ``trials``.
    """
    tol, nt_max = _check(system, tol, nt_max)

    def solve(nt, ns):
        return floquet(system, nt, ns, nq=nq)

    def estimate(r):
        est, model, amp = _floquet_estimate(system, r)
        return est, model, 0.5 * np.log(_SAFETY * tol / amp)

    r, est, cost, trials = _search(solve, estimate, tol, nt_max, system, "floquet(tol=...)")
    values = {f.name: getattr(r, f.name) for f in fields(FloquetResult)}
    return AdaptiveFloquetResult(**values, tol=tol, error_estimate=float(est), cost=cost, trials=trials)
