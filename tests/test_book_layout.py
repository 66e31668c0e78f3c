"""The printed outputs of the executed notebooks fit the book's text column.

A line longer than ``TEXT_COLUMNS`` characters hides its end behind a scroll bar on a
laptop screen (tests/test_book_browser.py measures the column); tables are printed one
row per line, so they are kept to that width.  Cells tagged ``wide-output`` (sympy
expressions, which no line break would make readable) are exempt.
"""

from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXECUTED = sorted((ROOT / "book").glob("*.ipynb"))
TEXT_COLUMNS = 100  # as tests/test_book_browser.py (that module needs Chromium to import)


def _text(output):
    if output.output_type == "stream":
        return output.text
    return output.get("data", {}).get("text/plain", "")


@pytest.mark.parametrize("path", EXECUTED, ids=[p.stem for p in EXECUTED])
def test_printed_lines_fit_the_text_column(path):
    nb = nbformat.read(path, as_version=4)
    long_lines = [
        (index, len(line), line[:60])
        for index, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and "wide-output" not in cell.metadata.get("tags", [])
        for output in cell.get("outputs", [])
        for line in _text(output).splitlines()
        if len(line) > TEXT_COLUMNS
    ]
    assert not long_lines, (
        f"book/{path.name}: output lines longer than {TEXT_COLUMNS} characters (cell, length, start): "
        f"{long_lines[:5]}; wrap them (textwrap) or tag a formula's cell `wide-output`")


def test_the_exemption_is_for_formulas_only():
    tagged = [
        (path.stem, index)
        for path in EXECUTED
        for index, cell in enumerate(nbformat.read(path, as_version=4).cells)
        if "wide-output" in cell.metadata.get("tags", []) and "sp." not in cell.source and "sympy" not in cell.source
    ]
    assert not tagged, f"cells tagged wide-output that print no sympy expression: {tagged}"


@pytest.mark.parametrize("path", EXECUTED, ids=[p.stem for p in EXECUTED])
def test_the_parameter_check_cell_is_collapsed(path):
    # the intro says that every chapter's parameter-check cell (the one after the papermill
    # `parameters` cell) is collapsed in the book, and its results-file cell too
    cells = nbformat.read(path, as_version=4).cells
    tags = [c.metadata.get("tags", []) for c in cells]
    first = next(i for i, t in enumerate(tags) if "parameters" in t)
    check = next(i for i in range(first + 1, len(cells)) if cells[i].cell_type == "code")
    assert "hide-input" in tags[check], f"{path.name}: cell {check} after the parameters cell is not collapsed"
    writers = [i for i, c in enumerate(cells) if c.cell_type == "code" and "write_text(json.dumps" in c.source]
    assert writers and any("hide-input" in tags[i] for i in writers), f"{path.name}: its results-file cell shows"
