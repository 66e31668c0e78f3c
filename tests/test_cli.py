"""rotortfe.cli: the notebook parameter checks, the notebook runner's report, the tables."""

import json
import subprocess
from pathlib import Path

import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_notebook

from rotortfe import cli
from rotortfe.cli import ParameterError


# --- parameter checks ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: cli.check_real("fast", "mu"), "mu"),
        (lambda: cli.check_real(-1.0, "gamma", minimum=0.0, strict_min=True), "gamma"),
        (lambda: cli.check_real(float("nan"), "theta"), "theta"),
        (lambda: cli.check_count(1, "ns", minimum=2), "ns"),
        (lambda: cli.check_count(2.5, "nt"), "nt"),
        (lambda: cli.check_count(4.0, "nt"), "nt"),
        (lambda: cli.check_counts([2, 1], "nss", minimum=2), "nss"),
        (lambda: cli.check_counts([], "nts"), "nts"),
        (lambda: cli.check_counts("248", "nts"), "nts"),
        (lambda: cli.check_choice("rk4", "method", ("dense", "sparse")), "method"),
        (lambda: cli.check_directory(""), "results_dir"),
    ],
)
def test_bad_parameters_raise_a_value_error_naming_them(call, name):
    with pytest.raises(ValueError, match=f"papermill parameter `{name}`") as info:
        call()
    assert isinstance(info.value, ParameterError)


def test_good_parameters_are_normalized(tmp_path):
    assert cli.check_real(3, "gamma", minimum=0.0, strict_min=True) == 3.0
    assert isinstance(cli.check_real(3, "gamma"), float)
    assert cli.check_count(8, "nt") == 8
    assert cli.check_counts((2, 4), "nss", minimum=2) == [2, 4]
    assert cli.check_choice("dense", "method", ("dense", "sparse")) == "dense"
    out = cli.check_directory(str(tmp_path / "a" / "b"))
    assert out.is_dir() and isinstance(out, Path)


# --- the notebook runner -------------------------------------------------------------------


def test_notebook_order_puts_reproducibility_last():
    paths = [Path(f"{n}.ipynb") for n in ("reproducibility", "convergence", "basis_functions", "zeta")]
    assert [p.stem for p in cli.notebook_order(paths)] == ["basis_functions", "convergence", "zeta", "reproducibility"]


def _repo(tmp_path, cells):
    (tmp_path / "_toc.yml").write_text("format: jb-book\nroot: book/intro\n")
    (tmp_path / "notebooks").mkdir()
    for name, source in cells.items():
        nb = new_notebook(cells=[new_code_cell(s) for s in source])
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        nbformat.write(nb, tmp_path / "notebooks" / f"{name}.ipynb")
    return tmp_path


def test_run_notebooks_reports_the_failing_notebook_cell_and_error(tmp_path):
    root = _repo(tmp_path, {"good": ["x = 1", "print(x)"], "bad": ["x = 1", "raise ValueError('parameter `ns` is bad')"]})
    (root / "book").mkdir()
    committed = new_notebook(cells=[new_code_cell("x = 1")])
    nbformat.write(committed, root / "book" / "bad.ipynb")
    before = (root / "book" / "bad.ipynb").read_bytes()
    runs = cli.run_notebooks(root, progress=False, timeout=120)
    by = {r.name: r for r in runs}
    assert by["good"].ok and (root / "book" / "good.ipynb").is_file()
    assert nbformat.read(root / "book" / "good.ipynb", as_version=4).metadata.papermill["output_path"] == "book/good.ipynb"
    assert not by["bad"].ok
    assert "cell 1" in by["bad"].error and "ValueError" in by["bad"].error and "`ns`" in by["bad"].error
    # the committed copy is left alone (a failure emptied its outputs); the partly executed one is kept aside
    assert (root / "book" / "bad.ipynb").read_bytes() == before
    assert (root / "_build" / "failed" / "bad.ipynb").is_file() and "_build/failed/bad.ipynb" in by["bad"].error


def test_the_cell_timeout_is_whole_seconds(tmp_path, capsys):
    # --timeout 1.5 was accepted, and papermill's kernel client then refused it with a TraitError
    with pytest.raises(SystemExit) as info:
        cli.main(["book", "--timeout", "1.5", "--no-build"])
    assert info.value.code == 2 and "must be an integer >= 1" in capsys.readouterr().err
    with pytest.raises(TypeError, match="`timeout` must be an integer"):
        cli.run_notebooks(_repo(tmp_path, {"good": ["1"]}), progress=False, timeout=1.5)


