"""Meshes that cannot fit in memory are refused before anything is allocated.

The refusal uses a lower bound of what each route holds at once, so the tests check
both sides: a mesh far too large raises an InputError naming ``nt`` (instead of numpy's
MemoryError deep in the solve, or minutes of swapping), and the bound claimed for a
mesh that fits is below the peak that tracemalloc measures while it is solved (a
bound above the peak would refuse meshes that fit).
"""

import tracemalloc

import numpy as np
import pytest

import rotortfe as rt
import importlib

from rotortfe import _resources, element
from rotortfe.errors import InputError
from rotortfe.marching import transfer_chunked
from rotortfe.models.synthetic import blade_chain


periodic_module = importlib.import_module("rotortfe.periodic")  # (rotortfe.periodic is the function)


def duffing():
    return rt.NonlinearSystem([[1.0]], lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None])


HUGE = 10**12  # elements: > 10^4 TiB on every route

SOLVES = {
    "periodic": lambda s, nt, ns: rt.periodic(s, nt, ns),
    "periodic dense": lambda s, nt, ns: rt.periodic(s, nt, ns, method="dense"),
    "periodic sparse": lambda s, nt, ns: rt.periodic(s, nt, ns, method="sparse"),
    "floquet": lambda s, nt, ns: rt.floquet(s, nt, ns),
    "march": lambda s, nt, ns: rt.march(s, [0.0], [0.0], nt, ns),
    "element_matrices": lambda s, nt, ns: element.element_matrices(s, nt, ns),
    "transfer_chunked": lambda s, nt, ns: transfer_chunked(s, nt, ns),
    "transition_correction": lambda s, nt, ns: rt.estimate.transition_correction(s, nt, ns),
}


@pytest.mark.skipif(_resources.physical_memory() is None, reason="the machine's memory is unknown")
@pytest.mark.parametrize("name", sorted(SOLVES))
def test_a_mesh_far_too_large_is_refused_naming_nt(name):
    with pytest.raises(InputError, match=r"nt = 1000000000000 elements .*need at least .* GiB.*`nt` must be <= \d+"):
        SOLVES[name](rt.models.flapping(), HUGE, 8)


@pytest.mark.skipif(_resources.physical_memory() is None, reason="the machine's memory is unknown")
def test_a_nonlinear_mesh_far_too_large_is_refused_naming_nt():
    with pytest.raises(InputError, match=r"`nt` must be <= \d+"):
        rt.periodic(duffing(), HUGE, 8)


def test_the_dense_route_names_its_global_matrix_and_the_structured_remedy(monkeypatch):
    monkeypatch.setattr(periodic_module, "physical_memory", lambda: 2**30)
    monkeypatch.setattr(element, "physical_memory", lambda: 2**30)
    # 8 * (2000 * 8)^2 = 2 GiB > 1 GiB, while the element arrays are a few MB
    with pytest.raises(InputError, match=r"dense route's global matrix of 16000 unknowns.*method='structured'"):
        rt.periodic(rt.models.flapping(), 2000, 8, method="dense")
    rt.periodic(rt.models.flapping(), 2000, 8)  # the default route fits


def test_the_largest_nt_named_passes_and_one_more_is_refused(monkeypatch):
    memory = 10 * 2**20
    monkeypatch.setattr(element, "physical_memory", lambda: memory)
    per_element = 5000
    largest = memory // (8 * per_element)
    element.check_memory(largest, 8, 1, per_element)
    with pytest.raises(InputError, match=rf"`nt` must be <= {largest} here"):
        element.check_memory(largest + 1, 8, 1, per_element)


def test_unknown_memory_refuses_nothing(monkeypatch):
    monkeypatch.setattr(element, "physical_memory", lambda: None)
    element.check_memory(HUGE, 8, 1, 10**6)


def _claimed_and_peak(monkeypatch, solve):
    """The bytes every memory test of ``solve`` claimed (largest), and tracemalloc's peak while solving."""
    claimed = []
    real = _resources.require_memory

    def record(nbytes, *args, **kwargs):
        claimed.append(nbytes)
        return real(nbytes, *args, **kwargs)

    monkeypatch.setattr(element, "require_memory", record)
    monkeypatch.setattr(periodic_module, "require_memory", record)
    tracemalloc.start()
    try:
        solve()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert claimed, "no memory test ran"
    return max(claimed), peak


