"""The middle-surface stage: the V3 = 0 surface (docs/theory.md §3, §8) and the model error of the
method (Fig. 5).

``middle_surface(scene, mesh=..., thickness_potential=..., frames=...) -> MiddleSurface``: the
isosurface as a triangle mesh (numpy arrays; a pyvista PolyData on demand), its drift from the true
middle surface (divided by h) and the angle between n0 and the true normal, where the shell knows
its middle surface.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .sampling import evaluate_mapped, subdivided_tets

if TYPE_CHECKING:  # pragma: no cover
    import pyvista

    from .frames import Frames
    from .meshing import MeshResult
    from .potentials import ThicknessPotential

__all__ = ["MiddleSurface", "middle_surface", "midsurface_drift", "extract_isosurface", "marching_tets",
           "to_polydata"]


@dataclass(frozen=True)
class MiddleSurface:
    """The V3 = 0 surface (point data n0 and, where known, drift_over_h) and its statistics.

    ``points`` (n, 3) and ``triangles`` (k, 3) are plain arrays (no VTK is imported to compute
    them); ``area`` is the sum of the triangles' areas (the stage has it from the weights of its
    means); ``surface`` is the same surface as a pyvista PolyData, built on first use."""

    points: np.ndarray
    triangles: np.ndarray
    area: float
    point_data: dict = field(default_factory=dict)
    drift: dict = field(default_factory=dict)
    normal_angle_deg: dict = field(default_factory=dict)
    reference: str | None = None
    exact_mean_drift_over_h: float | None = None
    timings: dict = field(default_factory=dict)

    @functools.cached_property
    def surface(self) -> "pyvista.PolyData":
        return to_polydata(self.points, self.triangles, self.point_data)

    @property
    def drift_rel_error(self) -> float | None:
        """|computed mean drift / closed form - 1| where the shell has the closed form."""
        exact = self.exact_mean_drift_over_h
        if exact is None or not self.drift or exact == 0:
            return None
        return abs(self.drift["mean_drift_over_h"] / exact - 1)

    def summary(self) -> dict:
        out = {"points": int(len(self.points)), "area": self.area,
               "reference": self.reference}
        if self.drift:
            out["mid_surface"] = dict(self.drift)
            out["normal_angle_deg"] = self.normal_angle_deg
            if self.exact_mean_drift_over_h is not None:
                out["mid_surface"]["exact_mean_drift_over_h"] = self.exact_mean_drift_over_h
                out["exact_errors"] = {"mean_drift_rel": self.drift_rel_error}
                if self.reference == "true":  # n0 against the exact normal: its error
                    out["exact_errors"]["normal_angle_deg_max"] = self.normal_angle_deg["max"]
        return out

    def warnings(self) -> list[str]:
        rel = self.drift_rel_error
        if rel is not None and rel > DRIFT_WARNING:
            return [f"the middle surface drifts {self.drift['mean_drift_over_h']:.4g} h on average, the closed form "
                    f"says {self.exact_mean_drift_over_h:.4g} h ({rel:.0%} off): the mesh and order do not "
                    "resolve it; raise the order or mesh.min_layers"]
        return []


# a mean drift this far (relative) from its closed form is reported as unresolved
DRIFT_WARNING = 0.25


def _point_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area attached to each point: a third of each adjacent triangle (weights for means). (The
    cross product by components: 1.5x faster than np.cross and np.linalg.norm, measured.)"""
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    a, b = p1 - p0, p2 - p0
    cx = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    cy = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    cz = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    third = np.sqrt(cx * cx + cy * cy + cz * cz) / 6
    return sum(np.bincount(triangles[:, k], weights=third, minlength=len(points)) for k in range(3))


def to_polydata(points: np.ndarray, triangles: np.ndarray, point_data: dict | None = None):
    """A pyvista PolyData of a triangle surface with its point fields."""
    import pyvista as pv

    faces = np.column_stack([np.full(len(triangles), 3), triangles]).ravel()
    surface = pv.PolyData(np.asarray(points, dtype=float), faces=faces)
    for name, values in (point_data or {}).items():
        surface.point_data[name] = values
    return surface


