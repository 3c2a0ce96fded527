"""The user's own shell (docs/theory.md §10): closed triangulated surfaces from segmentation or CAD,
meshed by Netgen's STL route and curved onto Netgen's smoothed STL surface.

Three ways to give the shell: ``outer`` and ``inner`` (two closed surfaces, the inner inside the
outer); ``surface`` and ``h`` (one closed surface offset inwards by h along smoothed normals); or
``volume`` and ``faces`` (a labelled tetrahedral mesh from another mesher, gmsh .msh or VTU, its
boundary markers mapped to face names: ``faces = {outer = 1, inner = 2}``; used as it is, straight,
:mod:`workbench.volumemesh`). Paths are relative to the scene file. ``scale`` converts the file's units to µm. ``pole_cut`` < 1 cuts both
surfaces by the planes z = pole_cut x the middle surface's z extremes (faces pole-, pole+: the axial
potential V_z then runs); the slit needs an interior face, which Netgen's one-domain STL route does
not make, so Vθ stays with the CSG shells. ``vitelline`` = true takes the outer surface as the
vitelline membrane (its level set: the four ellipsoid pieces through the outer surface's extremes)
so the morphogenesis stages run. Everything is checked when the scene is validated, before Netgen
runs (:mod:`workbench.trisurface`).
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from .. import trisurface as ts
from ..errors import GeometryError
from ..volumemesh import LabelledMesh, read_volume_mesh
from .base import Shell, check_positive

__all__ = ["SurfacesShell", "Prepared"]

# surfaces closer than this fraction of the median thickness "touch": Netgen would need elements
# of that size there (measured thickness, from the inner vertices to the outer surface)
TOUCH_FRACTION = 1e-3
# the inner surface's vertices tested for lying inside the outer one (the winding number); with no
# crossing triangles (checked first) one would do, a few guard against a vertex on the surface
INSIDE_SAMPLES = 16
# Netgen's STL edge detection: faces meeting at more than this angle (deg) are separate faces. The
# polar rims meet the outer surface at >= 40 deg on the shipped shapes; a segmented surface's noise
# stays below ~15 deg after smoothing
EDGE_ANGLE_DEG = 25.0


@dataclass(frozen=True)
class Prepared:
    """The checked surfaces of a :class:`SurfacesShell` (outward normals, cut where it has poles),
    what was measured and fixed, and the triangulation handed to Netgen."""

    outer: ts.TriSurface
    inner: ts.TriSurface
    h: float
    thickness: dict
    notes: tuple[str, ...]
    pole_z: tuple[float, float] | None
    stl_points: np.ndarray | None  # the triangulation handed to Netgen (None: a given volume mesh)
    stl_triangles: np.ndarray | None
    stl_volume: float               # the volume the mesh should have: the triangulation's, or the given mesh's
    radius_of_curvature: float
    distances: tuple = field(default=(), repr=False)  # SurfaceDistance of (outer, inner)
    labelled: LabelledMesh | None = field(default=None, repr=False)


_PREPARED: dict = {}


@dataclass(frozen=True)
class SurfacesShell(Shell):
    """``outer`` + ``inner``, or ``surface`` + ``h``; ``h`` with two surfaces: 0 measures it (the
    median distance of the inner surface from the outer) and scales V3 = +-h/2 (Eq. 19)."""

    kind: ClassVar[str] = "surfaces"
    summary: ClassVar[str] = "your own shell: closed triangulated surfaces (STL, OBJ, PLY, VTK) meshed by Netgen"
    path_fields: ClassVar[tuple[str, ...]] = ("outer", "inner", "surface", "volume")
    geometry_survives_reload: ClassVar[bool] = False  # meshed in process (Shell.geometry_survives_reload)
    outer: str = ""
    inner: str = ""
    surface: str = ""
    volume: str = ""
    # face name -> marker of a volume mesh's boundary triangles (a TOML table)
    faces: tuple = field(default=(), metadata={"table": True})
    h: float = 0.0
    scale: float = 1.0
    pole_cut: float = 1.0
    vitelline: bool = False
    smoothing: int = 10

    def __post_init__(self):
        # pairs stay tuples (hashable) when a scene is read back from its to_dict() lists
        pairs = self.faces
        if not (isinstance(pairs, (tuple, list)) and all(isinstance(p, (tuple, list)) and len(p) == 2
                                                        and isinstance(p[0], str) for p in pairs)):
            raise GeometryError(f"geometry.faces = {pairs!r}: must be a table of face name = marker, e.g. "
                                "faces = {outer = 1, inner = 2}")
        object.__setattr__(self, "faces", tuple(tuple(pair) for pair in pairs))
        # h = 0 with two surfaces or a volume mesh is the measured median thickness: every stage
        # reads geometry.h (V3 = +-h/2), so the shell carries the number used; the files are read
        # (and checked) here
        if self.h == 0 and not self.surface and ((self.outer and self.inner) or self.volume):
            self._check_parameters()
            prep = self._prepare()
            object.__setattr__(self, "h", prep.h)
            _PREPARED[(self, self._stamps())] = prep

    # ---- validation ---------------------------------------------------------------------------
    def _check_parameters(self) -> None:
        # the numbers first (a NaN thickness is named as such, whatever the files), then the files
        if self.surface and self.h == 0:
            raise GeometryError("geometry.surface needs geometry.h, the thickness of its inward offset")
        if self.surface or self.h != 0:
            check_positive(self.kind, h=self.h)
        if not (self.scale > 0 and math.isfinite(self.scale)):
            raise GeometryError(f"geometry.scale = {self.scale!r}: must be a positive number (file units to µm)")
        if not 0.5 <= self.pole_cut <= 1.0:
            raise GeometryError(f"geometry.pole_cut = {self.pole_cut!r}: must be in [0.5, 1] (the polar faces sit "
                                "at z = pole_cut x the middle surface's extremes; 1 keeps the surfaces closed)")
        if not 0 <= self.smoothing <= 1000:
            raise GeometryError(f"geometry.smoothing = {self.smoothing!r}: must be in [0, 1000]")
        if self.faces and not self.volume:
            raise GeometryError("geometry.faces is given without geometry.volume (the labelled mesh it names)")
        if self.volume:
            if self.outer or self.inner or self.surface:
                raise GeometryError("geometry.volume is given with surfaces (outer, inner or surface): give one of "
                                    "the three (outer + inner, surface + h, volume + faces)")
            names = dict(self.faces)
            bad = [(n, m) for n, m in self.faces if isinstance(m, bool) or not isinstance(m, int)]
            if bad:
                raise GeometryError(f"geometry.faces.{bad[0][0]} = {bad[0][1]!r}: must be an integer marker")
            for needed in self.thickness_faces:
                if needed not in names:
                    raise GeometryError(f"geometry.faces = {names}: needs the marker of the {needed!r} face "
                                        "(e.g. faces = {outer = 1, inner = 2})")
            if self.pole_cut < 1.0:
                raise GeometryError("geometry.pole_cut < 1 with geometry.volume: a given mesh is not cut; mark its "
                                    "polar faces as pole- and pole+ in geometry.faces")
            return
        two = bool(self.outer) or bool(self.inner)
        if two and self.surface:
            raise GeometryError("geometry.surface is given with geometry.outer/inner: give either both surfaces "
                                "(outer, inner) or one surface and its thickness (surface, h)")
        if two and not (self.outer and self.inner):
            missing = "inner" if self.outer else "outer"
            raise GeometryError(f"geometry.{missing} is missing: two-surface shells need outer and inner "
                                "(or give surface and h)")
        if not two and not self.surface:
            raise GeometryError("a surfaces shell needs files: geometry.outer and geometry.inner, or "
                                "geometry.surface and its thickness, or geometry.volume and its faces (paths "
                                "relative to the scene file)")

    def validate(self) -> None:
        self._check_parameters()
        self.prepared()

    def _stamps(self) -> tuple:
        return tuple((p, os.path.getmtime(p), os.path.getsize(p)) if os.path.isfile(p) else (p, None, None)
                     for p in (self.outer, self.inner, self.surface, self.volume) if p)

    def prepared(self) -> Prepared:
        """Read, check and prepare the surfaces once per parameters and file versions."""
        key = (self, self._stamps())
        if key not in _PREPARED:
            if len(_PREPARED) > 8:
                _PREPARED.clear()
            _PREPARED[key] = self._prepare()
        return _PREPARED[key]

    def _prepare(self) -> Prepared:
        if self.volume:
            return self._prepare_volume()
        if self.surface:
            outer = ts.read_surface(self.surface, self.scale, "surface")
            inner = ts.offset_inward(outer, self.h, self.smoothing, check=False)  # _check_nested does it
            notes = outer.notes + (f"inner surface: {outer.name} offset inwards by h = {self.h:g} µm "
                                   f"({self.smoothing} normal smoothings)",)
        else:
            outer = ts.read_surface(self.outer, self.scale, "outer")
            inner = ts.read_surface(self.inner, self.scale, "inner")
            notes = outer.notes + inner.notes
        _check_nested(outer, inner, offset=bool(self.surface))
        d_outer, d_inner = ts.SurfaceDistance(outer), ts.SurfaceDistance(inner)
        local, thickness = _thickness(d_outer, inner)
        if thickness["min_um"] < TOUCH_FRACTION * thickness["median_um"]:
            i = int(np.argmin(local))
            raise GeometryError(f"geometry.inner = {inner.name} touches geometry.outer = {outer.name} near "
                                f"{ts._fmt(inner.points[i])} µm (gap {thickness['min_um']:.3g} µm, median thickness "
                                f"{thickness['median_um']:.3g} µm)")
        h = self.h or thickness["median_um"]
        radius = min(_radius_of_curvature(outer, self.smoothing), _radius_of_curvature(inner, self.smoothing))
        pole_z = None
        if self.pole_cut < 1.0:
            zo, zi = outer.points[:, 2], inner.points[:, 2]
            pole_z = (self.pole_cut * 0.5 * (zo.min() + zi.min()), self.pole_cut * 0.5 * (zo.max() + zi.max()))
            for z0 in pole_z:
                if not inner.points[:, 2].min() < z0 < inner.points[:, 2].max():
                    raise GeometryError(f"geometry.pole_cut = {self.pole_cut!r}: the polar plane z = {z0:.4g} µm "
                                        "must cut through the cavity (the inner surface); lower pole_cut")
        points, triangles = _stl_triangulation(outer, inner, pole_z)
        closed = ts.TriSurface(points=points, triangles=triangles)
        return Prepared(outer=outer, inner=inner, h=h, thickness=thickness, notes=tuple(notes), pole_z=pole_z,
                        stl_points=points, stl_triangles=triangles, stl_volume=closed.volume,
                        radius_of_curvature=radius, distances=(d_outer, d_inner))

    def _prepare_volume(self) -> Prepared:
        labelled = read_volume_mesh(self.volume, dict(self.faces), self.scale)
        # the faces' normals point out of the material; the inner surface's distance normals point
        # out of its cavity (towards the outer surface), as on the surface route
        outer, inner = labelled.face("outer"), labelled.face("inner").flipped()
        d_outer, d_inner = ts.SurfaceDistance(outer), ts.SurfaceDistance(inner)
        _, thickness = _thickness(d_outer, inner)
        pole_z = None
        present = set(labelled.names.tolist())
        if {"pole-", "pole+"} <= present:
            pole_z = tuple(float(labelled.points[labelled.triangles[labelled.names == f]][..., 2].mean())
                           for f in ("pole-", "pole+"))
        radius = min(_radius_of_curvature(outer, self.smoothing, closed=False),
                     _radius_of_curvature(inner, self.smoothing, closed=False))
        return Prepared(outer=outer, inner=inner, h=self.h or thickness["median_um"], thickness=thickness,
                        notes=labelled.notes, pole_z=pole_z, stl_points=None, stl_triangles=None,
                        stl_volume=labelled.volume, radius_of_curvature=radius, distances=(d_outer, d_inner),
                        labelled=labelled)

    # ---- capabilities ---------------------------------------------------------------------------
    @property
    def has_poles(self) -> bool:
        if self.volume:
            return {"pole-", "pole+"} <= {name for name, _ in self.faces}
        return self.pole_cut < 1.0

    @property
    def pole_z(self) -> tuple[float, float]:
        if not self.has_poles:
            raise GeometryError(f"{self.kind} geometry {self} has no polar faces (geometry.pole_cut = 1, or no "
                                "pole-/pole+ in geometry.faces)")
        return self.prepared().pole_z

    @property
    def has_vitelline_membrane(self) -> bool:
        return self.vitelline

    @property
    def refinable(self) -> bool:
        """A given volume mesh refines (straight); Netgen's STL geometry does not (Shell.refinable)."""
        return bool(self.volume)

    # ---- meshing ---------------------------------------------------------------------------------
    def csg(self):
        """Netgen's STL geometry of the closed triangulation: the outer surface outwards, the inner
        one towards the cavity, and the polar rings (written as full-precision ASCII STL); None for
        a given volume mesh."""
        from netgen.stl import STLGeometry
        prep = self.prepared()
        if prep.labelled is not None:
            return None
        with tempfile.TemporaryDirectory(prefix="workbench-stl-") as folder:
            path = str(Path(folder) / "shell.stl")
            ts.write_stl(path, prep.stl_points, prep.stl_triangles)
            return STLGeometry(path)

    def prebuilt_mesh(self):
        prep = self.prepared()
        return None if prep.labelled is None else prep.labelled.netgen()

    def mesh_parameters(self, maxh: float, curvature_safety: float) -> dict:
        """Netgen's STL route sizes elements by the surface curvature through its own STL parameters;
        ``maxh`` is capped at the thickness so that an element spans it at most once, and the
        curvature is honoured by capping it at radius / curvature_safety."""
        prep = self.prepared()
        h_cap = min(maxh, prep.h, prep.radius_of_curvature / max(curvature_safety, 1e-9))
        return {"maxh": h_cap, "yangle": EDGE_ANGLE_DEG, "contyangle": 0.5 * EDGE_ANGLE_DEG}

    def name_faces(self, ngmesh) -> None:
        """Name Netgen's STL faces outer, inner, pole-, pole+ by where their triangles lie (a given
        volume mesh has its names already)."""
        prep = self.prepared()
        if prep.labelled is not None:
            return
        elements = ngmesh.Elements2D().NumPy()
        index = elements["index"]
        nodes = elements["nodes"][:, :3].astype(np.int64) - 1
        coords = ngmesh.Coordinates()
        for fd in np.unique(index):
            centres = coords[nodes[index == fd]].mean(axis=1)
            name = None
            if prep.pole_z is not None:
                for z0, label in zip(prep.pole_z, ("pole-", "pole+")):
                    if np.all(np.abs(centres[:, 2] - z0) < 1e-6 * (1 + abs(z0))):
                        name = label
            if name is None:
                d_out = prep.distances[0].closest(centres)[0]
                d_in = prep.distances[1].closest(centres)[0]
                name = "outer" if np.median(d_out) < np.median(d_in) else "inner"
            ngmesh.SetBCName(int(fd) - 1, name)

    def size_hint(self) -> tuple[float, float]:
        prep = self.prepared()
        return prep.stl_volume, prep.radius_of_curvature

    def surface_deviation(self, mesh, order: int) -> dict:
        """How far the curved mesh lies from the given surfaces: the distance of points on the curved
        outer and inner faces (a degree-(order + 1) rule on each boundary triangle) from the input
        triangulation, and the volume against the triangulation's."""
        from ngsolve import CF, Integrate

        from ..sampling import boundary_rule_points
        prep = self.prepared()
        if prep.labelled is not None:
            return {}  # the given mesh is the geometry
        xyz, per = boundary_rule_points(mesh, order + 1)
        dist = np.zeros(len(xyz))
        for label, index in (("outer", prep.distances[0]), ("inner", prep.distances[1])):
            mine = per == label
            if mine.any():
                dist[mine] = index.closest(xyz[mine])[0]
        on = np.isin(per, ("outer", "inner"))
        volume = Integrate(CF(1.0), mesh)
        return {"max_distance_um": float(dist[on].max()), "rms_distance_um": float(np.sqrt(np.mean(dist[on] ** 2))),
                "max_distance_over_h": float(dist[on].max() / prep.h),
                "volume_vs_triangulation": float(volume / prep.stl_volume - 1.0)}

    # ---- the middle surface ------------------------------------------------------------------------
    def middle_surface(self):
        """The nominal middle surface: points as far from the outer as from the inner surface; the
        signed distance (d_inner - d_outer) / 2 (positive towards the outer surface)."""
        prep = self.prepared()

        def distance(p):
            d_out, _, n_out = prep.distances[0].closest(p)
            d_in, _, n_in = prep.distances[1].closest(p)
            n = n_out + n_in
            return 0.5 * (d_in - d_out), n / np.linalg.norm(n, axis=1)[:, None]
        return distance, "nominal"

    def kappa_h(self) -> float:
        prep = self.prepared()
        return prep.h / prep.radius_of_curvature

    # ---- the vitelline membrane ----------------------------------------------------------------
    def membrane_semi_axes(self, x_sign: float, z_sign: float):
        """The outer surface's extremes along z (AP), x (DV) on each side, and y: the four ellipsoid
        pieces of the membrane level set (only its direction matters: the gap is measured from the
        undeformed outer surface, Eq. 42)."""
        if not self.vitelline:
            raise GeometryError(f"{self.kind} geometry {self} has no vitelline membrane (geometry.vitelline = false)")
        p = self.prepared().outer.points
        a = p[:, 2].max() if z_sign > 0 else -p[:, 2].min()
        b = p[:, 0].max() if x_sign > 0 else -p[:, 0].min()
        return float(a), float(b), float(np.abs(p[:, 1]).max())

    def outer_surface_point(self, theta: float, z0: float, inset: float = 0.0):
        """Where the ray from (0, 0, z0) at angle theta about z leaves the outer triangulation, moved
        ``inset`` inward along its normal; with the outward unit normal."""
        prep = self.prepared()
        a, b, c = prep.outer.corners
        origin = np.array([0.0, 0.0, z0])
        direction = np.array([math.cos(theta), math.sin(theta), 0.0])
        hit = _ray_hits(origin, direction, a, b, c)
        if hit is None:
            raise GeometryError(f"no point of the outer surface at angle {theta:.3g} rad and z = {z0:.4g} µm")
        t, k = hit
        n = prep.outer.normals[k]
        n = n / np.linalg.norm(n)
        return origin + t * direction - inset * n, n


