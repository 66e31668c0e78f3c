"""Benchmarks: rotortfe against the tools a user would pick today, at equal accuracy.

    python benchmarks/run.py            # full run (the 10^6 splu baseline takes ~30 s, ~9 GB)
    python benchmarks/run.py --quick    # CI-size smoke run (seconds; writes no file)
    python benchmarks/run.py --json out.json

Prints one table (our time, the baseline's time in the same run at the same
accuracy, the ratio, the accuracy each reached against the spectral/tight
reference) and writes every measurement to a JSON file (``--json``; a full run
of all rows defaults to benchmarks/results.json, the record the README cites).  Times are medians of repeated runs; in rows 1, 2
and 4 the final timings of ours and the baseline are interleaved
(:func:`paired_times`), so that drifts of a shared machine's speed hit both.  Rows:

1. periodic response of Eq. (49) to <= 1e-10 vs solve_ivp shooting (Eq. 50);
2. transition matrix of Eq. (49) to <= 1e-12 vs solve_ivp on the 2 columns;
3. scale: the blade chain (rotortfe.models.synthetic) in imposed periodicity,
   N = NS ND NT from 10^3 to 10^6, vs splu of the assembled matrix, each case
   in its own process (time, increase of peak RSS); ours condenses element
   chunks on worker threads (rotortfe.marching.condense_threads; splu has one
   thread), and the largest case is also timed with ROTORTFE_THREADS=1;
4. Floquet of the 100-blade chain (200 x 200 transition matrix) vs solve_ivp
   on 200 columns;
5. flap-lag: trim + nonlinear periodic response + Floquet at one mu vs the
   solve_ivp shooting reference (when rotortfe.models.flap_lag/trim exist);
6. rotortfe.sweep on 2 local workers vs 1.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import baselines

import rotortfe as rt
from rotortfe.floquet import floquet_decomposition
from rotortfe.marching import product, transfer_chunked
from rotortfe.models.synthetic import blade_chain
from rotortfe.reference import fourier_periodic


def median_time(f, repeat=7, min_seconds=0.05):
    """Median over ``repeat`` runs of the time per call (calls batched to >= min_seconds / repeat)."""
    t0 = time.perf_counter()
    f()
    once = max(time.perf_counter() - t0, 1e-7)
    number = max(1, int(min_seconds / repeat / once))
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            f()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times))


def paired_times(f_ours, f_base, repeat=7, min_seconds=0.05):
    """Median time per call of ``f_ours`` and of ``f_base``, their batches interleaved.

    On a shared machine the speed drifts within a run (seen here: the same
    row 1 gave 39x and 25x in two runs a minute apart). Alternating the two
    batches exposes both sides to the same conditions, so the ratio is steady
    even when the absolute times are not.
    """
    numbers = []
    for f in (f_ours, f_base):
        t0 = time.perf_counter()
        f()
        numbers.append(max(1, int(min_seconds / repeat / max(time.perf_counter() - t0, 1e-7))))
    times = ([], [])
    for _ in range(repeat):
        for f, number, out in zip((f_ours, f_base), numbers, times):
            t0 = time.perf_counter()
            for _ in range(number):
                f()
            out.append((time.perf_counter() - t0) / number)
    return float(np.median(times[0])), float(np.median(times[1]))


def paired(best, base, f_ours, f_base, **timing):
    """Re-time the chosen ``best`` and ``base`` interleaved (:func:`paired_times`); keep the first timings too."""
    if not best or not base:
        return
    best["seconds_unpaired"], base["seconds_unpaired"] = best["seconds"], base["seconds"]
    best["seconds"], base["seconds"] = paired_times(f_ours, f_base, **timing)


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def tolerances(loosest, tightest):
    """Tolerances 5, 3, 2, 1 x 10^k from ``loosest`` down to ``tightest`` (both powers of ten or 3 x one).

    Steps of 1.5-2x: a baseline given decades only was timed at up to 10x the tolerance it
    needed (row 1 took rtol 1e-9, the first of its list, where 2e-9 already met 1e-10: 6.4
    against 6.7 ms).
    """
    k_hi, k_lo = int(np.floor(np.log10(loosest) + 1e-9)), int(np.floor(np.log10(tightest) + 1e-9))
    grid = [m * 10.0**k for k in range(k_hi, k_lo - 1, -1) for m in (5, 3, 2, 1)]
    return tuple(float(f"{t:.0e}") for t in grid if tightest * (1 - 1e-9) <= t <= loosest * (1 + 1e-9))


def loosest_baseline(rtols, run, error, target, **timing):
    """The baseline at the loosest tolerance (first in ``rtols``) whose error meets ``target``.

    ``run(rtol)`` computes the baseline's answer, ``error(answer)`` its error
    against the reference; returns {"rtol", "error", "seconds"} or None.
    """
    for rtol in rtols:
        err = float(error(run(rtol)))
        if err <= target:
            return {"rtol": rtol, "error": err, "seconds": median_time(lambda: run(rtol), **timing)}
    return None


# --------------------------------------------------------------------------- rows 1, 2


def periodic_error(r, ref):
    """max over nodes of |q_h - q| / max|q| and over element ends of |q'_h - q'| / max|q'|."""
    q = ref.q(r.psi_nodes)
    v = ref.qdot(r.psi_ends)
    return max(rel(r.q_nodes, q), rel(r.qdot_ends, v))


