"""The classroom notebooks (issue 7): each runs top to bottom in a fresh kernel, and is committed with its outputs.

Every notebooks/*.ipynb is picked up, so a new notebook is tested as soon as it is added. The notebooks run at
the reduced budget (REST_NOTEBOOK_BUDGET=small) here; the committed copies keep the outputs of a full-budget run,
so they read well on a code host, and say so in their first code cell's output.
"""

import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT_S = 600


def execute(notebook, directory: Path):
    """Run every cell of `notebook` in a fresh python3 kernel started in `directory`; raises on a cell's error."""
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(directory)}})
    client.execute()
    return notebook


def code_cells(notebook):
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def test_notebook_kernel_runs_this_python():
    """The 'python3' kernel the notebooks run in is this interpreter (the project's venv), not another Python."""
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import sys; print(sys.prefix)")])
    output = execute(notebook, Path.cwd()).cells[0].outputs[0]
    assert output.text.strip() == sys.prefix  # the environment, not the binary a venv's python links to


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_runs_top_to_bottom_at_the_small_budget(path, monkeypatch):
    """Issue 7: each notebook runs top to bottom in a fresh kernel, cwd notebooks/, with REST_NOTEBOOK_BUDGET=small."""
    monkeypatch.setenv("REST_NOTEBOOK_BUDGET", "small")  # the kernel inherits this process's environment
    notebook = execute(nbformat.read(path, as_version=4), path.parent)
    outputs = [output for cell in code_cells(notebook) for output in cell.outputs]
    assert not [output for output in outputs if output.output_type == "error"]
    assert any("REST_NOTEBOOK_BUDGET=small" in output.get("text", "") for output in outputs)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_committed_notebook_keeps_the_outputs_of_one_full_budget_run(path):
    """Issue 7: the committed notebook was run top to bottom at the full budget and stores its figures and text."""
    cells = code_cells(nbformat.read(path, as_version=4))
    assert [cell.execution_count for cell in cells] == list(range(1, len(cells) + 1)), "run once, top to bottom"
    outputs = [output for cell in cells for output in cell.outputs]
    assert not [output for output in outputs if output.output_type == "error"]
    assert any("image/png" in output.get("data", {}) for output in outputs), "no figure is stored"
    assert any("REST_NOTEBOOK_BUDGET=full" in output.get("text", "") for output in outputs), "not a full-budget run"
    silent = [cell.source.splitlines()[0] for cell in cells
              if ("print(" in cell.source or "plt.show()" in cell.source)
              and "def " not in cell.source and not cell.outputs]
    assert not silent, f"cells that print or plot but store no output: {silent}"
