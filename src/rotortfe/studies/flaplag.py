"""Flap-lag studies (the paper's Figs. 5-7): plain data for the notebooks, no drawing.

* :func:`response` / :func:`response_curves`: trimmed periodic response beta(psi),
  zeta(psi) over one revolution (Figs. 5, 6) with its harmonics.
* :func:`stability` / :func:`stability_sweep`: Floquet exponents of the equations
  linearized about the trimmed periodic response, two modes labelled flap and two lag
  by the degree of freedom that dominates their eigenvectors (Fig. 7).
* :func:`soft_vs_stiff`: the paper's conclusion (the soft in-plane rotor is more
  stable) checked on a sweep, with the numbers.
"""

import numpy as np
from scipy.optimize import linear_sum_assignment

from .. import _validate
from ..errors import ConvergenceError, InputError, InputTypeError
from ..floquet import floquet
from ..nonlinear import linearize
from ..models.flaplag import flap_lag_model
from ..models.trim import harmonics
from ..models.trim import trim as _trim

__all__ = [
    "classify_modes",
    "linearized",
    "periodic_harmonics",
    "response",
    "response_curves",
    "soft_vs_stiff",
    "stability",
    "stability_sweep",
    "trim_continued",
]

_TRIMS = ("propulsive", "moment")


def linearized(system, solution):
    """The LinearSystem of the perturbation equations about a periodic solution.

    C(psi) = dg/dq', K(psi) = dg/dq on ``solution.q(psi)``, ``solution.qdot(psi)``.
    :func:`rotortfe.linearize` on any solution with ``q`` and ``qdot`` (finite-element,
    Fourier or shooting).

    The coefficients are smooth only inside the elements of a finite-element
    ``solution`` (its q' jumps at their ends) and between the azimuths where the
    reverse-flow region reaches the blade root: analyse them on fixed meshes
    aligned with the solution's (as :func:`stability` does); error control
    (``floquet(lin, tol=...)``) is not reliable here (see "Limits" in
    :mod:`rotortfe.adaptive`).
    """
    return linearize(system, solution)


def periodic_harmonics(solution, period=2 * np.pi):
    """beta0, beta1c, beta1s, zeta0, zeta1c, zeta1s (rad) of a periodic flap-lag solution."""
    h0, hc, hs = harmonics(solution.q, period)
    return {"beta0": float(h0[0]), "beta1c": float(hc[0]), "beta1s": float(hs[0]),
            "zeta0": float(h0[1]), "zeta1c": float(hc[1]), "zeta1s": float(hs[1])}


def _winding(lin, vector, eta, nt, ns, dof):
    """Integer k such that Im(eta) + k is the rotating-frame frequency of the mode.

    The mode is x(psi) = exp(eta psi) p(psi) with p periodic; k is the winding number of
    the displacement component ``dof`` (the mode's label) of p over one period (marched
    with the time finite elements from the eigenvector's real and imaginary parts).
    The labelled component, not the largest at psi = 0: where coupling makes the lag
    mode's flap share the larger, the frequency of "the lag mode" would otherwise jump
    by an integer (1.52 -> 0.54 per rev between mu = 0.4 and 0.5 at gamma = 15,
    nu_zeta = 1.5).
    """
    from ..marching import march

    nd = lin.nd
    parts = []
    for part in (vector.real, vector.imag):
        res = march(lin, part[:nd], part[nd:], nt, ns)
        parts.append(res.q[:, dof])
    x = parts[0] + 1j * parts[1]
    p = x * np.exp(-eta * res.psi)
    turn = np.unwrap(np.angle(p))
    return int(np.round((turn[-1] - turn[0]) / (2 * np.pi)))


def _conjugate_pairs(eta):
    """Index pairs (k, j) of complex-conjugate exponents (a complex multiplier pair), each once."""
    pairs, used = [], set()
    for k in range(eta.size):
        if k in used or not np.isfinite(eta[k]) or abs(eta[k].imag) <= 1e-9 * max(1.0, abs(eta[k])):
            continue
        gaps = np.abs(eta - np.conj(eta[k]))
        gaps[[k, *used]] = np.inf
        j = int(np.argmin(gaps))
        if gaps[j] <= 1e-7 * max(1.0, abs(eta[k])):
            pairs.append((k, j))
            used.update((k, j))
    return pairs


