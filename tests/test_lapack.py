"""The GIL-free band LU (rotortfe._lapack) against scipy's f2py LAPACK wrappers."""

import threading

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.linalg.lapack import dgbsv

from rotortfe import _lapack


def band_system(n=60, kl=3, ku=2, nrhs=5, seed=0):
    rng = np.random.default_rng(seed)
    ab = np.zeros((2 * kl + ku + 1, n), order="F")
    ab[kl:] = rng.standard_normal((kl + ku + 1, n))
    b = np.asfortranarray(rng.standard_normal((n, nrhs)))
    A = np.zeros((n, n))
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            A[i, j] = ab[kl + ku + i - j, j]
    return ab, b, A


def test_the_pointers_are_bound_on_this_scipy():
    # if scipy changes the C signatures, the fallback keeps results right but loses the parallel
    # speed-up of the banded condensation: this test says so
    assert _lapack.RELEASES_GIL


@pytest.mark.parametrize("bound", [True, False])
def test_solve_is_scipys_gbsv_bit_for_bit(bound, monkeypatch):
    if not bound:
        monkeypatch.setattr(_lapack, "_BOUND", None)
    ab, b, A = band_system()
    kl, ku = 3, 2
    _, _, x_ref, info_ref = dgbsv(kl, ku, ab.copy(order="F"), b.copy(order="F"))
    lu, piv, info = _lapack.gbtrf(ab.copy(order="F"), kl, ku)
    assert info == info_ref == 0
    assert piv.dtype == np.intc and piv.min() >= 1  # LAPACK's 1-based interchanges either way
    x = _lapack.gbtrs(lu, kl, ku, b.copy(order="F"), piv)
    assert np.array_equal(x, x_ref)
    assert np.allclose(A @ x, b, rtol=0, atol=1e-10 * np.abs(b).max() * np.linalg.cond(A))
    xt = _lapack.gbtrs(lu, kl, ku, b.copy(order="F"), piv, transpose=True)
    assert np.allclose(xt, sla.solve(A.T, b), rtol=1e-10, atol=1e-10)


def test_exactly_singular_band_reports_the_zero_pivot():
    ab, _, _ = band_system(n=10, kl=1, ku=1)
    ab[:, 4:] = 0.0  # columns 4.. zero: U[4, 4] = 0
    _, _, info = _lapack.gbtrf(ab, 1, 1)
    assert info == 5


def test_in_place_and_argument_checks():
    ab, b, _ = band_system(n=20, kl=2, ku=2, nrhs=3)
    lu, piv, _ = _lapack.gbtrf(ab, 2, 2)
    assert lu is ab
    assert _lapack.gbtrs(lu, 2, 2, b, piv) is b
    with pytest.raises(TypeError, match="Fortran-ordered"):
        _lapack.gbtrf(np.ascontiguousarray(ab), 2, 2)
    with pytest.raises(ValueError, match="2 kl \\+ ku \\+ 1 = 10"):
        _lapack.gbtrf(np.asfortranarray(ab[:6]), 3, 3)
    with pytest.raises(TypeError, match="`b`"):
        _lapack.gbtrs(lu, 2, 2, np.ascontiguousarray(b), piv)
    with pytest.raises(TypeError, match="`piv`"):
        _lapack.gbtrs(lu, 2, 2, b, piv.astype(np.int64))


def test_threads_get_the_same_answers():
    systems = [band_system(n=400, kl=8, ku=8, nrhs=40, seed=s) for s in range(4)]
    serial = []
    for ab, b, _ in systems:
        lu, piv, _ = _lapack.gbtrf(ab.copy(order="F"), 8, 8)
        serial.append(_lapack.gbtrs(lu, 8, 8, b.copy(order="F"), piv))
    threaded = [None] * 4

    def run(k):
        ab, b, _ = systems[k]
        lu, piv, _ = _lapack.gbtrf(ab.copy(order="F"), 8, 8)
        threaded[k] = _lapack.gbtrs(lu, 8, 8, b.copy(order="F"), piv)

    workers = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    for a, b in zip(serial, threaded):
        assert np.array_equal(a, b)


def test_banded_condensation_is_the_same_through_the_fallback(monkeypatch):
    # the floquet and periodic routes of a narrow-coupled chain run the band LU (and floquet(tol=)'s
    # transposed solves); scipy's f2py wrappers, used when the pointers cannot be bound, agree bit for bit
    import rotortfe as rt
    from rotortfe import marching

    system = rt.models.blade_chain(20)
    assert marching.banded_pays(8, 20, 1, 1)  # (so that this test exercises the band route)
    bound = rt.periodic(system, 6, 8), rt.floquet(system, tol=1e-6)
    monkeypatch.setattr(_lapack, "_BOUND", None)
    fallback = rt.periodic(system, 6, 8), rt.floquet(system, tol=1e-6)
    assert np.array_equal(bound[0].q_nodes, fallback[0].q_nodes)
    assert np.array_equal(bound[0].qdot_ends, fallback[0].qdot_ends)
    assert np.array_equal(bound[1].exponents, fallback[1].exponents)
    assert bound[1].error_estimate == fallback[1].error_estimate