def _case_table() -> dict[int, list[tuple[tuple[int, int], ...]]]:
    """Marching tetrahedra: for each pattern of vertex signs (bit k set: vertex k has V >= 0), the
    triangles of V = 0 as triples of crossed edges (local vertex pairs), each facing the side V > 0
    of a positively oriented tetrahedron (det(p1 - p0, p2 - p0, p3 - p0) > 0)."""
    corners = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    table = {}
    for code in range(1, 15):
        plus = [k for k in range(4) if code >> k & 1]
        minus = [k for k in range(4) if not code >> k & 1]
        if len(plus) in (1, 3):
            lone, others = (plus[0], minus) if len(plus) == 1 else (minus[0], plus)
            triangles = [tuple((lone, o) for o in others)]
        else:  # a quadrilateral p0-m0, p0-m1, p1-m1, p1-m0, split along one diagonal
            (p0, p1), (m0, m1) = plus, minus
            quad = [(p0, m0), (p0, m1), (p1, m1), (p1, m0)]
            triangles = [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
        oriented = []
        for triangle in triangles:
            # the orientation is the same for any values of this sign pattern (the crossing points
            # move inside their edges, the triangle never degenerates): take the edge midpoints
            p = np.array([corners[a] + corners[b] for a, b in triangle]) / 2
            a, b = triangle[0]
            uphill = (corners[b] - corners[a]) * (1 if b in plus else -1)
            if np.cross(p[1] - p[0], p[2] - p[0]) @ uphill < 0:
                triangle = (triangle[0], triangle[2], triangle[1])
            oriented.append(triangle)
        table[code] = oriented
    return table


_CASES = _case_table()
# the same as arrays indexed by the sign pattern: crossed edges (16, 2, 3, 2) and triangle counts
_EDGE_TABLE = np.zeros((16, 2, 3, 2), dtype=np.int64)
_TRIANGLES = np.zeros(16, dtype=np.int64)
for _code, _triangles in _CASES.items():
    _TRIANGLES[_code] = len(_triangles)
    for _k, _triangle in enumerate(_triangles):
        _EDGE_TABLE[_code, _k] = _triangle


def marching_tets(xyz: np.ndarray, tets: np.ndarray, values: np.ndarray, merge_tol: float = 1e-6):
    """The surface values = 0 of a field linear on each tetrahedron (vectorized marching tetrahedra).

    ``tets`` must be positively oriented (det(p1 - p0, p2 - p0, p3 - p0) > 0, as
    :func:`~workbench.sampling.subdivided_tets` gives them): the triangles then face the side
    values > 0 by the case table alone. Returns (points (n, 3), triangles (k, 3), edges (n, 2),
    weights (n,)): each point is (1 - w) xyz[e0] + w xyz[e1] on the lattice edge (e0, e1), so any
    other per-point data interpolates the same way; points are numbered in the order of e0 (element
    by element on an element-major lattice, which makes evaluating fields at them 2-4x faster,
    measured). Points of different elements that coincide (within ``merge_tol`` times the size of
    the box, ~5e-4 µm on the embryo) are merged; triangles that collapse (a lattice point on or
    next to the surface) are dropped. ``merge_tol`` >= 2^-21: the rounded coordinates share one
    int64 key."""
    values = np.asarray(values, dtype=float)
    positive = (values >= 0).astype(np.uint8)
    code = positive[tets[:, 0]] | positive[tets[:, 1]] << 1 | positive[tets[:, 2]] << 2 | positive[tets[:, 3]] << 3
    crossed = np.flatnonzero((code != 0) & (code != 15))
    if not len(crossed):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    cut, code = tets[crossed], code[crossed]
    # every crossed tet gives its first triangle; the two-and-two cases a second one
    second = np.flatnonzero(_TRIANGLES[code] == 2)
    local = np.concatenate([_EDGE_TABLE[code, 0], _EDGE_TABLE[code[second], 1]])  # (k, 3, 2)
    cut = np.concatenate([cut, cut[second]])
    ends = cut[np.arange(len(cut))[:, None, None], local]  # (k, 3, 2) lattice point pairs
    n = len(xyz)
    key, corner = np.unique((np.minimum(ends[..., 0], ends[..., 1]) * n
                             + np.maximum(ends[..., 0], ends[..., 1])).ravel(), return_inverse=True)
    e0, e1 = key // n, key % n
    v0, v1 = values[e0], values[e1]
    weights = v0 / (v0 - v1)
    points = xyz[e0] + weights[:, None] * (xyz[e1] - xyz[e0])
    # merge coincident points of neighbouring elements (their lattices agree on shared faces): one
    # int64 key per point from its coordinates rounded to merge_tol of the box (2^21 cells a side)
    low = np.array([xyz[:, k].min() for k in range(3)])  # (column by column: 10x faster than axis=0)
    scale = merge_tol * max(max(float(xyz[:, k].max()) - low[k] for k in range(3)), 1e-300)
    cells = np.rint((points - low) / scale).astype(np.int64)
    _, first, same = np.unique((cells[:, 0] << 42) | (cells[:, 1] << 21) | cells[:, 2], return_index=True,
                               return_inverse=True)
    order = np.argsort(e0[first], kind="stable")  # the merged points in the order of their lattice edges
    number = np.empty(len(first), dtype=np.int64)
    number[order] = np.arange(len(first))
    triangles = number[same.ravel()[corner.ravel()]].reshape(-1, 3)
    keep = (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2]) & (triangles[:, 0] != triangles[:, 2])
    pick = first[order]
    return points[pick], triangles[keep], np.column_stack([e0[pick], e1[pick]]), weights[pick]


