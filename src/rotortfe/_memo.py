"""A one-entry cache for functions of psi that are called twice in a row at the same points."""

import numpy as np


def last_psi(func):
    """``func(psi)`` keeping its last result: the same psi (array-equal) is not evaluated twice.

    For pairs of callers that sample one function at the same points: the damping and
    stiffness of a linearized system (both from one Jacobian evaluation), the rotor loads
    and the harmonics of a trim (both from q on one azimuth grid).
    """
    last = {}

    def cached(psi):
        psi = np.asarray(psi)
        if "psi" not in last or not np.array_equal(last["psi"], psi):
            last["psi"], last["value"] = psi.copy(), func(psi)
        return last["value"]

    return cached