def _thickness(outer_distance: ts.SurfaceDistance, inner: ts.TriSurface) -> tuple[np.ndarray, dict]:
    """The local thickness at each inner vertex (its distance from the outer triangles) and its
    min / median / max in µm."""
    local = outer_distance.closest(inner.points)[0]
    return local, {"min_um": float(local.min()), "median_um": float(np.median(local)), "max_um": float(local.max())}


def _ray_hits(origin, direction, a, b, c):
    """(distance, triangle) of the farthest crossing of the ray with the triangles (Moller-Trumbore)."""
    e1, e2 = b - a, c - a
    pvec = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > 1e-14 * np.abs(e1).max() ** 2
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = origin - a
    u = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    v = (qvec @ direction) * inv
    t = np.einsum("ij,ij->i", e2, qvec) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not hit.any():
        return None
    k = int(np.where(hit)[0][np.argmax(t[hit])])
    return float(t[k]), k


def _check_nested(outer: ts.TriSurface, inner: ts.TriSurface, offset: bool = False) -> None:
    """Neither surface crosses itself or the other (one test on both together), and the inner surface
    lies inside the outer one. ``offset``: the inner surface is the outer one's inward offset."""
    both = ts.TriSurface(points=np.concatenate([outer.points, inner.points]),
                         triangles=np.concatenate([outer.triangles, inner.triangles + len(outer.points)]))
    crossing = ts.self_intersections(both)
    side = crossing >= len(outer.triangles)  # True: a triangle of the inner surface
    role_outer = "surface" if offset else "outer"
    for label, mine in ((f"geometry.{role_outer} = {outer.name}", ~side.any(axis=1)),
                        ("the inward offset by geometry.h" if offset else f"geometry.inner = {inner.name}",
                         side.all(axis=1))):
        if mine.any():
            centre = both.points[both.triangles[crossing[mine][0, 0]]].mean(axis=0)
            raise GeometryError(f"{label} intersects itself ({int(mine.sum())} crossing triangle pairs), e.g. "
                                f"near {ts._fmt(centre)} µm")
    mixed = crossing[side[:, 0] != side[:, 1]]
    if len(mixed):
        centre = both.points[both.triangles[mixed[0, 0]]].mean(axis=0)
        raise GeometryError(f"geometry.inner = {inner.name} intersects geometry.outer = {outer.name} "
                            f"({len(mixed)} crossing triangle pairs), e.g. near {ts._fmt(centre)} µm")
    rng = np.random.default_rng(0)
    sample = inner.points[rng.choice(len(inner.points), size=min(INSIDE_SAMPLES, len(inner.points)), replace=False)]
    inside = ts.winding_number(outer, sample) > 0.5
    if not inside.all():
        swapped = (ts.winding_number(inner, outer.points[:1]) > 0.5).all()
        hint = " (the two look swapped: the outer surface lies inside the inner one)" if swapped else ""
        raise GeometryError(f"geometry.inner = {inner.name} is not inside geometry.outer = {outer.name}: e.g. "
                            f"its point {ts._fmt(sample[np.argmin(inside)])} µm lies outside{hint}")