def coarsest_meshes(error_of, target, nts=(1, 2, 4, 8), ns_range=range(4, 41)):
    """For each NT in ``nts``, the smallest NS whose ``error_of(nt, ns)`` meets ``target``: [(nt, ns, error)].

    The meshes are searched, not listed by hand: rows 1 and 2 then time the cheapest mesh of each
    NT that reaches the row's accuracy, as the baseline is timed at its loosest tolerance that does.
    (The lists before 2026-12-17 held (1, 24) for row 1, where (1, 23) already met 1e-10.)
    """
    found = []
    for nt in nts:
        for ns in ns_range:
            err = float(error_of(nt, ns))
            if err <= target:
                found.append((nt, ns, err))
                break
    return found


def row_periodic(quick, target=1e-10):
    system = rt.models.flapping()
    ref = fourier_periodic(system)
    grid = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    scale = np.array([np.max(np.abs(ref.q(grid))), np.max(np.abs(ref.qdot(grid)))])
    x_ref = np.array([ref.q0[0], ref.qdot0[0]])
    ours = []
    for nt, ns, err in coarsest_meshes(lambda nt, ns: periodic_error(rt.periodic(system, nt, ns), ref), target):
        t = median_time(lambda nt=nt, ns=ns: rt.periodic(system, nt, ns), repeat=5 if quick else 15)
        ours.append({"nt": nt, "ns": ns, "error": err, "seconds": t})
    best = min(ours, key=lambda o: o["seconds"])
    rhs = baselines.eq49_rhs()
    base = loosest_baseline(
        tolerances(1e-7, 1e-12),
        lambda rtol: baselines.eq49_shooting(rtol, rhs),
        lambda x: np.max(np.abs(x - x_ref) / scale),
        target, repeat=3 if quick else 7,
    )
    paired(best, base, lambda: rt.periodic(system, best["nt"], best["ns"]),
           lambda: baselines.eq49_shooting(base["rtol"], rhs), repeat=3 if quick else 9,
           min_seconds=0.05 if quick else 0.4)
    return {
        "row": 1, "name": "periodic Eq. 49 <= 1e-10", "target_ratio": 30.0,
        "ours": best, "ours_candidates": ours, "baseline": base,
        "ours_label": f"periodic(NT={best['nt']}, NS={best['ns']})",
        "baseline_label": f"solve_ivp DOP853 shooting rtol={base['rtol']:.0e}",
        "error_note": "ours: max over all nodes; baseline: state at psi = 0 (relative to max|q|, max|q'|)",
    }