def extract_isosurface(mesh, potential_gf, subdivision: int, normal=None, newton_steps: int = 2):
    """V3 = 0 as (points, triangles, n0 values or None): marching tetrahedra on the curved
    subdivided mesh, then ``newton_steps`` projections x <- x - V3 grad V3 / |grad V3|^2 of every
    vertex onto the discrete isosurface (linear interpolation alone is off by O(spacing^2 *
    curvature)). With ``normal`` given, its values at the points before the last, second-order-small
    step are returned.

    Each vertex keeps the element and the reference coordinates it came from (interpolated along
    its lattice edge, inside one element), so the projection steps evaluate in that element,
    dxi = J^-1 dx, without point location (which cost 0.6 s per step for 64k points, measured).
    A vertex that steps past its element's face (by ~1e-3 of the element) keeps its element."""
    from ngsolve import CF, InnerProduct, Inv, TaskManager, grad, x, y, z
    from ngsolve.fem import specialcf

    xyz, tets, mapped = subdivided_tets(mesh, subdivision)
    v3 = evaluate_mapped(potential_gf, mapped)[:, 0]
    points, triangles, edges, w = marching_tets(xyz, tets, v3)
    if not len(points):
        return points, triangles, (np.zeros((0, 3)) if normal is not None else None)
    located = mapped[edges[:, 0]]  # both ends of a lattice edge lie in one element
    ref = np.column_stack([mapped[name] for name in ("x", "y", "z")])
    xi = ref[edges[:, 0]] + w[:, None] * (ref[edges[:, 1]] - ref[edges[:, 0]])
    # the step in reference coordinates, dxi = J^-1 dx = -V3 J^-1 grad V3 / |grad V3|^2, in one
    # compiled field with n0 (a chord step that keeps the first direction is cheaper, but off by
    # 1.5e-5 in the mean drift at kappa h = 1, measured; full steps agree to 2e-7 there)
    g = grad(potential_gf)
    step_fields = [CF((potential_gf, Inv(specialcf.JacobianMatrix(3)) * g / InnerProduct(g, g)) + extra).Compile()
                   for extra in ((), (normal,) if normal is not None else ())]  # (n0 at the last step only)
    normal_values = None
    for k in range(newton_steps):
        located["x"], located["y"], located["z"] = xi[:, 0], xi[:, 1], xi[:, 2]
        with TaskManager():  # evaluation in parallel: half the time on 2 cores (measured)
            values = np.asarray(step_fields[k == newton_steps - 1](located), dtype=float).reshape(len(points), -1)
        step = values[:, :1] * values[:, 1:4]
        step[~np.isfinite(step).all(axis=1)] = 0.0  # (grad V3 = 0: no step)
        if normal is not None and k == newton_steps - 1:
            normal_values = values[:, 4:7]
        # a vertex on an element face may step a little past it: it stays with its element, whose
        # polynomials extend smoothly (they differ from the neighbour's there by the jump of the
        # normal derivative times a step of ~1e-3 of the element: far below the discretization error)
        xi = xi - step
    located["x"], located["y"], located["z"] = xi[:, 0], xi[:, 1], xi[:, 2]
    with TaskManager():
        if normal is not None and normal_values is None:  # (no projection step: n0 where it ended)
            normal_values = np.asarray(normal(located), dtype=float).reshape(len(points), -1)
        points = np.asarray(CF((x, y, z))(located), dtype=float).reshape(-1, 3)
    return points, triangles, normal_values


