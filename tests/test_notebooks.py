"""The notebooks: committed without outputs, and they run to the end with a short horizon.

Each notebook reads its simulated time from DRAKE_CONTROL_NOTEBOOK_DURATION
(first code cell); here it is 0.5 s. The force notebook's runs that must
reach the wall take at least 2.5 s whatever the horizon, so it runs for about
a minute here, the other two for about 10 s each.
The kernel is "python3" of the running interpreter (jupyter_client starts
``python`` of the kernelspec as ``sys.executable``).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
EXPECTED = {"01_joint_space.ipynb", "02_task_space.ipynb", "03_force_control.ipynb"}
SHORT_DURATION = 0.5
"""Simulated time [s] of every run when the notebooks are tested."""
HORIZON_VARIABLE = "DRAKE_CONTROL_NOTEBOOK_DURATION"

# Appended to each notebook when tested: the notebook read the short horizon.
_CHECK_HORIZON = f"assert DURATION == {SHORT_DURATION}, DURATION"


def test_every_chapter_section_has_a_notebook():
    assert EXPECTED <= {path.name for path in NOTEBOOKS}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_committed_clean(path: Path):
    notebook = nbformat.read(path, as_version=nbformat.NO_CONVERT)
    assert notebook.nbformat == 4
    nbformat.validate(notebook)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    for cell in code:
        assert cell.outputs == [], f"{path.name}: a cell has outputs:\n{cell.source[:200]}"
        assert cell.execution_count is None, f"{path.name}: a cell has an execution count"
    assert HORIZON_VARIABLE in code[0].source, "the first code cell must read the horizon"
    source = "".join(cell.source for cell in code)
    assert "duration=DURATION" in source, "no run uses the horizon"
    assert "StartRecording" in source and "PublishRecording" in source, "no MeshCat recording"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_to_the_end(path: Path, tmp_path, monkeypatch):
    from nbclient import NotebookClient

    monkeypatch.setenv(HORIZON_VARIABLE, str(SHORT_DURATION))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    notebook = nbformat.read(path, as_version=4)
    notebook.cells.append(nbformat.v4.new_code_cell(_CHECK_HORIZON))
    client = NotebookClient(
        notebook,
        timeout=120,
        startup_timeout=60,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()  # raises CellExecutionError, with the cell, on any error

    outputs = [output for cell in notebook.cells if "outputs" in cell for output in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2, f"{path.name} drew {len(images)} figures"
    printed = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "http://localhost:" in printed, "MeshCat did not start (no address printed)"
