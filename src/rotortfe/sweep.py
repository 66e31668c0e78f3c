"""Parameter sweeps on local processes or a cluster: :func:`sweep`.

A study is a function of keyword parameters, ``func(**point) -> value``,
evaluated on every point of a grid by any :class:`concurrent.futures.Executor`
(local processes by default) or a ``dask.distributed.Client`` (the optional
extra ``rotortfe[distributed]``).  Every point comes back as a
:class:`Record` in grid order; a point that raises is recorded with its error
and loses none of the others, and so is one whose worker process dies when the
pool is the default one.

Warnings raised in a worker process do not reach the caller's console or notebook by
themselves (a process pool prints them to the worker's stderr, dask to its logs), so
they come back with the records: each :class:`Record` holds its point's
``warnings``, and :func:`sweep` ends with one warning per category that says how many
points warned, and the first message.

BLAS is pinned to one thread in every worker (``threadpoolctl``): two
processes each running a 2-thread BLAS on 2 cores would only fight over them,
and the small dense solves of the solvers gain nothing from threads anyway.
With a thread-based executor (``ThreadPoolExecutor``, a dask cluster with
``processes=False``) the workers share the caller's process, so its BLAS
stays pinned to one thread after the sweep.
"""

import concurrent.futures as cf
import functools
import itertools
import os
import pickle
import traceback as _traceback
import warnings as _warnings
from collections.abc import Mapping
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from tqdm.auto import tqdm

from . import _validate
from .errors import InputError, InputTypeError

__all__ = ["Record", "grid_points", "sweep"]


class Params(dict):
    """A read-only dict (a record's parameters): json, ``**`` and pandas take it as a dict."""

    def _read_only(self, *args, **kwargs):
        raise TypeError("a sweep record's params are read-only (copy them: dict(record.params))")

    __setitem__ = __delitem__ = __ior__ = _read_only
    clear = pop = popitem = setdefault = update = _read_only

    def __reduce__(self):  # (unpickling a dict subclass goes through __setitem__)
        return (type(self), (dict(self),))


@dataclass(frozen=True, eq=False)
class Record:
    """One evaluated grid point.

    Records compare and hash by identity (``eq=False``): a value holding arrays has no
    single truth value for ``==``, and the params dict is not hashable.

    Attributes
    ----------
    params : dict
        The keyword arguments of the call (a read-only copy of the grid point, a dict subclass).
    value : Any
        ``func(**params)``, or None if it raised.
    error : str or None
        ``"ExceptionType: message"`` if the call raised, else None.
    traceback : str or None
        The formatted traceback of that exception (from the worker); None if the
        worker process died.
    warnings : tuple of (type, str)
        (category, message) of every warning the call raised in a worker process, under
        the worker's filters (a location warns once per point).  Empty for a
        ThreadPoolExecutor: its calls warn in the caller's process, as usual.
    """

    params: dict
    value: Any
    error: str | None = None
    traceback: str | None = None
    warnings: tuple = ()

    def __post_init__(self):
        # a read-only copy: the record is frozen, but r.params["x"] = 99 changed it
        object.__setattr__(self, "params", Params(self.params))

    @property
    def ok(self):
        return self.error is None


def grid_points(grid):
    """The list of parameter dicts of ``grid``.

    ``grid`` is either a mapping name -> sequence of values (the Cartesian
    product, the last name varying fastest) or an iterable of mappings (the
    points themselves, in that order).
    """
    if isinstance(grid, Mapping):
        names = list(grid)
        if not names:
            return []  # no parameters, no points (sweep refuses an empty grid)
        for name in names:
            if not isinstance(name, str):
                raise InputTypeError(f"`grid` keys must be parameter names (str), got {name!r}.")
            if isinstance(grid[name], (str, bytes)):
                # a string is a sequence of letters: {"method": "sparse"} made 6 points
                raise InputTypeError(f"`grid[{name!r}]` must be a sequence of values, got the string "
                                     f"{grid[name]!r}; for one value give [{grid[name]!r}].")
        try:
            values = [list(grid[name]) for name in names]
        except TypeError:
            raise InputTypeError("`grid` as a dict must map each name to a sequence of values.") from None
        return [dict(zip(names, combo)) for combo in itertools.product(*values)]
    try:
        points = [dict(p) for p in grid]
    except (TypeError, ValueError):
        raise InputTypeError(
            "`grid` must be a dict of name -> values or an iterable of dicts of parameters."
        ) from None
    for k, point in enumerate(points):
        for name in point:
            if not isinstance(name, str):  # (as in the dict form; the call then failed at every such point)
                raise InputTypeError(f"`grid` point {k}: keys must be parameter names (str), got {name!r}.")
    return points


