"""Meshing (docs/theory.md §2): Netgen meshes of a shell's CSG, layers through the thickness, uniform
refinement and high-order curving.

``mesh_scene(scene) -> MeshResult``. The mesher asks the shell for its CSG, its face names and its
Netgen parameters; it knows nothing of any particular shape. Lengths in µm; the AP axis is z.
"""
from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import BudgetError, MeshingError, NetgenFailure, SceneError
from .scene import NETGEN_OPTIMIZE_STEPS

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import Mesh

__all__ = ["MeshResult", "mesh_scene", "generate_mesh", "uniform_refine", "thickness_layers", "curved_quality",
           "shape_quality", "boundary_vertices", "element_corners", "estimate_elements", "check_element_budget"]


# regenerating a base mesh whose curved elements fold: Netgen's curvaturesafety (element size
# ~ radius of curvature / curvaturesafety) is raised by this factor each time, at most this often
CURVATURE_SAFETY_STEP = 1.5
MAX_REGENERATIONS = 4


@dataclass(frozen=True)
class MeshResult:
    """A curved NGSolve mesh, what it cost, how it resolves the thickness and how good its curved
    elements are. ``refinements`` counts Netgen's uniform refinements (each tetrahedron into 8)
    applied to the generated mesh; ``quality`` is :func:`curved_quality`; ``generation`` says which
    curvature safety the base mesh was generated with and how often it was regenerated."""

    mesh: "Mesh"
    order: int
    timings: dict = field(default_factory=dict)
    layers: dict = field(default_factory=dict)
    refinements: int = 0
    quality: dict = field(default_factory=dict)
    generation: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)  # a distributed mesh: {"ne", "nv"} of the whole mesh
    # a geometry given as a triangulation: how far the curved mesh lies from it (Shell.surface_deviation)
    deviation: dict = field(default_factory=dict)

    @property
    def ne(self) -> int:
        return self.counts.get("ne", self.mesh.ne)

    def summary(self) -> dict:
        return {"ne": self.ne, "nv": self.counts.get("nv", self.mesh.nv), "curve_order": self.order,
                "refinements": self.refinements, "layers": self.layers, "quality": self.quality,
                **({"surface_deviation": self.deviation} if self.deviation else {}), **self.generation}

    def warnings(self) -> list[str]:
        out = []
        if self.quality.get("inverted_elements"):
            out.append(f"{self.quality['inverted_elements']} curved elements fold (min det J / max det J = "
                       f"{self.quality['min_jacobian_ratio']:.3g}): integrals count part of them twice and the "
                       "geometry error stops falling with the order; use mesh.curving = 'regenerate' or a "
                       "larger mesh.curvature_safety")
        return out


def curved_quality(mesh: "Mesh", order: int) -> dict:
    """The Jacobian ratio min det J / max det J of every curved element, sampled on a lattice of
    ``order + 2`` points per edge (det J of a degree-p map is a polynomial of degree 3(p - 1); the
    lattice finds a sign change of any fold wider than a lattice cell). Straight elements have ratio
    1; a ratio <= 0 means the element folds (its map is not invertible: integrals count part of it
    twice). Only elements touching a curved boundary are sampled, the others are straight.
    Returns {"min_jacobian_ratio", "inverted_elements", "sampled_elements"}."""
    return _quality_and_folds(mesh, order)[0]


def shape_quality(mesh: "Mesh") -> tuple[float, float]:
    """Min and median of 6 sqrt(2) |volume| / rms(edge)^3 over the straight tetrahedra (1 for the
    regular one, 0 for a flat one): the shapes a refinement flattens and ``mesh.smooth_refined``
    rounds again (docs/performance.md)."""
    p = element_corners(mesh)
    volume = np.abs(np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])) / 6
    rms = np.sqrt(np.mean([((p[:, i] - p[:, j]) ** 2).sum(axis=1)
                           for i, j in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))], axis=0))
    quality = 6 * np.sqrt(2) * volume / rms ** 3
    return float(quality.min()), float(np.median(quality))


