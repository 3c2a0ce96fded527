"""Stage 1: Netgen CSG shells with named boundaries, meshed and curved at the solution order.

``mesh_scene(scene) -> MeshResult``. Lengths in µm; the long (AP) axis is z (SPEC §2).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import MeshingError

# which named boundaries carry V3 = +h/2 and V3 = -h/2 (SPEC §3, Eq. 19)
THICKNESS_FACES = {
    "ellipsoid": ("outer", "inner"),
    "sphere": ("outer", "inner"),
    "torus": ("outer", "inner"),
    "prolate": ("outer", "inner"),
    "slab": ("top", "bottom"),
}


def prolate_spheroids(g):
    """Semi-axes (along z, across) of the inner and outer confocal spheroids and the focal
    half-distance f of a :class:`~workbench.scene.ProlateGeometry`."""
    f = math.sqrt(g.a ** 2 - g.b ** 2)
    b_in, b_out = g.b - g.h / 2, g.b + g.h / 2
    return (math.hypot(b_in, f), b_in), (math.hypot(b_out, f), b_out), f


def csg_geometry(geometry):
    """The Netgen ``CSGeometry`` of a validated geometry spec, boundaries named per SPEC §2."""
    from netgen.csg import CSGeometry, Ellipsoid, Plane, Pnt, Sphere, Torus, Vec

    g = geometry
    o = Pnt(0, 0, 0)
    kind = g.kind
    if kind == "ellipsoid":
        def ell(d):  # semi-axis vectors: a along z, b along x, c along y
            return Ellipsoid(o, Vec(0, 0, g.a + d), Vec(g.b + d, 0, 0), Vec(0, g.c + d, 0))
        solid = ell(g.h / 2).bc("outer") - ell(-g.h / 2).bc("inner")
    elif kind == "sphere":
        solid = Sphere(o, g.R + g.h / 2).bc("outer") - Sphere(o, g.R - g.h / 2).bc("inner")
    elif kind == "torus":
        axis = Vec(0, 0, 1)
        solid = Torus(o, axis, g.R, g.r + g.h / 2).bc("outer") - Torus(o, axis, g.R, g.r - g.h / 2).bc("inner")
    elif kind == "prolate":
        (ai, bi), (ae, be), _ = prolate_spheroids(g)
        solid = (Ellipsoid(o, Vec(0, 0, ae), Vec(be, 0, 0), Vec(0, be, 0)).bc("outer")
                 - Ellipsoid(o, Vec(0, 0, ai), Vec(bi, 0, 0), Vec(0, bi, 0)).bc("inner"))
    elif kind == "slab":
        x, y, z = g.Lx / 2, g.Ly / 2, g.h / 2
        solid = (Plane(Pnt(0, 0, z), Vec(0, 0, 1)).bc("top") * Plane(Pnt(0, 0, -z), Vec(0, 0, -1)).bc("bottom")
                 * Plane(Pnt(x, 0, 0), Vec(1, 0, 0)).bc("lateral") * Plane(Pnt(-x, 0, 0), Vec(-1, 0, 0)).bc("lateral")
                 * Plane(Pnt(0, y, 0), Vec(0, 1, 0)).bc("lateral") * Plane(Pnt(0, -y, 0), Vec(0, -1, 0)).bc("lateral"))
    else:  # unreachable for validated scenes
        raise ValueError(f"geometry kind {kind!r} has no CSG builder")
    geo = CSGeometry()
    geo.Add(solid)
    return geo


@dataclass
class MeshResult:
    """A curved NGSolve mesh with what it cost and how it resolves the thickness."""

    mesh: object
    order: int
    timings: dict = field(default_factory=dict)
    layers: dict = field(default_factory=dict)
    refinements: int = 0

    @property
    def ne(self) -> int:
        return self.mesh.ne

    def summary(self) -> dict:
        return {"ne": self.mesh.ne, "nv": self.mesh.nv, "curve_order": self.order,
                "bisections": self.refinements, "layers": self.layers}


def thickness_layers(mesh, faces) -> dict:
    """Elements through the thickness, measured as the graph distance (in mesh edges) from each
    vertex of the second face in ``faces`` to the first: {min, p5, mean} over those vertices.

    One layer of tetrahedra gives 1 everywhere; each bisection doubles it (up to the few new
    edges that join the two faces directly, hence the 5th percentile as the robust figure)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import shortest_path

    ngm = mesh.ngmesh
    tets = ngm.Elements3D().NumPy()["nodes"][:, :4].astype(np.int64) - 1  # netgen counts from 1
    nv = mesh.nv
    top, bottom = set(), set()
    for el in mesh.Elements(_bnd()):
        if el.mat == faces[0]:
            top.update(v.nr for v in el.vertices)
        elif el.mat == faces[1]:
            bottom.update(v.nr for v in el.vertices)
    if not top or not bottom:
        return {"min": 0.0, "p5": 0.0, "mean": 0.0}
    pairs = [(i, j) for i in range(4) for j in range(i + 1, 4)]
    rows = np.concatenate([tets[:, i] for i, _ in pairs])
    cols = np.concatenate([tets[:, j] for _, j in pairs])
    # one extra "source" vertex joined to the whole first face: a multi-source BFS in one call
    src = np.fromiter(top, dtype=np.int64)
    rows = np.concatenate([rows, np.full(len(src), nv)])
    cols = np.concatenate([cols, src])
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(nv + 1, nv + 1)).tocsr()
    dist = shortest_path(graph, directed=False, unweighted=True, indices=[nv])[0] - 1.0
    d = dist[np.fromiter(bottom, dtype=np.int64)]
    return {"min": float(d.min()), "p5": float(np.percentile(d, 5)), "mean": float(d.mean())}