def row_floquet(quick, target=1e-12):
    system = rt.models.flapping()
    Phi_ref = baselines.eq49_transition(2.3e-14)  # DOP853 at its tightest
    cross = rt.floquet(system, 8, 16).transition_matrix  # an independent method agrees to ~1e-14
    ours = []
    for nt, ns, err in coarsest_meshes(lambda nt, ns: rel(rt.floquet(system, nt, ns).transition_matrix, Phi_ref), target):
        t = median_time(lambda nt=nt, ns=ns: rt.floquet(system, nt, ns), repeat=5 if quick else 15)
        ours.append({"nt": nt, "ns": ns, "error": err, "seconds": t})
    best = min(ours, key=lambda o: o["seconds"])
    rhs = baselines.eq49_rhs()[0]
    base = loosest_baseline(
        tolerances(1e-9, 3e-14),
        lambda rtol: baselines.eq49_transition(rtol, rhs),
        lambda Phi: rel(Phi, Phi_ref),
        target, repeat=3 if quick else 7,
    )
    paired(best, base, lambda: rt.floquet(system, best["nt"], best["ns"]),
           lambda: baselines.eq49_transition(base["rtol"], rhs), repeat=3 if quick else 9,
           min_seconds=0.05 if quick else 0.4)
    return {
        "row": 2, "name": "transition matrix Eq. 49 <= 1e-12", "target_ratio": 20.0,
        "ours": best, "ours_candidates": ours, "baseline": base,
        "ours_label": f"floquet(NT={best['nt']}, NS={best['ns']})",
        "baseline_label": f"solve_ivp DOP853, 2 columns, rtol={base['rtol']:.0e}",
        "reference_check": rel(cross, Phi_ref),
    }


# --------------------------------------------------------------------------- row 3


def run_case(method, nd, ns, nt, timeout=600, **env_extra):
    cmd = [sys.executable, str(HERE / "scale_case.py"), method, str(nd), str(ns), str(nt)]
    env = dict(os.environ, **env_extra)
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, check=False)
    if out.returncode != 0:
        return {"method": method, "nd": nd, "ns": ns, "nt": nt, "failed": out.stderr[-2000:]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def extrapolate(cases, key, n_new):
    """Power-law fit of ``key`` over the last three cases that have it, evaluated at n_new unknowns."""
    pts = [(c["unknowns"], c["baseline"][key]) for c in cases if c["baseline"] and key in c["baseline"]][-3:]
    if len(pts) < 2:
        return None
    slope, icpt = np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)
    return float(np.exp(icpt + slope * np.log(n_new))), float(slope)