def _join_pairs(eta, share, dof):
    """Give both members of every conjugate pair one label (in place), keeping two modes per dof.

    A pair's eigenvectors are conjugate, so their shares are equal, and the two are one
    oscillation: the assignment could still split them where a dof's two slots went to a real
    mode and a pair member (nu_zeta = 0.3, mu = 0.6: one pair listed as "flap, 0.613/rev" and
    "lag, 0.387/rev").  A split pair (a in dof d1 with x, b in d2 with y) is joined by moving
    a and b into d1 or d2 and x, y into the other, whichever keeps the larger sum of shares.
    """
    for _ in range(2 * len(eta)):  # each pass joins a split pair; moves can split another, rarely
        split = [(a, b) for a, b in _conjugate_pairs(eta) if dof[a] != dof[b]]
        if not split:
            return
        a, b = split[0]
        d1, d2 = dof[a], dof[b]
        x = next(k for k in range(len(dof)) if dof[k] == d1 and k != a)
        y = next(k for k in range(len(dof)) if dof[k] == d2 and k != b)
        keep1 = share[a, d1] + share[b, d1] + share[x, d2] + share[y, d2]
        keep2 = share[a, d2] + share[b, d2] + share[x, d1] + share[y, d1]
        pair_dof, other = (d1, d2) if keep1 >= keep2 else (d2, d1)
        dof[[a, b]], dof[[x, y]] = pair_dof, other


def classify_modes(exponents, eigenvectors, nd=2, names=("flap", "lag")):
    """Label the Floquet modes, two per dof, by the shares of their displacement eigenvectors.

    Each dof gets exactly two of the 2 ND modes (a conjugate pair, or two real
    exponents): the labelling that maximizes the sum of the labelled shares
    (``scipy.optimize.linear_sum_assignment`` with every dof as two slots), with the two
    members of a conjugate pair kept under one label (:func:`_join_pairs`).  Labelling
    each mode by its own largest share alone put all four flap-lag modes under "flap"
    where coupling is strong (gamma = 15, nu_zeta = 1.5, mu = 0.5: the lag pair's flap
    share is 0.60), so ``lag`` came out NaN and ``flap`` jumped to the lag mode's value.

    Parameters
    ----------
    exponents : array_like, shape (2 ND,), complex
    eigenvectors : array_like, shape (2 ND, 2 ND), complex
        Columns in the order of ``exponents``; the first ND rows are displacements.
    nd : int
    names : sequence of ND str

    Returns
    -------
    list of dict
        ``real``, ``imag`` (Im eta, modulo 1 in (-1/2, 1/2]), ``dof`` (a name), ``dof_index``, ``share``
        (|v_dof| / sum |v_i| over the displacement entries, for the labelled dof: below
        1 / ND where coupling makes the label a continuation rather than a dominance).
    """
    nd = _validate.count(nd, "nd", minimum=1)
    eta = np.asarray(exponents, dtype=complex)  # (may hold -inf: a zero multiplier)
    if eta.shape != (2 * nd,):
        raise InputError(f"`exponents` must have shape ({2 * nd},) for nd = {nd}, got {eta.shape}.")
    vec = _validate.array(eigenvectors, "eigenvectors", shape=(2 * nd, 2 * nd), allow_complex=True)
    if isinstance(names, str) or len(names) != nd:
        raise InputError(f"`names` must be a sequence of nd = {nd} names, got {names!r}.")
    mag = np.abs(vec[:nd]).T  # (modes, dofs)
    total = mag.sum(axis=1, keepdims=True)
    share = np.divide(mag, total, out=np.full_like(mag, 1.0 / nd), where=total > 0)
    modes, slots = linear_sum_assignment(-np.repeat(share, 2, axis=1))  # slot 2 d, 2 d + 1: dof d
    dof = np.empty(2 * nd, dtype=int)
    dof[modes] = slots // 2
    _join_pairs(eta, share, dof)
    return [{"real": float(eta[k].real), "imag": float(eta[k].imag), "dof": names[dof[k]], "dof_index": int(dof[k]),
             "share": float(share[k, dof[k]])} for k in range(2 * nd)]


#: Largest and smallest advance-ratio step of :func:`trim_continued`.
CONTINUATION_STEPS = (0.1, 0.01)


