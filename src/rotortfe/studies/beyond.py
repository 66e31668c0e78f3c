"""Studies of the "Beyond the paper" chapter: work-precision data and sparse scaling (plain data).

* :func:`work_precision`: error of the periodic state of Eq. (49) at psi = 0 against
  the spectral reference, and the time it took, for marching to the periodic state
  (the paper's Table 1 procedure), imposed periodicity, solve_ivp shooting
  (Eq. 50, :func:`rotortfe.reference.periodic_ivp`) and Fourier collocation
  (:func:`rotortfe.reference.fourier_periodic`), each over its own accuracy knob.
* :func:`scaling`: time of the imposed-periodicity solve of the blade chain along NT,
  structured route vs splu of the assembled matrix (the 'sparse' route).
"""

import time

import numpy as np

from .. import _validate
from ..errors import InputError
from .convergence import measured_meshes, paper_march
from ..models.flapping import flapping
from ..models.synthetic import blade_chain
from ..periodic import periodic
from ..reference import exponent_error, fourier_periodic, periodic_error, periodic_ivp, transition_matrix_ivp

__all__ = ["estimate_effectivity", "growth_exponent", "scaling", "state_error", "timed", "work_precision"]


def timed(f, repeat=3):
    """(result, median seconds over ``repeat`` calls of f()), after one call that is not timed.

    The untimed call takes the first-call costs (caches, fresh memory pages, thread start):
    without it the book's scaling plot had splu at 171 ms for N = 1000 and 71 ms for N = 3000.
    """
    repeat = _validate.count(repeat, "repeat", minimum=1)
    times = []
    out = f()
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def state_error(q0, qdot0, ref, scale):
    """max(|q0 - q0_ref| / max|q|, |q0' - q0'_ref| / max|q'|) for one-DOF states; ``scale`` = (max|q|, max|q'|)."""
    return float(max(abs(float(np.ravel(q0)[0]) - ref.q0[0]) / scale[0],
                     abs(float(np.ravel(qdot0)[0]) - ref.qdot0[0]) / scale[1]))


