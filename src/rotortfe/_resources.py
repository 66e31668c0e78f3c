"""The memory this process may use, to refuse a mesh that cannot fit before allocating it."""

import os
from functools import lru_cache
from pathlib import Path

from .errors import InputError

_CGROUP_LIMITS = (Path("/sys/fs/cgroup/memory.max"), Path("/sys/fs/cgroup/memory/memory.limit_in_bytes"))


@lru_cache(maxsize=1)  # read once per process: ~10 us of system calls against a ~250 us small solve
def physical_memory():
    """Bytes of RAM this process may use: physical memory, capped by a cgroup limit; None if unknown."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not a POSIX system
        total = None
    for path in _CGROUP_LIMITS:
        try:
            text = path.read_text().strip()
        except OSError:
            continue
        if text.isdigit():  # "max" (v2) means no limit
            limit = int(text)
            total = limit if total is None else min(total, limit)
    return total if total and total > 0 else None


def _gib(nbytes):
    return f"{nbytes / 2**30:.3g} GiB"


#: What the message of :func:`require_memory` suggests by default.
FEWER_ELEMENTS = ("the error at the element ends falls as h^(2 ns - 2), so fewer elements of more nodes "
                  "reach the same accuracy")


def require_memory(nbytes, what, argument, largest, memory=None, hint=FEWER_ELEMENTS):
    """Raise InputError when ``nbytes`` (a lower bound of what a solve holds) exceeds the RAM.

    Parameters
    ----------
    nbytes : int
        Bytes the solve is certain to hold at once (a lower bound, so that a mesh that
        would fit is never refused).
    what : str
        What needs them, for the message (e.g. "nt = 10^9 elements of ns = 24, 1 DOF").
    argument : str
        The argument to reduce, named in the message.
    largest : int
        Its largest value that passes this test.
    memory : int, optional
        Bytes available (default :func:`physical_memory`; None or unknown: no test).
    hint : str
        The remedy, ending the message.
    """
    memory = physical_memory() if memory is None else memory
    if memory is None or nbytes <= memory:
        return
    raise InputError(
        f"{what} need at least {_gib(nbytes)} of memory at once, more than this machine's {_gib(memory)}: "
        f"`{argument}` must be <= {largest} here ({hint})."
    )


def require_size(size, value, what, argument, memory, hint):
    """:func:`require_memory` for an argument whose bytes ``size(value)`` grow with it; names its largest value.

    The largest value that fits is found by bisection on ``size`` (increasing), so that each
    caller states its memory model once.  ``memory`` None (unknown): no test.
    """
    if memory is None or size(value) <= memory:
        return
    lo, hi = 0, value  # size(lo) <= memory < size(hi), taking size(0) as fitting
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if size(mid) <= memory else (lo, mid)
    require_memory(size(value), what, argument, largest=lo, memory=memory, hint=hint)
