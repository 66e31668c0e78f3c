"""The notebooks' papermill parameters: bad values stop a notebook in its first cell after the
parameters, with a ValueError naming the parameter; good values produce the JSON contract.

Each case executes a source notebook of ``notebooks/`` with papermill (a fresh kernel), so
the file runs in about a minute.
"""

import ast
import json
from pathlib import Path

import nbformat
import papermill
import pytest

from rotortfe.cli import ParameterError
from rotortfe.studies.convergence import paper_tables

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
PAPER_TABLES = paper_tables()


def _execute(name, tmp_path, **parameters):
    parameters.setdefault("results_dir", str(tmp_path / "results"))
    out = tmp_path / f"{name}.out.ipynb"
    papermill.execute_notebook(
        str(NOTEBOOKS / f"{name}.ipynb"), str(out), parameters=parameters, cwd=str(ROOT),
        progress_bar=False, log_output=False, execution_timeout=300,
    )
    return tmp_path / "results"


def _parameters_cell(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{name}: exactly one cell must be tagged `parameters`, found {len(tagged)}"
    return tagged[0]


BAD = [
    ("flapping_stability", "ns", 1),
    ("flapping_stability", "gamma", -2.0),
    ("flapping_stability", "mu_max", "fast"),
    ("flapping_stability", "n_mu", 2.5),
    ("convergence", "mu", "fast"),
    ("convergence", "nss", [1, 4]),
    ("convergence", "gamma", 0.0),
    ("flapping_equation", "gamma", -1.0),
    ("bilinear_formulation", "nts", "many"),
    ("imposed_periodicity", "spy_nss", [2]),
    ("basis_functions", "ns_plot_max", 99),
    ("reproducibility", "budget_s", -1.0),
    ("reproducibility", "book_dir", "notebooks/"),  # the sources, with no papermill record: was "all True"
    ("flap_lag_derivation", "nu_beta", 0.5),  # a negative flap spring
    # a scalar or an empty list where a list is expected
    ("flap_lag_stability", "nu_zeta_values", 0.7),
    ("flap_lag_stability", "mu_values", []),
    ("flap_lag_response", "mu_values", 0.2),
    ("beyond_the_paper", "scale_nt", 10),
    ("beyond_the_paper", "scale_nt", []),
    # the trim does not converge above mu = 0.6, nor without lag stiffness
    ("flap_lag_stability", "mu_values", [0.0, 0.7]),
    ("flap_lag_stability", "nu_zeta_values", [0.0, 1.4]),
    ("flap_lag_response", "mu_values", [0.2, 0.7]),
    ("flap_lag_response", "nu_zeta_values", [0.0]),
]


@pytest.mark.parametrize("name, parameter, value", BAD, ids=[f"{n}-{p}" for n, p, _ in BAD])
def test_bad_parameter_stops_in_the_first_cell_after_parameters(name, parameter, value, tmp_path):
    stale = tmp_path / "results" / f"{name}.json"  # an earlier run's numbers: a reader would take them
    stale.parent.mkdir()
    stale.write_text("{}")
    with pytest.raises(papermill.PapermillExecutionError) as info:
        _execute(name, tmp_path, **{parameter: value})
    err = info.value
    # papermill injects its parameters cell right after the tagged one
    assert err.cell_index == _parameters_cell(name) + 2, (
        f"{name}: stopped in cell {err.cell_index}, not in the first cell after the parameters")
    assert err.ename == ParameterError.__name__
    assert f"`{parameter}`" in err.evalue, f"the message does not name `{parameter}`: {err.evalue}"
    assert not stale.exists(), f"{name}: a failed run left an earlier run's {stale.name}"


def test_parameter_error_is_a_value_error():
    assert issubclass(ParameterError, ValueError)


@pytest.mark.parametrize("name", sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")))
def test_every_notebook_has_results_dir_and_no_outputs(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    source = nb.cells[_parameters_cell(name)].source
    assert "results_dir" in source, f"{name}: the parameters cell has no `results_dir`"
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        f"{name}: source notebooks are stored without outputs (the executed copies live in book/)")


# papermill's inspection skips a parameter line holding more than one "=" (e.g. ">=" in its
# comment): such a parameter is missing from `papermill --help-notebook`; this test catches it.


@pytest.mark.parametrize("name", sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")))
def test_help_notebook_lists_every_parameter(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    names = set()
    for node in ast.parse(nb.cells[_parameters_cell(name)].source).body:
        if isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, ast.AnnAssign):
            names.add(node.target.id)
    inspected = papermill.inspect_notebook(str(NOTEBOOKS / f"{name}.ipynb"))
    listed = set(inspected)
    assert names == listed, f"{name}: `papermill --help-notebook` misses {sorted(names - listed)}"
    # book/rerun.md promises "every parameter with its type": an annotation gives papermill the type
    untyped = sorted(k for k, v in inspected.items() if v["inferred_type_name"] in ("None", "", None))
    assert not untyped, f"{name}: `papermill --help-notebook` shows no type for {untyped}"


def test_convergence_contract(tmp_path):
    results = _execute("convergence", tmp_path, nts=[2, 4], nss=[4, 8], total_nodes=8, repeats=1)
    data = json.loads((results / "convergence.json").read_text())
    for key in ("table1_marching", "table2_imposed_periodicity"):
        rows = data[key]
        assert [(r["NT"], r["NS"]) for r in rows] == [(2, 4), (2, 8), (4, 4), (4, 8)]
        paper_keys = set(PAPER_TABLES[key][0])
        assert all(set(r) == paper_keys for r in rows), f"{key}: row keys {set(rows[0])} != {paper_keys}"
        # convergence in NS at fixed NT: the run computed something real
        by = {(r["NT"], r["NS"]): r["displacement_error_percent"] for r in rows}
        assert by[(2, 8)] < by[(2, 4)] and by[(4, 8)] < by[(4, 4)]
    assert "det_I_minus_Phi" in data and "paper_det_I_minus_Phi" in data


def test_flapping_stability_contract(tmp_path):
    results = _execute("flapping_stability", tmp_path, gamma=9.0, n_mu=21, n_gamma=2)
    data = json.loads((results / "flapping_stability.json").read_text())
    mu_c = data["mu_critical"]
    sweep = data["sweep"]
    assert mu_c is not None and len(sweep["mu"]) == 21
    # the root lies where the swept max Re(eta) changes sign
    k = next(i for i, x in enumerate(sweep["max_real"]) if x > 0)
    assert sweep["mu"][k - 1] < mu_c < sweep["mu"][k]
    assert data["parameters"]["gamma"] == 9.0


def test_flapping_stability_reports_no_crossing_as_null(tmp_path):
    results = _execute("flapping_stability", tmp_path, mu_max=1.0, n_mu=11, n_gamma=2)
    data = json.loads((results / "flapping_stability.json").read_text())
    assert data["mu_critical"] is None
    assert max(data["sweep"]["max_real"]) < 0


def _printed(name, tmp_path):
    """Everything the executed notebook printed (stdout streams), one string."""
    nb = nbformat.read(tmp_path / f"{name}.out.ipynb", as_version=4)
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                   if o.get("name") == "stdout")


FLAP_LAG_SMALL = {"mu_values": [0.0, 0.2], "trim": "moment", "nt": 8, "ns": 6}


def test_flap_lag_stability_compares_the_softest_with_the_stiffest_rotor(tmp_path):
    # the order of nu_zeta_values must not decide which rotor is the soft one
    results = _execute("flap_lag_stability", tmp_path, nu_zeta_values=[1.4, 0.7], **FLAP_LAG_SMALL)
    data = json.loads((results / "flap_lag_stability.json").read_text())
    assert data["soft_more_stable"] == {"moment": True}
    assert data["min_margin"]["moment"] > 0
    printed = _printed("flap_lag_stability", tmp_path)
    assert "soft rotor nu_zeta = 0.7, stiff rotor nu_zeta = 1.4" in printed
    # the mode that decides is computed, not asserted by the text (a soft rotor in moment trim
    # turns unstable through its flap mode near mu = 0.6)
    assert "least damped over the sweep: the lag mode" in printed and "(stable)" in printed


def test_flap_lag_response_trims_at_the_edge_of_its_documented_range(tmp_path):
    # mu = 0.6 (the documented limit) with a stiff rotor died in the trim's ConvergenceError: the
    # cold start fails there, and the study now continues the trim from hover
    results = _execute("flap_lag_response", tmp_path, mu_values=[0.6], nu_zeta_values=[2.0], trim="moment",
                       nt=8, ns=8, n_span_values=[8], nt_values=[8])
    data = json.loads((results / "flap_lag_response.json").read_text())
    assert data["parameters"]["mu_values"] == [0.6]


def test_flapping_stability_lists_the_sign_changes_of_a_heavy_blade(tmp_path):
    # gamma = 20: max Re eta crosses zero at 1.29, 1.74 and 1.77; the notebook said "stable below
    # it, unstable above" and shaded everything right of the first crossing as unstable
    _execute("flapping_stability", tmp_path, gamma=20.0, mu_min=1.0, mu_max=2.0, n_mu=101, n_gamma=2)
    printed = _printed("flapping_stability", tmp_path)
    assert "mu_critical = 1.29" in printed
    assert "max Re eta changes sign 3 times on the sweep grid" in printed


def test_flap_lag_stability_says_why_there_is_no_verdict_for_one_rotor(tmp_path):
    results = _execute("flap_lag_stability", tmp_path, nu_zeta_values=[0.7], **FLAP_LAG_SMALL)
    data = json.loads((results / "flap_lag_stability.json").read_text())
    assert data["soft_more_stable"] == {}
    assert "no verdict: comparing a soft and a stiff rotor needs two different lag frequencies" in (
        _printed("flap_lag_stability", tmp_path))


def test_beyond_the_paper_without_splu(tmp_path):
    # sparse_max below every NT: splu runs for no NT, which is said, not a crash
    results = _execute("beyond_the_paper", tmp_path, repeat=1, scale_nt=[10, 30], sparse_max=5,
                       n_mu=2, n_gamma=2, workers=1)
    data = json.loads((results / "beyond_the_paper.json").read_text())
    assert data["scaling"]["nt"] == [10, 30]
    assert "splu not run for any NT" in _printed("beyond_the_paper", tmp_path)


@pytest.mark.parametrize("ns_cond_max", [9, 11, 12])
def test_basis_functions_fits_the_growth_only_on_three_points(ns_cond_max, tmp_path):
    # the growth of log10(cond) is a line through NS >= 10: three points at least
    results = _execute("basis_functions", tmp_path, ns_cond_max=ns_cond_max)
    data = json.loads((results / "basis_functions.json").read_text())
    growth, at12 = data["log10_cond_growth_per_ns"], data["cond_at_ns12"]
    if ns_cond_max >= 12:
        assert all(g is not None for g in growth.values()) and all(c > 1 for c in at12.values())
    else:
        assert all(g is None for g in growth.values()) and all(c is None for c in at12.values())
        assert "growth of log10(cond) not fitted" in _printed("basis_functions", tmp_path)


# --- parameter-robustness of flapping_stability, convergence, imposed_periodicity,
# --- bilinear_formulation and reproducibility


def _stdout_of(name, tmp_path):
    """Everything a notebook run by _execute printed to stdout, one string."""
    nb = nbformat.read(tmp_path / f"{name}.out.ipynb", as_version=4)
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                   if o.get("name") == "stdout")


def test_flapping_stability_says_unstable_over_the_whole_range(tmp_path):
    results = _execute("flapping_stability", tmp_path, mu_min=1.6, mu_max=2.0, n_mu=5, n_gamma=2)
    data = json.loads((results / "flapping_stability.json").read_text())
    assert data["mu_critical"] is None and min(data["sweep"]["max_real"]) > 0
    out = _stdout_of("flapping_stability", tmp_path)
    assert "the blade is unstable over the whole range" in out
    assert "paper" not in out  # the paper's mu ~ 1.41 is for gamma = 11.2 only


def test_flapping_stability_paper_value_only_for_the_papers_gamma(tmp_path):
    _execute("flapping_stability", tmp_path, gamma=9.0, n_mu=11, n_gamma=2)
    assert "mu ~ 1.41" not in _stdout_of("flapping_stability", tmp_path)


def test_flapping_stability_needs_a_gamma_range(tmp_path):
    with pytest.raises(papermill.PapermillExecutionError) as info:
        _execute("flapping_stability", tmp_path, gamma_min=5.0, gamma_max=5.0)
    assert info.value.cell_index == _parameters_cell("flapping_stability") + 2
    assert info.value.ename == ParameterError.__name__ and "`gamma_max`" in info.value.evalue


def test_convergence_constant_response_has_finite_relative_errors(tmp_path):
    # mu = lambda_i = 0: beta is constant, beta' = 0; its errors must not be divided by ~0
    results = _execute("convergence", tmp_path, mu=0.0, lambda_i=0.0, nts=[2, 4], nss=[4], total_nodes=8, repeats=1)
    data = json.loads((results / "convergence.json").read_text())
    for row in data["table2_imposed_periodicity"]:
        assert row["displacement_error_percent"] < 1e-6 and row["velocity_error_percent"] < 1e-6
    out = _stdout_of("convergence", tmp_path)
    assert "differ by < 1e-9 % in beta and beta': True" in out
    assert "relative difference ours / paper" not in out  # not the paper's problem
    assert "NS >= 12 entries" not in out and "NS = 4 entries (no NS >= 12 given)" in out


def test_imposed_periodicity_reports_no_unique_periodic_solution(tmp_path):
    results = _execute("imposed_periodicity", tmp_path, mu=0.0, gamma=1e-12)
    data = json.loads((results / "imposed_periodicity.json").read_text())
    assert data["beta0_NT4_NS8"] is None
    out = _stdout_of("imposed_periodicity", tmp_path)
    assert "NoUniquePeriodicSolution" in out and "rcond of I - Phi_h" in out


def test_imposed_periodicity_warns_above_the_stability_limit(tmp_path):
    results = _execute("imposed_periodicity", tmp_path, gamma=12.0, mu=1.5)
    data = json.loads((results / "imposed_periodicity.json").read_text())
    assert data["stable_NT4_NS8"] is False
    assert "WARNING: the blade is unstable" in _stdout_of("imposed_periodicity", tmp_path)


@pytest.mark.parametrize("parameters, says", [
    ({"k1": 50.0, "k2": 100.0, "m2": 0.01, "nts": [8, 16, 32, 64], "nss": [2, 4]}, "unstable"),
    # (either classification names roundoff: at 1024 the error used to grow past NT = 512, 3.1e-9
    # "roundoff-bound"; with the sign and inertia in the element GEMM (5a76784) it is 6.1e-10, "at the
    # roundoff floor at NT = 256, 1024")
    ({"nts": [256, 512, 1024], "nss": [6]}, "roundoff"),
    ({"nts": [16], "nss": [2]}, "n/a (one NT)"),
], ids=["unstable", "roundoff", "one-nt"])
def test_bilinear_formulation_fits_no_order_where_there_is_none(parameters, says, tmp_path):
    results = _execute("bilinear_formulation", tmp_path, **parameters)
    data = json.loads((results / "bilinear_formulation.json").read_text())
    assert all(p is None for p in data["observed_order"].values())
    assert all(says in note for note in data["observed_order_note"].values())


def test_reproducibility_finds_the_commit_from_any_directory(tmp_path):
    import subprocess

    if subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True).returncode != 0:
        pytest.skip("not a git checkout")
    out = tmp_path / "reproducibility.out.ipynb"
    papermill.execute_notebook(
        str(NOTEBOOKS / "reproducibility.ipynb"), str(out), cwd=str(tmp_path), progress_bar=False,
        log_output=False, execution_timeout=300,
        parameters={"book_dir": str(ROOT / "book"), "budget_s": 1e-6, "results_dir": str(tmp_path / "results")},
    )
    data = json.loads((tmp_path / "results" / "reproducibility.json").read_text())
    assert data["versions"]["git commit"] != "unknown"
    assert "within the 1e-06 s budget: False (over it: " in _stdout_of("reproducibility", tmp_path)
