"""rotortfe.sweep: grid order, error records, executors (processes, threads, dask LocalCluster)."""

import concurrent.futures as cf
import math
import os

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.errors import InputError, InputTypeError
from rotortfe.studies.stability_map import flapping_max_real, stability_map
from rotortfe.sweep import Record, grid_points


def power(base, exponent=2):
    """Module-level (importable) test study; fails for a negative base."""
    if base < 0:
        raise ValueError(f"negative base {base}")
    return base**exponent


def blas_threads(**_):
    from threadpoolctl import threadpool_info

    return max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"), default=1)


def die_at_three(base):
    """Module-level test study whose worker process dies (no exception, no cleanup) at base 3."""
    if base == 3:
        os._exit(1)
    return 10 * base


class _LocalWarning(UserWarning):
    pass


def warn_at_odd(base):
    """Module-level test study that warns (twice, in two categories) at odd bases."""
    import warnings

    if base % 2:
        warnings.warn(f"odd base {base}", rt.errors.AccuracyWarning)
        warnings.warn(f"still odd {base}", RuntimeWarning)
    return base


def test_grid_points_product_and_list():
    pts = grid_points({"a": [1, 2], "b": [10, 20, 30]})
    assert pts[:2] == [{"a": 1, "b": 10}, {"a": 1, "b": 20}] and len(pts) == 6
    assert grid_points([{"x": 1}, {"x": 2}]) == [{"x": 1}, {"x": 2}]


def test_records_in_grid_order_with_errors():
    grid = [{"base": b, "exponent": 3} for b in (3, -1, 2, 5)]
    with cf.ThreadPoolExecutor(2) as pool:
        records = rt.sweep(power, grid, executor=pool, progress=False)
    assert all(isinstance(r, Record) for r in records)
    assert [r.params["base"] for r in records] == [3, -1, 2, 5]
    assert [r.value for r in records] == [27, None, 8, 125]
    assert records[1].error.startswith("ValueError: negative base -1") and not records[1].ok
    assert "Traceback" in records[1].traceback
    assert all(r.error is None for i, r in enumerate(records) if i != 1)


def test_default_local_processes():
    records = rt.sweep(power, {"base": [1, 2, 3, 4]}, progress=False)
    assert [r.value for r in records] == [1, 4, 9, 16]



def test_model_systems_travel_to_and_from_worker_processes():
    """A model's system is a value a study may return (or take): it must pickle."""
    records = rt.sweep(rt.models.flapping, {"mu": [0.1, 0.3]}, progress=False)
    assert [r.error for r in records] == [None, None]
    for r in records:
        np.testing.assert_array_equal(rt.periodic(r.value, 2, 6).q0, rt.periodic(rt.models.flapping(**r.params), 2, 6).q0)

def test_blas_pinned_in_workers():
    records = rt.sweep(blas_threads, [{}, {}], progress=False)
    assert [r.value for r in records] == [1, 1]


def test_unpicklable_func_is_refused():
    with pytest.raises(InputTypeError, match="importable"):
        rt.sweep(lambda base: base, {"base": [1]}, progress=False)

    def local(base):
        return base

    with pytest.raises(InputTypeError, match="module level"):
        rt.sweep(local, {"base": [1]}, progress=False)


def test_bad_arguments():
    with pytest.raises(InputTypeError, match="callable"):
        rt.sweep(3, {"base": [1]})
    with pytest.raises(InputError, match="empty"):
        rt.sweep(power, [])
    with pytest.raises(InputTypeError, match="executor"):
        rt.sweep(power, {"base": [1]}, executor="cluster")
    with pytest.raises(InputTypeError, match="grid"):
        rt.sweep(power, 5)


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None, silence_logs=40
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_dask_local_cluster(dask_client):
    grid = {"base": [2, -3, 4], "exponent": [1, 2]}
    records = rt.sweep(power, grid, executor=dask_client, progress=False)
    assert [r.params for r in records] == grid_points(grid)
    expected = [None if b < 0 else b**e for b in (2, -3, 4) for e in (1, 2)]
    assert [r.value for r in records] == expected
    assert sum(r.error is not None for r in records) == 2


