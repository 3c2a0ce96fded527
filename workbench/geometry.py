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
    "bean": ("outer", "inner"),
    "patch": ("outer", "inner"),
    "annulus": ("outer", "inner"),
}

# face pairs of the face-pair potentials V1, V2 (Eqs. 25-26): value -1 on the first, +1 on the second
FACE_PAIRS = {
    "patch": {"V1": ("theta-", "theta+"), "V2": ("z-", "z+")},
    "slab": {"V1": ("x-", "x+"), "V2": ("y-", "y+")},
}

# sides of a slit geometry: the materials above (y > 0) and below (y < 0) the plane y = 0; the
# slit is the part x > 0 of that plane, between UPPER[0] and LOWER[0]
UPPER = ("upper+", "upper-")
LOWER = ("lower+", "lower-")


def has_slit(geometry) -> bool:
    return bool(getattr(geometry, "slit", False))


def has_poles(geometry) -> bool:
    return getattr(geometry, "pole_cut", 1.0) < 1.0


def prolate_spheroids(g):
    """Semi-axes (along z, across) of the inner and outer confocal spheroids and the focal
    half-distance f of a :class:`~workbench.scene.ProlateGeometry`."""
    f = math.sqrt(g.a ** 2 - g.b ** 2)
    b_in, b_out = g.b - g.h / 2, g.b + g.h / 2
    return (math.hypot(b_in, f), b_in), (math.hypot(b_out, f), b_out), f


def csg_geometry(geometry):
    """The Netgen geometry of a validated geometry spec, boundaries named per SPEC §2
    (``CSGeometry``; a 2D ``SplineGeometry`` for the annulus)."""
    if geometry.kind == "annulus":
        return _annulus_geometry(geometry)
    from netgen.csg import CSGeometry, Ellipsoid, Plane, Pnt, Sphere, Torus, Vec

    g = geometry
    o = Pnt(0, 0, 0)
    kind = g.kind
    if kind in ("ellipsoid", "patch"):
        def ell(d):  # semi-axis vectors: a along z, b along x, c along y
            return Ellipsoid(o, Vec(0, 0, g.a + d), Vec(g.b + d, 0, 0), Vec(0, g.c + d, 0))
        solid = ell(g.h / 2).bc("outer") - ell(-g.h / 2).bc("inner")
    elif kind == "bean":
        return _bean_geometry(g)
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
                 * Plane(Pnt(x, 0, 0), Vec(1, 0, 0)).bc("x+") * Plane(Pnt(-x, 0, 0), Vec(-1, 0, 0)).bc("x-")
                 * Plane(Pnt(0, y, 0), Vec(0, 1, 0)).bc("y+") * Plane(Pnt(0, -y, 0), Vec(0, -1, 0)).bc("y-"))
    else:  # unreachable for validated scenes
        raise ValueError(f"geometry kind {kind!r} has no CSG builder")
    if kind == "patch":
        # Plane(p, n) keeps the side (x - p).n <= 0: n is the outward normal of the face
        t0, t1 = math.radians(g.theta_min), math.radians(g.theta_max)
        solid = (solid * Plane(o, Vec(math.sin(t0), -math.cos(t0), 0)).bc("theta-")
                 * Plane(o, Vec(-math.sin(t1), math.cos(t1), 0)).bc("theta+")
                 * Plane(Pnt(0, 0, g.z_min), Vec(0, 0, -1)).bc("z-")
                 * Plane(Pnt(0, 0, g.z_max), Vec(0, 0, 1)).bc("z+"))
    solid = _cut_poles(g, solid)
    if getattr(g, "half", False):
        solid = solid * Plane(o, Vec(0, -1, 0)).bc("half")  # its own plane object: its own name
    geo = CSGeometry()
    if has_slit(g):
        # four quadrant domains: every face descriptor then has one (domin, domout) pair, so the
        # half x > 0 of the plane y = 0 (the slit) can be told from the half x < 0 (the seam)
        for name, quadrant in _quadrants():
            geo.Add((solid * quadrant).mat(name))
    else:
        geo.Add(solid)
    return geo


