"""Execute every notebook top to bottom with a real kernel (they are committed without outputs)."""

import pathlib

import nbformat
import pytest

# Each notebook runs in a real kernel: 0.5–2.5 min apiece.
pytestmark = pytest.mark.slow
from nbclient import NotebookClient

NOTEBOOKS = sorted((pathlib.Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    # No wall-time assertion (timings belong in benchmarks; the suite's --durations report
    # shows each notebook's): the per-cell timeout only stops a hang.
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert errors == []
    # Every code cell ran and the figures were drawn.
    assert all(c.get("execution_count") for c in nb.cells if c.cell_type == "code")
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.get("outputs", []))
    assert images >= 1
