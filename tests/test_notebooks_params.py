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
]


@pytest.mark.parametrize("name, parameter, value", BAD, ids=[f"{n}-{p}" for n, p, _ in BAD])
def test_bad_parameter_stops_in_the_first_cell_after_parameters(name, parameter, value, tmp_path):
    with pytest.raises(papermill.PapermillExecutionError) as info:
        _execute(name, tmp_path, **{parameter: value})
    err = info.value
    # papermill injects its parameters cell right after the tagged one
    assert err.cell_index == _parameters_cell(name) + 2, (
        f"{name}: stopped in cell {err.cell_index}, not in the first cell after the parameters")
    assert err.ename == ParameterError.__name__
    assert f"`{parameter}`" in err.evalue, f"the message does not name `{parameter}`: {err.evalue}"
    assert not (tmp_path / "results" / f"{name}.json").exists()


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
    listed = set(papermill.inspect_notebook(str(NOTEBOOKS / f"{name}.ipynb")))
    assert names == listed, f"{name}: `papermill --help-notebook` misses {sorted(names - listed)}"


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