def _quality_and_folds(mesh: "Mesh", order: int) -> tuple[dict, np.ndarray]:
    """:func:`curved_quality` and which elements fold (a boolean per element)."""
    if order <= 1 or mesh.ne == 0:  # (rank 0 of a distributed mesh holds no elements)
        return ({"min_jacobian_ratio": 1.0, "inverted_elements": 0, "sampled_elements": 0},
                np.zeros(mesh.ne, dtype=bool))
    from ngsolve import specialcf
    from ngsolve.fem import Det

    from .sampling import evaluate_mapped, map_points, reference_lattice

    ref, _ = (reference_lattice(order + 2) if mesh.dim == 3 else _triangle_lattice(order + 2))
    det = Det(specialcf.JacobianMatrix(mesh.dim))
    values = evaluate_mapped(det, map_points(mesh, ref))[:, 0].reshape(mesh.ne, -1)
    near = np.zeros(mesh.ne, dtype=bool)
    near[_elements_touching_boundary(mesh)] = True
    ratio = np.where(near, values.min(axis=1) / values.max(axis=1), 1.0)
    return ({"min_jacobian_ratio": float(ratio.min()), "inverted_elements": int((ratio <= 0).sum()),
             "sampled_elements": int(near.sum())}, ratio <= 0)


def _fold_restrictions(mesh: "Mesh", folded: np.ndarray, refinements: int) -> np.ndarray:
    """Rows (x, y, z, h) asking the base mesh for a third of the size of each folded element there:
    its centroid, and its longest edge x 2^refinements (the base element it came from) / 3. (A
    half left a fold next to the first ones on the h = 12.5 µm ellipsoid and on the bean at P3, a
    second regeneration each; a third needs one: 4 908 and 2 549 tets, measured.)"""
    corners = element_corners(mesh)[folded]  # (k, 4, 3)
    pairs = [(i, j) for i in range(corners.shape[1]) for j in range(i)]
    longest = np.max([np.linalg.norm(corners[:, i] - corners[:, j], axis=1) for i, j in pairs], axis=0)
    return np.column_stack([corners.mean(axis=1), longest * 2 ** refinements / 3])


# how many orders above the elements' own a geometry may be curved where the elements' own order folds
SUPERPARAMETRIC_STEPS = 2


def curve_without_folds(mesh: "Mesh", order: int, highest: int | None = None) -> int | None:
    """Curve ``mesh`` at the lowest order from ``order`` to ``highest`` (default ``order`` +
    SUPERPARAMETRIC_STEPS) whose curved elements do not fold (:func:`curved_quality`); returns that
    order, or None when every one folds (the mesh is left curved at ``order``). A geometry of higher
    order than the elements is at least as accurate (the error of the curved boundary falls with its
    own order); folding is not monotone in the order (measured on the slit Table 1 shell with
    openings at 0.965 a, 6 806 tets: 8 folds at order 3, none at 2, 4, 5, 6), so one order up often
    saves a finer mesh (there: 38 678 tets)."""
    highest = order + SUPERPARAMETRIC_STEPS if highest is None else highest
    for geometry in range(order, max(highest, order) + 1):
        mesh.Curve(geometry)
        if curved_quality(mesh, geometry)["inverted_elements"] == 0:
            return geometry
    mesh.Curve(order)
    return None


def _triangle_lattice(m: int):
    from .sampling import reference_triangle_lattice
    return reference_triangle_lattice(m)


def _cells(mesh: "Mesh", boundary: bool = False) -> np.ndarray:
    """The vertex numbers (0-based, NGSolve's) of the volume elements, or with ``boundary`` of the
    boundary elements (triangles; segments on a 2D mesh), one row each."""
    ngm = mesh.ngmesh
    dim = mesh.dim - int(boundary)
    elements = (ngm.Elements1D, ngm.Elements2D, ngm.Elements3D)[dim - 1]()
    return elements.NumPy()["nodes"][:, :dim + 1].astype(np.int64) - 1


def element_corners(mesh: "Mesh") -> np.ndarray:
    """The straight volume elements' vertex coordinates, (ne, dim + 1, dim): the mesh's own points,
    not the curved geometry."""
    return np.asarray(mesh.ngmesh.Coordinates(), dtype=float)[_cells(mesh)]


def boundary_vertices(mesh: "Mesh") -> np.ndarray:
    """The numbers (0-based, sorted) of the vertices on the mesh's boundary faces."""
    return np.unique(_cells(mesh, boundary=True))


def _elements_touching_boundary(mesh: "Mesh") -> np.ndarray:
    """Indices of the volume elements with a vertex on the boundary (the curved ones among them)."""
    on_boundary = np.zeros(mesh.nv, dtype=bool)
    on_boundary[boundary_vertices(mesh)] = True
    return np.where(on_boundary[_cells(mesh)].any(axis=1))[0]