def _drift_over_h(dist, weights, h) -> dict:
    return {"max_drift_over_h": float(np.abs(dist).max() / h),
            "mean_drift_over_h": float(np.average(np.abs(dist), weights=weights) / h),
            "signed_mean_drift_over_h": float(np.average(dist, weights=weights) / h)}


def midsurface_drift(mesh, potential_gf, geometry, subdivision: int = 2) -> dict:
    """Max, mean and signed mean distance of V3 = 0 from the true (or nominal) middle surface, over
    h (Fig. 5), without frames: the study runner records it at every step."""
    distance, reference = geometry.middle_surface()
    if distance is None:
        raise ValueError(f"no known middle surface for {geometry.kind} geometry {geometry}")
    points, triangles, _ = extract_isosurface(mesh, potential_gf, max(subdivision, 1))
    dist, _ = distance(points)
    return _drift_over_h(dist, _point_areas(points, triangles), geometry.h)


def middle_surface(scene: Any, *, mesh: "MeshResult", thickness_potential: "ThicknessPotential",
                   frames: "Frames") -> MiddleSurface:
    """The V3 = 0 isosurface with n0 on it, and its deviation from the known middle surface."""
    t0 = time.perf_counter()
    points, triangles, n0 = extract_isosurface(mesh.mesh, thickness_potential.gf, max(scene.viz.subdivision, 1),
                                               frames.normal)
    point_data = {"n0": n0}
    distance, reference = scene.geometry.middle_surface()
    drift, normal_angle = {}, {}
    weights = _point_areas(points, triangles)
    if distance is not None and len(points):
        h = scene.geometry.h
        dist, normal = distance(points)
        ok = np.isfinite(n0).all(axis=1)
        cosine = np.clip(np.abs(np.einsum("ij,ij->i", n0[ok], normal[ok])), 0.0, 1.0)
        angle = np.degrees(np.arccos(cosine))
        point_data["drift_over_h"] = dist / h
        drift = _drift_over_h(dist, weights, h)
        normal_angle = {"max": float(angle.max()), "mean": float(np.average(angle, weights=weights[ok]))}
    return MiddleSurface(points=points, triangles=triangles, area=float(weights.sum()), point_data=point_data,
                         drift=drift, normal_angle_deg=normal_angle, reference=reference,
                         exact_mean_drift_over_h=scene.geometry.exact_mean_drift_over_h(),
                         timings={"middle_surface": time.perf_counter() - t0})
