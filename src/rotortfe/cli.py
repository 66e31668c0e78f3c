"""The ``rotortfe`` command line, and the parameter checks of the book's notebooks.

Subcommands
-----------
``rotortfe book``
    Execute every notebook of ``notebooks/`` with papermill (default parameters) into
    ``book/``, with a progress bar over the notebooks and a report naming each notebook
    that failed, the cell and the error; then build the HTML with
    ``jupyter-book build . -W -n --keep-going`` (warnings are errors).
``rotortfe tables``
    Print Tables 1 and 2 of the paper recomputed, beside the paper's values, with the
    ratio of our error to the paper's and our CPU time.

The functions :func:`check_real`, :func:`check_count` and :func:`check_counts` are what a
notebook's first cell after its ``parameters`` cell calls: they turn every bad papermill
parameter (wrong type, out of range, not finite) into a :class:`ParameterError` -- a
``ValueError`` whose message names the parameter.
"""

import argparse
import contextlib
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from . import _validate
from .errors import InputError

__all__ = [
    "FIGURE_STYLE",
    "NotebookRun",
    "ParameterError",
    "build_book",
    "check_choice",
    "check_count",
    "check_counts",
    "check_directory",
    "check_real",
    "check_reals",
    "format_tables",
    "main",
    "run_notebooks",
    "summarized_warnings",
]

#: The book's matplotlib settings (``plt.rcParams.update({**FIGURE_STYLE, "figure.figsize": ...})``,
#: with ``%config InlineBackend.figure_formats = ['retina']``).  At 90 dpi a figure 7 in wide is
#: 630 CSS px, the text column of a laptop; retina PNGs hold twice the pixels, sharp on a
#: high-resolution screen and under a phone's zoom.  On a phone (a 358 px column) a figure is
#: shown at 0.4-0.6 of its size, so the text is set large for a figure: legends at 7 pt there
#: came out 3.5 CSS px high.
FIGURE_STYLE = {
    "figure.dpi": 90,
    "font.size": 11,
    "axes.titlesize": 11,
    "axes.labelsize": 11,
    "legend.fontsize": 9.5,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
}


@contextlib.contextmanager
def summarized_warnings(what="the calls of this cell"):
    """Collect the warnings of a notebook cell's many solves; print one summary per category at the end.

    A coarse mesh warns at every point of a sweep: flapping_stability at ``nt=1, ns=2`` printed
    335 AccuracyWarning blocks, 307 of them in one cell, and buried its results.  Inside this
    context they are counted instead, and after it one line per warning category gives the
    count and the first message (printed to stdout, so that the summary is part of the cell's
    output).  Nothing is printed when nothing warned.

    The filters in force are kept: a warning they ignore (``warnings.filterwarnings("ignore",
    category=AccuracyWarning)`` before the cell) is neither counted nor printed, and one they
    turn into an error still raises.  Only their deduplication ("default", "once", "module")
    is lifted, so that every warning is counted.

    Yields the list of caught ``warnings.WarningMessage`` (filled when the block ends).
    """
    saved = list(warnings.filters)
    with warnings.catch_warnings(record=True) as caught:
        # ("always" alone counted the warnings the caller had asked to ignore)
        warnings.resetwarnings()
        warnings.simplefilter("always")
        for action, message, category, module, lineno in reversed(saved):
            # (message and module are compiled patterns, None, or -- from some plug-ins -- plain strings)
            warnings.filterwarnings("always" if action in ("default", "once", "module") else action,
                                    getattr(message, "pattern", message) or "", category,
                                    getattr(module, "pattern", module) or "", lineno)
        yield caught
    by_category = {}
    for w in caught:
        by_category.setdefault(w.category.__name__, []).append(w)
    for name, group in by_category.items():
        head = f"{len(group)} {name}{'s' if len(group) > 1 else ''} in {what}; the first: "
        print(textwrap.fill(head + str(group[0].message), 100, subsequent_indent="    "))


# The reproducibility chapter reads the other executed notebooks' metadata: it runs last.
LAST_NOTEBOOKS = ("reproducibility",)