@pytest.mark.parametrize("name", sorted(SOLVES))
@pytest.mark.parametrize("model, nt, ns", [("flapping", 400, 8), ("chain", 40, 6)])
def test_the_claimed_memory_is_a_lower_bound_of_the_peak(monkeypatch, name, model, nt, ns):
    system = rt.models.flapping() if model == "flapping" else blade_chain(4)
    if name == "march" and model == "chain":
        solve = lambda: rt.march(system, np.zeros(4), np.zeros(4), nt, ns)  # noqa: E731
    else:
        solve = lambda: SOLVES[name](system, nt, ns)  # noqa: E731
    claimed, peak = _claimed_and_peak(monkeypatch, solve)
    assert claimed <= peak, f"{name}: claimed {claimed} bytes, peak {peak}"


def test_the_claimed_memory_of_newton_is_a_lower_bound_of_the_peak(monkeypatch):
    claimed, peak = _claimed_and_peak(monkeypatch, lambda: rt.periodic(duffing(), 200, 8))
    assert claimed <= peak


@pytest.mark.parametrize("name", sorted(SOLVES))
def test_an_element_order_far_too_high_is_refused_naming_ns(name, monkeypatch):
    # the element tensors (nq ns^2) and the Gauss rule's eigenvalue problem (nq^2) do not depend on NT:
    # (1, 3000) asked numpy for 201 GiB, nq = 10^7 for 728 TiB, and nq = 40000 was killed by the kernel
    monkeypatch.setattr(element, "physical_memory", lambda: 2**30)
    with pytest.raises(InputError, match=r"ns = 3000 shape functions .*`ns` must be <= \d+ here"):
        SOLVES[name](rt.models.flapping(), 1, 3000)


def _clear_rule_caches():
    import rotortfe.basis as basis

    element._cached_weight_table.cache_clear()
    element._forcing_weights.cache_clear()
    for value in vars(basis).values():
        if hasattr(value, "cache_clear"):
            value.cache_clear()


@pytest.mark.parametrize("name", ["periodic", "floquet", "march"])
def test_the_bound_of_a_high_order_element_is_close_to_its_peak(name):
    """ns = 1000 passed the bound (3 nq ns^2 floats) and the kernel killed the process: the element
    weights were built from (nq, ns, ns) temporaries and held in two caches, 6-12 times 8 ns^3 at the
    peak.  Now the bound (2 nq ns^2) is a lower bound within 25 % of the measured peak."""
    ns = 160
    _clear_rule_caches()
    tracemalloc.start()
    try:
        SOLVES[name](rt.LinearSystem(1.0, 0.1, 2.0, 1.0), 4, ns)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    bound = element._rule_bytes(ns, ns)
    assert bound <= peak <= 1.25 * bound, (bound, peak)


def test_a_large_weight_table_is_shared_while_in_use_and_not_kept(monkeypatch):
    """Above TABLE_CACHE_BYTES the table is not cached (ns = nq = 400 held 2 GB for the rest of the process),
    and the condensation threads that ask for it at once get one table (each built its own: twice the peak)."""
    monkeypatch.setattr(element, "TABLE_CACHE_BYTES", 2**20)
    _clear_rule_caches()
    builds = []
    real = element._build_weight_table
    monkeypatch.setattr(element, "_build_weight_table", lambda ns, nq: builds.append((ns, nq)) or real(ns, nq))
    a = element._gemm_weights(60, 60, True)
    b = element._gemm_weights(60, 60, False)
    assert np.shares_memory(a, b) and builds == [(60, 60)]
    np.testing.assert_array_equal(a, real(60, 60))
    del a, b
    assert len(element._large_tables) == 0 and element._cached_weight_table.cache_info().currsize == 0
    r = rt.periodic(rt.LinearSystem(1.0, 0.1, 2.0, 1.0), 4, 60)
    assert r.q0[0] == pytest.approx(0.5, abs=1e-12) and len(element._large_tables) == 0


