"""examples/quickstart.ipynb runs top to bottom on the real trials, draws its figures inline, and is
committed without outputs (so diffs stay readable and no machine's numbers or paths are stored)."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "quickstart.ipynb"


def test_committed_notebook_has_no_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    assert all(not c.outputs and c.execution_count is None for c in code), "strip outputs before committing"


@pytest.mark.timeout(600)
def test_notebook_runs_and_draws_inline(data_dir, monkeypatch, tmp_path):
    monkeypatch.setenv("BROADBENCH_DATA", str(data_dir))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2  # Figure 8 and the per-trial error plot
    text = "".join(o.get("text", "") + o.get("data", {}).get("text/plain", "") for o in outputs)
    assert "TAGP" in text and "of 39 trials" in text and "my filter" not in text  # numbers, not labels
