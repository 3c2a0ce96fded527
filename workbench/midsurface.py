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
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .errors import SolverError
from .sampling import evaluate_mapped, subdivided_tets

if TYPE_CHECKING:  # pragma: no cover
    import pyvista

    from .frames import Frames
    from .meshing import MeshResult
    from .potentials import ThicknessPotential

__all__ = ["MiddleSurface", "middle_surface", "midsurface_drift", "extract_isosurface", "edge_roots",
           "marching_tets", "to_polydata"]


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


# the largest table of flags (bytes) that _unique_edges builds instead of sorting
DENSE_EDGE_FLAGS = 100_000_000


def _unique_edges(low: np.ndarray, high: np.ndarray, n: int):
    """The distinct edges (low < high point numbers) in increasing order, and each input edge's
    position among them. The crossed edges of a lattice join near points (point numbers within 16
    of each other on the element-major lattice): one flag per (low, high - low) marks them in a
    table of n x span bytes, 3x faster than np.unique's sort (measured: 8 against 28 ms for 3.7e5
    edges); a lattice without that locality falls back to the sort."""
    span = int((high - low).max()) + 1
    if n * span > DENSE_EDGE_FLAGS:
        key, inverse = np.unique(low * n + high, return_inverse=True)
        return key // n, key % n, inverse
    flat = low * span + (high - low)
    used = np.zeros(n * span, dtype=bool)
    used[flat] = True
    key = np.flatnonzero(used)
    return key // span, key // span + key % span, np.searchsorted(key, flat)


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
    e0, e1, corner = _unique_edges(np.minimum(ends[..., 0], ends[..., 1]).ravel(),
                                   np.maximum(ends[..., 0], ends[..., 1]).ravel(), len(xyz))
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


