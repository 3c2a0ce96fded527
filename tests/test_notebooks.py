"""The notebooks run headless, top to bottom, on small settings."""
import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


@pytest.mark.parametrize("name", ["01_thickness_potential.ipynb", "02_coordinates.ipynb",
                                  "03_elementary_deformations.ipynb", "04_convergence.ipynb",
                                  "05_sweeps.ipynb", "06_morphogenesis.ipynb"])
def test_notebook_runs(name, monkeypatch):
    monkeypatch.setenv("WORKBENCH_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert len(images) >= 1  # every notebook shows its pictures
