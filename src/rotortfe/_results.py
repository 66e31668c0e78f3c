"""Immutability of the result dataclasses: their array fields are read-only."""

from dataclasses import fields

import numpy as np

#: Arrays up to this size are shown by value in a result's repr.
SMALL_ARRAY = 8
_FIELD_NAMES = {}  # class -> its field names (dataclasses.fields costs ~3 us a call)


class ReadOnlyArrays:
    """Base of the frozen result dataclasses: array fields become read-only views.

    ``frozen=True`` stops rebinding a field, not writing into an array it holds
    (``sol.element_nodes[:] = 0`` silently changed what ``sol.q`` returns).  A view
    is locked, not the array itself, so an array the caller passed in stays
    writable for the caller.  Results compare and hash by identity (``eq=False``):
    elementwise array comparison has no single truth value.
    """

    __slots__ = ()

    def _field_names(self, shown=False):
        """The dataclass field names (``shown``: only those with repr=True)."""
        key = (type(self), shown)
        names = _FIELD_NAMES.get(key)
        if names is None:
            names = _FIELD_NAMES[key] = tuple(f.name for f in fields(type(self)) if f.repr or not shown)
        return names

    def __post_init__(self):
        self._lock_arrays()

    def __setstate__(self, state):
        """Unpickling and copy.deepcopy: restore the fields, then lock the arrays again.

        (They bypass __post_init__: a result sent back from a worker process came with
        writable arrays, and ``r.element_nodes[:] = 0`` silently changed ``r.q``.)
        """
        if isinstance(state, tuple):  # (instance dict, slot values)
            state, slots = state
            state = {**(state or {}), **(slots or {})}
        for name, value in (state or {}).items():
            object.__setattr__(self, name, value)
        self._lock_arrays()

    def _lock_arrays(self):
        for name in self._field_names():
            value = getattr(self, name)
            if type(value) is np.ndarray and value.flags.writeable:
                view = value.view()
                view.flags.writeable = False
                object.__setattr__(self, name, view)

    def __repr__(self):
        """One line: scalars and small arrays by value, larger arrays by dtype and shape, objects by type.

        (The dataclass repr printed every array in full: 4 k characters for a periodic
        response on 8 elements, 7.6 k for a trim, which holds a system and a solution.)
        Subclasses are declared with ``@dataclass(repr=False)`` so that this one serves.
        """
        parts = []
        for name in self._field_names(shown=True):  # (a field(repr=False) was printed all the same)
            if name.startswith("_"):
                continue  # private fields (e.g. the solve_ivp solution of a shooting result)
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                if value.size <= SMALL_ARRAY:
                    text = np.array2string(value, precision=6, separator=", ").replace("\n", "")
                else:
                    text = f"<{value.dtype} array {value.shape}>"
            elif value is None or isinstance(value, (bool, int, float, complex, str, np.generic)):
                text = repr(value)
            elif isinstance(value, tuple) and len(repr(value)) <= 80:
                text = repr(value)
            else:
                text = f"<{type(value).__name__}>"
            parts.append(f"{name}={text}")
        return f"{type(self).__name__}({', '.join(parts)})"
