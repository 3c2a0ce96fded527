"""One large solve on MPI: the distributed V3 gives the serial capacitance (docs/performance.md)."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.mpi
# as root, Open MPI needs both to start at all
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
SPHERE = ["geometries/sphere.toml", "--set", 'needs=["thickness_potential"]', "--set", "order=3"]


def _need_mpi():
    if shutil.which("mpirun") is None:
        pytest.skip("no mpirun (Debian: apt-get install openmpi-bin libopenmpi-dev)")
    pytest.importorskip("mpi4py")


def _run(args, ranks=None, timeout=300):
    cmd = [sys.executable, "-m", "workbench.cli", "run", *args]
    if ranks:
        cmd = ["mpirun", "-np", str(ranks), *cmd]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=ENV)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    proc = _run(SPHERE + ["--out", str(out)])
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text())


# 2 ranks in the default suite (one computing rank: the distributed code path); 3 (two parts, on 2
# cores) under -m slow
@pytest.mark.parametrize("ranks", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_the_distributed_capacitance_is_the_serial_one(tmp_path, serial, ranks):
    """The same mesh and space on N ranks (N - 1 of them holding elements): the same discrete V3, so
    the capacitance agrees to the solver's tolerance (1e-12 residual; 1e-9 is the issue's bound), and
    so do the errors against the closed form. Only rank 0 prints."""
    _need_mpi()
    proc = _run(SPHERE + ["--out", str(tmp_path)], ranks=ranks)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["mpi_ranks"] == ranks
    assert summary["ndof"] == serial["ndof"] and summary["mesh"]["ne"] == serial["mesh"]["ne"]
    assert summary["capacitance"] == pytest.approx(serial["capacitance"], rel=1e-9)
    assert summary["exact_errors"]["V3"]["h1_rel"] == pytest.approx(serial["exact_errors"]["V3"]["h1_rel"], rel=1e-6)
    assert summary["potentials"]["thickness"]["method"] == "cg+bddc"
    assert proc.stdout.count("capacitance  ") == 1  # one table, from rank 0
    # the pieces read as one grid carrying V3 = +-h/2 on the faces
    pv = pytest.importorskip("pyvista")
    grid = pv.read(tmp_path / "sphere.pvtu")
    assert grid.n_cells > 0
    assert grid.point_data["V3"].max() == pytest.approx(7.5, abs=1e-9)
    assert grid.point_data["V3"].min() == pytest.approx(-7.5, abs=1e-9)


def test_stages_that_do_not_distribute_are_refused_before_meshing(tmp_path):
    _need_mpi()
    proc = _run(["geometries/ellipsoid.toml", "--out", str(tmp_path)], ranks=2)
    assert proc.returncode == 2
    assert "'frames', 'middle_surface' cannot run on 2 MPI ranks" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("method", ["direct", "cg+schwarz"])
def test_solvers_that_do_not_distribute_are_refused_before_meshing(tmp_path, method):
    """The sparse factorization and the two-level Schwarz preconditioner (its coarse correction
    slices a serial vector's P1 dofs) run serially only: refused under MPI with the key and the
    value, before meshing."""
    _need_mpi()
    proc = _run(SPHERE + ["--set", f"solver.method='{method}'", "--out", str(tmp_path)], ranks=2)
    assert proc.returncode == 2
    assert f"solver.method = '{method}' does not run distributed" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "summary.json").exists()
