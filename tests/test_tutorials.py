"""The tutorial notebooks of docs/tutorials run from top to bottom (a failing cell fails the suite)."""

from __future__ import annotations

import pytest

from tests.conftest import REPO

NOTEBOOKS = sorted((REPO / "docs" / "tutorials").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_tutorial_runs(path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "notebooks are stored without outputs"
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()  # raises CellExecutionError, naming the cell, when one fails
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.outputs
                 if "image/png" in o.get("data", {}) or "text/html" in o.get("data", {}))
    assert images > 0, "a tutorial shows its figures"


def test_there_are_the_four_tutorials():
    assert [p.stem for p in NOTEBOOKS] == ["01-read-a-cdem2d-run", "02-calibrate-a-material",
                                          "03-watch-a-running-model", "04-measure-the-structures"]