def test_run_notebooks_rejects_unknown_names(tmp_path):
    root = _repo(tmp_path, {"good": ["1"]})
    with pytest.raises(ValueError, match="unknown notebook"):
        cli.run_notebooks(root, names=["nope"], progress=False)


def test_book_command_exit_code_reports_failure(tmp_path, capsys):
    root = _repo(tmp_path, {"bad": ["1 / 0"]})
    code = cli.main(["book", "--no-build", "--no-progress", "--root", str(root)])
    out = capsys.readouterr().out
    assert code == 1
    assert "bad" in out and "ZeroDivisionError" in out and "1 notebook(s) failed" in out


def test_find_root_needs_toc_and_notebooks(tmp_path):
    with pytest.raises(ValueError, match="no rotortfe repository"):
        cli.find_root(tmp_path)
    root = _repo(tmp_path, {"good": ["1"]})
    assert cli.find_root(root) == root.resolve()
    with pytest.raises(ValueError, match="must be a folder, got the file"):
        cli.find_root(root / "_toc.yml")  # (was taken for the folder that holds it)


# --- rotortfe tables -----------------------------------------------------------------------


def _row(nt, ns, d, v, t=1.0):
    return {"NT": nt, "NS": ns, "cpu_time_s": t, "displacement_error_percent": d, "velocity_error_percent": v}


def test_format_tables_prints_ratios_beside_the_paper():
    ours = {"table1_marching": [_row(2, 4, 2.0, 3.0, 0.001)], "table2_imposed_periodicity": [_row(2, 4, 1.0, 1.0)]}
    paper = {"table1_marching": [_row(2, 4, 4.0, 3.0, 1.25)], "table2_imposed_periodicity": []}
    text = cli.format_tables(ours, paper)
    line1 = next(l for l in text.splitlines() if l.startswith(" 2  4") and "4.00000e+00" in l)
    assert "0.5" in line1 and "(1.25)" in line1  # ratio 2/4 and the paper's CPU time
    assert "Table 2" in text and "-" in text.splitlines()[-1]  # no paper row: no ratio


# --- bad command-line arguments: a one-line usage error, exit code 2 -------------------------


@pytest.mark.parametrize(
    "argv, message",
    [
        (["tables", "--repeats", "0"], "argument --repeats: must be an integer >= 1, got 0"),
        (["tables", "--repeats", "two"], "argument --repeats: must be an integer >= 1"),
        (["tables", "--paper", "/nonexistent.json"], "argument --paper: cannot read '/nonexistent.json'"),
        (["book", "--timeout", "-1"], "argument --timeout: must be an integer >= 1, got -1"),
        (["book", "--timeout", "nan"], "argument --timeout: must be an integer >= 1, got 'nan'"),
    ],
)
def test_bad_arguments_are_usage_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert f"rotortfe {argv[0]}: error: {message}" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "content, message",
    [("not json", "is not valid JSON"), ("[1, 2]", "must hold a JSON object"),
     ('{"table1_marching": [{"NT": 2}]}', "lists of rows with NT and NS"),
     # found only after the whole computation (a TypeError), or printed '-' everywhere
     ('{"table1_marching": [{"NT": 2, "NS": 2, "displacement_error_percent": "abc"}]}', "and finite numbers (or null)"),
     ('{"table1_marching": [{"NT": 2, "NS": 2, "velocity_error_percent": [1]}]}', "and finite numbers (or null)"),
     # Python's json reads NaN and -Infinity, which printed "nan" and a ratio of "-0"
     ('{"table1_marching": [{"NT": 2, "NS": 2, "velocity_error_percent": NaN}]}', "and finite numbers (or null)"),
     ('{"table1_marching": [{"NT": 2, "NS": 2, "cpu_time_s": -Infinity}]}', "and finite numbers (or null)"),
     ("{}", "(at least one)")],
)
def test_bad_paper_file_is_a_usage_error(tmp_path, content, message, capsys):
    path = tmp_path / "paper.json"
    path.write_text(content)
    with pytest.raises(SystemExit) as info:
        cli.main(["tables", "--paper", str(path)])
    assert info.value.code == 2 and message in capsys.readouterr().err


