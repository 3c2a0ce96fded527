"""Evaluating CoefficientFunctions on curved meshes, as numpy arrays (used by the middle-surface
stage and by the drawing stage; imports nothing of the workbench's later stages).

``subdivided_tets`` maps a lattice of each reference tetrahedron through the curved element
map, so a drawing honours curved elements; every sub-tetrahedron is oriented positively."""
from __future__ import annotations

import weakref
from functools import lru_cache
from itertools import permutations

import numpy as np


@lru_cache(maxsize=None)
def reference_lattice(m: int):
    """Points and sub-tetrahedra of the reference tet {x, y, z >= 0, x + y + z <= 1} split into
    m^3 congruent pieces: the Kuhn simplex 0 <= w3 <= w2 <= w1 <= m is a union of Freudenthal
    cells of the unit-cube grid, and the affine map w -> (w1 - w2, w2 - w3, w3)/m takes it onto
    the reference tet."""
    m = max(int(m), 1)
    index = {}
    points = []
    for w1 in range(m + 1):
        for w2 in range(w1 + 1):
            for w3 in range(w2 + 1):
                index[(w1, w2, w3)] = len(points)
                points.append(((w1 - w2) / m, (w2 - w3) / m, w3 / m))
    tets = []
    for i in range(m):
        for j in range(m):
            for k in range(m):
                for perm in permutations(range(3)):
                    path = [(i, j, k)]
                    for axis in perm:
                        step = list(path[-1])
                        step[axis] += 1
                        path.append(tuple(step))
                    if all(p in index for p in path):
                        tets.append([index[p] for p in path])
    return np.array(points), np.array(tets, dtype=np.int64)


@lru_cache(maxsize=None)
def reference_triangle_lattice(m: int):
    """Points and sub-triangles of the reference triangle split into m^2 pieces."""
    m = max(int(m), 1)
    index = {}
    points = []
    for j in range(m + 1):
        for i in range(m + 1 - j):
            index[(i, j)] = len(points)
            points.append((i / m, j / m))
    tris = []
    for j in range(m):
        for i in range(m - j):
            tris.append([index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]])
            if i + j + 2 <= m:
                tris.append([index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]])
    return np.array(points), np.array(tris, dtype=np.int64)


def map_points(mesh, ref_points):
    """The MappedIntegrationPoints of ``ref_points`` on every volume element (element-major)."""
    from ngsolve import VOL, IntegrationRule

    rule = IntegrationRule(points=[tuple(p) for p in ref_points], weights=[0.0] * len(ref_points))
    return mesh.MapToAllElements(rule, VOL)


def subdivided_triangles(mesh, subdivision: int):
    """2D meshes: (points (n, 3) with z = 0, triangles (k, 3) counter-clockwise, mapped points)."""
    from ngsolve import CF, x, y

    ref, local = reference_triangle_lattice(2 ** subdivision)
    mapped = map_points(mesh, ref)
    xy = evaluate_mapped(CF((x, y)), mapped)
    npe = len(ref)
    tris = (np.arange(mesh.ne)[:, None, None] * npe + local[None, :, :]).reshape(-1, 3)
    p = xy[tris]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    flip = area < 0
    tris[flip, 1], tris[flip, 2] = tris[flip, 2].copy(), tris[flip, 1].copy()
    return np.column_stack([xy, np.zeros(len(xy))]), tris, mapped


def evaluate_mapped(cf, mapped):
    """Values of ``cf`` at mapped points as an (n, dim) array (in parallel: half the time on 2
    cores, measured)."""
    from ngsolve import TaskManager

    if len(mapped) == 0:  # (an empty part of a distributed mesh)
        return np.zeros((0, cf.dim))
    with TaskManager():
        values = np.asarray(cf(mapped))
    return values.reshape(len(values), -1)


# the lattice of each mesh alive (NGSolve meshes are not hashable: by id, with a weak reference
# that is checked and a finalizer that drops the entry), for the netgen mesh's timestamp (which
# curving and refining advance) and the subdivision: the middle surface and the drawing of one run
# share one
_LATTICES: dict = {}


