"""Closed triangulated surfaces from segmentation or CAD (docs/theory.md §10): reading, the checks a
shell's surface must pass before Netgen sees it, distances, the inward offset, plane cuts.

NumPy and SciPy only (meshio reads the files). Every check raises :class:`GeometryError` naming the
file and the defect with a location in µm; fixable defects (an inverted or inconsistent orientation)
are fixed and reported in ``TriSurface.notes``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .errors import GeometryError

__all__ = ["TriSurface", "read_surface", "check_closed", "self_intersections", "winding_number",
           "SurfaceDistance", "offset_inward", "cut_by_planes", "write_stl", "EMBRYO_SCALE_UM"]

# a Drosophila embryo is ~500 µm long: a surface 40x larger or smaller than this is almost surely in
# other units (mm, nm, voxels); the message says which scale would fix it
EMBRYO_SCALE_UM = 500.0
UNIT_FACTOR = 40.0


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in p) + ")"


@dataclass(frozen=True)
class TriSurface:
    """A triangulation: ``points`` (n, 3) in µm, ``triangles`` (m, 3) vertex indices, the file it
    came from, and ``notes`` on what was fixed when it was read."""

    points: np.ndarray
    triangles: np.ndarray
    path: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def name(self) -> str:
        return repr(self.path) if self.path else "the surface"

    @property
    def corners(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = self.triangles
        return self.points[t[:, 0]], self.points[t[:, 1]], self.points[t[:, 2]]

    @property
    def normals(self) -> np.ndarray:
        """Area vectors (twice the area, along the right-hand normal) of the triangles."""
        a, b, c = self.corners
        return np.cross(b - a, c - a)

    @property
    def areas(self) -> np.ndarray:
        return 0.5 * np.linalg.norm(self.normals, axis=1)

    @property
    def volume(self) -> float:
        """Enclosed volume (divergence theorem); positive when the normals point outwards."""
        a, b, c = self.corners
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    @property
    def extent(self) -> float:
        """Diagonal of the bounding box."""
        return float(np.linalg.norm(self.points.max(axis=0) - self.points.min(axis=0)))

    @property
    def edge_length(self) -> float:
        """Median edge length."""
        a, b, c = self.corners
        return float(np.median(np.linalg.norm(np.concatenate([b - a, c - b, a - c]), axis=1)))

    def flipped(self) -> "TriSurface":
        return replace(self, triangles=self.triangles[:, ::-1].copy())

    def vertex_normals(self, smoothing: int = 0) -> np.ndarray:
        """Area-weighted unit vertex normals, averaged ``smoothing`` times over the edge neighbours."""
        n = np.zeros_like(self.points)
        for k in range(3):
            np.add.at(n, self.triangles[:, k], self.normals)
        if smoothing:
            edges = _undirected_edges(self.triangles)
            degree = np.bincount(edges.ravel(), minlength=len(self.points)).astype(float)
            for _ in range(smoothing):
                avg = np.zeros_like(n)
                np.add.at(avg, edges[:, 0], n[edges[:, 1]])
                np.add.at(avg, edges[:, 1], n[edges[:, 0]])
                n = 0.5 * n / np.linalg.norm(n, axis=1)[:, None] + 0.5 * avg / np.maximum(degree, 1)[:, None]
        return n / np.linalg.norm(n, axis=1)[:, None]


def _undirected_edges(triangles: np.ndarray) -> np.ndarray:
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


# ---------------------------------------------------------------------------------------------
# reading


def read_surface(path: str | Path, scale: float = 1.0, role: str = "surface") -> TriSurface:
    """Read a closed triangulated surface (STL, OBJ, PLY, VTK/VTU or anything meshio reads), scale
    it to µm, merge coincident points (STL stores each triangle's corners), split quadrilaterals,
    and check it (:func:`check_closed`). ``role`` names it in messages (geometry.outer, ...)."""
    path = Path(path)
    where = f"geometry.{role} = {str(path)!r}"
    data = read_mesh_file(path, where, "a surface mesh", "STL, OBJ, PLY, VTK and VTU")
    blocks = []
    for block in data.cells:
        if block.type == "triangle":
            blocks.append(np.asarray(block.data, dtype=np.int64))
        elif block.type == "quad":
            q = np.asarray(block.data, dtype=np.int64)
            blocks.append(np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]))
    if not blocks:
        raise GeometryError(f"{where}: holds no triangles (cells: {', '.join(b.type for b in data.cells) or 'none'}): "
                            "not a surface mesh, or an empty one")
    points = np.asarray(data.points, dtype=float)[:, :3] * scale
    if points.shape[1] != 3 or not np.isfinite(points).all():
        raise GeometryError(f"{where}: its points are not finite 3D coordinates")
    triangles = np.concatenate(blocks)
    surface = merge_points(TriSurface(points=points, triangles=triangles, path=str(path)))
    return check_closed(surface, role)


def read_mesh_file(path: Path, where: str, what: str, formats: str):
    """meshio's reading of ``path``, quiet (its STL sniffing overflows on ASCII files, harmlessly; its
    PLY reader prints and exits on a bad file); a missing or unreadable file is a GeometryError
    starting with ``where``."""
    if not path.is_file():
        raise GeometryError(f"{where}: no such file")
    try:
        import contextlib
        import io
        import warnings

        import meshio
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore", RuntimeWarning)
            return meshio.read(str(path))
    except (Exception, SystemExit) as exc:  # meshio raises ReadError, ValueError, ...; its PLY reader exits
        raise GeometryError(f"{where}: cannot be read as {what} ({type(exc).__name__}: {exc}); {formats} "
                            "are supported") from None


def check_scale(size: float, where: str, noun: str) -> None:
    """A shell 40x an embryo (or 1/40) is in other units: refuse it, saying which scale fixes it
    (``size``: the bounding-box diagonal in µm)."""
    if size > UNIT_FACTOR * EMBRYO_SCALE_UM or size < EMBRYO_SCALE_UM / UNIT_FACTOR:
        factor = 10.0 ** (3 * round(math.log10(EMBRYO_SCALE_UM / size) / 3)) if size > 0 else 1.0
        raise GeometryError(
            f"{where}: the {noun} is {size:.4g} µm across (bounding-box diagonal), {size / EMBRYO_SCALE_UM:.3g}x "
            f"an embryo (~{EMBRYO_SCALE_UM:g} µm); lengths are in µm. If the file is in other units, set "
            f"geometry.scale (e.g. scale = {factor:g})")


def merge_points(surface: TriSurface, tolerance: float = 1e-9) -> TriSurface:
    """Merge points closer than ``tolerance`` x the extent, drop unused ones."""
    p = surface.points
    step = tolerance * max(surface.extent, 1e-300)
    keys = np.round(p / step).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    triangles = inverse.reshape(-1)[surface.triangles]
    used, new_index = np.unique(triangles, return_inverse=True)
    return replace(surface, points=p[first][used], triangles=new_index.reshape(-1, 3))


# ---------------------------------------------------------------------------------------------
# checks


def check_closed(surface: TriSurface, role: str = "surface") -> TriSurface:
    """The surface is one closed, manifold, consistently oriented piece without degenerate triangles
    and of an embryo's scale; an orientation that is inverted or inconsistent is fixed (and said in
    ``notes``). Returns the surface with outward normals."""
    where = f"geometry.{role} = {surface.name}"
    t, p = surface.triangles, surface.points
    if len(t) < 4:
        raise GeometryError(f"{where}: {len(t)} triangles cannot close a surface")
    size = surface.extent
    if not size > 0:
        raise GeometryError(f"{where}: all its points coincide")
    check_scale(size, where, "surface")
    repeated = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 2] == t[:, 0])
    areas = surface.areas
    # a sliver whose area is 1e-10 of a median triangle's has no usable normal (Netgen's STL charts)
    tiny = repeated | (areas <= 1e-10 * np.median(areas))
    if tiny.any():
        i = int(np.argmax(tiny))
        raise GeometryError(f"{where}: {int(tiny.sum())} degenerate triangles (zero area or a repeated "
                            f"vertex), e.g. triangle {i} with corners {', '.join(_fmt(p[j]) for j in t[i])}")
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    undirected, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True,
                                            return_counts=True)
    inverse = inverse.reshape(-1)
    open_edges = undirected[counts == 1]
    if len(open_edges):
        holes = _count_loops(open_edges)
        centre = p[open_edges[0]].mean(axis=0)
        raise GeometryError(f"{where}: not closed: {len(open_edges)} boundary edges around {holes} "
                            f"hole{'s' if holes > 1 else ''}, one near {_fmt(centre)} µm; a shell surface must "
                            "be closed (fill the holes, e.g. with a mesh repair tool)")
    if (counts > 2).any():
        e = undirected[np.argmax(counts > 2)]
        raise GeometryError(f"{where}: not manifold: {int((counts > 2).sum())} edges shared by more than two "
                            f"triangles, e.g. the edge {_fmt(p[e[0]])}-{_fmt(p[e[1]])}")
    pieces = _components(t, inverse)
    if pieces.max() > 0:
        raise GeometryError(f"{where}: has {pieces.max() + 1} separate pieces; give each closed surface in its "
                            "own file (geometry.outer, geometry.inner)")
    notes = list(surface.notes)
    same_way = _same_direction_pairs(directed, inverse)
    if same_way:
        t = _orient_consistently(t, inverse)
        notes.append(f"{surface.name}: {same_way} edges were traversed the same way by both their triangles; "
                     "the triangles were reoriented consistently")
    surface = replace(surface, triangles=t, notes=tuple(notes))
    if surface.volume < 0:
        surface = surface.flipped()
        surface = replace(surface, notes=surface.notes + (f"{surface.name}: the normals pointed inwards; "
                                                          "the orientation was inverted",))
    return surface


def _count_loops(edges: np.ndarray) -> int:
    """Connected components of a set of edges (the holes of an open surface)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    nodes, idx = np.unique(edges, return_inverse=True)
    idx = idx.reshape(-1, 2)
    graph = coo_matrix((np.ones(len(idx)), (idx[:, 0], idx[:, 1])), shape=(len(nodes), len(nodes)))
    return int(connected_components(graph, directed=False)[0])