def trim_continued(mu, nu_zeta, trim_method="propulsive", **trim_kw):
    """:func:`rotortfe.models.trim`, continued from hover when the cold start fails.

    A cold trim (linear-theory start) at high advance ratio may not converge where a
    trim continued along mu does: nu_zeta = 2.0 and 0.3 at mu = 0.6 (moment and
    propulsive trim; the stiff rotor converges cold up to 0.55).  Then the trim is
    stepped from mu = 0 to ``mu``, each from the previous one (``start=``), in steps of
    at most 0.1, halved where a step fails, down to 0.01.  Where even that fails there is
    likely no trim on this branch: the ConvergenceError names the last advance ratio
    trimmed and its collective.  (The model has linear lift and no stall, so a trim that
    converges is not necessarily a flyable one: nu_zeta = 0.3, moment trim, takes
    theta0 = 0.78 rad at mu = 0.6.)

    ``start=`` (a Trim, in ``trim_kw``) starts the first attempt; where that fails, the
    continuation starts from it too when it is a trim of the same method and nu_zeta at a
    lower advance ratio, else from hover.
    """
    # (start= went on to the continuation's trims as well: "got multiple values for keyword 'start'")
    start = trim_kw.pop("start", None)
    try:
        return _trim(mu, nu_zeta, trim_method, start=start, **trim_kw)
    except ConvergenceError as cold:
        first_error = cold
    largest, smallest = CONTINUATION_STEPS
    rotor = flap_lag_model(getattr(start, "system", None))
    if (start is not None and start.method == trim_method and start.mu < mu
            and rotor is not None and rotor.nu_zeta == float(nu_zeta)):
        tr, at, step = start, start.mu, largest
    else:
        tr, at, step = _trim(0.0, nu_zeta, trim_method, **trim_kw), 0.0, largest
    while at < mu:
        target = min(float(mu), at + step)
        try:
            tr, at, step = _trim(target, nu_zeta, trim_method, start=tr, **trim_kw), target, min(largest, 2 * step)
        except ConvergenceError as exc:
            step /= 2
            if step < smallest:
                raise ConvergenceError(
                    f"no {trim_method} trim found at mu = {float(mu):g} for nu_zeta = {float(nu_zeta):g}: a cold start "
                    f"failed, and continuation from hover reached mu = {at:g} (collective theta0 = {tr.theta0:.3g} rad) "
                    f"but not mu = {target:g} in steps down to {smallest:g}; the rotor may have no trim on this branch "
                    f"there (lower mu, or another nu_zeta or trim method).  The cold start's error: {first_error}",
                    residual=getattr(exc, "residual", None)) from exc
    return tr


def response(mu, nu_zeta, trim_method="propulsive", n_psi=181, nt=8, ns=8, backend="auto", **trim_kw):
    """Trimmed periodic response over one revolution (Figs. 5, 6).

    Returns
    -------
    dict
        ``mu``, ``nu_zeta``, ``trim`` (method), ``psi_deg`` (n_psi,), ``beta``, ``zeta``
        (n_psi,) in rad, ``harmonics`` (beta0 ... zeta1s), ``controls`` (theta0, theta1c,
        theta1s, inflow, alpha, phi_s), ``backend``, ``trim_iterations`` and ``trim_result``
        (the :class:`~rotortfe.models.trim.Trim`, with the system and its periodic solution).
        The trim is :func:`trim_continued`'s (continued from hover where a cold start fails).
    """
    _validate.choice(trim_method, "trim_method", _TRIMS)
    n_psi = _validate.count(n_psi, "n_psi", minimum=2)
    tr = trim_continued(mu, nu_zeta, trim_method, backend=backend, nt=nt, ns=ns, **trim_kw)
    psi = np.linspace(0.0, 2 * np.pi, n_psi)
    q = tr.solution.q(psi)
    return {
        "mu": float(mu), "nu_zeta": float(nu_zeta), "trim": trim_method,
        "psi_deg": np.degrees(psi), "beta": q[:, 0], "zeta": q[:, 1],
        "harmonics": periodic_harmonics(tr.solution),
        "controls": {"theta0": tr.theta0, "theta1c": tr.theta1c, "theta1s": tr.theta1s,
                     "inflow": tr.inflow, "alpha": tr.alpha, "phi_s": tr.phi_s},
        "backend": tr.backend, "trim_iterations": tr.iterations, "trim_result": tr,
    }


