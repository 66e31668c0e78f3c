"""The benchmark script runs and each side reaches the accuracy its row asks for.

Speed is not asserted here (no timed assertions in unit tests): the ratios are
printed by ``python benchmarks/run.py`` on the full sizes.  This smoke run keeps
the script working and checks the *accuracy* half of every row: ours and the
baseline are compared at equal accuracy only if both really reach it.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ACCURACY = {1: 1e-10, 2: 1e-12, 4: 1e-10}


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "results.json"
    run = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--rows", "1,2,4", "--json", str(out)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout, json.loads(out.read_text())


def test_table_is_printed_with_every_row(quick):
    stdout, data = quick
    for row in ACCURACY:
        assert any(line.startswith(f"{row}. ") for line in stdout.splitlines()), stdout
    assert data["meta"]["quick"] is True


@pytest.mark.parametrize("row", sorted(ACCURACY))
def test_both_sides_reach_the_row_accuracy(quick, row):
    _, data = quick
    entry = [r for r in data["rows"] if r["row"] == row][0]
    assert entry["ours"]["error"] <= ACCURACY[row], entry
    assert entry["baseline"]["error"] <= ACCURACY[row], entry
    assert entry["ours"]["seconds"] > 0 and entry["baseline"]["seconds"] > 0


# the error-control study (benchmarks/error_control.py, about a minute): every case must meet tol;
# the cases above 2x the cheapest fixed mesh may not grow in number (a ratchet on the
# counts measured when the bubble and dual-weighted estimates landed).  Re-based once, for
# hold-out and new floquet (5 -> 6, 12 -> 14): numpy 2.4's np.negative(out=) had corrupted the
# (NT, NS) = (1, 8) meshes, so the cheapest fixed mesh of three Eq. 49 cases was measured too
# dear; with (1, 8) computed right the same searches ((1, 5), (1, 12) or (1, 13)) cost 2.12 and
# 2.25 times it.  The searches themselves did not change.
OVER_2X_AT_MOST = {("development", "periodic"): 1, ("development", "floquet"): 0, ("fresh", "periodic"): 2,
                   ("fresh", "floquet"): 1, ("hold-out", "periodic"): 6, ("hold-out", "floquet"): 6,
                   ("final", "periodic"): 12, ("final", "floquet"): 12, ("new", "periodic"): 16, ("new", "floquet"): 14}


def test_error_control_study_meets_tol_everywhere(tmp_path):
    out = tmp_path / "cases.json"
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "error_control.py"), "--json", str(out)],
                         capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    cases = json.loads(out.read_text())
    assert len(cases) == 2 * 8 * (9 + 11 + 26 + 34 + 36)
    assert all(c["true_error"] <= c["tol"] for c in cases)
    for (name, kind), limit in OVER_2X_AT_MOST.items():
        ratios = [c["ratio"] for c in cases if c["set"] == name and c["kind"] == kind]
        assert sum(r > 2.0 for r in ratios) <= limit, (name, kind)
        assert sorted(ratios)[len(ratios) // 2] <= 1.75, (name, kind)  # median


# the "broad" set (benchmarks/error_control.py --sets broad, 1-2 minutes): a wider family made after the
# search was fixed.  No returned result may exceed tol; the cases above 2x and the refusals (tol below
# the exponents' roundoff floor) may not grow in number (measured 2026-12-18: 104 and 137 above 2x, 28
# floquet refusals, 19 of them where a fixed mesh meets tol).
BROAD_AT_MOST = {"periodic": {"over_2x": 104, "refused": 0}, "floquet": {"over_2x": 137, "refused": 28}}


def test_error_control_broad_set_returns_nothing_above_tol(tmp_path):
    out = tmp_path / "broad.json"
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "error_control.py"), "--sets", "broad", "--json",
                          str(out)], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    cases = json.loads(out.read_text())
    assert len(cases) == 2 * 8 * 30
    for kind, limits in BROAD_AT_MOST.items():
        sel = [c for c in cases if c["kind"] == kind]
        assert not [c for c in sel if c["true_error"] > c["tol"] and not c["refused"]], kind
        assert sum(c["refused"] for c in sel) <= limits["refused"], kind
        assert sum(c["ratio"] > 2 for c in sel if c["cheapest"] is not None) <= limits["over_2x"], kind


def test_error_control_replay_runs_the_shipped_search(monkeypatch, tmp_path):
    """The offline replay (benchmarks/error_control_replay.py) makes the same trials and cost as
    the live ``tol=`` solves, on a few problems of the development set."""
    import numpy as np

    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import error_control
        import error_control_replay as replay
    finally:
        sys.path.pop(0)
    import rotortfe as rt

    monkeypatch.setattr(replay, "CACHE", tmp_path / "tables.pkl")
    for label, system in error_control.problem_set("development")[:3]:
        table = replay.Table(label, system)
        for tol in (1e-5, 1e-9):
            for kind, solve in (("periodic", rt.periodic), ("floquet", rt.floquet)):
                live = solve(system, tol=tol)
                cost, true, trials = replay.replay_one(table, kind, tol)
                assert cost == live.cost and trials == tuple(t[:2] for t in live.trials), (label, kind, tol)
                assert np.isfinite(true) and true <= tol
                # the oracle search is a lower bound: the accepted mesh's estimate met tol too
                oracle = replay.oracle_cost(table, kind, tol, trials[0])
                assert oracle is not None and trials[0][0] * trials[0][1] * system.nd <= oracle <= cost, (label, kind, tol)



def test_nonlinear_error_control_quick_run_meets_tol():
    """benchmarks/error_control_nonlinear.py (backs the table of rotortfe.adaptive_nonlinear), smoke run."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import error_control_nonlinear
    finally:
        sys.path.pop(0)
    cases = error_control_nonlinear.run(limit=2, tols=(1e-4, 1e-9))
    assert len(cases) == 4 and all(c["true_error"] <= c["tol"] for c in cases)
    assert "true error > tol in 0" in error_control_nonlinear.summary(cases)