class ParameterError(InputError):
    """A papermill parameter of a notebook is invalid (a ``ValueError``)."""


def _as_parameter_error(name, check, *args, **kwargs):
    try:
        return check(*args, **kwargs)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"papermill parameter `{name}`: {exc}") from None


def check_real(value, name, **bounds):
    """Return the parameter ``value`` as a finite float within ``bounds``.

    ``bounds`` are those of ``rotortfe._validate.real``: ``minimum``, ``maximum``,
    ``strict_min``, ``strict_max``.  Raises :class:`ParameterError` naming ``name``.
    """
    return _as_parameter_error(name, _validate.real, value, name, **bounds)


def check_count(value, name, minimum=1, maximum=None):
    """Return the parameter ``value`` as an int in [minimum, maximum]; else :class:`ParameterError`."""
    if isinstance(value, float) and value.is_integer():
        # papermill's -p passes "4.0" as a float: say how to pass an integer there
        raise ParameterError(f"papermill parameter `{name}`: must be an integer, got the float {value!r} "
                             f"(write it without a decimal point: -p {name} {int(value)}).")
    return _as_parameter_error(name, _validate.count, value, name, minimum=minimum, maximum=maximum)


def _list_hint(name, values):
    """How to pass a list on papermill's command line (-p passes a string or a number)."""
    if isinstance(values, (str, bytes, int, float)) and not isinstance(values, bool):
        example = values if isinstance(values, (str, bytes)) and str(values).startswith("[") else f"[{values}]"
        return f"; -p passes one value: give a list with -y \"{name}: {example}\""
    return ""