def thickness_layers(mesh: "Mesh", faces: tuple[str, str]) -> dict:
    """Elements through the thickness, measured as the graph distance (in mesh edges) from each
    vertex of the second face in ``faces`` to the first: {min, p5, median, mean} over those vertices.

    One layer of tetrahedra gives 1 everywhere; each refinement doubles it, except at vertices
    next to faces that cross the thickness (slit, cuts, lateral faces), whose triangulation keeps
    edges joining the two faces directly: the median is the robust figure."""
    ngm = mesh.ngmesh
    if mesh.dim == 3:
        cells = ngm.Elements3D().NumPy()["nodes"][:, :4].astype(np.int64) - 1  # netgen counts from 1
        top, bottom = _face_vertices(mesh, faces)
    else:
        cells = ngm.Elements2D().NumPy()["nodes"][:, :3].astype(np.int64) - 1
        top, bottom = _boundary_vertices_2d(mesh, faces)
    if not len(top) or not len(bottom):
        return {"min": 0.0, "p5": 0.0, "median": 0.0, "mean": 0.0}
    corners = cells.shape[1]
    pairs = [(i, j) for i in range(corners) for j in range(i + 1, corners)]
    # mesh edges, both directions (duplicates from neighbouring elements do no harm)
    tails = np.concatenate([cells[:, i] for i, j in pairs] + [cells[:, j] for i, j in pairs])
    heads = np.concatenate([cells[:, j] for i, j in pairs] + [cells[:, i] for i, j in pairs])
    # breadth-first from the whole first face at once, one vectorized sweep over the edges per level
    # (scipy's shortest_path cost an import and 0.4 s on the default mesh: measured)
    dist = np.full(mesh.nv, -1, dtype=np.int64)
    dist[top] = 0
    level = 0
    while (dist[bottom] < 0).any():
        reached = np.zeros(mesh.nv, dtype=bool)
        reached[heads[dist[tails] == level]] = True
        new = reached & (dist < 0)
        if not new.any():  # the second face is not connected to the first
            break
        level += 1
        dist[new] = level
    d = dist[bottom].astype(float)
    d = d[d >= 0]
    if not len(d):
        return {"min": 0.0, "p5": 0.0, "median": 0.0, "mean": 0.0}
    return {"min": float(d.min()), "p5": float(np.percentile(d, 5)), "median": float(np.median(d)),
            "mean": float(d.mean())}