def response_curves(mu_values=(0.2, 0.4), nu_zeta_values=(0.7, 1.4), trim_method="propulsive", **kw):
    """:func:`response` for every (mu, nu_zeta); a list of dicts, mu-major."""
    return [response(mu, nz, trim_method, **kw) for mu in mu_values for nz in nu_zeta_values]


def stability(mu, nu_zeta, trim_method="propulsive", nt=8, ns=8, backend="auto", resolve_frequency=True,
              **trim_kw):
    """Floquet exponents of the flap-lag blade linearized about its trimmed periodic response.

    The default mesh (nt, ns) = (8, 8) gives the paper's rotors (gamma = 5) to ~1e-9; at
    high advance ratio and Lock number the reverse-flow kinks inside the elements cost
    digits (gamma = 8, nu_zeta = 0.3, mu = 0.5: exponents 6e-6 and the response 6e-6 off
    against shooting at (8, 8), 1e-6 and 2e-7 at (16, 12), with a plateau near 1e-8 from
    (32, 12) on): compare with a finer mesh when more digits matter (the book uses nt = 16).
    The trim is :func:`trim_continued`'s (continued from hover where a cold start fails).

    Returns
    -------
    dict
        ``mu``, ``nu_zeta``, ``trim``, ``modes`` (list of dicts from :func:`classify_modes`,
        plus ``frequency``: the rotating-frame frequency per rev resolved from the
        eigenvector when ``resolve_frequency``), ``flap`` and ``lag``: the largest Re eta
        of the two modes labelled with that dof, ``max_real``, ``harmonics``,
        ``controls``.
    """
    return _stability(mu, nu_zeta, trim_method, nt, ns, backend, resolve_frequency, **trim_kw)[0]


def _stability(mu, nu_zeta, trim_method, nt, ns, backend, resolve_frequency, **trim_kw):
    """:func:`stability`'s dict and the Trim it linearized about."""
    _validate.choice(trim_method, "trim_method", _TRIMS)
    resolve_frequency = _validate.flag(resolve_frequency, "resolve_frequency")  # ('no' was taken as true)
    # continued from hover where the cold (or the sweep's previous-point) start fails, as response()
    # does: stability(0.4, 1.0) raised where response(0.4, 1.0) trimmed
    start, tr = trim_kw.pop("start", None), None
    if start is not None:
        try:
            tr = _trim(mu, nu_zeta, trim_method, backend=backend, nt=nt, ns=ns, start=start, **trim_kw)
        except ConvergenceError:
            pass  # the previous point does not lead here: from the cold start, then from hover
    if tr is None:
        tr = trim_continued(mu, nu_zeta, trim_method, backend=backend, nt=nt, ns=ns, **trim_kw)
    lin = linearized(tr.system, tr.solution)
    fl = floquet(lin, nt, ns)
    modes = classify_modes(fl.exponents, fl.eigenvectors)
    if resolve_frequency:
        for k, m in enumerate(modes):
            m["frequency"] = float(m["imag"] + _winding(lin, fl.eigenvectors[:, k], fl.exponents[k], nt, ns,
                                                        m["dof_index"]))
    best = {}
    for name in ("flap", "lag"):
        vals = [m["real"] for m in modes if m["dof"] == name]
        best[name] = float(max(vals)) if vals else float("nan")
    return {"mu": float(mu), "nu_zeta": float(nu_zeta), "trim": trim_method, "modes": modes,
            "flap": best["flap"], "lag": best["lag"], "max_real": float(fl.exponents.real[0]),
            "harmonics": periodic_harmonics(tr.solution),
            "controls": {"theta0": tr.theta0, "theta1c": tr.theta1c, "theta1s": tr.theta1s,
                         "inflow": tr.inflow, "alpha": tr.alpha, "phi_s": tr.phi_s}}, tr


