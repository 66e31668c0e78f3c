"""Argument checks shared by the public entry points (one place, one wording)."""

import math
import numbers

import numpy as np

from .errors import InputError, InputTypeError


def count(value, name, minimum=1, maximum=None):
    """Return ``value`` as an int, checking it is an integer in [minimum, maximum]."""
    if type(value) is int and value >= minimum and (maximum is None or value <= maximum):
        return value  # (the common case without the ABC checks: ~1 us of every small solve)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        # bool is an Integral (and a Real), but True as a count is a mistake, not a 1
        if isinstance(value, (bool, np.bool_)):
            raise InputTypeError(f"`{name}` must be an integer, got the bool {bool(value)}.")
        if isinstance(value, numbers.Real) and float(value).is_integer():
            raise InputTypeError(
                f"`{name}` must be an integer, got the float {value!r}; pass int({value!r})."
            )
        raise InputTypeError(f"`{name}` must be an integer, got {type(value).__name__} {value!r}.")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        upper = "" if maximum is None else f" and <= {maximum}"
        raise InputError(f"`{name}` must be >= {minimum}{upper}, got {value}.")
    return value


def flag(value, name):
    """Return ``value`` as a bool if it is one (numpy's included); a string like 'no' is no flag."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputTypeError(f"`{name}` must be True or False, got {value!r}.")
    return bool(value)


def real(value, name, minimum=None, maximum=None, strict_min=False, strict_max=False):
    """Return ``value`` as a finite float within the given bounds."""
    if (type(value) is float and math.isfinite(value) and (minimum is None or value > minimum)
            and (maximum is None or value < maximum)):
        return value  # (strictly inside the bounds: the common case without the ABC checks)
    is_scalar_array = isinstance(value, np.ndarray) and value.ndim == 0 and np.isrealobj(value)
    if isinstance(value, bool) or not (isinstance(value, numbers.Real) or is_scalar_array):
        raise InputTypeError(f"`{name}` must be a real number, got {type(value).__name__} {value!r}.")
    value = float(value)
    if not math.isfinite(value):  # (math, not numpy: ~1 us less on a Python float, on every call)
        raise InputError(f"`{name}` must be finite, got {value}.")
    if minimum is not None and (value < minimum or (strict_min and value == minimum)):
        op = ">" if strict_min else ">="
        raise InputError(f"`{name}` must be {op} {minimum}, got {value}.")
    if maximum is not None and (value > maximum or (strict_max and value == maximum)):
        op = "<" if strict_max else "<="
        raise InputError(f"`{name}` must be {op} {maximum}, got {value}.")
    return value


def array(value, name, shape=None, dtype=float, allow_complex=False):
    """Return ``value`` as a finite ndarray, checking its shape.

    ``shape`` is a tuple whose entries are ints or None (any length).
    """
    try:
        out = np.asarray(value, dtype=complex if allow_complex else None)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(f"`{name}` must be array_like of numbers: {exc}") from None
    if out.dtype == bool:  # like real() and count(): True is no stiffness, though numpy calls it 1
        raise InputTypeError(f"`{name}` must be array_like of numbers, got booleans (dtype bool).")
    if out.dtype == object or not np.issubdtype(out.dtype, np.number):
        raise InputTypeError(f"`{name}` must be array_like of numbers, got dtype {out.dtype}.")
    if np.iscomplexobj(out) and not allow_complex:
        raise InputTypeError(f"`{name}` must be real, got a complex array.")
    out = out.astype(complex if allow_complex else dtype, copy=False)
    if shape is not None:
        if out.ndim != len(shape) or any(s is not None and s != o for s, o in zip(shape, out.shape)):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise InputError(f"`{name}` must have shape {want}, got {out.shape}.")
    if not np.all(np.isfinite(out)):
        raise InputError(f"`{name}` must be finite, got non-finite entries (NaN or inf).")
    return out


def azimuths(psi, name="psi"):
    """Return ``psi`` (a number or array_like of shape (n,), rad) as a finite 1-D float array.

    Every solution object's ``q(psi)`` / ``qdot(psi)`` takes its azimuths through here, so they all
    answer alike: shape (n, ND) out, an empty psi gives (0, ND), and a 2-D psi is refused rather
    than flattened by some results and refused by others.
    """
    out = array(np.atleast_1d(psi), name)
    if out.ndim != 1:
        raise InputError(f"`{name}` must be a number or 1-dimensional, shape (n,); got shape {out.shape} "
                         "(pass psi.ravel() and reshape the result).")
    return out


def choice(value, name, allowed):
    """Check that ``value`` is one of ``allowed`` (a tuple of strings); InputTypeError if it is not a string."""
    if not isinstance(value, str):
        raise InputTypeError(f"`{name}` must be one of {', '.join(map(repr, allowed))}; got {type(value).__name__}.")
    if value not in allowed:
        raise InputError(f"`{name}` must be one of {', '.join(map(repr, allowed))}; got {value!r}.")
    return value