def _triangle_adjacency(inverse: np.ndarray) -> np.ndarray:
    """Pairs of triangles sharing an edge (each interior edge once)."""
    m = len(inverse) // 3
    tri = np.tile(np.arange(m), 3)
    order = np.argsort(inverse, kind="stable")
    e, t = inverse[order], tri[order]
    same = e[1:] == e[:-1]
    return np.stack([t[:-1][same], t[1:][same]], axis=1)


def _components(triangles: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    m = len(triangles)
    pairs = _triangle_adjacency(inverse)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    return connected_components(graph, directed=False)[1]


def _same_direction_pairs(directed: np.ndarray, inverse: np.ndarray) -> int:
    """Interior edges both of whose triangles traverse them the same way (inconsistent orientation)."""
    forward = directed[:, 0] < directed[:, 1]
    ups = np.bincount(inverse, weights=forward.astype(float))
    return int((ups != 1).sum())


def _orient_consistently(triangles: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    """Breadth-first from triangle 0: a neighbour that traverses the shared edge the same way is flipped."""
    from collections import deque
    m = len(triangles)
    t = triangles.copy()
    pairs = _triangle_adjacency(inverse)
    neighbours = [[] for _ in range(m)]
    for a, b in pairs:
        neighbours[a].append(b)
        neighbours[b].append(a)
    done = np.zeros(m, dtype=bool)
    done[0] = True
    queue = deque([0])

    def directed_edges(tri):
        return {(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])}

    while queue:
        a = queue.popleft()
        ea = directed_edges(t[a])
        for b in neighbours[a]:
            if done[b]:
                continue
            if directed_edges(t[b]) & ea:  # the shared edge runs the same way: flip b
                t[b] = t[b][::-1]
            done[b] = True
            queue.append(b)
    return t


def _orient(a, b, c, d):
    """Signed volume (x6) of the tetrahedron abcd, row-wise."""
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))