def check_counts(values, name, minimum=1, maximum=None):
    """Return the parameter ``values`` (a non-empty list of counts) as a list of ints."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise ParameterError(f"papermill parameter `{name}`: must be a list of integers, got {values!r}"
                             f"{_list_hint(name, values)}.")
    values = list(values)
    if not values:
        raise ParameterError(f"papermill parameter `{name}`: must be a non-empty list of integers.")
    return [check_count(v, name, minimum=minimum, maximum=maximum) for v in values]


def check_reals(values, name, **bounds):
    """Return the parameter ``values`` (a non-empty list of reals) as a list of floats.

    Every entry is checked by :func:`check_real` with ``bounds``; a scalar, a string or an
    empty list raises :class:`ParameterError` naming ``name``.
    """
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise ParameterError(f"papermill parameter `{name}`: must be a list of real numbers, got {values!r}"
                             f"{_list_hint(name, values)}.")
    values = list(values)
    if not values:
        raise ParameterError(f"papermill parameter `{name}`: must be a non-empty list of real numbers.")
    return [check_real(v, name, **bounds) for v in values]


def check_choice(value, name, allowed):
    """Return ``value`` if it is one of ``allowed``; else :class:`ParameterError`."""
    return _as_parameter_error(name, _validate.choice, value, name, allowed)


def check_directory(value, name="results_dir", stale=None):
    """Create the output directory ``value`` (a path string) if needed and return it as a Path.

    ``stale``: the name of the results file the notebook writes at its end, removed here so
    that a run that fails later leaves no earlier run's numbers behind for a reader to take.
    """
    if not isinstance(value, (str, Path)) or not str(value).strip():
        raise ParameterError(f"papermill parameter `{name}`: must be a directory path, got {value!r}.")
    path = Path(value)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"papermill parameter `{name}`: cannot create {str(path)!r}: {exc}") from None
    if stale is not None:
        (path / stale).unlink(missing_ok=True)
    return path


# --- rotortfe book -------------------------------------------------------------------------


@dataclass(frozen=True)
class NotebookRun:
    """Outcome of executing one notebook.

    Attributes
    ----------
    name : str
        Notebook stem, e.g. ``"convergence"``.
    seconds : float
        Wall-clock execution time, s.
    error : str or None
        ``None`` on success; otherwise the failing cell and the error.
    """

    name: str
    seconds: float
    error: str | None = None

    @property
    def ok(self):
        return self.error is None


def find_root(start=None):
    """The repository root: the first parent of ``start`` (default: cwd) holding ``_toc.yml``."""
    here = Path(start or Path.cwd()).resolve()
    if start is not None and here.exists() and not here.is_dir():  # (a file was taken for its folder)
        raise InputError(f"the repository root must be a folder, got the file {here}.")
    for folder in (here, *here.parents):
        if (folder / "_toc.yml").is_file() and (folder / "notebooks").is_dir():
            return folder
    raise InputError(f"no rotortfe repository (a folder with _toc.yml and notebooks/) at or above {here}.")


def notebook_order(paths):
    """Sort notebook paths by name, with :data:`LAST_NOTEBOOKS` at the end."""
    return sorted(paths, key=lambda p: (p.stem in LAST_NOTEBOOKS, p.stem))


def _describe_failure(exc):
    # papermill's PapermillExecutionError carries the cell index and the kernel's error
    cell = getattr(exc, "cell_index", None)
    ename = getattr(exc, "ename", type(exc).__name__)
    evalue = getattr(exc, "evalue", str(exc))
    if cell is None:  # (a cell timeout has no index either: it was not "before execution", as this said)
        return f"{ename}: {evalue}"
    return f"cell {cell} (counted from 0): {ename}: {evalue}"


def run_notebooks(root, names=None, timeout=600, progress=True):
    """Execute the notebooks of ``root/notebooks`` into ``root/book`` with papermill.

    Parameters
    ----------
    root : path
        Repository root.
    names : list of str, optional
        Notebook stems to run (default: all of ``notebooks/*.ipynb``).
    timeout : int
        Per-cell timeout, s.
    progress : bool
        Show a tqdm progress bar over the notebooks.

    Returns
    -------
    list of NotebookRun
    """
    import nbformat
    import papermill
    from tqdm import tqdm

    timeout = _validate.count(timeout, "timeout")  # (papermill takes whole seconds)
    root = Path(root)
    sources = notebook_order((root / "notebooks").glob("*.ipynb"))
    if names:
        known = {p.stem: p for p in sources}
        # "convergence", "convergence.ipynb" and "notebooks/convergence.ipynb" name one notebook
        names = [Path(n).stem if n.endswith(".ipynb") else n for n in names]
        missing = sorted(set(names) - set(known))
        if missing:
            raise InputError(f"unknown notebook(s) {missing}; available: {sorted(known)}.")
        sources = [p for p in sources if p.stem in set(names)]
    (root / "book").mkdir(exist_ok=True)
    # executed into _build/executing and moved into book/ when it succeeds: a failing run (a cell
    # timeout, a bad parameter) left the committed, nbval-checked copy without its outputs
    executing, failed = root / "_build" / "executing", root / "_build" / "failed"
    executing.mkdir(parents=True, exist_ok=True)
    runs = []
    bar = tqdm(sources, unit="notebook", disable=not progress, file=sys.stderr)
    for src in bar:
        bar.set_description(f"{src.stem:<24s}")
        start = time.perf_counter()
        out, final = executing / src.name, root / "book" / src.name
        try:
            papermill.execute_notebook(
                str(src),
                str(out),
                parameters={},
                cwd=str(root),
                progress_bar=False,
                log_output=False,
                execution_timeout=timeout,
            )
            # one read and one write for the three touches of papermill's notebook (they were three of each)
            nb = nbformat.read(str(out), as_version=4)
            _coalesce(nb)
            _relative_paths(nb, root, output_path=final)
            nb.metadata["rotortfe"] = _source_record(root, src)
            nbformat.write(nb, str(out))
            os.replace(out, final)
            error = None
        except Exception as exc:  # noqa: BLE001 - report every failure and go on with the rest
            error = _describe_failure(exc)
            if out.is_file():  # the partly executed copy, for reading the failure
                failed.mkdir(parents=True, exist_ok=True)
                os.replace(out, failed / src.name)
                error += f" (the partly executed notebook: {failed / src.name}; {final.relative_to(root)} is unchanged)"
        runs.append(NotebookRun(src.stem, time.perf_counter() - start, error))
        if error:
            tqdm.write(f"FAILED {src.name}: {error}", file=sys.stderr)
    bar.close()
    return runs


def source_version(root, source):
    """(short git commit of ``root``'s HEAD, whether ``source`` or src/ differ from it); ("unknown", None) without git."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=str(root), capture_output=True, text=True, check=True).stdout.strip()

    try:
        commit = git("rev-parse", "--short", "HEAD")
        changed = bool(git("status", "--porcelain", "--", str(Path(source).resolve().relative_to(Path(root).resolve())), "src"))
    except (OSError, ValueError, subprocess.CalledProcessError):
        return "unknown", None
    return commit, changed


def record_source_version(path, root, source):
    """Store in the executed notebook at ``path`` the commit its ``source`` and the package ran from.

    The reproducibility chapter listed one commit for the whole book, the one it ran at itself,
    while the chapters had been executed at several others.  ``metadata.rotortfe`` holds
    ``git_commit`` and ``changed_since_commit`` (the source notebook or src/ had uncommitted
    changes then; None without git).
    """
    _rewrite(path, lambda nb: nb.metadata.update(rotortfe=_source_record(root, source)) or True)


def _rewrite(path, transform):
    """Apply ``transform(nb)`` (an in-memory edit, as run_notebooks applies them) to the notebook at
    ``path``; write it back when the result is truthy, and return the result."""
    import nbformat

    nb = nbformat.read(str(path), as_version=4)
    result = transform(nb)
    if result:
        nbformat.write(nb, str(path))
    return result


def _source_record(root, source):
    commit, changed = source_version(root, source)
    return {"git_commit": commit, "changed_since_commit": changed}


def relative_papermill_paths(path, root, output_path=None):
    """Record papermill's input and output paths of the notebook at ``path`` relative to ``root``.

    papermill stores the paths it was given (absolute here), so every run from another checkout
    changed the committed notebooks' metadata.  ``output_path``: the path to record as the output
    (the notebook was executed elsewhere and moved to it).  Returns True when the notebook was rewritten.
    """
    return _rewrite(path, lambda nb: _relative_paths(nb, root, output_path))


def _relative_paths(nb, root, output_path=None):
    """:func:`relative_papermill_paths` on a notebook in memory; True when it changed it."""
    record = nb.metadata.setdefault("papermill", {}) if output_path is not None else nb.metadata.get("papermill", {})
    changed = output_path is not None
    if changed:
        record["output_path"] = str(Path(output_path).resolve())
    for key in ("input_path", "output_path"):
        value = record.get(key)
        if value and Path(value).is_absolute():
            try:
                record[key] = Path(value).resolve().relative_to(Path(root).resolve()).as_posix()
                changed = True
            except ValueError:  # outside the repository: leave it
                pass
    return changed


def _require(module, command):
    """Raise InputError naming the extra to install when ``module`` is missing (for ``command``)."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise InputError(f"`{command}` needs the Python package {module!r}, which is not installed: "
                         "pip install 'rotortfe[book]' (or pip install -r requirements.txt in the repository).")


def coalesce_streams(path):
    """Merge the consecutive stdout (stderr) outputs of every cell of the notebook at ``path``.

    The kernel flushes a cell's prints in pieces as it pleases, so one ``print`` loop came out as
    one box in one run and two in the next: the book showed split outputs, and the stored
    notebook changed with no change of its content.  Returns the number of outputs merged away.
    """
    return _rewrite(path, _coalesce)


def _coalesce(nb):
    """:func:`coalesce_streams` on a notebook in memory; the number of outputs merged away."""
    merged = 0
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        outputs = []
        for out in cell.outputs:
            last = outputs[-1] if outputs else None
            if (out.output_type == "stream" and last is not None and last.output_type == "stream"
                    and last.name == out.name):
                last.text += out.text
                merged += 1
            else:
                outputs.append(out)
        cell.outputs = outputs
    return merged


def build_book(root, extra_args=()):
    """Run ``jupyter-book build . -W -n --keep-going`` in ``root``; return its exit code.

    The previous HTML and doctrees are removed first: Sphinx's incremental build does not
    redraw the navigation of unchanged pages when the table of contents changes.
    """
    for stale in ("html", ".doctrees"):
        shutil.rmtree(Path(root) / "_build" / stale, ignore_errors=True)
    cmd = [sys.executable, "-c", "from jupyter_book.cli.main import main; main()",
           "build", ".", "-W", "-n", "--keep-going", *extra_args]
    print("$ jupyter-book build . -W -n --keep-going", *extra_args, flush=True)
    return subprocess.call(cmd, cwd=str(root))


def _report(runs):
    width = max((len(r.name) for r in runs), default=10)
    print("\nnotebook".ljust(width + 2), "time, s  status")
    for r in runs:
        status = "ok" if r.ok else f"FAILED  {r.error}"
        print(f"{r.name:<{width}}  {r.seconds:7.1f}  {status}")
    failed = [r.name for r in runs if not r.ok]
    if failed:
        print(f"\n{len(failed)} notebook(s) failed: {', '.join(failed)} "
              f"(the partly executed copies are in _build/failed/ for inspection; book/ keeps the committed ones).")


def _cmd_book(args):
    root = find_root(args.root)
    if args.no_execute and args.no_build:
        raise InputError("--no-execute and --no-build together leave nothing to do.")
    if args.no_execute and args.notebooks:  # (the names were ignored: the whole book was built, exit 0)
        raise InputError(f"notebook names ({', '.join(args.notebooks)}) select what to execute; with --no-execute "
                         "nothing is executed and the whole book is built: drop the names or --no-execute.")
    if not args.no_execute:  # (a missing one failed every notebook or the build with a bare ModuleNotFoundError)
        _require("papermill", "rotortfe book")
    if not args.no_build:
        _require("jupyter_book", "rotortfe book")
    code = 0
    if not args.no_execute:
        runs = run_notebooks(root, names=args.notebooks, timeout=args.timeout, progress=not args.no_progress)
        _report(runs)
        if not all(r.ok for r in runs):
            code = 1
    if not args.no_build:
        if build_book(root) != 0:
            print("jupyter-book build failed (see the warnings above).")
            code = code or 2
        else:
            print(f"book built: {root / '_build' / 'html' / 'index.html'}")
    return code


# --- rotortfe tables -----------------------------------------------------------------------

TABLE_KEYS = (("table1_marching", "Table 1: marching mode"),
              ("table2_imposed_periodicity", "Table 2: imposed periodicity"))


def format_tables(ours, paper):
    """Both tables as text: our errors and CPU time beside the paper's, with ratios.

    Parameters
    ----------
    ours, paper : dict
        JSON-like dicts with keys ``table1_marching`` and ``table2_imposed_periodicity``,
        each a list of rows with ``NT``, ``NS``, ``cpu_time_s``,
        ``displacement_error_percent`` and ``velocity_error_percent`` (the layout of the
        paper's ``tables.json``).
    """
    lines = []
    for key, title in TABLE_KEYS:
        lines += ["", title, "NT NS |  disp. err. %  (paper)       ratio |  vel. err. %  (paper)        ratio"
                  " | CPU s  (paper)"]
        theirs = {(r["NT"], r["NS"]): r for r in paper.get(key, [])}
        for row in ours[key]:
            ref = theirs.get((row["NT"], row["NS"]), {})
            cells = []
            for field in ("displacement_error_percent", "velocity_error_percent"):
                mine, their = row[field], ref.get(field)
                ratio = f"{mine / their:9.3g}" if their else "        -"
                their_s = f"{their:11.5e}" if their is not None else "          -"
                cells.append(f"{mine:11.5e} ({their_s}) {ratio}")
            cpu_paper = ref.get("cpu_time_s")
            cpu = f"{row['cpu_time_s']:6.4f} ({cpu_paper if cpu_paper is not None else '-'})"
            lines.append(f"{row['NT']:2d} {row['NS']:2d} | " + " | ".join(cells) + f" | {cpu}")
    return "\n".join(lines)


def _cmd_tables(args):
    from .studies import convergence

    paper = convergence.paper_tables() if args.paper is None else args.paper  # parsed by _paper_tables_file
    ours = convergence.tables(repeats=args.repeats, progress=not args.no_progress)
    print("Eq. (49) with the paper's values; errors in % of the exact periodic state at psi = 2 pi;"
          " ratio = ours / paper; CPU s = our median of", args.repeats, "runs (paper's in parentheses).")
    print(format_tables(ours, paper))
    if "det_I_minus_Phi" in ours:
        print(f"\ndet(I - Phi): ours {ours['det_I_minus_Phi']:.12f}, paper {paper.get('paper_det_I_minus_Phi', '-')}")
    return 0


DESCRIPTION = ("Bilinear time finite elements for helicopter rotor blades: rebuild the book "
               "of notebooks, or print the paper's Tables 1 and 2 recomputed.")


def _positive_int(text):
    # argparse turns ArgumentTypeError into "argument --x: ..." and exit code 2
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def _paper_tables_file(text):
    """The parsed ``tables.json`` at path ``text``: an object of lists of rows with NT and NS."""
    try:
        paper = json.loads(Path(text).read_text())
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot read {text!r}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not valid JSON: {exc}") from None
    def number(value):  # a finite JSON number (bool is an int in Python, not in JSON; NaN is not JSON) or absent
        return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool)
                                 and math.isfinite(value))

    fields = ("displacement_error_percent", "velocity_error_percent", "cpu_time_s")
    rows_ok = isinstance(paper, dict) and any(key in paper for key, _ in TABLE_KEYS) and all(
        isinstance(paper.get(key, []), list)
        and all(isinstance(r, dict) and "NT" in r and "NS" in r and all(number(r.get(f)) for f in fields)
                for r in paper.get(key, []))
        for key, _ in TABLE_KEYS
    )
    if not rows_ok:
        # checked here, before the tables are computed: a text error value crashed the
        # formatting with a TypeError after the whole computation, and {} printed '-' everywhere
        keys = " and ".join(key for key, _ in TABLE_KEYS)
        raise argparse.ArgumentTypeError(
            f"{text!r} must hold a JSON object with {keys} (at least one): lists of rows with NT and NS, "
            f"and finite numbers (or null) for {', '.join(fields)}"
        )
    return paper


def main(argv=None):
    """Entry point of the ``rotortfe`` console script; returns the exit code.

    Bad arguments exit with code 2 and a one-line usage error, as argparse does.
    """
    from . import __version__

    parser = argparse.ArgumentParser(prog="rotortfe", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"rotortfe {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    book = sub.add_parser("book", help="execute the notebooks into book/ and build the HTML book")
    book.add_argument("notebooks", nargs="*", help="notebook names to execute (default: all)")
    book.add_argument("--no-execute", action="store_true", help="build from the notebooks already in book/")
    book.add_argument("--no-build", action="store_true", help="execute the notebooks only")
    book.add_argument("--no-progress", action="store_true", help="no progress bar")
    # (an integer: papermill's kernel client refused 1.5 with a TraitError, after the run had started)
    book.add_argument("--timeout", type=_positive_int, default=600, help="per-cell timeout, whole s (default 600)")
    book.add_argument("--root", default=None, help="repository root (default: found from the cwd)")
    book.set_defaults(func=_cmd_book, parser=book)

    tables = sub.add_parser("tables", help="print Tables 1 and 2 recomputed beside the paper's values")
    tables.add_argument("--paper", type=_paper_tables_file, default=None,
                        help="a tables.json with the paper's values to compare with")
    tables.add_argument("--repeats", type=_positive_int, default=5,
                        help="timing runs per case (median), default 5")
    tables.add_argument("--no-progress", action="store_true", help="no progress bar")
    tables.set_defaults(func=_cmd_tables, parser=tables)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        # what the commands reject is an argument (an unknown notebook, no repository at
        # --root): a usage error, not a traceback
        args.parser.error(str(exc))


if __name__ == "__main__":
    sys.exit(main())
