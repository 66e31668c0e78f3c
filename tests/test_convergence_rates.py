"""Observed h-convergence rates against the derived ones.

Derivation (documented in the book, chapter "Convergence"): with NS nodes the
trial space is continuous piecewise polynomials of degree p = NS - 1 and the
discrete equations are the Galerkin equations of Hamilton's weak form with test
functions of the same degree (v(h) = 0 in marching).  The error e = q - q_h is
orthogonal to the test space, so the element-end values, which are functionals
of e against the adjoint solution, are accurate to O(h^p) * O(h^p) = O(h^(2p))
(nodal superconvergence of continuous Galerkin time stepping); the Gauss rule
with NQ = NS = p + 1 points is exact to degree 2p + 1 and its own error,
O(h^(2p+2)) per element, does not spoil it.  Inside an element the best
approximation by degree-p polynomials limits displacement to O(h^(p+1)) and its
derivative to O(h^p).  The end velocities (from the end momentum, Eq. 34) are
end values too: O(h^(2p)).
"""

import numpy as np
import pytest

import rotortfe as rt

CASES = [(2, [32, 64, 128, 256]), (3, [16, 32, 64, 128]), (4, [8, 16, 32, 64])]


@pytest.fixture(scope="module")
def exact():
    return rt.reference.fourier_periodic(rt.models.flapping())


def rate(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


@pytest.mark.parametrize("ns, nts", CASES)
def test_h_convergence_rates(exact, ns, nts):
    s = rt.models.flapping()
    p = ns - 1
    E, V, I, D = [], [], [], []
    for nt in nts:
        r = rt.periodic(s, nt, ns)
        h = 2 * np.pi / nt
        ends = r.psi_ends[:-1]
        inside = (ends[:, None] + h * np.linspace(0.05, 0.95, 19)[None, :]).ravel()
        E.append(np.abs(r.q(ends) - exact.q(ends)).max())
        V.append(np.abs(r.qdot(ends) - exact.qdot(ends)).max())
        I.append(np.abs(r.q(inside) - exact.q(inside)).max())
        D.append(np.abs(r.qdot(inside) - exact.qdot(inside)).max())
    hs = 2 * np.pi / np.array(nts)
    got = {"end q": rate(hs, E), "end q'": rate(hs, V), "interior q": rate(hs, I), "interior q'": rate(hs, D)}
    want = {"end q": 2 * p, "end q'": 2 * p, "interior q": p + 1, "interior q'": p}
    for k in want:
        assert abs(got[k] - want[k]) < 0.25, f"NS={ns}: {k} rate {got[k]:.2f}, derived {want[k]}"