def _cut_poles(g, solid):
    """Open the poles: keep pole- <= z <= pole+ (faces named pole-, pole+)."""
    if not has_poles(g):
        return solid
    from netgen.csg import Plane, Pnt, Vec
    z_minus, z_plus = g.pole_z
    return (solid * Plane(Pnt(0, 0, z_plus), Vec(0, 0, 1)).bc("pole+")
            * Plane(Pnt(0, 0, z_minus), Vec(0, 0, -1)).bc("pole-"))


def _quadrants():
    """(material name, half-space product) of the four quadrants of the (x, y) plane."""
    half = _half_spaces()
    return ((UPPER[0], half["y+"] * half["x+"]), (UPPER[1], half["y+"] * half["x-"]),
            (LOWER[1], half["y-"] * half["x-"]), (LOWER[0], half["y-"] * half["x+"]))


def _half_spaces():
    """The half-spaces x >= 0, x <= 0, ... bounded by the coordinate planes, as shared Plane
    objects: the bean's tangential joints and the slit's quadrant split lie on the same planes,
    and Netgen finds no edges when one plane comes as several separate surface objects."""
    if _half_spaces.cache is None:
        from netgen.csg import Plane, Pnt, Vec
        o = Pnt(0, 0, 0)
        _half_spaces.cache = {f"{axis}{sign}": Plane(o, Vec(*[(-1.0 if sign == "+" else 1.0) * (i == k)
                                                               for i in range(3)]))
                              for k, axis in enumerate("xyz") for sign in "+-"}
    return _half_spaces.cache


_half_spaces.cache = None


def _bean_geometry(g):
    """The bean: four ellipsoid pieces (anterior/posterior x dorsal/ventral) joined tangentially
    on z = 0 and x = 0 (equal cross-sections there), inner and outer surfaces the pieces with
    every middle semi-axis -+ h/2. Each piece is meshed as its own domain, split again by y = 0
    into quadrant materials: as one union Netgen finds no edges along the tangential joints once
    any other face (a pole, the slit) is added; as eight domains it meshes in a fraction of a
    second, and the joints become interior faces."""
    from netgen.csg import CSGeometry, Ellipsoid, Pnt, Vec

    o = Pnt(0, 0, 0)
    half = _half_spaces()
    geo = CSGeometry()
    for za, zside in ((g.anterior, "z+"), (g.posterior, "z-")):
        for xa, xside in ((g.dorsal, "x+"), (g.ventral, "x-")):
            def piece(d):
                return Ellipsoid(o, Vec(0, 0, za + d), Vec(xa + d, 0, 0), Vec(0, g.lateral + d, 0))
            shell = (piece(g.h / 2).bc("outer") - piece(-g.h / 2).bc("inner")) * half[zside] * half[xside]
            shell = _cut_poles(g, shell)
            for name, quadrant in _quadrants():
                if name.endswith(xside[1]):  # the quadrant on this piece's side of x = 0
                    geo.Add((shell * quadrant).mat(name))
    return geo


def _annulus_geometry(g):
    """2D annulus with two domains, upper (y > 0) and lower (y < 0); the segment y = 0, x > 0 is
    the slit, y = 0, x < 0 the seam. Circles are exact (rational quadratic splines)."""
    from netgen.geom2d import SplineGeometry

    geo = SplineGeometry()
    pts = {}
    for r in (g.ri, g.re):
        for k, (cx, cy) in enumerate(((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))):
            pts[(r, k)] = geo.AppendPoint(r * cx, r * cy)
    # domains: 1 = upper, 2 = lower; arcs run counter-clockwise, domain on the left
    for r, bc, inside_left in ((g.re, "outer", True), (g.ri, "inner", False)):
        for k0 in (0, 2, 4, 6):
            p0, p1, p2 = pts[(r, k0)], pts[(r, k0 + 1)], pts[(r, (k0 + 2) % 8)]
            dom = 1 if k0 < 4 else 2
            left, right = (dom, 0) if inside_left else (0, dom)
            geo.Append(["spline3", p0, p1, p2], bc=bc, leftdomain=left, rightdomain=right)
    geo.Append(["line", pts[(g.ri, 0)], pts[(g.re, 0)]], bc="slit", leftdomain=1, rightdomain=2)
    geo.Append(["line", pts[(g.re, 4)], pts[(g.ri, 4)]], bc="seam", leftdomain=1, rightdomain=2)
    geo.SetMaterial(1, "upper")
    geo.SetMaterial(2, "lower")
    return geo


