"""The executed notebooks in book/ are those of notebooks/: same cells, same sources.

``pytest --nbval book/*.ipynb`` checks that the stored outputs match a fresh run of the
*stored* sources; this checks that those sources are still the ones in notebooks/, i.e. that
nobody edited a source notebook without re-running ``rotortfe book``.
"""

from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _cells(path):
    nb = nbformat.read(path, as_version=4)
    # papermill adds an "injected-parameters" cell only when parameters are passed
    return [(c.cell_type, c.source) for c in nb.cells if "injected-parameters" not in c.metadata.get("tags", [])]


@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_executed_copy_matches_its_source(source):
    executed = ROOT / "book" / source.name
    assert executed.is_file(), f"book/{source.name} is missing: run `rotortfe book {source.stem}`"
    ours, stored = _cells(source), _cells(executed)
    changed = [i for i, (a, b) in enumerate(zip(ours, stored)) if a != b]
    assert len(ours) == len(stored) and not changed, (
        f"book/{source.name} was executed from another version of notebooks/{source.name} "
        f"(cells differ: {changed or 'count'}): run `rotortfe book {source.stem}`")


@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_executed_with_default_parameters_and_without_error(source):
    nb = nbformat.read(ROOT / "book" / source.name, as_version=4)
    record = nb.metadata.get("papermill", {})
    assert record, f"book/{source.name} was not written by papermill"
    assert not record.get("parameters"), f"book/{source.name} ran with parameters {record['parameters']}"
    assert not record.get("exception"), f"book/{source.name} stopped with an error"