def stability_sweep(mu_values, nu_zeta_values=(0.7, 1.4), trim_methods=("propulsive", "moment"), nt=8, ns=8,
                    backend="auto", resolve_frequency=False, **trim_kw):
    """Re eta of the flap and lag modes vs mu (Fig. 7) for every rotor and trim.

    Each trim after the first of a rotor starts from the previous advance ratio's
    (continuation, ``trim(..., start=)``), which follows one branch of trim solutions.
    On fine steps it is also cheaper than independent points (41 points over
    mu = 0-0.4, stiff rotor: 180 instead of 217 periodic solves, and no moment-trim
    derivatives); on coarse ones (11 points) it costs about the same (59 against 57).
    The results agree with independent :func:`stability` calls to within the trim
    tolerance.

    Returns
    -------
    dict
        ``mu`` (list), and for each trim method a dict keyed by ``str(nu_zeta)`` with
        lists ``flap``, ``lag``, ``max_real`` over mu and ``points`` (the per-mu results of
        :func:`stability`).
    """
    mus = _validate.array(np.atleast_1d(mu_values), "mu_values", shape=(None,))
    if np.any(mus < 0):  # checked before the first trim, not when the sweep reaches it
        raise InputError(f"`mu_values` must be >= 0, got {mus[mus < 0][0]} among them.")
    _validate.flag(resolve_frequency, "resolve_frequency")
    if "start" in trim_kw:
        raise InputTypeError("`start` is chosen by stability_sweep itself (the previous advance ratio's trim).")
    # a single value where a sequence is expected: a string would be iterated letter by letter
    if isinstance(trim_methods, str):
        trim_methods = (trim_methods,)
    nu_zeta_values = _validate.array(np.atleast_1d(nu_zeta_values), "nu_zeta_values", shape=(None,))
    out = {"mu": [float(m) for m in mus]}
    for method in trim_methods:
        _validate.choice(method, "trim_methods", _TRIMS)
    for method in trim_methods:
        per = {}
        for nz in nu_zeta_values:
            pts, previous = [], None
            for mu in mus:
                point, previous = _stability(mu, nz, method, nt, ns, backend, resolve_frequency, start=previous,
                                             **trim_kw)
                pts.append(point)
            per[str(float(nz))] = {"flap": [p["flap"] for p in pts], "lag": [p["lag"] for p in pts],
                                   "max_real": [p["max_real"] for p in pts], "points": pts}
        out[method] = per
    return out


def soft_vs_stiff(sweep, soft=0.7, stiff=1.4):
    """Compare the soft and stiff in-plane rotors of a stability sweep, mu by mu.

    Parameters
    ----------
    sweep : dict
        The result of :func:`stability_sweep`: trim method -> str(nu_zeta) -> per-mu lists.
    soft, stiff : float
        The lag frequencies (per rev) of the two rotors compared.

    Returns
    -------
    dict
        Keyed by trim method; each value a dict with

        - ``soft_lag``, ``stiff_lag``: the lag modes' Re eta, lists over mu;
        - ``soft_max_real``, ``stiff_max_real``: the largest Re eta of each rotor;
        - ``margin``: stiff_max_real - soft_max_real at every mu (positive: the soft
          rotor is the more stable one);
        - ``min_margin``: its minimum, and ``soft_more_stable``: whether it is positive.
    """
    if not isinstance(sweep, dict) or not any(isinstance(sweep.get(m), dict) for m in _TRIMS):
        # ({'moment': 3} raised a raw TypeError)
        raise InputTypeError(f"`sweep` must be the result of stability_sweep: a dict of trim method ({', '.join(_TRIMS)}) "
                             f"-> dict of str(nu_zeta) -> per-mu lists, got {sweep!r:.80}.")
    out = {}
    for method in _TRIMS:
        if not isinstance(sweep.get(method), dict):
            continue
        for nz in (soft, stiff):
            if str(float(nz)) not in sweep[method]:
                raise InputError(f"the sweep has no rotor with nu_zeta = {float(nz)} ({method} trim): it has "
                                 f"{', '.join(sweep[method])}; pass `soft` and `stiff` from those.")
        s = sweep[method][str(float(soft))]
        t = sweep[method][str(float(stiff))]
        margin = [b - a for a, b in zip(s["max_real"], t["max_real"])]
        out[method] = {"soft_lag": s["lag"], "stiff_lag": t["lag"], "soft_max_real": s["max_real"],
                       "stiff_max_real": t["max_real"], "margin": margin,
                       "min_margin": float(min(margin)), "soft_more_stable": bool(min(margin) > 0)}
    return out
