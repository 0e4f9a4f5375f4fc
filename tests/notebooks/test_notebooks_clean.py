"""The notebooks in ``notebooks/`` are stored clean: no outputs, no execution counts, no widget state.

They are executed in CI by ``make notebooks`` (nbmake); this test only checks how they are stored, so it
needs nothing beyond the standard library. To clean a notebook: ``nbstripout notebooks/*.ipynb`` or
``jupyter nbconvert --clear-output --inplace notebooks/*.ipynb``.
"""

import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))


def _cells(path: Path) -> list[dict]:
    return json.loads(path.read_text(encoding="utf-8"))["cells"]


def _source(cell: dict) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 4, f"expected the example notebooks in notebooks/, found {NOTEBOOKS}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_has_no_outputs(path: Path):
    dirty = [i for i, c in enumerate(_cells(path))
             if c["cell_type"] == "code" and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, (f"{path.name}: cells {dirty} have outputs or execution counts; strip them before "
                       "committing (nbstripout, or jupyter nbconvert --clear-output --inplace)")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_has_no_widget_state(path: Path):
    meta = json.loads(path.read_text(encoding="utf-8")).get("metadata", {})
    assert "widgets" not in meta, f"{path.name}: saved ipywidgets state in the metadata; strip it"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_layout(path: Path):
    cells = _cells(path)
    assert cells[0]["cell_type"] == "markdown", f"{path.name}: the first cell must say what the notebook shows"
    first_code = next(c for c in cells if c["cell_type"] == "code")
    assert any(line.startswith("SIZE =") for line in _source(first_code).splitlines()), \
        f"{path.name}: the first code cell must define SIZE (the knob to go bigger)"
    last_code = [c for c in cells if c["cell_type"] == "code"][-1]
    assert "assert " in _source(last_code), f"{path.name}: the last code cell must assert the notebook's key fact"