def test_book_argument_errors_are_usage_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["book", "--no-build", "--no-execute", "--root", str(tmp_path)])
    assert info.value.code == 2 and "rotortfe book: error: no rotortfe repository" in capsys.readouterr().err
    (tmp_path / "repo").mkdir()
    root = _repo(tmp_path / "repo", {"good": ["1"]})
    with pytest.raises(SystemExit) as info:
        cli.main(["book", "nope", "--no-build", "--no-progress", "--root", str(root)])
    assert info.value.code == 2 and "unknown notebook(s) ['nope']" in capsys.readouterr().err


def test_tables_with_a_paper_file(tmp_path, capsys):
    from rotortfe.studies import convergence

    paper = convergence.paper_tables()
    paper["table1_marching"] = paper["table1_marching"][:1]  # a partial file: the other rows show "-"
    path = tmp_path / "paper.json"
    path.write_text(json.dumps(paper))
    assert cli.main(["tables", "--repeats", "1", "--paper", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Table 1: marching mode" in out and "Table 2: imposed periodicity" in out


def test_help_describes_the_command_without_markup(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    out = capsys.readouterr().out
    assert info.value.code == 0
    assert "``" not in out and "parameter checks" not in out and "Tables 1 and 2" in out


def test_parameter_messages_say_how_to_pass_the_value_on_papermills_command_line():
    with pytest.raises(ParameterError, match=r"got the float 4.0 \(write it without a decimal point: -p nt 4\)"):
        cli.check_count(4.0, "nt")
    with pytest.raises(ParameterError, match=r"-p passes one value: give a list with -y \"nts: \[2, 4\]\""):
        cli.check_counts("[2, 4]", "nts")
    with pytest.raises(ParameterError, match=r"-y \"mu_values: \[0.2\]\""):
        cli.check_reals(0.2, "mu_values")


def test_check_directory_removes_the_results_of_an_earlier_run(tmp_path):
    old = tmp_path / "out" / "x.json"
    old.parent.mkdir()
    old.write_text("{}")
    keep = tmp_path / "out" / "y.json"
    keep.write_text("{}")
    assert cli.check_directory(str(tmp_path / "out"), stale="x.json") == tmp_path / "out"
    assert not old.exists() and keep.exists()
    cli.check_directory(str(tmp_path / "out"), stale="x.json")  # nothing to remove: fine


def test_small_command_line_conveniences(tmp_path, capsys):
    import subprocess
    import sys

    from rotortfe import __version__

    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"rotortfe {__version__}"
    run = subprocess.run([sys.executable, "-m", "rotortfe", "--version"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and run.stdout.strip() == f"rotortfe {__version__}"  # python -m rotortfe
    with pytest.raises(SystemExit) as info:
        cli.main(["book", "--no-execute", "--no-build"])
    assert info.value.code == 2 and "leave nothing to do" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:  # (the name was ignored: the whole book was built, exit 0)
        cli.main(["book", "--no-execute", "nosuch"])
    assert info.value.code == 2 and "drop the names or --no-execute" in capsys.readouterr().err
    root = _repo(tmp_path, {"good": ["x = 1"]})
    runs = cli.run_notebooks(root, names=["notebooks/good.ipynb"], progress=False, timeout=120)
    assert [r.name for r in runs] == ["good"] and runs[0].ok


def test_stream_outputs_are_coalesced(tmp_path):
    # the kernel flushed one cell's prints as two stream outputs in one run and one in another
    import nbformat

    from rotortfe.cli import coalesce_streams

    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("print('a'); print('b')")
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="a\n"),
                    nbformat.v4.new_output("stream", name="stdout", text="b\n"),
                    nbformat.v4.new_output("stream", name="stderr", text="w\n"),
                    nbformat.v4.new_output("stream", name="stdout", text="c\n")]
    nb.cells = [cell, nbformat.v4.new_markdown_cell("text")]
    path = tmp_path / "n.ipynb"
    nbformat.write(nb, str(path))
    assert coalesce_streams(path) == 1
    outs = nbformat.read(str(path), as_version=4).cells[0].outputs
    assert [(o.name, o.text) for o in outs] == [("stdout", "a\nb\n"), ("stderr", "w\n"), ("stdout", "c\n")]
    assert coalesce_streams(path) == 0


def test_executed_notebooks_record_paths_relative_to_the_repository(tmp_path):
    # papermill stored /work/main/notebooks/...: every run from another checkout changed book/*.ipynb
    import nbformat

    from rotortfe.cli import relative_papermill_paths

    root = Path(__file__).resolve().parents[1]
    for path in sorted((root / "book").glob("*.ipynb")):
        record = nbformat.read(str(path), as_version=4).metadata["papermill"]
        assert record["input_path"] == f"notebooks/{path.name}", (path.name, record["input_path"])
        assert record["output_path"] == f"book/{path.name}", (path.name, record["output_path"])
    nb = nbformat.v4.new_notebook()
    nb.metadata["papermill"] = {"input_path": str(tmp_path / "notebooks" / "a.ipynb"),
                                "output_path": "/elsewhere/a.ipynb"}
    path = tmp_path / "a.ipynb"
    nbformat.write(nb, str(path))
    assert relative_papermill_paths(path, tmp_path)
    record = nbformat.read(str(path), as_version=4).metadata["papermill"]
    assert record == {"input_path": "notebooks/a.ipynb", "output_path": "/elsewhere/a.ipynb"}
    assert not relative_papermill_paths(path, tmp_path)


def test_book_without_its_packages_says_which_extra(monkeypatch, capsys):
    # pip install rotortfe[distributed] alone: `rotortfe book` died in a bare ModuleNotFoundError
    import importlib.util

    from rotortfe import cli

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "papermill" else real(name, *a))
    with pytest.raises(SystemExit) as exit_:
        cli.main(["book", "--no-build", "--root", str(Path(__file__).resolve().parents[1])])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "needs the Python package 'papermill'" in err and "rotortfe[book]" in err


def test_summarized_warnings_prints_one_line_per_category(capsys):
    import warnings

    from rotortfe.cli import summarized_warnings
    from rotortfe.errors import AccuracyWarning

    with summarized_warnings("the test") as caught:
        for k in range(5):
            warnings.warn(f"point {k} is coarse", AccuracyWarning)
        warnings.warn("once", UserWarning)
    out = capsys.readouterr().out.splitlines()
    assert len(caught) == 6
    assert out == ["5 AccuracyWarnings in the test; the first: point 0 is coarse",
                   "1 UserWarning in the test; the first: once"]
    with summarized_warnings():
        pass
    assert capsys.readouterr().out == ""  # nothing warned: nothing printed


def test_summarized_warnings_keeps_the_callers_filters(capsys):
    import warnings

    import pytest

    from rotortfe.cli import summarized_warnings
    from rotortfe.errors import AccuracyWarning

    # (it counted and printed the warnings a notebook had asked to ignore)
    with warnings.catch_warnings():
        warnings.filterwarnings("once", category=UserWarning)
        warnings.filterwarnings("ignore", category=AccuracyWarning)
        warnings.filterwarnings("ignore", message="hush")  # (the first filter that matches decides)
        with summarized_warnings("the test") as caught:
            for k in range(3):
                warnings.warn(f"point {k} is coarse", AccuracyWarning)
                warnings.warn("hush", UserWarning)
                warnings.warn("say it", UserWarning)  # "once" would show it once: every one is counted
        assert [str(w.message) for w in caught] == ["say it"] * 3
        assert capsys.readouterr().out.splitlines() == ["3 UserWarnings in the test; the first: say it"]
        warnings.filterwarnings("error", category=RuntimeWarning)
        with pytest.raises(RuntimeWarning):
            with summarized_warnings():
                warnings.warn("an error", RuntimeWarning)
    assert not any(f[0] == "ignore" and f[2] is AccuracyWarning for f in warnings.filters)  # restored


def test_each_executed_notebook_records_the_commit_it_ran_at(tmp_path):
    import nbformat

    from rotortfe.cli import record_source_version, source_version

    # (the reproducibility chapter listed one commit for chapters executed at several)
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "notebooks").mkdir()
    (tmp_path / "src").mkdir()
    source = tmp_path / "notebooks" / "a.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), source)
    (tmp_path / "src" / "m.py").write_text("x = 1\n")
    assert source_version(tmp_path, source) == ("unknown", None)  # not a repository
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "c")
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    assert source_version(tmp_path, source) == (head, False)
    (tmp_path / "src" / "m.py").write_text("x = 2\n")
    assert source_version(tmp_path, source) == (head, True)
    executed = tmp_path / "a.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), executed)
    record_source_version(executed, tmp_path, source)
    assert nbformat.read(executed, as_version=4).metadata["rotortfe"] == {"git_commit": head, "changed_since_commit": True}