def work_precision(system=None, repeat=3):
    """Error vs time of four ways to the periodic response of Eq. (49) (paper's values by default).

    Returns
    -------
    dict
        method name -> list of dicts ``setting`` (str), ``error`` (relative, at psi = 0)
        and ``seconds`` (median of ``repeat``), for 'marching', 'imposed periodicity',
        'solve_ivp shooting', 'Fourier collocation'.
    """
    system = flapping() if system is None else system
    if getattr(system, "nd", 1) != 1:
        raise InputError(f"work_precision compares 1-DOF systems (Eq. 49 by default), got ND = {system.nd}.")
    ref = fourier_periodic(system)
    grid = np.linspace(0.0, system.period, 512, endpoint=False)
    scale = (float(np.max(np.abs(ref.q(grid)))), float(np.max(np.abs(ref.qdot(grid)))))
    out = {"marching": [], "imposed periodicity": [], "solve_ivp shooting": [], "Fourier collocation": []}
    for nt, ns in ((2, 4), (4, 5), (4, 6), (8, 6), (8, 8), (16, 8)):
        r, t = timed(lambda nt=nt, ns=ns: paper_march(system, nt, ns), repeat)
        out["marching"].append({"setting": f"NT={nt} NS={ns} ({r.revolutions} rev)",
                                "error": state_error(r.q_end, r.qdot_end, ref, scale), "seconds": t})
    for nt, ns in ((1, 4), (2, 4), (2, 6), (2, 8), (4, 8), (4, 10), (4, 12), (4, 14)):
        with measured_meshes():  # (the diagram plots each mesh's error)
            r, t = timed(lambda nt=nt, ns=ns: periodic(system, nt, ns), repeat)
        out["imposed periodicity"].append({"setting": f"NT={nt} NS={ns}",
                                           "error": state_error(r.q0, r.qdot0, ref, scale), "seconds": t})
    for rtol in (1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        r, t = timed(lambda rtol=rtol: periodic_ivp(system, rtol=rtol, atol=rtol * 1e-3), repeat)
        out["solve_ivp shooting"].append({"setting": f"rtol={rtol:.0e}",
                                          "error": state_error(r.q0, r.qdot0, ref, scale), "seconds": t})
    for h in (2, 3, 4, 6, 8, 10):
        r, t = timed(lambda h=h: fourier_periodic(system, n_harmonics=h), repeat)
        out["Fourier collocation"].append({"setting": f"H={h}",
                                           "error": state_error(r.q0, r.qdot0, ref, scale), "seconds": t})
    return out


def scaling(nts=(10, 30, 100, 300, 1000), nd=10, ns=10, sparse_max=300, repeat=3):
    """Solve time of the blade chain's periodic response along NT: structured vs splu ('sparse').

    Returns
    -------
    dict
        ``nt``, ``unknowns`` (N = NS ND NT), ``structured`` and ``sparse`` seconds (NaN
        above ``sparse_max`` elements), ``agreement`` max relative difference of q0.
    """
    if isinstance(nts, (str, bytes)) or not hasattr(nts, "__iter__"):
        raise InputError(f"`nts` must be a sequence of element counts, got {nts!r}.")
    system = blade_chain(nd)
    res = {"nt": [], "unknowns": [], "structured": [], "sparse": [], "agreement": []}
    for nt in nts:
        a, ta = timed(lambda nt=nt, ns=ns: periodic(system, nt, ns, method="structured"), repeat)
        if nt <= sparse_max:
            b, tb = timed(lambda nt=nt, ns=ns: periodic(system, nt, ns, method="sparse"), repeat)
            agree = float(np.max(np.abs(a.q0 - b.q0)) / np.max(np.abs(b.q0)))
        else:
            tb, agree = float("nan"), float("nan")
        res["nt"].append(int(nt))
        res["unknowns"].append(int(nt * ns * nd))
        res["structured"].append(ta)
        res["sparse"].append(tb)
        res["agreement"].append(agree)
    return res


def growth_exponent(x, t):
    """Least-squares slope of log t against log x (the growth exponent); x > 0, t > 0 where finite."""
    x = _validate.array(x, "x", shape=(None,))
    t = np.asarray(t, float)
    if t.shape != x.shape:
        raise InputError(f"`x` and `t` must have the same length, got {x.size} and {t.size}.")
    if np.any(x <= 0):
        raise InputError(f"`x` must be > 0 (sizes), got {x[x <= 0][0]}.")
    ok = np.isfinite(t) & (t > 0)
    if np.unique(x[ok]).size < 2:  # (polyfit's SVD failed with LAPACK's "DLASCL parameter 4 illegal")
        raise InputError(f"a growth exponent needs positive times at two sizes or more, got {int(ok.sum())} point(s).")
    return float(np.polyfit(np.log(x[ok]), np.log(t[ok]), 1)[0])


def estimate_effectivity(system, nts=(1, 2, 4), ns_range=(5, 20)):
    """The error estimates of error control against the true errors, mesh by mesh.

    For every (NT, NS), NT in ``nts`` and NS in ``ns_range`` (inclusive), the
    estimate that ``periodic(system, tol=...)`` accepts a mesh on
    (:func:`rotortfe.adaptive.periodic_estimate`) and that of
    ``floquet(system, tol=...)`` (2 x :func:`rotortfe.estimate.exponent_errors`),
    with the true errors against Fourier collocation and solve_ivp (rtol 1e-13).

    Returns
    -------
    list of dict
        Keys nt, ns, periodic_true, periodic_estimate, floquet_true, floquet_estimate.
    """
    from ..adaptive import _S_FLOQUET, _S_FLOQUET_NT1, periodic_estimate
    from ..estimate import exponent_errors, transition_correction
    from ..floquet import floquet

    if isinstance(ns_range, (str, bytes)) or len(ns_range) != 2:
        raise InputError(f"`ns_range` must be a pair (lo, hi) of shape-function counts, got {ns_range!r}.")
    lo, hi = (_validate.count(n, "ns_range", minimum=2) for n in ns_range)
    if hi < lo:
        raise InputError(f"`ns_range` must have lo <= hi, got {tuple(ns_range)}.")
    ref = fourier_periodic(system)
    Phi = transition_matrix_ivp(system)
    eta = np.log(np.linalg.eigvals(Phi).astype(complex)) / system.period
    out = []
    for nt in nts:
        nt = _validate.count(nt, "nts", minimum=1)
        for ns in range(lo, hi + 1):
            with measured_meshes():  # (the study reports each mesh's true error)
                r = periodic(system, nt, ns)
                f = floquet(system, nt, ns)
            factor = _S_FLOQUET_NT1 if nt == 1 else _S_FLOQUET
            f_est = factor * float(np.max(exponent_errors(f, transition_correction(system, nt, ns))))
            out.append({"nt": nt, "ns": ns, "periodic_true": periodic_error(r, ref),
                        "periodic_estimate": float(periodic_estimate(system, r)[0]),
                        "floquet_true": exponent_error(f.exponents, eta), "floquet_estimate": f_est})
    return out
