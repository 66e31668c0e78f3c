"""The (mu, gamma) stability map of Eq. (49), evaluated point by point with :func:`rotortfe.sweep`."""

import numpy as np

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
    mus = np.asarray(mus, dtype=float)
    gammas = np.asarray(gammas, dtype=float)
    grid = [{"mu": float(m), "gamma": float(g), "nt": nt, "ns": ns} for g in gammas for m in mus]
    records = sweep(flapping_max_real, grid, executor=executor, progress=progress)
    values = np.array([r.value if r.ok else np.nan for r in records], dtype=float)
    errors = [(r.params["mu"], r.params["gamma"], r.error) for r in records if not r.ok]
    return {"mu": mus, "gamma": gammas, "max_real": values.reshape(gammas.size, mus.size), "errors": errors}
