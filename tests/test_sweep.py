"""rotortfe.sweep: grid order, error records, executors (processes, threads, dask LocalCluster)."""

import concurrent.futures as cf
import math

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