def subdivided_tets(mesh, subdivision: int):
    """(points (n, 3), tets (k, 4), mapped points) with 2**subdivision pieces per element edge,
    read-only (they are kept for the mesh as long as it lives and is neither curved nor refined
    again: the middle-surface stage and the drawing of a run use one lattice).

    Points are per element (fields may be discontinuous across elements, like n0); each
    sub-tet is ordered so that det(p1 - p0, p2 - p0, p3 - p0) > 0 (VTK's order): the sign of a
    sub-tet is its sign on the reference times the sign of det J at its element's centroid (one
    evaluation per element instead of a determinant per sub-tet: 0.01 s against 0.08 s on the
    default mesh, measured; a curved element whose det J changes sign is folded, and the mesher
    regenerates such meshes)."""
    stamp = (getattr(mesh.ngmesh, "_timestamp", None), mesh.ne, int(subdivision))
    kept = _LATTICES.get(id(mesh))
    if stamp[0] is not None and kept is not None and kept[0]() is mesh and kept[1] == stamp:
        return kept[2]
    lattice = _subdivided_tets(mesh, subdivision)
    for array in lattice:
        array.flags.writeable = False
    if stamp[0] is not None:
        try:
            reference = weakref.ref(mesh)
        except TypeError:  # (a mesh object that takes no weak reference: nothing is kept)
            return lattice
        if kept is None or kept[0]() is not mesh:
            weakref.finalize(mesh, _LATTICES.pop, id(mesh), None)
        _LATTICES[id(mesh)] = (reference, stamp, lattice)  # only the newest: an older state is gone
    return lattice


def _subdivided_tets(mesh, subdivision: int):
    from ngsolve import CF, Det, x, y, z
    from ngsolve.fem import specialcf

    ref, local = reference_lattice(2 ** subdivision)
    mapped = map_points(mesh, ref)
    xyz = evaluate_mapped(CF((x, y, z)), mapped)
    npe = len(ref)
    r = ref[local]
    ref_sign = np.sign(np.einsum("ij,ij->i", np.cross(r[:, 1] - r[:, 0], r[:, 2] - r[:, 0]), r[:, 3] - r[:, 0]))
    centre = map_points(mesh, np.array([[0.25, 0.25, 0.25]]))
    element_sign = np.sign(evaluate_mapped(Det(specialcf.JacobianMatrix(3)), centre)[:, 0])
    # the sub-tets of an element with det J > 0 and of one with det J < 0, as two local tables (one
    # pass over the lattice instead of a masked swap: 2.5x faster, measured)
    swapped = local[:, [0, 2, 1, 3]]
    for_positive = np.where((ref_sign < 0)[:, None], swapped, local)
    for_negative = np.where((ref_sign > 0)[:, None], swapped, local)
    offsets = (np.arange(mesh.ne, dtype=np.int64) * npe)[:, None, None]
    tets = np.where((element_sign < 0)[:, None, None], for_negative[None], for_positive[None]) + offsets
    return xyz, tets.reshape(-1, 4), mapped


def evaluate_at(mesh, cf, points):
    """Values of ``cf`` at physical points (n, 3); points outside the mesh give NaN rows.

    Point location picks some element containing the point: use points off interfaces where
    ``cf`` jumps."""
    pts = np.ascontiguousarray(points, dtype=float)
    located = mesh(*(pts[:, k] for k in range(mesh.dim)))
    found = np.flatnonzero(located["nr"] >= 0)
    dim = cf.dim
    values = np.full((len(pts), dim), np.nan)
    if len(found):
        # evaluated element by element (2-4x faster than in the points' own order, measured), put back
        found = found[np.argsort(located["nr"][found], kind="stable")]
        values[found] = np.asarray(cf(located[found]), dtype=float).reshape(-1, dim)
    return values


def boundary_rule_points(mesh, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 3) of a degree-``order`` rule on every curved boundary triangle, element by
    element, and the face name of each point."""
    from ngsolve import BND, CF, ET, IntegrationRule, x, y, z
    rule = IntegrationRule(ET.TRIG, order)
    xyz = np.asarray(CF((x, y, z))(mesh.MapToAllElements(rule, BND)), dtype=float).reshape(-1, 3)
    names = mesh.GetBoundaries()
    faces = np.repeat([names[el.index] for el in mesh.Elements(BND)], len(rule))
    return xyz, faces