def _bnd():
    from ngsolve import BND
    return BND


def generate_mesh(scene):
    """Netgen volume mesh (straight, uncurved) of the scene's geometry; seconds spent."""
    from ngsolve import Mesh

    t0 = time.perf_counter()
    try:
        ngmesh = csg_geometry(scene.geometry).GenerateMesh(
            maxh=scene.mesh.maxh, curvaturesafety=scene.mesh.curvature_safety)
    except Exception as exc:  # netgen raises NgException (a plain Exception)
        raise MeshingError(
            f"Netgen could not mesh {scene.kind} geometry {scene.geometry} with mesh.maxh = "
            f"{scene.mesh.maxh:g}, mesh.curvature_safety = {scene.mesh.curvature_safety:g}: {exc}; "
            "where the shell is thin or strongly curved, raise curvature_safety or lower maxh") from None
    mesh = Mesh(ngmesh)
    if mesh.ne == 0:
        raise MeshingError(f"Netgen produced an empty mesh for {scene.geometry}")
    return mesh, time.perf_counter() - t0


def uniform_refine(mesh):
    """One uniform refinement (each tetrahedron into 8), new boundary points on the CSG surfaces.

    Netgen's own ``ngmesh.Refine()`` is used and a new NGSolve ``Mesh`` wraps the result:
    ``ngsolve.Mesh.Refine()`` refines by repeated bisection, whose children are shaped worse
    (measured: P2 interpolation of exp(x + y/2 + z) on the unit cube after one refinement has a
    2x larger H1 error, and h-rates fall to ~1.1-1.7 instead of 2). Curve the result again."""
    from ngsolve import Mesh

    ngmesh = mesh.ngmesh
    ngmesh.Refine()
    return Mesh(ngmesh)


def mesh_scene(scene) -> MeshResult:
    """Mesh, bisect until ``mesh.min_layers`` elements span the thickness, apply the extra
    ``mesh.refinements``, curve at ``scene.order``."""
    mesh, t_generate = generate_mesh(scene)
    faces = THICKNESS_FACES[scene.kind]
    t0 = time.perf_counter()
    layers = thickness_layers(mesh, faces)
    bisections = 0
    while layers["p5"] < scene.mesh.min_layers and bisections < 6:
        mesh = uniform_refine(mesh)
        bisections += 1
        layers = thickness_layers(mesh, faces)
    for _ in range(scene.mesh.refinements):
        mesh = uniform_refine(mesh)
        bisections += 1
    if scene.mesh.refinements:
        layers = thickness_layers(mesh, faces)
    t_refine = time.perf_counter() - t0
    t0 = time.perf_counter()
    mesh.Curve(scene.order)
    t_curve = time.perf_counter() - t0
    return MeshResult(mesh=mesh, order=scene.order, layers=layers, refinements=bisections,
                      timings={"generate": t_generate, "refine": t_refine, "curve": t_curve})