def self_intersections(surface: TriSurface, max_pairs: int = 20_000_000) -> np.ndarray:
    """Pairs (k, 2) of triangles that cross each other (an edge of one passes through the other's
    interior), among triangles sharing no vertex. Candidates are the pairs whose centroids are
    closer than the largest triangle diameter (a k-d tree); the test is exact in orientation signs."""
    from scipy.spatial import cKDTree
    a, b, c = surface.corners
    centroids = (a + b + c) / 3
    diameter = np.max([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                       np.linalg.norm(a - c, axis=1)], axis=0)
    pairs = cKDTree(centroids).query_pairs(float(diameter.max()), output_type="ndarray")
    if len(pairs) > max_pairs:
        raise GeometryError(f"{surface.name}: triangles of very different sizes ({diameter.min():.3g} to "
                            f"{diameter.max():.3g} µm) make the intersection check too costly; remesh it more uniformly")
    t = surface.triangles
    ti, tj = t[pairs[:, 0]], t[pairs[:, 1]]
    share = (ti[:, :, None] == tj[:, None, :]).any(axis=(1, 2))
    pairs = pairs[~share]
    # only triangles whose bounding boxes overlap can cross (most candidates go here, cheaply)
    lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    overlap = ((lo[pairs[:, 0]] <= hi[pairs[:, 1]]) & (lo[pairs[:, 1]] <= hi[pairs[:, 0]])).all(axis=1)
    pairs = pairs[overlap]
    hits = np.zeros(len(pairs), dtype=bool)
    p = surface.points
    for first, second in ((0, 1), (1, 0)):
        seg_tri, tri = t[pairs[:, first]], t[pairs[:, second]]
        A, B, C = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        for i, j in ((0, 1), (1, 2), (2, 0)):
            P, Q = p[seg_tri[:, i]], p[seg_tri[:, j]]
            sp, sq = _orient(A, B, C, P), _orient(A, B, C, Q)
            crosses = sp * sq < 0
            u, v, w = _orient(P, Q, A, B), _orient(P, Q, B, C), _orient(P, Q, C, A)
            inside = ((u > 0) & (v > 0) & (w > 0)) | ((u < 0) & (v < 0) & (w < 0))
            hits |= crosses & inside
    return pairs[hits]