def _face_vertices(mesh: "Mesh", faces: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    """Vertex numbers (from 0) of the surface triangles named ``faces[0]`` and ``faces[1]``."""
    ngm = mesh.ngmesh
    triangles = ngm.Elements2D().NumPy()
    index = triangles["index"]
    names = {i: ngm.FaceDescriptor(int(i)).bcname for i in np.unique(index)}
    nodes = triangles["nodes"][:, :3].astype(np.int64) - 1
    picked = []
    for face in faces:
        mine = np.isin(index, [i for i, name in names.items() if name == face])
        picked.append(np.unique(nodes[mine]))
    return picked[0], picked[1]


def _boundary_vertices_2d(mesh: "Mesh", faces: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    from ngsolve import BND

    top, bottom = set(), set()
    for el in mesh.Elements(BND):
        if el.mat == faces[0]:
            top.update(v.nr for v in el.vertices)
        elif el.mat == faces[1]:
            bottom.update(v.nr for v in el.vertices)
    return np.fromiter(top, dtype=np.int64), np.fromiter(bottom, dtype=np.int64)


# a regular tetrahedron of edge s has the volume s^3 / (6 sqrt 2)
_TET_VOLUME = 1.0 / (6.0 * math.sqrt(2.0))


def estimate_elements(scene: Any, curvature_safety: float | None = None, maxh: float | None = None) -> dict:
    """The element count the mesher expects, before Netgen runs: the shell's volume over the volume of
    a tetrahedron of the effective size s = min(maxh, smallest radius of curvature / curvature safety,
    thickness) (Netgen sizes elements by the curvature and keeps about one across the thickness),
    times 8 per uniform refinement (those that reach ``mesh.min_layers`` and the extra ones).
    Measured against Netgen on the shipped scenes it is 0.9-6x the real count: a bound to refuse
    runaway meshes (a needle-thin inner surface, a torus tube of half a micrometre), not a forecast."""
    shell = scene.geometry
    cs = curvature_safety or scene.mesh.curvature_safety
    maxh = shell.mesh_parameters(maxh or scene.mesh.maxh, cs)["maxh"]
    volume, radius = shell.size_hint()
    rim_length, rim_radius = shell.rim_hint()
    size = min(maxh, radius / cs if radius > 0 else 0.0, shell.h)
    cell = (lambda s: s ** 2 * math.sqrt(3) / 4) if shell.dim == 2 else (lambda s: s ** 3 * _TET_VOLUME)
    base = volume / cell(size) if size > 0 else math.inf
    layers = max(1.0, shell.h / size) if size > 0 else math.inf
    if rim_length > 0:  # a tube of elements of the rim's size along each tight rim
        rim_size = min(size, rim_radius / cs) if rim_radius > 0 else 0.0
        base += rim_length * shell.h * rim_size / cell(rim_size) if rim_size > 0 else math.inf
    to_layers = max(0, math.ceil(math.log2(scene.mesh.min_layers / layers))) if math.isfinite(layers) else 0
    refinements = min(to_layers, 6) + scene.mesh.refinements
    factor = (8 if shell.dim == 3 else 4) ** refinements
    return {"size_um": size, "base_elements": base, "refinements": refinements, "elements": base * factor}


def check_element_budget(scene: Any, curvature_safety: float | None = None, maxh: float | None = None) -> dict:
    """Refuse, before Netgen runs, a mesh whose estimated element count (:func:`estimate_elements`)
    exceeds ``mesh.max_elements``; returns the estimate."""
    estimate = estimate_elements(scene, curvature_safety, maxh)
    if not estimate["elements"] <= scene.mesh.max_elements:
        raise SceneError(
            f"the {scene.kind} mesh would have about {estimate['elements']:.3g} elements (effective size "
            f"{estimate['size_um']:.3g} µm from the radius of curvature, the thickness and maxh; "
            f"{estimate['refinements']} uniform refinements), above mesh.max_elements = "
            f"{scene.mesh.max_elements:.3g}; nothing was meshed. Check the geometry (a surface of almost "
            "no radius?), or set mesh.max_elements higher if the machine has the memory (~1 kB per element)")
    return estimate


# Netgen's mesh optimization runs its loops on NGSolve's task manager (the same mesh, point for
# point, on every scene in geometries/, measured): the whole mesh stage 7-9 % faster on a quiet
# machine with 2 cores, 27-65 % slower beside a busy process, the same in notebook 01's slider
# (benchmarks/parallel_meshing.py, docs/performance.md)
PARALLEL_MESHING = True

# meshes expected above this many elements are generated in a worker process (interruptible, and
# stopped at a deadline); smaller ones in-process, where the worker's start would dominate
WORKER_ELEMENTS = 50_000


def generate_mesh(scene: Any, curvature_safety: float | None = None,
                  restrictions: np.ndarray | None = None, maxh: float | None = None) -> tuple["Mesh", float]:
    """Netgen volume mesh (straight, uncurved) of the scene's shell; seconds spent. The element
    budget is checked first; large meshes, or any mesh under a time limit, are generated in a worker
    process that Ctrl-C or the deadline terminates. ``restrictions``: rows (x, y, z, h), local
    mesh sizes Netgen must respect (adaptive remeshing). ``maxh``: instead of ``scene.mesh.maxh``."""
    from ngsolve import Mesh

    from . import runtime

    shell = scene.geometry
    cs = curvature_safety or scene.mesh.curvature_safety
    estimate = check_element_budget(scene, cs, maxh)
    params = shell.mesh_parameters(maxh or scene.mesh.maxh, cs)
    if scene.mesh.optimize_steps != NETGEN_OPTIMIZE_STEPS:  # (Netgen's default is left unsaid)
        params.update(optsteps2d=scene.mesh.optimize_steps, optsteps3d=scene.mesh.optimize_steps)
    restrictions = None if restrictions is None or len(restrictions) == 0 else np.asarray(restrictions, dtype=float)
    t0 = time.perf_counter()
    runtime.check_deadline("meshing")
    console = _NetgenConsole()
    try:
        # a daemonic process (a Dask or multiprocessing pool worker) may not start children: there
        # Netgen runs in process, and the pool's own timeout is what bounds it
        import multiprocessing

        from .parallel import world
        # nor may an MPI rank fork safely (the MPI library's state is not fork-safe)
        in_worker_ok = (not multiprocessing.current_process().daemon and world() is None
                        and shell.geometry_survives_reload)
        if in_worker_ok and (estimate["base_elements"] > WORKER_ELEMENTS or runtime.deadline() is not None):
            ngmesh = _generate_in_worker(shell, params, restrictions)
        else:
            with console:
                ngmesh = _netgen(shell, params, restrictions)
    except (KeyboardInterrupt, BudgetError, MeshingError):  # (ours: e.g. a given mesh asked to remesh)
        raise
    except Exception as exc:  # netgen raises NgException (a plain Exception)
        raise NetgenFailure(
            f"Netgen could not mesh {shell.kind} geometry {shell} with "
            + ", ".join(f"{k} = {v:g}" for k, v in params.items())
            + f": {console.quoted(exc)}; where the shell is thin or strongly curved, raise curvature_safety or lower maxh",
            curvature_safety=cs) from None
    mesh = Mesh(ngmesh)
    if mesh.ne == 0:
        raise MeshingError(f"Netgen produced an empty mesh for {shell}")
    return mesh, time.perf_counter() - t0


class _NetgenConsole:
    """Netgen's own console lines (" ERROR: Problem in Surface mesh generation", printed to the
    process's stdout by its C++ code) kept out of the user's terminal or notebook: the mesher may
    retry and succeed, and a failure's message quotes them (:meth:`quoted`)."""

    def __init__(self):
        self._text, self._saved = "", None

    def __enter__(self):
        import os
        import sys
        import tempfile

        try:
            sys.stdout.flush()
            self._saved = os.dup(1)
        except (OSError, ValueError, AttributeError):  # no real stdout (an embedding host): leave it
            self._saved = None
            return self
        self._file = tempfile.TemporaryFile()
        os.dup2(self._file.fileno(), 1)
        return self

    def __exit__(self, *exc):
        import ctypes
        import os

        if self._saved is None:
            return False
        try:
            ctypes.CDLL(None).fflush(None)  # C stdio (and C++ cout, synced with it) into the file first
        except (OSError, AttributeError):
            pass
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._file.seek(0)
        self._text = self._file.read().decode(errors="replace")
        self._file.close()
        return False

    def quoted(self, exc) -> str:
        """``exc``'s message, and what Netgen printed where the message does not say it already."""
        said = " ".join(self._text.split())
        message = str(exc) or type(exc).__name__
        return message + (f" (Netgen printed: {said})" if said and said not in message else "")


def _netgen(shell, params: dict, restrictions: np.ndarray | None):
    """Netgen's mesh of the shell with its named faces; with local size restrictions if given. A
    shell given as a finished volume mesh (Shell.prebuilt_mesh) is used as it is."""
    prebuilt = shell.prebuilt_mesh()
    if prebuilt is not None:
        if restrictions is not None:
            raise MeshingError(f"{shell.kind} geometry {shell} is a given volume mesh: it cannot be remeshed "
                               "with local sizes (use uniform or bisection refinement)")
        return prebuilt
    from ngsolve import TaskManager

    geo = shell.csg()
    with TaskManager() if PARALLEL_MESHING else contextlib.nullcontext():
        if restrictions is None:
            ngmesh = geo.GenerateMesh(**params)
        else:
            from netgen.meshing import MeshingParameters
            mp = MeshingParameters(**params)
            for x, y, z, h in restrictions:
                mp.RestrictH(x=float(x), y=float(y), z=float(z), h=float(h))
            ngmesh = geo.GenerateMesh(mp=mp)
    shell.name_faces(ngmesh)
    return ngmesh


def _mesh_worker(shell, params, restrictions, path, error_path):  # runs in the worker process
    try:
        console = _NetgenConsole()
        with console:
            ngmesh = _netgen(shell, params, restrictions)
        ngmesh.Save(path)
    except Exception as exc:
        with open(error_path, "w") as fh:
            fh.write(console.quoted(exc))
        raise SystemExit(1)


def _generate_in_worker(shell, params, restrictions=None):
    """Netgen in a forked process that saves the mesh; the parent loads it and attaches the geometry
    again (curving needs it). Ctrl-C or the run's deadline terminate the worker."""
    import multiprocessing
    import tempfile
    from pathlib import Path

    import netgen.meshing

    from . import runtime

    with tempfile.TemporaryDirectory(prefix="workbench-mesh-") as folder:
        path, error_path = str(Path(folder) / "mesh.vol"), str(Path(folder) / "error.txt")
        worker = multiprocessing.get_context("fork").Process(target=_mesh_worker,
                                                             args=(shell, params, restrictions, path, error_path))
        worker.start()
        try:
            while worker.is_alive():
                worker.join(0.1)
                left = runtime.remaining()
                if left is not None and left <= 0:
                    raise BudgetError("the run's time limit ran out while Netgen was meshing "
                                      f"(the worker was stopped; {shell.kind} geometry {shell})")
        finally:
            if worker.is_alive():
                worker.terminate()
                worker.join(5)
                if worker.is_alive():
                    worker.kill()
                    worker.join()
        if worker.exitcode != 0:
            message = Path(error_path).read_text() if Path(error_path).exists() else f"exit code {worker.exitcode}"
            raise RuntimeError(f"Netgen failed in the worker: {message}")  # (generate_mesh names the geometry)
        ngmesh = netgen.meshing.Mesh()
        ngmesh.Load(path)
    geometry = shell.csg()
    if geometry is not None:  # a given volume mesh has none
        ngmesh.SetGeometry(geometry)
    return ngmesh


def uniform_refine(mesh: "Mesh", smoothing_passes: int = 0, optimization: str | None = None) -> "Mesh":
    """One uniform refinement (each tetrahedron into 8), new boundary points on the CSG surfaces,
    then ``smoothing_passes`` passes of Netgen's volume optimization (``mesh.smooth_refined``;
    ``optimization``: Netgen's optimize3d letters, REFINED_OPTIMIZATION by default).

    Netgen's own ``ngmesh.Refine()`` is used and a new NGSolve ``Mesh`` wraps the result:
    ``ngsolve.Mesh.Refine()`` refines by repeated bisection, whose children are shaped worse
    (measured: P2 interpolation of exp(x + y/2 + z) on the unit cube after one refinement has a
    2x larger H1 error, and h-rates fall to ~1.1-1.7 instead of 2). The optimization swaps faces
    and moves the interior points (``optimize3d = "sm"``; the surfaces' points stay where the
    refinement put them, on the geometry), deterministically: the refined shell's worst
    tetrahedra, flattened where a boundary midpoint moved onto the curved surface and its interior
    neighbours did not, get their shape back (docs/performance.md). Curve the result again."""
    from ngsolve import Mesh

    ngmesh = mesh.ngmesh
    ngmesh.Refine()
    if smoothing_passes:
        from netgen.meshing import MeshingParameters

        ngmesh.OptimizeVolumeMesh(MeshingParameters(optimize3d=optimization or REFINED_OPTIMIZATION,
                                                    optsteps3d=smoothing_passes))
    return Mesh(ngmesh)


# Netgen's volume optimization after a refinement: face swaps and node moves, no combining or
# dividing of elements (those change the element count: "cmdmustm", Netgen's default, takes 0.34 s
# instead of 0.07 s on the refined shell's 1.9e4 tetrahedra for the same condition number)
REFINED_OPTIMIZATION = "sm"


def mesh_scene(scene: Any, check_orders: tuple[int, ...] = (), restrictions: np.ndarray | None = None) -> MeshResult:
    """Mesh, refine uniformly until ``mesh.min_layers`` elements span the thickness, apply the
    extra ``mesh.refinements``, curve at ``scene.order``, check the curved elements.

    A coarse mesh of a curved shell can hold tetrahedra whose curved face bulges through the
    element (a face on the concave inner surface under a low apex): the element map folds
    (det J < 0), integrals count part of it twice, and the geometry error stops falling with the
    order (measured on a 324-tet sphere: volume error 1.8e-6 at order 4, then 3.1e-7, 8.8e-8 with
    one folded element; 4.4e-5 at every order >= 3 after one refinement, 16 folded). Refinement
    does not cure it; refinement followed by Netgen's smoothing does (``mesh.smooth_refined = 1``:
    1.8e-7 at order 4 with 2 folded after one, 6.9e-10 and none after two;
    benchmarks/refined_smoothing.py). With ``mesh.curving = "regenerate"`` (the default) such a
    mesh is generated again with curvature_safety x 1.5 until no element folds (Netgen sizes elements by the radius of
    curvature / curvaturesafety; at most 4 times); ``"keep"`` keeps it and reports it. A geometry
    Netgen itself gives up on (a thin shell under curvature-sized elements) is retried the same
    way, whatever ``mesh.curving`` says; the mesh summary lists where it failed. ``"local"``
    generates it again with a third of the size at the folded elements only (Netgen's local size
    restrictions), as often.
    ``check_orders``: the mesh must also not fold when curved at these orders (a p-study curves one
    mesh at several); it is returned curved at ``scene.order``. ``restrictions``: local sizes
    (rows x, y, z, h) for :func:`generate_mesh` (adaptive remeshing)."""
    from .parallel import world

    if world() is not None:
        if check_orders or restrictions is not None:
            raise ValueError("a distributed mesh is built for one order, without restrictions")
        return _mesh_distributed(scene, world())
    return _mesh_serial(scene, check_orders, restrictions)


def _mesh_serial(scene: Any, check_orders: tuple[int, ...] = (), restrictions: np.ndarray | None = None) -> MeshResult:
    cs = scene.mesh.curvature_safety
    t_generate = t_refine = t_curve = t_check = 0.0
    netgen_failures = []  # the curvature safeties Netgen gave up at
    fold_restrictions = 0  # local sizes asked at folded elements (mesh.curving = "local")
    for attempt in range(MAX_REGENERATIONS + 1):
        t0 = time.perf_counter()
        try:
            if scene.geometry.refinable:
                mesh, seconds = generate_mesh(scene, cs, restrictions)
                t_generate += seconds
                t0 = time.perf_counter()
                mesh, layers, refinements = _refine_to_layers(scene, mesh)
                t_refine += time.perf_counter() - t0
            else:  # no refinement: finer meshes generated instead (their maxh is reported)
                mesh, layers, maxh_used, seconds = _generate_to_layers(scene, cs, restrictions)
                refinements = 0
                t_generate += seconds
        except NetgenFailure as exc:
            # Netgen's surface mesher gives up where curvature-sized elements are far wider than
            # the shell is thick (the Table 1 ellipsoid at h = 5 µm and curvature safety 1.5,
            # measured; 2.25 meshes it): the same remedy as for folds, finer curvature sizes
            t_generate += time.perf_counter() - t0
            netgen_failures.append(cs)
            finer = cs * CURVATURE_SAFETY_STEP
            if attempt == MAX_REGENERATIONS or estimate_elements(scene, finer)["elements"] > scene.mesh.max_elements:
                tried = ", ".join(f"{c:.4g}" for c in netgen_failures)
                raise NetgenFailure(f"{exc} (tried mesh.curvature_safety = {tried})", curvature_safety=cs) from None
            cs = finer
            continue
        quality = {"min_jacobian_ratio": 1.0, "inverted_elements": 0, "sampled_elements": 0}
        folded = np.zeros(mesh.ne, dtype=bool)
        for order in sorted(set(check_orders) - {scene.order}) + [scene.order]:
            t0 = time.perf_counter()
            mesh.Curve(order)
            t_curve += time.perf_counter() - t0
            t0 = time.perf_counter()
            q, folds = _quality_and_folds(mesh, order)
            folded |= folds
            quality = {"min_jacobian_ratio": min(quality["min_jacobian_ratio"], q["min_jacobian_ratio"]),
                       "inverted_elements": max(quality["inverted_elements"], q["inverted_elements"]),
                       "sampled_elements": q["sampled_elements"]}
            t_check += time.perf_counter() - t0
        if quality["inverted_elements"] == 0 or scene.mesh.curving == "keep" or attempt == MAX_REGENERATIONS:
            break
        if scene.mesh.curving == "local":
            # a third of the size at the folded elements only, on top of what was asked before
            rows = _fold_restrictions(mesh, np.flatnonzero(folded), refinements)
            restrictions = rows if restrictions is None else np.vstack([restrictions, rows])
            fold_restrictions += len(rows)
            continue
        if estimate_elements(scene, cs * CURVATURE_SAFETY_STEP)["elements"] > scene.mesh.max_elements:
            break  # a finer base mesh would exceed the element budget: keep this one, and say so
        cs *= CURVATURE_SAFETY_STEP
    generation = {"curvature_safety": cs, "regenerations": attempt}
    if netgen_failures:
        generation["netgen_failed_at_curvature_safety"] = netgen_failures
    if fold_restrictions:
        generation["local_sizes_at_folds"] = fold_restrictions
    if not scene.geometry.refinable:
        generation["maxh_um"] = maxh_used
    t0 = time.perf_counter()
    deviation = scene.geometry.surface_deviation(mesh, scene.order)
    t_check += time.perf_counter() - t0
    return MeshResult(mesh=mesh, order=scene.order, layers=layers, refinements=refinements, quality=quality,
                      generation=generation, deviation=deviation,
                      timings={"generate": t_generate, "refine": t_refine, "curve": t_curve, "quality": t_check})


# a shell Netgen cannot refine is generated again with maxh divided by this until the layers are
# reached (Netgen's volume mesher keeps edges straight across the thickness down to maxh ~ h/3: on
# the Table 1 shell the median is 1 layer at maxh = h/2 and 2 at h/3, measured; halving would jump
# from 1 to 4 layers and 8x the elements)
LAYER_MAXH_STEP = 1.5


def _generate_to_layers(scene: Any, curvature_safety: float, restrictions) -> tuple["Mesh", dict, float, float]:
    """For a shell Netgen cannot refine (Shell.refinable: its STL geometry places the new points
    wrongly, measured: a sphere shell's volume 5x after one Refine, and NGSolve's Refine crashes),
    new meshes with maxh / 1.5, / 1.5^2, ... until ``mesh.min_layers`` elements span the thickness (at
    most 6 tries), then maxh halved once per ``mesh.refinements`` (a refinement's 8x). Returns (mesh,
    layers, the maxh it was generated with, seconds)."""
    faces = scene.geometry.thickness_faces
    maxh = scene.geometry.mesh_parameters(scene.mesh.maxh, curvature_safety)["maxh"]
    seconds = 0.0

    def generate(factor):  # -> (mesh, layers), the time added to seconds
        nonlocal seconds
        mesh, t = generate_mesh(scene, curvature_safety, restrictions, maxh=maxh / factor if factor != 1 else None)
        seconds += t
        return mesh, thickness_layers(mesh, faces)

    steps, factor = 0, 1.0
    mesh, layers = generate(factor)
    while layers["median"] < scene.mesh.min_layers and steps < 6:
        steps += 1
        factor = LAYER_MAXH_STEP ** steps
        mesh, layers = generate(factor)
    if scene.mesh.refinements:
        factor *= 2 ** scene.mesh.refinements
        mesh, layers = generate(factor)
    return mesh, layers, maxh / factor, seconds


def _refine_to_layers(scene: Any, mesh: "Mesh") -> tuple["Mesh", dict, int]:
    """Uniform refinements until ``mesh.min_layers`` elements span the thickness, then the extra
    ``mesh.refinements``: (mesh, layers, refinements applied)."""
    faces = scene.geometry.thickness_faces
    layers = thickness_layers(mesh, faces)
    refinements = 0
    while layers["median"] < scene.mesh.min_layers and refinements < 6:
        mesh = uniform_refine(mesh, scene.mesh.smooth_refined)
        refinements += 1
        layers = thickness_layers(mesh, faces)
    for _ in range(scene.mesh.refinements):
        mesh = uniform_refine(mesh, scene.mesh.smooth_refined)
        refinements += 1
    if scene.mesh.refinements:
        layers = thickness_layers(mesh, faces)
    return mesh, layers, refinements


def _mesh_distributed(scene: Any, comm) -> MeshResult:
    """Under MPI (docs/performance.md): rank 0 builds the serial mesh (generated, refined, curved,
    checked and regenerated where curved elements fold: the very mesh a serial run uses), NGSolve
    distributes a copy of it (rank 0 keeps none of its elements), and every rank curves its part."""
    import dataclasses

    import netgen.meshing
    from ngsolve import Mesh

    t0 = time.perf_counter()
    if comm.rank == 0:
        serial = _mesh_serial(scene)
        counts = {"ne": serial.mesh.ne, "nv": serial.mesh.nv}
        # a copy travels: distributing the curved mesh itself left rank 0 hanging in the parallel
        # Mesh() (measured); the copy carries no curving, every rank curves its part below
        ngmesh = serial.mesh.ngmesh.Copy().Distribute(comm)
        described = dataclasses.replace(serial, mesh=None, counts=counts)
    else:
        described = None
        ngmesh = netgen.meshing.Mesh.Receive(comm)
    described = comm.bcast(described, root=0)
    geometry = scene.geometry.csg()
    if geometry is not None:  # the parts arrive without it; curving needs it
        ngmesh.SetGeometry(geometry)
    mesh = Mesh(ngmesh)
    t1 = time.perf_counter()
    mesh.Curve(scene.order)
    t_curve = time.perf_counter() - t1
    timings = dict(described.timings, distribute=t1 - t0 - sum(described.timings.values()),
                   curve=described.timings.get("curve", 0.0) + t_curve)
    return dataclasses.replace(described, mesh=mesh, timings=timings,
                               generation=dict(described.generation, mpi_ranks=comm.size))