def _radius_of_curvature(surface: ts.TriSurface, smoothing: int, closed: bool = True) -> float:
    """A small radius of curvature of the surface: 1 / the 99th percentile over the edges of the turn
    of the smoothed vertex normals per unit length (the sizes Netgen must resolve). An open face (of a
    cut volume mesh) has no smoothing at its rim: its normals there are one-sided, still usable."""
    n = surface.vertex_normals(max(smoothing, 2) if closed else 2)
    e = ts._undirected_edges(surface.triangles)
    turn = np.linalg.norm(n[e[:, 0]] - n[e[:, 1]], axis=1) / np.linalg.norm(
        surface.points[e[:, 0]] - surface.points[e[:, 1]], axis=1)
    return float(1.0 / max(np.percentile(turn, 99), 1e-12))


def _stl_triangulation(outer: ts.TriSurface, inner: ts.TriSurface, pole_z):
    """One closed triangulation of the shell's boundary, oriented out of the material: the outer
    surface, the inner surface reversed, and with poles the two rings on the cutting planes."""
    if pole_z is None:
        points = np.concatenate([outer.points, inner.points])
        triangles = np.concatenate([outer.triangles, inner.triangles[:, ::-1] + len(outer.points)])
        return points, triangles
    cut_outer, loops_outer = ts.cut_by_planes(outer, *pole_z)
    cut_inner, loops_inner = ts.cut_by_planes(inner, *pole_z)
    offset = len(cut_outer.points)
    points = np.concatenate([cut_outer.points, cut_inner.points])
    triangles = [cut_outer.triangles, cut_inner.triangles[:, ::-1] + offset]
    for k, (lo, li) in enumerate(zip(loops_outer, loops_inner)):
        ring = np.array(ts.zip_annulus(cut_outer.points[lo, :2], cut_inner.points[li, :2]))
        index = np.concatenate([lo, li + offset])
        ring = index[ring]
        triangles.append(ring if k == 1 else ring[:, ::-1])  # pole+ faces +z, pole- faces -z
    return points, np.concatenate(triangles)


SHELL = SurfacesShell