def best_of(method, nd, ns, nt, repeats):
    """Median time over ``repeats`` fresh processes; the RSS of the median run."""
    runs = [run_case(method, nd, ns, nt) for _ in range(repeats)]
    ok = [r for r in runs if "failed" not in r]
    if not ok:
        return runs[0]
    ok.sort(key=lambda r: r["seconds"])
    mid = dict(ok[len(ok) // 2])
    mid["all_seconds"] = [r["seconds"] for r in ok]
    mid["rss_increase_mb"] = float(np.median([r["rss_increase_mb"] for r in ok]))
    return mid


def row_scale(quick, skip_big_splu):
    ns, nd = 10, 10
    nts = (10, 100, 1000) if quick else (10, 30, 100, 300, 1000, 3000, 10000)
    along_nt = []
    for nt in nts:
        n = ns * nd * nt
        ours = best_of("structured", nd, ns, nt, 1 if (quick or nt >= 3000) else 3)
        if skip_big_splu and n > 3 * 10**5:
            base = None
        else:
            base = best_of("splu", nd, ns, nt, 1)
        agree = rel(ours["q0"], base["q0"]) if base and "q0" in base and "q0" in ours else None
        case = {"nt": nt, "unknowns": n, "ours": ours, "baseline": base, "agreement": agree,
                "dense_bytes": 8.0 * n * n}
        if nt == nts[-1]:  # the largest case once more with one condensation thread (splu has one)
            case["ours_one_thread"] = run_case("structured", nd, ns, nt, ROTORTFE_THREADS="1")
        if base is None or "seconds" not in base:  # splu could not (or was not asked to) factor it
            case["baseline_failed"] = base
            est = {k: extrapolate(along_nt, k, n) for k in ("seconds", "rss_increase_mb")}
            if est["seconds"]:
                case["baseline"] = {"seconds": est["seconds"][0], "rss_increase_mb": (est["rss_increase_mb"] or
                                    (None, None))[0], "extrapolated": True,
                                    "fit_exponents": [est["seconds"][1], (est["rss_increase_mb"] or (0, None))[1]]}
        along_nt.append(case)
    big = [c for c in along_nt if c["nt"] >= 100 and "seconds" in c["ours"]]
    exponent = None
    if len(big) >= 2:
        exponent = float(np.polyfit(np.log([c["nt"] for c in big]), np.log([c["ours"]["seconds"] for c in big]), 1)[0])
    nds = (1, 3, 10) if quick else (1, 3, 10, 30, 100)
    nt_fixed = 10 if quick else 100
    along_nd = []
    for k in nds:
        n = ns * k * nt_fixed
        ours = best_of("structured", k, ns, nt_fixed, 1)
        base = best_of("splu", k, ns, nt_fixed, 1)
        along_nd.append({"nd": k, "nt": nt_fixed, "unknowns": n, "ours": ours, "baseline": base,
                         "dense_bytes": 8.0 * n * n})
    return {"row": 3, "name": "scale (blade chain, NS=10)", "along_nt": along_nt, "growth_exponent_nt": exponent,
            "along_nd": along_nd, "targets": {"seconds_1e6": 5.0, "mb_1e6": 2048, "speedup": 5.0,
                                               "leaner": 4.0, "exponent": 1.1}}


# --------------------------------------------------------------------------- row 4


def row_floquet_chain(quick):
    nd = 20 if quick else 100
    system = blade_chain(nd).homogeneous()
    ref = rt.floquet(system, 16, 16).transition_matrix
    tight = baselines.transition_ivp(system, 1e-13)
    ref_check = rel(tight, ref)
    target = 1e-10
    cands = []
    for nt, ns in ((4, 8), (3, 9), (2, 11), (2, 12), (3, 10), (4, 9), (4, 10)):
        err = rel(rt.floquet(system, nt, ns).transition_matrix, ref)
        if err <= target:
            cands.append({"nt": nt, "ns": ns, "error": err,
                          "seconds": median_time(lambda nt=nt, ns=ns: rt.floquet(system, nt, ns), repeat=3 if quick else 5)})
    ours = min(cands, key=lambda o: o["seconds"]) if cands else None

    def ivp_floquet(rtol):
        # the same answer as rt.floquet: Phi and its eigen-decomposition (multipliers, exponents, modes)
        Phi = baselines.transition_ivp(system, rtol)
        return Phi, floquet_decomposition(Phi, system.period)

    base = loosest_baseline(
        tolerances(1e-8, 1e-12), ivp_floquet, lambda out: rel(out[0], ref), target, repeat=3, min_seconds=0,
    )
    paired(ours, base, lambda: rt.floquet(system, ours["nt"], ours["ns"]), lambda: ivp_floquet(base["rtol"]),
           repeat=3 if quick else 5, min_seconds=0)
    phi_only = None
    if ours and base:  # the transition matrix alone on both sides (no eigen-decomposition)
        phi_only = {
            "ours_seconds": median_time(lambda: product(transfer_chunked(system, ours["nt"], ours["ns"],
                                                                         forcing=False, nodal=False).T), repeat=5),
            "baseline_seconds": median_time(lambda: baselines.transition_ivp(system, base["rtol"]), repeat=3, min_seconds=0),
        }
    return {"row": 4, "name": f"Floquet blade chain ND={nd} ({2 * nd}x{2 * nd}) <= 1e-10", "target_ratio": 5.0,
            "ours": ours, "ours_candidates": cands, "baseline": base, "transition_matrix_only": phi_only,
            "ours_label": f"floquet(NT={ours['nt']}, NS={ours['ns']})" if ours else "-",
            "baseline_label": (f"solve_ivp DOP853, {2 * nd} columns, rtol={base['rtol']:.0e}, + the same eig of Phi"
                               if base else "-"),
            "reference": f"floquet(16, 16); solve_ivp rtol 1e-13 agrees to {ref_check:.1e}"}


# --------------------------------------------------------------------------- row 5


def row_flaplag(quick):
    try:
        import rotortfe.models.flaplag
        import rotortfe.models.trim  # noqa: F401
    except ImportError as exc:
        return {"row": 5, "name": "flap-lag", "skipped": f"not available: {exc}"}
    import flaplag_bench  # benchmarks/flaplag_bench.py

    return flaplag_bench.run(quick, median_time)


# --------------------------------------------------------------------------- row 6


def row_sweep(quick):
    import concurrent.futures as cf

    from rotortfe.studies.stability_map import flapping_max_real
    from rotortfe.sweep import grid_points

    n = 4 if quick else 8
    grid = {"mu": list(np.linspace(0.0, 2.0, n)), "gamma": list(np.linspace(2.0, 14.0, n)),
            "nt": [2000 if quick else 6000], "ns": [12]}
    runs = {1: [], 2: []}
    values = {}
    with cf.ProcessPoolExecutor(1) as one, cf.ProcessPoolExecutor(2) as two:
        pools = {1: one, 2: two}
        for workers, pool in pools.items():
            # warm up every worker (process start, BLAS pinning) outside the timing
            rt.sweep(flapping_max_real, {"mu": [0.1] * (2 * workers), "gamma": [5.0]}, executor=pool, progress=False)
        # the two pools' runs interleaved (as paired_times): a drift of the machine's speed
        # hits both (seen here: 1.5x and 2.0x from one-after-the-other runs an hour apart)
        for _ in range(1 if quick else 3):
            for workers, pool in pools.items():
                t0 = time.perf_counter()
                records = rt.sweep(flapping_max_real, grid, executor=pool, progress=False)
                runs[workers].append(time.perf_counter() - t0)
                values[workers] = [r.value for r in records]
    times = {workers: float(np.median(r)) for workers, r in runs.items()}
    assert values[1] == values[2]
    return {"row": 6, "name": f"sweep (mu, gamma) {len(grid_points(grid))} points", "target_ratio": 1.7,
            "ours": {"seconds": times[2], "workers": 2}, "baseline": {"seconds": times[1], "workers": 1},
            "ours_label": "rotortfe.sweep, 2 processes", "baseline_label": "rotortfe.sweep, 1 process"}


# --------------------------------------------------------------------------- table


def fmt_t(s):
    if s is None:
        return "-"
    return f"{s * 1e3:.3f} ms" if s < 1 else f"{s:.2f} s"


def print_table(results):
    lines = []
    head = f"{'row':<44} {'ours':>11} {'baseline':>11} {'ratio':>8} {'target':>7} {'err ours':>9} {'err base':>9}"
    lines.append(head)
    lines.append("-" * len(head))
    for r in results:
        if r.get("skipped"):
            lines.append(f"{r['row']}. {r['name']:<41} skipped: {r['skipped']}")
            continue
        if r["row"] == 3:
            for c in r["along_nt"] + r["along_nd"]:
                o, b = c["ours"], c["baseline"] or {}
                label = f"3. N={c['unknowns']:.0e} ND={c.get('nd', 10)} NT={c['nt']}"
                if b.get("extrapolated"):
                    label += " (splu extrap.)"
                ts, tb = o.get("seconds"), b.get("seconds")
                mo, mb = o.get("rss_increase_mb"), b.get("rss_increase_mb")
                ratio = f"{tb / ts:.1f}x" if ts and tb else "-"
                lean = f"{mb / mo:.1f}x" if mo and mb else "-"
                mem_o = f"{mo:.0f}" if mo is not None else "-"
                mem_b = f"{mb:.0f}" if mb is not None else "-"
                lines.append(f"{label:<44} {fmt_t(ts):>11} {fmt_t(tb):>11} {ratio:>8} {'5x':>7} "
                             f"RSS+ {mem_o}/{mem_b} MB ({lean} leaner, target 4x); dense route "
                             f"{c['dense_bytes'] / 2**30:.3g} GiB")
                one = c.get("ours_one_thread")
                if one and "seconds" in one:
                    versus = f", {tb / one['seconds']:.1f}x the baseline" if tb else ""
                    lines.append(f"{'':<6}ours with one condensation thread (ROTORTFE_THREADS=1): "
                                 f"{fmt_t(one['seconds'])}{versus}")
                failed = c.get("baseline_failed") or (b if "failed" in b else None)
                if failed:
                    lines.append(f"{'':<6}splu failed: {str(failed.get('failed', 'not run'))[-90:].strip()}")
            g = r["growth_exponent_nt"]
            lines.append(f"{'3. growth exponent in NT (NT >= 100)':<44} {g if g is None else round(g, 3)!s:>11}"
                         "  target <= 1.1")
            continue
        o, b = r["ours"], r["baseline"]
        ts, tb = (o or {}).get("seconds"), (b or {}).get("seconds")
        ratio = f"{tb / ts:.1f}x" if ts and tb else "-"
        eo = f"{o['error']:.1e}" if o and "error" in o else "-"
        eb = f"{b['error']:.1e}" if b and "error" in b else "-"
        lines.append(f"{str(r['row']) + '. ' + r['name']:<44} {fmt_t(ts):>11} {fmt_t(tb):>11} {ratio:>8} "
                     f"{r.get('target_ratio', '-')!s:>6}x {eo:>9} {eb:>9}")
        if "ours_label" in r:
            lines.append(f"{'':<6}ours: {r['ours_label']}; baseline: {r['baseline_label']}")
        if r.get("transition_matrix_only"):
            po = r["transition_matrix_only"]
            lines.append(f"{'':<6}transition matrix alone (no eig on either side): {fmt_t(po['ours_seconds'])} against "
                         f"{fmt_t(po['baseline_seconds'])}, {po['baseline_seconds'] / po['ours_seconds']:.1f}x")
        if "fig7_sweep_seconds" in r:
            lines.append(f"{'':<6}Fig. 7 sweep (2 rotors x 41 mu): {r['fig7_sweep_seconds']:.1f} s serial, "
                         f"{r['fig7_sweep_parallel_seconds']:.1f} s with rotortfe.sweep on {os.cpu_count()} "
                         f"processes ({r['fig7_sweep_parallel_failed']} failed points; target < 10 s)")
    text = "\n".join(lines)
    print(text)
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="CI-size smoke run")
    ap.add_argument("--json", default=None,
                    help="where to write the results (default: benchmarks/results.json for a full run of all rows; "
                         "a --quick or --rows run writes nothing unless given: it would replace the committed record)")
    ap.add_argument("--rows", default="1,2,3,4,5,6", help="comma-separated rows to run")
    ap.add_argument("--skip-big-splu", action="store_true", help="no splu baseline above 3e5 unknowns")
    ap.add_argument("--threads", type=int, default=1,
                    help="BLAS threads for ours and the baselines alike (default 1: on a shared 2-core "
                         "machine threaded BLAS only adds noise; the sweep row pins its workers to 1 anyway)")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=args.threads)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(args.threads)  # for the scale cases' subprocesses
    rows = {int(x) for x in args.rows.split(",") if x}
    results = []
    runners = {1: lambda: row_periodic(args.quick), 2: lambda: row_floquet(args.quick),
               3: lambda: row_scale(args.quick, args.skip_big_splu or args.quick),
               4: lambda: row_floquet_chain(args.quick), 5: lambda: row_flaplag(args.quick),
               6: lambda: row_sweep(args.quick)}
    for k in sorted(rows):
        t0 = time.perf_counter()
        load_before = os.getloadavg()[0]
        res = runners[k]()
        res["load_average_1min"] = [load_before, os.getloadavg()[0]]
        res["wall_seconds"] = time.perf_counter() - t0
        results.append(res)
        print(f"[row {k} done in {res['wall_seconds']:.1f} s]", file=sys.stderr, flush=True)
    table = print_table(results)
    from rotortfe.marching import condense_threads

    meta = {"quick": args.quick, "blas_threads": args.threads, "condense_threads": condense_threads(),
            "python": sys.version.split()[0], "numpy": np.__version__,
            "cpu_count": os.cpu_count(), "load_average": os.getloadavg(), "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out = args.json
    if out is None and not args.quick and rows == set(runners):
        out = str(HERE / "results.json")
    if out is None:
        print("results not written (a --quick or partial run; give --json to write them)")
        return
    Path(out).write_text(json.dumps({"meta": meta, "rows": results, "table": table}, indent=1, default=float))
    print(f"results written to {out}")


if __name__ == "__main__":
    main()
