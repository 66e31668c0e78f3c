"""A posteriori error estimate of a discrete periodic response by hierarchical bubbles.

The discrete displacement q_h is, in every element, a polynomial of degree
NS-1.  Its error e = q - q_h satisfies, for every test function v that vanishes
at both ends of the element (so that the end momenta of Eq. 14 drop out),

    B(e, v) = R(v) = -int v^T F dpsi - B(q_h, v),                       (Eqs. 13, 14)

with B the bilinear form of Eq. (13).  Restricting e and v to the next
``extra`` hierarchical bubbles phi_m = P_m - P_(m-2), m = NS, ..., NS+extra-1
(P_m Legendre polynomials in the reference coordinate, phi_m(+-1) = 0), gives
one small dense system per element,

    sum_(m, b) B(phi_m e_b, phi_n e_a) c_(m, b) = R(phi_n e_a),

of size extra*ND: NT independent solves, batched.  The correction
e_b = sum c_(m, b) phi_m e_b is the part of the error that the next degrees
would remove; its values at the element nodes estimate the nodal error of q_h.
Nothing global is solved again, so the estimate costs O(NT (NS + extra) ND^2)
for the residual and O(NT (extra ND)^3) for the local systems, against the
O(NT (NS ND)^3) of the condensation it checks.

Measured (``rotortfe.adaptive``): on random 1-3 DOF systems, Eq. (49) and
blade_chain, for true errors between 1e-11 and 1e-3, with extra = 2 the
true error max_nodes |q_h - q| / max|q| is 0.83 to 2.7 times the estimate
``max_nodes |e_b| / max|q_h|`` in 98 % of the cases with NT = 1 and 0.91 to 1.4
times with NT = 2 (worst 4.8 and 3.0, coarse meshes).  One bubble (extra = 1)
spreads twice as wide; three or four change little.  It is an estimate, not a bound: like every
residual estimate it assumes the next degrees carry the error, which fails for
coefficients with a kink inside an element (see :mod:`rotortfe.adaptive`).
"""

from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as npleg

from . import _validate
from .basis import gauss_points, shape_functions
from .basis import nodes as basis_nodes
from .element import system_period

__all__ = ["bubble_correction"]


@lru_cache(maxsize=64)
def _bubbles(ns, extra, nq):
    """phi_m = P_m - P_(m-2), m = ns..ns+extra-1, and d/dtau: at nq Gauss points and at the ns nodes.

    Returns (tau, w, phi, dphi, phi_nodes, H, dH): Gauss points and weights (nq,),
    bubbles and their tau-derivatives there (nq, extra), bubbles at the element
    nodes (ns, extra), and the element shape functions at the Gauss points (nq, ns).
    """
    tau, w = gauss_points(nq)
    top = ns + extra - 1
    eye = np.eye(top + 1)
    m = np.arange(ns, ns + extra)
    coef = eye[m] - eye[m - 2]  # (extra, top+1): Legendre series of each bubble
    phi = npleg.legval(tau, coef.T).T  # (nq, extra)
    dcoef = np.stack([npleg.legder(c) for c in coef], axis=0)
    dphi = npleg.legval(tau, dcoef.T).T
    phi_nodes = npleg.legval(basis_nodes(ns), coef.T).T
    H, dH = shape_functions(tau, ns)
    out = (tau, w, phi, dphi, phi_nodes, H, dH)
    for a in out:
        a.setflags(write=False)
    return out


def bubble_correction(system, element_nodes, *, extra=2, forcing=True):
    """Hierarchical-bubble estimate of the error of a discrete solution, element by element.

    Parameters
    ----------
    system : LinearSystem
        The system the discrete solution belongs to (period T, NT uniform elements).
    element_nodes : ndarray, shape (NT, NS, ND)
        Nodal displacements of the discrete solution per element (node 0 = element start),
        e.g. :attr:`rotortfe.periodic.PeriodicResult.element_nodes`.
    extra : int
        Number of bubbles (degrees NS .. NS+extra-1) per element; 2 by default.
    forcing : bool
        Include F(psi) in the residual (False for homogeneous solutions).

    Returns
    -------
    coefficients : ndarray, shape (NT, extra, ND)
        Bubble coefficients c_(m, d) of the correction per element.
    at_nodes : ndarray, shape (NT, NS, ND)
        The correction at the element nodes (zero at both ends), in the units of q.
    """
    period = system_period(system)  # InputTypeError unless a LinearSystem
    nd = system.nd
    element_nodes = _validate.array(element_nodes, "element_nodes", shape=(None, None, nd))
    nt, ns, _ = element_nodes.shape
    _validate.count(nt, "element_nodes.shape[0] (NT)", minimum=1)
    _validate.count(ns, "element_nodes.shape[1] (NS)", minimum=2)
    extra = _validate.count(extra, "extra", minimum=1, maximum=8)
    nq = ns + extra + 1  # exact for the polynomial part of every integrand below
    tau, w, phi, dphi, phi_nodes, H, dH = _bubbles(ns, extra, nq)
    h = period / nt
    jac = 0.5 * h  # dpsi = jac dtau
    psi = (h * np.arange(nt)[:, None] + jac * (tau[None, :] + 1.0)).reshape(-1)
    C = system.damping(psi).reshape(nt, nq, nd, nd)
    K = system.stiffness(psi).reshape(nt, nq, nd, nd)
    q = np.einsum("gj,ejd->egd", H, element_nodes)
    dq = np.einsum("gj,ejd->egd", dH, element_nodes) / jac
    dphi = dphi / jac
    wphi = jac * w[:, None] * phi  # (nq, extra): weights of the integrals against phi_n
    wdphi = jac * w[:, None] * dphi
    # R(phi_n e_a) = -int phi_n F_a - int (phi_n' (M q')_a - phi_n (C q' + K q)_a)
    load = np.einsum("egab,egb->ega", C, dq) + np.einsum("egab,egb->ega", K, q)
    if forcing and system.has_forcing:
        load -= system.forcing(psi).reshape(nt, nq, nd)
    R = np.einsum("gn,ega->ena", wphi, load) - np.einsum("gn,egb,ab->ena", wdphi, dq, system.M)
    # A[(n, a), (m, b)] = B(phi_m e_b, phi_n e_a)
    A = -np.einsum("gn,gm,egab->enamb", wphi, dphi, C) - np.einsum("gn,gm,egab->enamb", wphi, phi, K)
    A += np.einsum("gn,gm,ab->namb", wdphi, dphi, system.M)[None]
    k = extra * nd
    c = np.linalg.solve(A.reshape(nt, k, k), R.reshape(nt, k, 1)).reshape(nt, extra, nd)
    return c, np.einsum("jm,emd->ejd", phi_nodes, c)