def test_stability_map_with_dask_matches_serial(dask_client):
    mus, gammas = [0.0, 1.5], [4.0, 11.2]
    out = stability_map(mus, gammas, nt=4, ns=8, executor=dask_client)
    assert out["max_real"].shape == (2, 2) and not out["errors"]
    for i, g in enumerate(gammas):
        for j, m in enumerate(mus):
            assert out["max_real"][i, j] == pytest.approx(flapping_max_real(m, g, 4, 8), abs=1e-14)
    # hover: Re eta = -gamma/16 exactly (the paper's check)
    np.testing.assert_allclose(out["max_real"][:, 0], -np.array(gammas) / 16, atol=1e-8)
    assert math.isfinite(out["max_real"].sum())


def test_thread_pool_takes_any_callable():
    # nothing is pickled for threads: lambdas and local functions are fine there
    offset = 5

    def local(base):
        return base + offset

    with cf.ThreadPoolExecutor(2) as pool:
        assert [r.value for r in rt.sweep(lambda base: -base, {"base": [1, 2]}, executor=pool, progress=False)] == [-1, -2]
        assert [r.value for r in rt.sweep(local, {"base": [1, 2]}, executor=pool, progress=False)] == [6, 7]
    with cf.ProcessPoolExecutor(1) as pool, pytest.raises(InputTypeError, match="module level"):
        rt.sweep(lambda base: base, {"base": [1]}, executor=pool, progress=False)


def test_a_dying_worker_fails_only_its_point():
    # the sweep's own pool is replaced; the points in flight with the culprit are rerun
    records = rt.sweep(die_at_three, {"base": list(range(8))}, progress=False)
    assert [r.value for r in records] == [0, 10, 20, None, 40, 50, 60, 70]
    assert records[3].error.startswith("BrokenProcessPool: the worker process died")
    assert "this point" in records[3].error
    assert all(r.ok for i, r in enumerate(records) if i != 3)


def test_a_dying_worker_of_a_given_pool_is_named():
    # a pool of the caller's is not replaced: the points it could not finish say why
    with cf.ProcessPoolExecutor(1) as pool:
        records = rt.sweep(die_at_three, {"base": [1, 3, 4]}, executor=pool, progress=False)
    assert records[0].value == 10
    for r in records[1:]:
        assert not r.ok and "worker process died" in r.error and "executor is broken" in r.error


class _Unpicklable:
    def __reduce__(self):
        raise TypeError("not picklable")


def unpicklable_value(x):
    """Module-level test study whose value cannot be pickled back to the caller."""
    return _Unpicklable() if x == 1 else x


def exits_at_one(x):
    """Module-level test study that calls sys.exit at x = 1 (as an argparse-based script would)."""
    import sys

    if x == 1:
        sys.exit("bye")
    return x


def test_a_value_that_cannot_travel_back_is_a_failed_point(dask_client):
    """A dask worker that could not serialize a result left the sweep waiting for ever."""
    for executor in (None, dask_client):
        records = rt.sweep(unpicklable_value, {"x": [0, 1, 2]}, executor=executor, progress=False)
        assert [r.value for r in records] == [0, None, 2]
        assert "cannot be pickled back" in records[1].error
    with cf.ThreadPoolExecutor(2) as pool:  # threads pickle nothing: the value is kept
        assert isinstance(rt.sweep(unpicklable_value, {"x": [1]}, executor=pool, progress=False)[0].value, _Unpicklable)


def test_a_point_that_exits_loses_none_of_the_others():
    for executor in (None, cf.ThreadPoolExecutor(2)):
        records = rt.sweep(exits_at_one, {"x": [0, 1, 3]}, executor=executor, progress=False)
        assert [r.value for r in records] == [0, None, 3]
        assert records[1].error == "SystemExit: bye"