def test_nonlinear_starts_all_converge_quick():
    """benchmarks/nonlinear_starts.py (backs the count in rotortfe.nonlinear._newton), first 8 solves."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import nonlinear_starts
    finally:
        sys.path.pop(0)
    assert nonlinear_starts.run(limit=8) == (8, 0, 8)


def test_a_quick_run_does_not_replace_the_committed_record(tmp_path):
    """benchmarks/results.json is the record the README cites: a smoke or partial run must not overwrite it."""
    record = ROOT / "benchmarks" / "results.json"
    before = record.read_bytes() if record.exists() else None
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--rows", "2"],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "results not written" in run.stdout
    assert (record.read_bytes() if record.exists() else None) == before


def test_the_nonlinear_resolution_check_is_backed_by_its_measurement():
    """benchmarks/mesh_checks.py --nonlinear: the table behind rotortfe.nonlinear.RESOLUTION_WARN."""
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "mesh_checks.py"), "--nonlinear"],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "(377 solves, 1 meshes whose Newton iteration failed skipped)" in run.stdout
    assert "more than 10 % off    70 solves,  70 warned" in run.stdout
    assert "more than 10 % off and not warned: 0; within 3.3e-03 and warned: 0" in run.stdout
    assert ("0.85 ... 1.45 on the 15 within 1e-2; 8 more than 10 % off, 0 of them not warned; within 3.3e-03 and "
            "warned: 0") in run.stdout
    assert ("(249 solves of 6 systems made after the thresholds): more than 10 % off 30, 30 warned; 3 ... 10 % off 23, "
            "20 warned; within 3.3e-3 155, 4 warned") in run.stdout


def test_the_mesh_check_measurements_back_their_thresholds():
    """benchmarks/mesh_checks.py: the numbers quoted by check_data_resolution and DAMPED_RESOLUTION."""
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "mesh_checks.py")], capture_output=True,
                         text=True, timeout=300, cwd=ROOT)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "above             64 cases: 4.2e-03 ... 5.8e+02, median 1.0e+00" in run.stdout
    assert "below             50 cases: 1.9e-09 ... 1.6e-01, median 1.3e-04" in run.stdout
