"""Flapping stability of Eq. (49) (the paper's Fig. 4): plain data for the notebooks."""

import warnings
from functools import partial

import numpy as np

from .. import _validate
from ..errors import AccuracyWarning, InputError
from ..floquet import floquet, max_real_exponent, recorded_accuracy_warnings, stability_boundary
from ..models.flapping import flapping

__all__ = ["critical_mu", "critical_mu_curve", "flapping_exponents"]


def _system(mu, gamma):
    return flapping(gamma=gamma, mu=mu)


def flapping_exponents(mus, gamma=11.2, nt=8, ns=12):
    """Floquet exponents of the homogeneous Eq. (49) over advance ratios.

    Parameters
    ----------
    mus : array_like, shape (n,)
        Advance ratios (>= 0).
    gamma : float
        Lock number.
    nt, ns : int
        Discretization of :func:`rotortfe.floquet`.

    Returns
    -------
    dict
        ``mu`` (n,), ``real`` (n, 2) and ``imag`` (n, 2): exponents sorted by
        descending real part (imag modulo 1), ``max_real`` (n,).
    """
    mus = _validate.array(np.atleast_1d(mus), "mus", shape=(None,))
    if mus.size == 0:
        raise InputError("`mus` must hold at least one advance ratio.")
    if np.any(mus < 0):  # (flapping() would name its own `mu`)
        raise InputError(f"`mus` must be >= 0, got {mus[mus < 0][0]} among them.")
    gamma = _validate.real(gamma, "gamma", minimum=0.0, strict_min=True)
    eta = np.array([floquet(_system(mu, gamma), nt, ns).exponents for mu in mus])
    return {"mu": mus, "real": eta.real, "imag": eta.imag, "max_real": eta.real[:, 0]}


def critical_mu(gamma=11.2, mu_min=0.0, mu_max=2.5, n_scan=26, nt=8, ns=12):
    """Smallest advance ratio in [mu_min, mu_max] where max Re eta crosses zero, or None.

    A scan of ``n_scan`` points finds the first sign change, then Brent's method
    (:func:`rotortfe.stability_boundary`) refines it to 1e-12.

    None means that max Re eta does not change sign on the scan: the blade is stable over
    the whole range, or unstable over all of it (``max_real_exponent`` at ``mu_min`` tells
    which), or a crossing lies between two scan points and back again.  The first crossing
    may also be from unstable to stable when the blade is unstable at ``mu_min``.

    Parameters
    ----------
    gamma : float, > 0
        Lock number.
    mu_min, mu_max : float, 0 <= mu_min < mu_max
        The advance-ratio range scanned.
    n_scan : int, >= 2
        Scan points, equally spaced.
    nt, ns : int
        The mesh of every Floquet analysis (:func:`rotortfe.floquet`).

    Returns
    -------
    float or None

    Warns
    -----
    AccuracyWarning
        When the Floquet analyses that decide the answer warned (once, naming the last).
    """
    gamma = _validate.real(gamma, "gamma", minimum=0.0, strict_min=True)
    mu_min = _validate.real(mu_min, "mu_min", minimum=0.0)
    mu_max = _validate.real(mu_max, "mu_max", minimum=mu_min, strict_min=True)
    n_scan = _validate.count(n_scan, "n_scan", minimum=2)
    mus = np.linspace(mu_min, mu_max, n_scan)
    f, warned = np.empty(n_scan), []  # warned: the AccuracyWarnings of each scan point
    for i, mu in enumerate(mus):
        with recorded_accuracy_warnings() as caught:
            f[i] = max_real_exponent(_system(mu, gamma), nt, ns)
        warned.append(caught)
    change = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]
    # one warning in all (the scan's and the boundary's), on the analyses that decide the answer: the two
    # scan points around the crossing and the boundary's own; or, without a crossing, any scan point
    if change.size == 0:
        notes = [w[-1] for w in warned if w]
        value = None
    else:
        k = change[0]
        with recorded_accuracy_warnings() as inner:
            value = stability_boundary(partial(_system, gamma=gamma), (mus[k], mus[k + 1]), nt=nt, ns=ns).value
        notes = [w[-1] for w in warned[k:k + 2] if w] + list(inner)
    if notes:
        found = f"mu_critical = {value:.6g}" if value is not None else "no crossing, which may be missed"
        warnings.warn(f"critical_mu on the mesh (NT, NS) = ({nt}, {ns}): {found}, but the Floquet analyses that decide "
                      f"it warned (the last: {notes[-1].message})", AccuracyWarning, stacklevel=2)
    return value


def critical_mu_curve(gammas, mu_max=2.5, nt=8, ns=12):
    """The stability boundary in the (mu, gamma) plane: critical mu for each Lock number.

    Returns a dict with ``gamma`` (n,) and ``mu_critical`` (n,), NaN-free: a
    gamma whose sweep does not cross zero below ``mu_max`` is reported as None.
    """
    gammas = _validate.array(np.atleast_1d(gammas), "gammas", shape=(None,))
    if gammas.size == 0:  # (returned empty lists, where flapping_exponents([]) and stability_map refuse)
        raise InputError("`gammas` must hold at least one Lock number, got none.")
    return {"gamma": [float(g) for g in gammas], "mu_critical": [critical_mu(g, 0.0, mu_max, nt=nt, ns=ns) for g in gammas]}