_PINNED = False


def _pin_blas():
    """Limit BLAS/OpenMP to one thread in this process (once)."""
    global _PINNED
    if not _PINNED:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=1)
        _PINNED = True


def _picklable_category(category):
    """``category``, or UserWarning if it cannot travel back to the caller (e.g. a class local to a function)."""
    try:
        pickle.dumps(category)
    except Exception:  # noqa: BLE001 - pickling can fail in many ways
        return UserWarning
    return category


def _call(func, params, pickled=True):
    """Worker side: evaluate one point; exceptions become (None, error, traceback, warnings).

    Any exception but KeyboardInterrupt: a point that calls sys.exit (argparse does) raised
    SystemExit through the sweep and every result was lost.  With ``pickled`` (the result
    travels back to another process) the value is pickled here first: a dask worker that
    cannot serialize a result leaves its future pending for ever; and the warnings are
    recorded, to travel back with it (threads share the caller's warnings instead:
    ``catch_warnings`` is not thread-safe).
    """
    _pin_blas()
    if not pickled:
        return (*_evaluate(func, params, pickled), ())
    with _warnings.catch_warnings(record=True) as caught:
        # (the filters stay the worker's; entering the context resets the once-per-location
        # registry, so a warning is recorded for every point that raises it)
        outcome = _evaluate(func, params, pickled)
    return (*outcome, tuple((_picklable_category(w.category), str(w.message)) for w in caught))


def _evaluate(func, params, pickled):
    """(value, error, traceback) of one call (see :func:`_call`)."""
    try:
        value = func(**params)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - any failure of a point is recorded, not raised
        return None, f"{type(exc).__name__}: {exc}", _traceback.format_exc()
    if pickled:
        try:
            pickle.dumps(value)
        except Exception as exc:  # noqa: BLE001 - pickling can fail in many ways
            return (None, f"{type(exc).__name__}: the value of this point cannot be pickled back to the caller: "
                    f"{exc}", _traceback.format_exc())
    return value, None, None


def _check_picklable(func, points):
    name = getattr(func, "__qualname__", repr(func))
    if "<lambda>" in name or "<locals>" in name:
        raise InputTypeError(
            f"`func` must be an importable, picklable function defined at module level (it is "
            f"pickled to the worker processes); got {name!r}. Move it to a module and import it."
        )
    try:
        pickle.dumps(func)
    except Exception as exc:  # noqa: BLE001 - pickling can fail in many ways
        raise InputTypeError(
            f"`func` must be an importable, picklable function defined at module level (it is "
            f"pickled to the worker processes); pickling {name!r} failed: {exc}"
        ) from None
    for p in points:
        try:
            pickle.dumps(p)
        except Exception as exc:  # noqa: BLE001
            raise InputTypeError(f"grid point {p!r} is not picklable: {exc}") from None


def _as_executor(executor):
    """A concurrent.futures.Executor for the user's ``executor`` (an Executor or a dask Client)."""
    if isinstance(executor, cf.Executor):
        return executor
    # a dask.distributed Client: its concurrent.futures facade
    get = getattr(executor, "get_executor", None)
    if callable(get) and type(executor).__module__.startswith("distributed"):
        return get(pure=False)
    raise InputTypeError(
        "`executor` must be None (local processes), a concurrent.futures.Executor or a "
        f"dask.distributed.Client; got {type(executor).__name__}."
    )


_DIED = "BrokenProcessPool: the worker process died (os._exit, a crash, out of memory)"


def _outcome(fut):
    """(value, error, traceback, warnings) of a finished future whose call did not break the pool."""
    try:
        return fut.result()
    except Exception as exc:  # noqa: BLE001 - e.g. the result did not unpickle
        return None, f"{type(exc).__name__}: {exc}", _traceback.format_exc(), ()


def _run_given(pool, func, points, record):
    """Evaluate every point on the user's executor (which is not ours to replace if it breaks)."""
    call = functools.partial(_call, pickled=not isinstance(pool, cf.ThreadPoolExecutor))
    try:
        futures = {pool.submit(call, func, p): i for i, p in enumerate(points)}
    except RuntimeError as exc:  # "cannot schedule new futures after shutdown"
        raise InputError(f"`executor` cannot run anything: {exc}.") from None
    for fut in cf.as_completed(futures):
        if isinstance(fut.exception(), BrokenProcessPool):
            record(futures[fut], None, f"{_DIED} while this point or another one was running or queued; "
                   "the executor is broken and runs nothing more.", None, ())
        else:
            record(futures[fut], *_outcome(fut))


