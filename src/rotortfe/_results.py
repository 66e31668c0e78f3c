"""Immutability of the result dataclasses: their array fields are read-only."""

from dataclasses import fields

import numpy as np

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

    def __post_init__(self):
        cls = type(self)
        names = _FIELD_NAMES.get(cls)
        if names is None:
            names = _FIELD_NAMES[cls] = tuple(f.name for f in fields(cls))
        for name in names:
            value = getattr(self, name)
            if type(value) is np.ndarray and value.flags.writeable:
                view = value.view()
                view.flags.writeable = False
                object.__setattr__(self, name, view)