def test_grid_forms_a_user_would_try():
    import types

    with pytest.raises(InputTypeError, match=r"`grid\['method'\]` must be a sequence of values, got the string"):
        grid_points({"method": "sparse"})  # was 6 points, one per letter
    assert grid_points({"method": ["sparse"]}) == [{"method": "sparse"}]
    assert grid_points(types.MappingProxyType({"a": [1, 2]})) == [{"a": 1}, {"a": 2}]
    with pytest.raises(InputError, match="`grid` is empty"):
        rt.sweep(power, {}, progress=False)  # was one call with no arguments
    with pytest.raises(InputTypeError, match="`progress` must be True or False"):
        rt.sweep(power, {"base": [1]}, progress="no")


def test_records_compare_by_identity_and_hash():
    a, b = rt.sweep(power, [{"base": 2}, {"base": 2}], executor=cf.ThreadPoolExecutor(1), progress=False)
    assert a != b and a == a and len({a, b}) == 2  # (with arrays as values == raised ValueError)


def test_a_shut_down_executor_is_named():
    pool = cf.ThreadPoolExecutor(1)
    pool.shutdown()
    with pytest.raises(InputError, match="`executor` cannot run anything"):
        rt.sweep(power, {"base": [1]}, executor=pool, progress=False)


def test_record_params_are_read_only_and_still_a_dict():
    # the record is frozen, but r.params["x"] = 99 changed it
    import copy
    import json
    import pickle

    rec = Record({"x": 3}, 9)
    with pytest.raises(TypeError, match="read-only"):
        rec.params["x"] = 99
    with pytest.raises(TypeError, match="read-only"):
        rec.params.update(x=1)
    assert rec.params == {"x": 3} and isinstance(rec.params, dict) and json.dumps(rec.params) == '{"x": 3}'
    for back in (pickle.loads(pickle.dumps(rec)), copy.deepcopy(rec)):
        assert back.params == {"x": 3}
        with pytest.raises(TypeError):
            back.params["x"] = 1
    swept = rt.sweep(power, {"base": [2]}, progress=False)[0]
    with pytest.raises(TypeError, match="read-only"):
        swept.params["base"] = 5
    assert swept.params == {"base": 2} and swept.value == power(base=2)


@pytest.mark.parametrize("executor", ["own processes", "dask"])
def test_worker_warnings_come_back_with_the_records_and_once_per_category(executor, request):
    # (a process pool printed them to the workers' stderr: lost in a notebook, uncounted by
    # summarized_warnings; dask sent them to its logs)
    given = None if executor == "own processes" else request.getfixturevalue("dask_client")
    with pytest.warns(Warning) as accuracy:
        records = rt.sweep(warn_at_odd, {"base": [1, 2, 3, 4, 5]}, executor=given, progress=False)
    assert [r.warnings for r in records[:2]] == [
        ((rt.errors.AccuracyWarning, "odd base 1"), (RuntimeWarning, "still odd 1")), ()]
    assert records[4].warnings[0] == (rt.errors.AccuracyWarning, "odd base 5")
    ours = [w for w in accuracy.list if "sweep points warned" in str(w.message)]
    by_category = {w.category: str(w.message) for w in ours}
    assert len(ours) == 2 and set(by_category) == {rt.errors.AccuracyWarning, RuntimeWarning}
    assert by_category[rt.errors.AccuracyWarning].startswith("3 of 5 sweep points warned (3 AccuracyWarnings")
    assert "the first, at {'base': 1}: odd base 1" in by_category[rt.errors.AccuracyWarning]
    assert all(w.filename == __file__ for w in ours)  # (pointing at the caller's sweep call)


def test_a_thread_pool_leaves_warnings_to_the_caller():
    with pytest.warns(Warning) as caught:
        with cf.ThreadPoolExecutor(1) as pool:
            records = rt.sweep(warn_at_odd, {"base": [1, 2]}, executor=pool, progress=False)
    assert [str(w.message) for w in caught] == ["odd base 1", "still odd 1"]  # (as raised: no summary)
    assert records[0].warnings == ()


def test_an_unpicklable_warning_category_comes_back_as_user_warning():
    from rotortfe.sweep import _picklable_category

    local = type("Local", (UserWarning,), {})  # (not importable by name: cannot be pickled by reference)
    assert _picklable_category(local) is UserWarning
    assert _picklable_category(_LocalWarning) is _LocalWarning
