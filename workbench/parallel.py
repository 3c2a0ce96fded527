"""One large solve on MPI: ``mpirun -np N workbench run SCENE`` (docs/performance.md).

Rank 0 meshes with Netgen (and refines to the scene's layers), then NGSolve distributes the mesh:
rank 0 keeps no elements, ranks 1..N-1 get one part each (METIS), so N ranks compute on N - 1.
Every rank curves its part, assembles and solves V3 with CG + BDDC (a direct factorization does not
run distributed); integrals are summed over the ranks. Only rank 0 prints and writes summary.json;
every rank with elements writes its piece of the VTU, and rank 0 the ParaView file (.pvtu) that
joins them. The stages that need the whole surface or the whole mesh at once (frames onwards) are
refused under MPI before any meshing.

mpi4py is imported only when the process was started by mpirun with more than one rank.
"""
from __future__ import annotations

import os
from typing import Any

from .errors import SceneError

__all__ = ["world", "ranks", "is_root", "MPI_STAGES", "check_scene"]

# what a distributed run computes
MPI_STAGES = ("mesh", "thickness_potential")
# set by the MPI launchers: Open MPI, MPICH / Intel MPI (PMI), Slurm
_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "SLURM_NTASKS")


def world():
    """MPI.COMM_WORLD when started by mpirun with more than one rank, else None."""
    size = next((int(os.environ[v]) for v in _SIZE_VARIABLES if os.environ.get(v, "").isdigit()), 1)
    if size <= 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise SceneError(f"started on {size} MPI ranks, but mpi4py is not installed: pip install mpi4py "
                         "(Debian: apt-get install openmpi-bin libopenmpi-dev first)") from None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.size > 1 else None


def ranks() -> int:
    comm = world()
    return 1 if comm is None else comm.size


def is_root() -> bool:
    try:
        comm = world()
    except SceneError:  # mpirun without mpi4py: every rank says so
        return True
    return comm is None or comm.rank == 0


def check_scene(scene: Any) -> None:
    """Refuse, before meshing, a scene that needs more than a distributed run computes."""
    if world() is None:
        return
    extra = [s for s in scene.stages() if s not in MPI_STAGES]
    if extra:
        raise SceneError(f"needs: {', '.join(repr(s) for s in extra)} cannot run on {ranks()} MPI ranks (a "
                         f"distributed run computes {', '.join(MPI_STAGES)}); run it serially, or set "
                         "needs = [\"thickness_potential\"]")
    if scene.solver.method in ("direct", "cg+schwarz"):
        raise SceneError(f"solver.method = {scene.solver.method!r} does not run distributed: use 'cg+bddc' or "
                         "'auto' under MPI")
