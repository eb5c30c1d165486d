"""Every notebook runs top to bottom (at small sizes), so none of them rots."""

import pathlib

import pytest

FOLDER = pathlib.Path(__file__).resolve().parent.parent / "notebooks"
# optimise_deployment.ipynb runs in tests/test_optimise.py, which also checks its result.
# The Monte Carlo and reproduction notebooks take one to two minutes each: slow.
SLOW = {"monte_carlo.ipynb", "reproduce_modi_misra.ipynb"}
NOTEBOOKS = [
    pytest.param(path, marks=pytest.mark.slow) if path.name in SLOW else path
    for path in sorted(FOLDER.glob("*.ipynb"))
    if path.name != "optimise_deployment.ipynb"
]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    nbformat = pytest.importorskip("nbformat")
    monkeypatch.setenv("JAXTETHER_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()  # raises CellExecutionError with the failing cell's traceback
    errors = [
        output
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
        if output.get("output_type") == "error"
    ]
    assert not errors