def _name_interfaces(ngmesh) -> None:
    """Name the interior faces of a slit geometry: "slit" between upper+ and lower+, "seam"
    between upper- and lower-, "cut" on x = 0."""
    if ngmesh.dim != 3:
        return
    materials = {i + 1: ngmesh.GetMaterial(i + 1) for i in range(len(ngmesh.GetRegionNames(dim=3)))}
    for i in range(ngmesh.GetNFaceDescriptors()):
        fd = ngmesh.FaceDescriptor(i + 1)
        if fd.domin == 0 or fd.domout == 0:
            continue
        pair = {materials[fd.domin], materials[fd.domout]}
        name = ("slit" if pair == {UPPER[0], LOWER[0]} else
                "seam" if pair == {UPPER[1], LOWER[1]} else "cut")
        fd.bc = i + 1
        ngmesh.SetBCName(i, name)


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

    One layer of tetrahedra gives 1 everywhere; each refinement doubles it, except at vertices
    next to faces that cross the thickness (slit, cuts, lateral faces), whose triangulation keeps
    edges joining the two faces directly: the median is the robust figure."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import shortest_path

    ngm = mesh.ngmesh
    if mesh.dim == 3:
        cells = ngm.Elements3D().NumPy()["nodes"][:, :4].astype(np.int64) - 1  # netgen counts from 1
    else:
        cells = ngm.Elements2D().NumPy()["nodes"][:, :3].astype(np.int64) - 1
    nv = mesh.nv
    top, bottom = set(), set()
    from ngsolve import BND

    for el in mesh.Elements(BND):
        if el.mat == faces[0]:
            top.update(v.nr for v in el.vertices)
        elif el.mat == faces[1]:
            bottom.update(v.nr for v in el.vertices)
    if not top or not bottom:
        return {"min": 0.0, "p5": 0.0, "median": 0.0, "mean": 0.0}
    corners = cells.shape[1]
    pairs = [(i, j) for i in range(corners) for j in range(i + 1, corners)]
    rows = np.concatenate([cells[:, i] for i, _ in pairs])
    cols = np.concatenate([cells[:, j] for _, j in pairs])
    # one extra "source" vertex joined to the whole first face: a multi-source BFS in one call
    src = np.fromiter(top, dtype=np.int64)
    rows = np.concatenate([rows, np.full(len(src), nv)])
    cols = np.concatenate([cols, src])
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(nv + 1, nv + 1)).tocsr()
    dist = shortest_path(graph, directed=False, unweighted=True, indices=[nv])[0] - 1.0
    d = dist[np.fromiter(bottom, dtype=np.int64)]
    return {"min": float(d.min()), "p5": float(np.percentile(d, 5)), "median": float(np.median(d)),
            "mean": float(d.mean())}


def effective_maxh(scene) -> float:
    """mesh.maxh, capped where Netgen's surface mesher is known to fail: on a torus shell it needs
    maxh below about half the inner tube radius r - h/2 (measured, R = 150, r = 50: h = 15 meshes
    with maxh 25 and fails with 40; h = 30 and 50 need 15)."""
    maxh = scene.mesh.maxh
    g = scene.geometry
    if g.kind == "torus":
        maxh = min(maxh, 0.4 * (g.r - g.h / 2))
    return maxh


def generate_mesh(scene):
    """Netgen volume mesh (straight, uncurved) of the scene's geometry; seconds spent."""
    from ngsolve import Mesh

    t0 = time.perf_counter()
    try:
        geo = csg_geometry(scene.geometry)
        if scene.kind == "annulus":
            ngmesh = geo.GenerateMesh(maxh=min(scene.mesh.maxh, scene.geometry.maxh))
        else:
            ngmesh = geo.GenerateMesh(maxh=effective_maxh(scene),
                                      curvaturesafety=scene.mesh.curvature_safety)
        if has_slit(scene.geometry):
            _name_interfaces(ngmesh)
    except Exception as exc:  # netgen raises NgException (a plain Exception)
        raise MeshingError(
            f"Netgen could not mesh {scene.kind} geometry {scene.geometry} with mesh.maxh = "
            f"{effective_maxh(scene):g}, mesh.curvature_safety = {scene.mesh.curvature_safety:g}: {exc}; "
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
    while layers["median"] < scene.mesh.min_layers and bisections < 6:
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