def check_no_intersections(surface: TriSurface, role: str) -> None:
    crossing = self_intersections(surface)
    if len(crossing):
        centre = surface.points[surface.triangles[crossing[0, 0]]].mean(axis=0)
        raise GeometryError(f"geometry.{role} = {surface.name}: intersects itself ({len(crossing)} crossing "
                            f"triangle pairs), e.g. near {_fmt(centre)} µm")


def winding_number(surface: TriSurface, points: np.ndarray) -> np.ndarray:
    """The generalized winding number of the surface about each point (1 inside, 0 outside a closed
    outward-oriented surface): the sum of the solid angles of the triangles (Van Oosterom-Strackee)."""
    points = np.atleast_2d(points)
    A, B, C = surface.corners
    out = np.empty(len(points))
    for k, x in enumerate(points):
        a, b, c = A - x, B - x, C - x
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
        denominator = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
                       + np.einsum("ij,ij->i", c, a) * lb)
        out[k] = 2 * np.arctan2(numerator, denominator).sum() / (4 * math.pi)
    return out


# ---------------------------------------------------------------------------------------------
# distances


def closest_on_triangles(x: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Row-wise closest point to x on triangle abc (Ericson, Real-Time Collision Detection 5.1.5)."""
    ab, ac, ax = b - a, c - a, x - a
    d1, d2 = np.einsum("ij,ij->i", ab, ax), np.einsum("ij,ij->i", ac, ax)
    bx = x - b
    d3, d4 = np.einsum("ij,ij->i", ab, bx), np.einsum("ij,ij->i", ac, bx)
    cx = x - c
    d5, d6 = np.einsum("ij,ij->i", ab, cx), np.einsum("ij,ij->i", ac, cx)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]  # inside the face
        # edge regions
        t_ab = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out[m] = (a + ab * t_ab[:, None])[m]
        t_ac = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out[m] = (a + ac * t_ac[:, None])[m]
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out[m] = (b + (c - b) * t_bc[:, None])[m]
    # vertex regions last: they win over the degenerate divisions above
    out[(d1 <= 0) & (d2 <= 0)] = a[(d1 <= 0) & (d2 <= 0)]
    m = (d3 >= 0) & (d4 <= d3)
    out[m] = b[m]
    m = (d6 >= 0) & (d5 <= d6)
    out[m] = c[m]
    return out


class SurfaceDistance:
    """Distances to a triangulation: the closest point among the triangles of the ``neighbours``
    centroids nearest to each query (exact where the closest triangle is among them, which holds for
    queries within a few triangle sizes of a surface of uniform triangles)."""

    def __init__(self, surface: TriSurface, neighbours: int = 12):
        from scipy.spatial import cKDTree
        self.surface = surface
        a, b, c = surface.corners
        self._abc = (a, b, c)
        self._tree = cKDTree((a + b + c) / 3)
        self._k = min(neighbours, len(a))
        n = surface.normals
        self._unit = n / np.linalg.norm(n, axis=1)[:, None]

    def closest(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance (n,), closest point (n, 3), unit normal of its triangle (n, 3))."""
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        _, candidates = self._tree.query(x, k=self._k)
        candidates = candidates.reshape(len(x), -1)
        a, b, c = (v[candidates.ravel()] for v in self._abc)
        xs = np.repeat(x, candidates.shape[1], axis=0)
        q = closest_on_triangles(xs, a, b, c)
        d = np.linalg.norm(q - xs, axis=1).reshape(len(x), -1)
        best = d.argmin(axis=1)
        rows = np.arange(len(x))
        q = q.reshape(len(x), -1, 3)[rows, best]
        return d[rows, best], q, self._unit[candidates[rows, best]]

    def signed(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distance, positive outside; unit normal) of the closest triangle."""
        d, q, n = self.closest(x)
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        sign = np.sign(np.einsum("ij,ij->i", x - q, n))
        return np.where(sign == 0, 1.0, sign) * d, n


# ---------------------------------------------------------------------------------------------
# building the inner surface and the openings


def offset_inward(surface: TriSurface, h: float, smoothing: int = 10, check: bool = True) -> TriSurface:
    """The surface moved inwards by ``h`` along smoothed vertex normals. A fold (a triangle whose
    normal turns over: a radius of curvature below h) is refused, as is (``check``) an offset that
    crosses itself."""
    n = surface.vertex_normals(smoothing)
    inner = replace(surface, points=surface.points - h * n, notes=(), path=f"{surface.path} offset by {h:g} µm")
    before, after = surface.normals, inner.normals
    folded = np.einsum("ij,ij->i", before, after) <= 0
    if inner.volume <= 0:  # turned inside out as a whole (normals keep their direction, the volume its sign)
        folded[:] = True
    if folded.any():
        i = int(np.argmax(folded))
        raise GeometryError(f"geometry.surface = {surface.name}: the inward offset by h = {h:g} µm folds over "
                            f"{int(folded.sum())} triangles (a radius of curvature below h), e.g. near "
                            f"{_fmt(surface.points[surface.triangles[i]].mean(axis=0))} µm; give a smaller h or the "
                            "inner surface itself (geometry.inner)")
    crossing = self_intersections(inner) if check else ()
    if len(crossing):
        centre = inner.points[inner.triangles[crossing[0, 0]]].mean(axis=0)
        raise GeometryError(f"geometry.surface = {surface.name}: the inward offset by h = {h:g} µm intersects "
                            f"itself ({len(crossing)} crossing triangle pairs), e.g. near {_fmt(centre)} µm")
    return inner


def cut_by_planes(surface: TriSurface, z_minus: float, z_plus: float) -> tuple[TriSurface, list[np.ndarray]]:
    """The part z_minus <= z <= z_plus of the surface (triangles split along the planes) and, for
    each plane, the closed loop (k, 3) of cut points in order (counter-clockwise about +z)."""
    p, t = surface.points, surface.triangles
    for z0, keep_below in ((z_plus, True), (z_minus, False)):
        p, t = _clip(p, t, z0, keep_below)
    cut = merge_points(TriSurface(points=p, triangles=t, path=surface.path, notes=surface.notes), 1e-12)
    loops = [_plane_loop(cut, z0) for z0 in (z_minus, z_plus)]
    return cut, loops


def _clip(p: np.ndarray, t: np.ndarray, z0: float, keep_below: bool):
    """Keep the side z <= z0 (or >= z0) of a triangulation; split the crossing triangles."""
    s = (p[:, 2] - z0) * (1 if keep_below else -1)
    # points within a hair of the plane are moved onto it, so no sliver triangles arise
    tol = 1e-9 * (np.abs(p).max() + 1)
    s = np.where(np.abs(s) < tol, 0.0, s)
    p = p.copy()
    p[s == 0, 2] = z0
    inside = s <= 0
    keep = inside[t].all(axis=1)
    out_tris = [t[keep]]
    new_points = [p]
    count = len(p)
    crossing = np.where(inside[t].any(axis=1) & ~keep)[0]
    cache: dict = {}

    def cut_point(i, j):
        nonlocal count
        key = (min(i, j), max(i, j))
        if key not in cache:
            w = s[i] / (s[i] - s[j])
            new_points.append((p[i] + w * (p[j] - p[i]))[None])
            new_points[-1][0, 2] = z0
            cache[key] = count
            count += 1
        return cache[key]

    for k in crossing:
        tri = t[k]
        ins = inside[tri]
        # rotate so the pattern starts at a fixed corner
        if ins.sum() == 1:
            r = int(np.argmax(ins))
            a, b, c = tri[r], tri[(r + 1) % 3], tri[(r + 2) % 3]
            out_tris.append(np.array([[a, cut_point(a, b), cut_point(a, c)]]))
        else:
            r = int(np.argmax(~ins))
            c, a, b = tri[r], tri[(r + 1) % 3], tri[(r + 2) % 3]  # c outside
            ca, cb = cut_point(a, c), cut_point(b, c)
            out_tris.append(np.array([[a, b, cb], [a, cb, ca]]))
    return np.concatenate(new_points), np.concatenate(out_tris)


def _plane_loop(surface: TriSurface, z0: float) -> np.ndarray:
    """The boundary loop of a cut surface lying on the plane z = z0, ordered counter-clockwise about +z."""
    t = surface.triangles
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.reshape(-1)] == 1]
    on = np.abs(surface.points[boundary, 2] - z0).max(axis=1) < 1e-6 * (1 + abs(z0))
    boundary = boundary[on]
    if not len(boundary):
        raise GeometryError(f"{surface.name}: the plane z = {z0:g} µm does not cut the surface")
    nxt = dict(zip(boundary[:, 0].tolist(), boundary[:, 1].tolist()))
    start = int(boundary[0, 0])
    loop, v = [start], nxt[start]
    while v != start:
        loop.append(v)
        v = nxt.get(v)
        if v is None or len(loop) > len(boundary):
            raise GeometryError(f"{surface.name}: the plane z = {z0:g} µm cuts the surface in more than one loop")
    if len(loop) != len(boundary):
        raise GeometryError(f"{surface.name}: the plane z = {z0:g} µm cuts the surface in more than one loop")
    pts = surface.points[loop]
    area = np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    return np.asarray(loop if area > 0 else loop[::-1])


def zip_annulus(outer_xy: np.ndarray, inner_xy: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles between two closed, counter-clockwise, star-shaped loops about a common centre
    (the polar ring between the cut outer and inner surfaces): advance along the loop whose next
    point has the smaller polar angle. Indices: outer 0..n-1, inner n..n+m-1; counter-clockwise."""
    centre = inner_xy.mean(axis=0)
    angle = lambda xy: np.unwrap(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))  # noqa: E731
    # start both loops at the point nearest to angle 0
    n, m = len(outer_xy), len(inner_xy)
    so = int(np.argmin(np.abs(np.angle(np.exp(1j * angle(outer_xy))))))
    si = int(np.argmin(np.abs(np.angle(np.exp(1j * angle(inner_xy))))))
    ao = angle(np.roll(outer_xy, -so, axis=0))
    ai = angle(np.roll(inner_xy, -si, axis=0))
    ao, ai = np.append(ao - ao[0], 2 * math.pi), np.append(ai - ai[0], 2 * math.pi)
    i = j = 0
    tris = []
    while i < n or j < m:
        o0, o1 = (so + i) % n, (so + i + 1) % n
        q0, q1 = (si + j) % m, (si + j + 1) % m
        if j >= m or (i < n and ao[i + 1] <= ai[j + 1]):
            tris.append((o0, o1, n + q0))
            i += 1
        else:
            tris.append((o0, n + q1, n + q0))
            j += 1
    return tris


