"""Row 5 of benchmarks/run.py: flap-lag trim + nonlinear periodic response + Floquet at one mu.

Ours: rotortfe.studies.flaplag.stability (trim with the finite-element periodic
solver, linearization about the trimmed orbit, Floquet by element transfer maps).
Baseline: the same trim with rotortfe.reference_nonlinear's solve_ivp shooting
(backend='shooting', DOP853 rtol 1e-12, Newton on the initial state; its monodromy
matrix of the variational equations gives the exponents).  The shooting result is
also the accuracy reference: ours is compared with it on the controls and exponents.
"""

import time

import numpy as np

MU, NU_ZETA = 0.3, 1.4


def _exponents_sorted(eta):
    eta = np.asarray(eta, dtype=complex)
    return eta[np.lexsort((eta.imag, eta.real))]


def run(quick, median_time):
    from rotortfe.models.trim import trim
    from rotortfe.studies.flaplag import stability, stability_sweep

    def ours():
        return stability(MU, NU_ZETA, backend="tfe", resolve_frequency=False)

    t_ours = median_time(ours, repeat=3 if quick else 5, min_seconds=0)
    st = ours()
    eta_ours = _exponents_sorted([complex(m["real"], m["imag"]) for m in st["modes"]])
    out = {"row": 5, "name": f"flap-lag trim+periodic+Floquet mu={MU}", "target_ratio": 10.0,
           "ours": {"seconds": t_ours}, "ours_label": "studies.flaplag.stability (tfe, NT=8, NS=8)",
           "baseline_label": "trim(backend='shooting'), solve_ivp DOP853 rtol 1e-12"}
    if quick:
        out["baseline"] = None
        out["note"] = "--quick: the shooting baseline (~1 min) is skipped"
    else:
        t0 = time.perf_counter()
        ref = trim(MU, NU_ZETA, backend="shooting")
        t_base = time.perf_counter() - t0
        eta_ref = _exponents_sorted(ref.solution.exponents)
        controls = np.array([st["controls"][k] for k in ("theta0", "theta1c", "theta1s")])
        controls_ref = np.array([ref.theta0, ref.theta1c, ref.theta1s])
        out["baseline"] = {"seconds": t_base, "runs": 1}
        out["ours"]["error"] = float(max(np.max(np.abs(eta_ours - eta_ref)), np.max(np.abs(controls - controls_ref))))
        out["ours"]["error_what"] = "max |eta - eta_shooting| and |controls - controls_shooting| (rad)"
        # the whole Fig. 7 sweep: two rotors x 41 advance ratios (propulsive trim)
        mus = np.linspace(0.0, 0.4, 41)
        t0 = time.perf_counter()
        stability_sweep(mus, (0.7, 1.4), ("propulsive",))
        out["fig7_sweep_seconds"] = time.perf_counter() - t0
        out["fig7_target_seconds"] = 10.0
        # the same 82 points with rotortfe.sweep on the local cores
        import rotortfe as rt

        grid = [{"mu": float(m), "nu_zeta": nz, "trim_method": "propulsive", "resolve_frequency": False}
                for nz in (0.7, 1.4) for m in mus]
        t0 = time.perf_counter()
        records = rt.sweep(stability, grid, progress=False)
        out["fig7_sweep_parallel_seconds"] = time.perf_counter() - t0
        out["fig7_sweep_parallel_failed"] = sum(not r.ok for r in records)
    return out