def edge_roots(value_at: Callable[[np.ndarray, np.ndarray], np.ndarray], v_start: np.ndarray, v_end: np.ndarray,
               tol: float = 1e-10, max_evaluations: int = 60) -> np.ndarray:
    """The root s in [0, 1] of f along each of n segments, f(0) = ``v_start`` and f(1) = ``v_end``
    of opposite signs (or one of them 0), from ``value_at(index, s)``: f of the segments ``index``
    at parameters ``s``. Inverse quadratic interpolation through the bracket's ends and the point
    that left it, regula falsi where that leaves the bracket, and a bisection where a step is not
    below half the step two steps before (Brent's safeguard: the steps at least halve every two,
    so the root is within ~3.4 ``tol`` of where a segment stops), vectorized over the segments not
    yet converged. A segment stops when its step is below ``tol`` (the steps fall superlinearly:
    ~5e-2, 6e-4, 7e-7, 1e-12 on the sphere's middle surface, so its root is then exact to
    round-off).

    Raises SolverError naming the segments that have not converged in ``max_evaluations``
    (bisection alone reaches 1e-12 in 40)."""
    a, fa = np.zeros(len(v_start)), np.array(v_start, dtype=float)
    b, fb = np.ones(len(v_end)), np.array(v_end, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(fa == fb, 0.5, fa / (fa - fb))  # the first guess: the chord (regula falsi)
    active = np.flatnonzero((fa != 0) & (fb != 0))  # (a lattice point on V = 0 is its own root)
    # Brent's safeguard: a step not below half the step two steps ago is replaced by a bisection
    step_1, step_2 = np.full(len(s), np.inf), np.full(len(s), np.inf)
    for _ in range(max_evaluations):
        if not len(active):
            return s
        sa, f = s[active], np.asarray(value_at(active, s[active]), dtype=float)
        aa, fa_, bb, fb_ = a[active], fa[active], b[active], fb[active]
        # the end with f's sign moves to s; the point it leaves is the third for the interpolation
        left = np.sign(f) == np.sign(fa_)
        ca, fca = np.where(left, aa, bb), np.where(left, fa_, fb_)
        aa, fa_ = np.where(left, sa, aa), np.where(left, f, fa_)
        bb, fb_ = np.where(left, bb, sa), np.where(left, fb_, f)
        with np.errstate(divide="ignore", invalid="ignore"):
            iqi = (aa * fb_ * fca / ((fa_ - fb_) * (fa_ - fca)) + bb * fa_ * fca / ((fb_ - fa_) * (fb_ - fca))
                   + ca * fa_ * fb_ / ((fca - fa_) * (fca - fb_)))
            chord = aa - fa_ * (bb - aa) / (fb_ - fa_)
        lo, hi = np.minimum(aa, bb), np.maximum(aa, bb)
        step_to = np.where(np.isfinite(iqi) & (iqi > lo) & (iqi < hi), iqi, chord)
        slow = ~np.isfinite(step_to) | (np.abs(step_to - sa) > 0.5 * step_2[active])
        step_to = np.where(slow, 0.5 * (lo + hi), step_to)
        step = np.abs(step_to - sa)
        done = (f == 0) | (step <= tol) | (hi - lo <= tol)
        a[active], fa[active], b[active], fb[active] = aa, fa_, bb, fb_
        step_2[active], step_1[active] = step_1[active], step
        s[active] = np.where(f == 0, sa, step_to)  # (a segment that stops keeps its last s: its root)
        active = active[~done]
    if len(active):
        raise SolverError(f"{len(active)} of {len(s)} edge roots did not converge to {tol:g} in "
                           f"{max_evaluations} evaluations (the first at index {int(active[0])})")
    return s


def extract_isosurface(mesh, potential_gf, subdivision: int, normal=None, tol: float = 1e-10):
    """V3 = 0 as (points, triangles, n0 values or None): marching tetrahedra on the curved
    subdivided mesh, then every vertex moved along its lattice edge onto the discrete V3 = 0
    (:func:`edge_roots`; linear interpolation alone is off by O(spacing^2 * curvature)). With
    ``normal`` given, its values at the points.

    Each vertex keeps the element and the reference coordinates of its lattice edge (both ends lie
    in one element), so V3 is evaluated there without point location (which cost 0.6 s per step
    for 64k points, measured). Along the edge only V3 is needed: ~3 evaluations of V3 cost less
    than one of the Newton step -V3 J^-1 grad V3 / |grad V3|^2 that this replaced (6 ms against
    27 ms at 6.1e4 points, measured; the mean drift moved by at most 1.6e-5 relative in the Fig. 5
    sweeps). Neighbouring elements' curved lattices agree on their shared faces, and so do their
    roots."""
    from ngsolve import CF, TaskManager, x, y, z

    xyz, tets, mapped = subdivided_tets(mesh, subdivision)
    v3 = evaluate_mapped(potential_gf, mapped)[:, 0]
    points, triangles, edges, w = marching_tets(xyz, tets, v3)
    if not len(points):
        return points, triangles, (np.zeros((0, 3)) if normal is not None else None)
    located = mapped[edges[:, 0]]
    ref = np.column_stack([mapped[name] for name in ("x", "y", "z")])
    start, direction = ref[edges[:, 0]], ref[edges[:, 1]] - ref[edges[:, 0]]

    def value_at(index, s):
        # (a subset is a copy, element-major like the points, which keeps evaluation fast)
        where = located if len(index) == len(located) else located[index]
        xi = start[index] + s[:, None] * direction[index]
        where["x"], where["y"], where["z"] = xi[:, 0], xi[:, 1], xi[:, 2]
        return np.asarray(potential_gf(where), dtype=float).ravel()

    # evaluation in parallel (half the time on 2 cores, measured), in one task manager for all the
    # steps (starting it costs up to 5 ms)
    with TaskManager():
        s = edge_roots(value_at, v3[edges[:, 0]], v3[edges[:, 1]], tol=tol)
        xi = start + s[:, None] * direction
        located["x"], located["y"], located["z"] = xi[:, 0], xi[:, 1], xi[:, 2]
        points = np.asarray(CF((x, y, z))(located), dtype=float).reshape(-1, 3)
        normal_values = np.asarray(normal(located), dtype=float).reshape(-1, 3) if normal is not None else None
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
