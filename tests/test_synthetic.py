"""The synthetic blade chain (rotortfe.models.synthetic) and the structured route at scale."""

import sys

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.errors import InputError
from rotortfe.marching import element_transfer, transfer_chunked
from rotortfe.models.synthetic import blade_chain
from rotortfe.reference import fourier_periodic

periodic_module = sys.modules["rotortfe.periodic"]


def test_one_blade_is_eq49():
    chain = blade_chain(1, mu=0.3, coupling=0.7)
    ref = rt.models.flapping(mu=0.3)
    psi = np.linspace(0.0, 2 * np.pi, 17)
    for a, b in ((chain.damping, ref.damping), (chain.stiffness, ref.stiffness), (chain.forcing, ref.forcing)):
        np.testing.assert_allclose(a(psi), b(psi), rtol=1e-15, atol=1e-15)


def test_blades_are_phase_shifted_copies():
    nd = 4
    chain = blade_chain(nd, coupling=0.0)
    ref = rt.models.flapping()
    psi = np.array([0.3, 1.7])
    for k in range(nd):
        shifted = psi + 2 * np.pi * k / nd
        np.testing.assert_allclose(chain.damping(psi)[:, k, k], ref.damping(shifted)[:, 0, 0], rtol=1e-14)
        np.testing.assert_allclose(chain.forcing(psi)[:, k], ref.forcing(shifted)[:, 0], rtol=1e-14)
    # uncoupled: the periodic response of blade k is blade 0's, delayed by a quarter period per blade
    r = rt.periodic(chain, 8, 8)
    q = r.q(psi)
    q0 = r.q(psi + 2 * np.pi / nd)[:, 0]
    np.testing.assert_allclose(q[:, 1], q0, rtol=1e-10)


def test_coupling_is_a_symmetric_laplacian():
    chain = blade_chain(5, mu=0.0, coupling=0.4)
    K = chain.stiffness(np.zeros(1))[0]
    np.testing.assert_allclose(K, K.T)
    np.testing.assert_allclose(K.sum(axis=1), np.full(5, 1.0))  # the springs add no net force on a uniform deflection
    assert np.count_nonzero(np.triu(K, 2)) == 0


@pytest.mark.parametrize("nd", [3, 6])
def test_chain_is_stable(nd):
    assert rt.floquet(blade_chain(nd, mu=0.4), 8, 8).max_real < 0.0


def test_periodic_response_matches_fourier():
    chain = blade_chain(3, mu=0.35, coupling=0.5)
    r = rt.periodic(chain, 8, 10)
    ref = fourier_periodic(chain)
    q = ref.q(r.psi_nodes)
    assert np.max(np.abs(r.q_nodes - q)) / np.max(np.abs(q)) < 1e-8


def test_arguments():
    with pytest.raises(InputError, match="nd"):
        blade_chain(0)
    with pytest.raises(InputError, match="mu"):
        blade_chain(3, mu=0.8)
    with pytest.raises(InputError, match="coupling"):
        blade_chain(3, coupling=-1.0)


def test_a_chain_too_large_for_memory_is_refused_with_the_largest_nd(monkeypatch):
    """nd = 10^7 raised numpy's MemoryError (728 TiB) from inside the model."""
    import importlib

    synthetic = importlib.import_module("rotortfe.models.synthetic")
    monkeypatch.setattr(synthetic, "physical_memory", lambda: 24 * 200**2)  # 24 nd^2 bytes fit up to nd = 200
    with pytest.raises(InputError, match=r"blade_chain\(nd = 10000000\).*`nd` must be <= 200 here"):
        blade_chain(10**7)
    with pytest.raises(InputError, match=r"`nd` must be <= 200 here"):
        blade_chain(201)
    assert blade_chain(200).nd == 200  # the largest allowed is built


# --- the structured route on the chain: chunked condensation and the cyclic solve ---


def test_chunked_transfer_equals_unchunked():
    chain = blade_chain(4)
    full = element_transfer(chain, 12, 5)
    chunked = transfer_chunked(chain, 12, 5, chunk_bytes=1)  # one element per chunk
    for a, b in ((full.T, chunked.T), (full.g, chunked.g), (full.Y, chunked.Y)):
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-15)
    assert chunked.matrices is None


@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_structured_route_equals_assembled(method):
    chain = blade_chain(3, coupling=0.3)
    a = rt.periodic(chain, 10, 5, method="structured")
    b = rt.periodic(chain, 10, 5, method=method)
    np.testing.assert_allclose(a.q_nodes, b.q_nodes, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(a.qdot_ends, b.qdot_ends, rtol=1e-11, atol=1e-13)


def test_cyclic_lu_equals_shooting(monkeypatch):
    chain = blade_chain(3, coupling=0.3)
    shooting = rt.periodic(chain, 10, 5)
    monkeypatch.setattr(periodic_module, "CLOSURE_TOL", -1.0)  # always take the block-cyclic LU
    lu = rt.periodic(chain, 10, 5)
    np.testing.assert_allclose(lu.q_nodes, shooting.q_nodes, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(lu.qdot_ends, shooting.qdot_ends, rtol=1e-12, atol=1e-14)


def test_growing_solutions_stay_accurate():
    # negative damping: homogeneous solutions grow by ~1e7 per period; the structured route
    # must agree with sparse LU of the assembled matrix (which never marches)
    system = rt.LinearSystem(
        np.eye(1),
        lambda p: (-3.0 + np.sin(p))[:, None, None],
        lambda p: (1.0 + 0.3 * np.cos(p))[:, None, None],
        lambda p: np.cos(p)[:, None],
    )
    a = rt.periodic(system, 64, 6)
    b = rt.periodic(system, 64, 6, method="sparse")
    assert np.max(np.abs(a.transition_matrix)) > 1e6
    np.testing.assert_allclose(a.q_nodes, b.q_nodes, rtol=1e-10, atol=1e-12 * np.abs(b.q_nodes).max())


@pytest.mark.parametrize("seed", [3, 8101, 9401])
def test_random_system_is_reproducible_and_stable(seed):
    from rotortfe.models.synthetic import random_system

    a, b = random_system(seed), random_system(seed)
    psi = np.linspace(0.0, 2 * np.pi, 9)
    assert 1 <= a.nd <= 3 and np.array_equal(a.M, b.M)
    for name in ("damping", "stiffness", "forcing"):
        assert np.array_equal(getattr(a, name)(psi), getattr(b, name)(psi))
    assert rt.floquet(a, 4, 10).max_real < 0.0  # damped: the periodic response is unique