def test_the_largest_ns_and_nq_named_pass_and_one_more_is_refused(monkeypatch):
    memory = 2**30
    monkeypatch.setattr(element, "physical_memory", lambda: memory)
    for argument, nq_of in (("ns", lambda ns, x: None), ("nq", lambda ns, x: x)):
        with pytest.raises(InputError) as info:
            element.check_counts(1, 3000 if argument == "ns" else 8, 10**6 if argument == "nq" else None)
        largest = int(info.value.args[0].split(f"`{argument}` must be <= ")[1].split()[0])
        ns_of = (lambda x: x) if argument == "ns" else (lambda x: 8)
        element.check_counts(1, ns_of(largest), nq_of(8, largest) if argument == "nq" else None)
        with pytest.raises(InputError, match=rf"`{argument}` must be <= {largest} here"):
            element.check_counts(1, ns_of(largest + 1), nq_of(8, largest + 1) if argument == "nq" else None)
    with pytest.raises(InputError, match=r"`ns` must be <= "):  # ns alone too large: ns is named, not nq
        element.check_counts(1, 3000, 3000)


def test_shape_functions_and_fourier_collocation_far_too_large_are_refused(monkeypatch):
    # shape_functions([0.], 10**6) and fourier_periodic(n_harmonics=10**6) died in numpy's MemoryError
    import importlib

    basis = importlib.import_module("rotortfe.basis")
    reference = importlib.import_module("rotortfe.reference")
    monkeypatch.setattr(basis, "physical_memory", lambda: 2**30)
    monkeypatch.setattr(reference, "physical_memory", lambda: 2**30)
    with pytest.raises(InputError, match=r"ns = 100000 shape functions .*`ns` must be <= 5792 here"):
        rt.shape_functions([0.0], 10**5)
    with pytest.raises(InputError, match=r"`ns` must be <= 5792 here"):
        rt.nodes(10**5)
    with pytest.raises(InputError, match=r"n_harmonics = 100000 .*`n_harmonics` must be <= 2364 here"):
        rt.reference.fourier_periodic(rt.models.flapping(), n_harmonics=10**5)
    assert rt.shape_functions([0.0], 12)[0].shape == (1, 12)
    rt.reference.fourier_periodic(rt.models.flapping(), n_harmonics=20)


@pytest.mark.skipif(_resources.physical_memory() is None, reason="the machine's memory is unknown")
@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_a_march_of_far_too_many_revolutions_is_refused_naming_revolutions(model):
    # (the history of every revolution is kept: revolutions=10**12 marched for hours toward a MemoryError)
    system = rt.models.flapping() if model == "linear" else duffing()
    with pytest.raises(InputError, match=r"history of 1000000000000 revolutions .*`revolutions` must be <= \d+ here"):
        rt.march(system, [0.0], [0.0], 4, 8, revolutions=HUGE)


def test_the_largest_revolutions_named_pass_and_one_more_is_refused(monkeypatch):
    monkeypatch.setattr(element, "physical_memory", lambda: 2**22)
    with pytest.raises(InputError) as info:
        rt.march(rt.models.flapping(), [0.0], [0.0], 4, 8, revolutions=10**6)
    largest = int(info.value.args[0].split("`revolutions` must be <= ")[1].split()[0])
    assert 500 < largest < 10**4
    rt.march(rt.models.flapping(), [0.0], [0.0], 4, 8, revolutions=largest)
    with pytest.raises(InputError, match=rf"`revolutions` must be <= {largest} here"):
        rt.march(rt.models.flapping(), [0.0], [0.0], 4, 8, revolutions=largest + 1)


@pytest.mark.parametrize("model, nt, ns, revolutions", [("flapping", 4, 8, 3000), ("chain", 3, 6, 400),
                                                        ("duffing", 4, 6, 30)])
def test_the_claimed_history_of_a_march_is_a_lower_bound_of_the_peak(monkeypatch, model, nt, ns, revolutions):
    system = {"flapping": rt.models.flapping, "chain": lambda: blade_chain(4), "duffing": duffing}[model]()
    zeros = np.zeros(system.nd)
    claimed, peak = _claimed_and_peak(monkeypatch, lambda: rt.march(system, zeros, zeros, nt, ns, revolutions=revolutions))
    assert claimed <= peak, f"{model}: claimed {claimed} bytes, peak {peak}"
    assert claimed > 0.3 * peak  # (and not so low that it refuses nothing)