def _run_owned(func, points, record):
    """Evaluate every point on process pools of our own, replacing a pool that a dying worker broke.

    At most two points per worker are in flight (one running, one queued to keep the
    worker busy), so a death fails only those, not every point of the grid still queued.
    They are rerun one at a time on a fresh pool: one that kills its worker alone is the
    culprit, recorded with the error; the others get their values.
    """
    try:
        workers = len(os.sched_getaffinity(0))  # the CPUs this process may use (a container's share)
    except AttributeError:  # not on Linux
        workers = os.cpu_count() or 1
    todo = list(range(len(points)))[::-1]  # popped from the end: grid order
    suspects = []
    in_flight = {}
    pool = None
    try:
        while todo or suspects or in_flight:
            if pool is None:
                pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_pin_blas)
            if suspects:
                if not in_flight:
                    i = suspects.pop()
                    in_flight[pool.submit(_call, func, points[i])] = i
            else:
                while todo and len(in_flight) < 2 * workers:
                    i = todo.pop()
                    in_flight[pool.submit(_call, func, points[i])] = i
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            if not any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                for fut in done:
                    record(in_flight.pop(fut), *_outcome(fut))
                continue
            # the pool is broken: every call in flight ends now, those that had not finished failing
            cf.wait(in_flight)
            alone = len(in_flight) == 1  # the only call running when the worker died: the culprit
            for fut, i in in_flight.items():
                if not isinstance(fut.exception(), BrokenProcessPool):
                    record(i, *_outcome(fut))
                elif alone:
                    record(i, None, f"{_DIED} while evaluating this point, run alone.", None, ())
                else:
                    suspects.append(i)
            in_flight = {}
            pool.shutdown(wait=True)
            pool = None
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def sweep(func, grid, executor=None, progress=True):
    """Evaluate ``func(**point)`` on every point of ``grid``, in parallel.

    Parameters
    ----------
    func : callable
        A function of keyword parameters.  Importable (module-level, picklable)
        unless ``executor`` is a ThreadPoolExecutor, which pickles nothing.
    grid : dict of name -> sequence, or iterable of dict
        The points (see :func:`grid_points`).
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        None: a ProcessPoolExecutor with one worker per core (created and shut
        down here); a worker that dies (``os._exit``, a crash) only fails the
        point it was running, the pool being replaced.  An Executor or Client
        given is used and left open; if one of its process workers dies, that
        point and all those not finished yet are recorded as failed.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    list of Record
        In grid order.  Failing points have ``value=None`` and ``error`` set.

    Warns
    -----
    Warning
        For every category of warning that points raised in worker processes, one warning
        of that category at the end: how many points warned, and the first message with
        its point (each record's ``warnings`` has them all).

    Raises
    ------
    InputTypeError
        ``func`` not callable or not picklable (lambda, local function) for a
        process or dask executor, a grid point not picklable, an unsupported
        executor.
    InputError
        An empty grid.
    """
    if not callable(func):
        raise InputTypeError(f"`func` must be callable, got {type(func).__name__}.")
    progress = _validate.flag(progress, "progress")
    points = grid_points(grid)
    if not points:
        raise InputError("`grid` is empty: give at least one point.")
    pool = None if executor is None else _as_executor(executor)
    if not isinstance(pool, cf.ThreadPoolExecutor):  # threads share the caller's objects
        _check_picklable(func, points)
    records = [None] * len(points)
    with tqdm(total=len(points), disable=not progress, desc=getattr(func, "__name__", "sweep")) as bar:

        def record(i, value, error, tb, caught):
            records[i] = Record(points[i], value, error, tb, caught)
            bar.update(1)

        if pool is None:
            _run_owned(func, points, record)
        else:
            _run_given(pool, func, points, record)
    _rewarn(records)
    return records


def _rewarn(records):
    """One warning per category of the workers' warnings (a process pool's went to its stderr, lost in a notebook)."""
    by_category = {}
    for r in records:
        for category, message in r.warnings:
            by_category.setdefault(category, []).append((r, message))
    for category, group in by_category.items():
        points = len({id(r) for r, _ in group})
        first, message = group[0]
        n = len(group)
        _warnings.warn(
            f"{points} of {len(records)} sweep points warned ({n} {category.__name__}{'s' if n > 1 else ''}; each "
            f"record's `warnings` holds its own); the first, at {dict(first.params)}: {message}",
            category, stacklevel=3)
