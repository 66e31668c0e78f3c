"""The (mu, gamma) stability map of Eq. (49), evaluated point by point with :func:`rotortfe.sweep`."""

import numpy as np

from .. import _validate
from ..element import check_counts
from ..errors import InputError
from ..floquet import max_real_exponent
from ..models.flapping import flapping
from ..sweep import sweep

__all__ = ["flapping_max_real", "stability_map"]


def flapping_max_real(mu, gamma, nt=8, ns=12):
    """max Re eta of the homogeneous Eq. (49) at advance ratio ``mu`` and Lock number ``gamma`` (1/rad)."""
    return max_real_exponent(flapping(gamma=gamma, mu=mu), nt, ns)


def stability_map(mus, gammas, nt=8, ns=12, executor=None, progress=False):
    """max Re eta on the grid mus x gammas, computed with :func:`rotortfe.sweep`.

    Returns
    -------
    dict
        ``mu`` (m,), ``gamma`` (g,), ``max_real`` (g, m) (NaN where a point
        failed; its message is in ``errors``), ``errors`` list of (mu, gamma, message).
    """
    # checked here, not point by point in the workers (nt = 0 came back as a NaN map with one
    # message per point; a scalar mus raised "iteration over a 0-d array")
    mus = _validate.array(np.atleast_1d(mus), "mus", shape=(None,))
    gammas = _validate.array(np.atleast_1d(gammas), "gammas", shape=(None,))
    if mus.size == 0 or gammas.size == 0:
        raise InputError("`mus` and `gammas` must each hold at least one value.")
    if np.any(mus < 0):
        raise InputError(f"`mus` must be >= 0, got {mus[mus < 0][0]} among them.")
    if np.any(gammas <= 0):
        raise InputError(f"`gammas` must be > 0, got {gammas[gammas <= 0][0]} among them.")
    nt, ns, _ = check_counts(nt, ns, None)
    grid = [{"mu": float(m), "gamma": float(g), "nt": nt, "ns": ns} for g in gammas for m in mus]
    records = sweep(flapping_max_real, grid, executor=executor, progress=progress)
    values = np.array([r.value if r.ok else np.nan for r in records], dtype=float)
    errors = [(r.params["mu"], r.params["gamma"], r.error) for r in records if not r.ok]
    return {"mu": mus, "gamma": gammas, "max_real": values.reshape(gammas.size, mus.size), "errors": errors}