def write_stl(path: str | Path, points: np.ndarray, triangles: np.ndarray) -> None:
    """An ASCII STL (what Netgen's STL reader takes), in full double precision: binary STL is single
    precision, 3e-5 µm on an embryo, which would floor the accuracy study near 1e-7."""
    a, b, c = points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    rows = np.concatenate([n, a, b, c], axis=1)
    facet = ("facet normal %.17g %.17g %.17g\n outer loop\n  vertex %.17g %.17g %.17g\n"
             "  vertex %.17g %.17g %.17g\n  vertex %.17g %.17g %.17g\n endloop\nendfacet\n")
    with open(path, "w") as fh:
        fh.write("solid workbench\n")
        fh.write("".join(facet % tuple(r) for r in rows))
        fh.write("endsolid workbench\n")


# ---------------------------------------------------------------------------------------------
# triangulated quadrics (tests, the accuracy benchmark, the sample data)


def icosphere(subdivisions: int) -> TriSurface:
    """The unit sphere: an icosahedron (two vertices on the poles +-z) whose triangles are split in
    four ``subdivisions`` times, the new points pushed onto the sphere (20 * 4^k triangles)."""
    g = (1 + math.sqrt(5)) / 2
    p = [(-1, g, 0), (1, g, 0), (-1, -g, 0), (1, -g, 0), (0, -1, g), (0, 1, g), (0, -1, -g), (0, 1, -g),
         (g, 0, -1), (g, 0, 1), (-g, 0, -1), (-g, 0, 1)]
    t = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    points = np.array(p, dtype=float)
    points /= np.linalg.norm(points, axis=1)[:, None]
    # turn about x so that the vertex (0, 1, g) lands on the pole: the z extremes are exact
    angle = math.atan2(1.0, g)
    ca, sa = math.cos(angle), math.sin(angle)
    points = np.stack([points[:, 0], ca * points[:, 1] - sa * points[:, 2], sa * points[:, 1] + ca * points[:, 2]], axis=1)
    triangles = np.array(t, dtype=np.int64)
    for _ in range(subdivisions):
        edges = _undirected_edges(triangles)
        mid = points[edges[:, 0]] + points[edges[:, 1]]
        mid /= np.linalg.norm(mid, axis=1)[:, None]
        key = {(int(a), int(b)): len(points) + k for k, (a, b) in enumerate(edges)}
        points = np.concatenate([points, mid])

        def m(a, b):
            return key[(min(a, b), max(a, b))]
        triangles = np.array([row for a, b, c in triangles.tolist()
                              for row in ((a, m(a, b), m(c, a)), (b, m(b, c), m(a, b)), (c, m(c, a), m(b, c)),
                                          (m(a, b), m(b, c), m(c, a)))], dtype=np.int64)
    return TriSurface(points=points, triangles=triangles)


def ellipsoid_surface(semi_axes: tuple[float, float, float], subdivisions: int) -> TriSurface:
    """The ellipsoid (x/a)^2 + (y/b)^2 + (z/c)^2 = 1, ``semi_axes`` = (a, b, c) along x, y, z: the
    icosphere scaled (its vertices lie on the ellipsoid), outward normals."""
    s = icosphere(subdivisions)
    return replace(s, points=s.points * np.asarray(semi_axes, dtype=float))
