"""The VTU writer, the vectorized marching tetrahedra and the roots along lattice edges, on cases
with exact answers."""
import numpy as np
import pytest

from workbench import midsurface
from workbench.midsurface import edge_roots, marching_tets
from workbench.vtu import SampledGrid, write_vtu


def _cube_tets(n: int):
    """The unit cube split into n^3 cubes of 6 positively oriented tetrahedra each (Kuhn), points
    shared."""
    g = np.linspace(0.0, 1.0, n + 1)
    xyz = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    index = np.arange((n + 1) ** 3).reshape(n + 1, n + 1, n + 1)
    # the 6 Kuhn tetrahedra of the unit cube: paths 0 -> e_a -> e_a + e_b -> (1, 1, 1)
    from itertools import permutations
    tets = []
    for i in range(n):
        for j in range(n):
            for k in range(n):
                for perm in permutations(range(3)):
                    corner = [i, j, k]
                    path = [index[tuple(corner)]]
                    for axis in perm:
                        corner[axis] += 1
                        path.append(index[tuple(corner)])
                    tets.append(path)
    tets = np.array(tets)
    p = xyz[tets]
    flip = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) < 0
    tets[flip, 1], tets[flip, 2] = tets[flip, 2].copy(), tets[flip, 1].copy()  # odd permutations
    return xyz, tets


def test_a_linear_field_gives_the_exact_plane_and_its_area():
    """x + 2y + 3z = 3 cut from the unit cube: linear on every tetrahedron, so the surface is exact
    (every point on the plane) and its area is the area of the plane's polygon in the cube."""
    xyz, tets = _cube_tets(4)
    values = xyz @ np.array([1.0, 2.0, 3.0]) - 3.0
    points, triangles, edges, weights = marching_tets(xyz, tets, values)
    assert np.abs(points @ np.array([1.0, 2.0, 3.0]) - 3.0).max() < 1e-12
    p = points[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (normal @ np.array([1.0, 2.0, 3.0]) > 0).all()  # every triangle faces values > 0
    # z = (3 - x - 2y) / 3 lies in [0, 1] over the whole unit square: the polygon projects onto all of
    # z = 0, so its area is 1 * |n| / n_z = sqrt(14) / 3
    assert 0.5 * np.linalg.norm(normal, axis=1).sum() == pytest.approx(np.sqrt(14) / 3, rel=1e-12)
    # interpolation weights reproduce the points from the lattice edges
    again = xyz[edges[:, 0]] + weights[:, None] * (xyz[edges[:, 1]] - xyz[edges[:, 0]])
    assert np.abs(again - points).max() < 1e-12
    # points are numbered in the order of their lattice edges (element by element on the
    # workbench's element-major lattice: evaluating fields at them is then 2-4x faster)
    assert (np.diff(edges[:, 0]) >= 0).all()


def test_every_sign_pattern_gives_triangles_facing_the_positive_side():
    """The case table alone orients the triangles: each of the 14 crossed patterns on one positively
    oriented tetrahedron, with random values of that sign pattern."""
    xyz = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    tets = np.array([[0, 1, 2, 3]])
    rng = np.random.default_rng(3)
    for code in range(1, 15):
        for _ in range(5):
            magnitude = rng.uniform(0.1, 1.0, 4)
            values = np.where([code >> k & 1 for k in range(4)], magnitude, -magnitude)
            points, triangles, _, _ = marching_tets(xyz, tets, values)
            assert len(triangles) == (2 if bin(code).count("1") == 2 else 1)
            # the linear field's gradient: solve values = c + grad . x on the four corners
            gradient = np.linalg.solve(np.column_stack([np.ones(4), xyz]), values)[1:]
            p = points[triangles]
            assert (np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) @ gradient > 0).all()


def test_a_sphere_isosurface_is_closed_and_converges_at_second_order():
    """|x - c|^2 - r^2 sampled linearly: a closed surface (every edge in two triangles, F = 2V - 4),
    whose vertices lie within O(spacing^2) of the sphere."""
    errors = []
    for n in (8, 16):
        xyz, tets = _cube_tets(n)
        values = np.linalg.norm(xyz - 0.5, axis=1) - 0.3
        points, triangles, _, _ = marching_tets(xyz, tets, values)
        edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
        _, count = np.unique(edges[:, 0] * len(points) + edges[:, 1], return_counts=True)
        assert (count == 2).all()
        assert len(triangles) == 2 * len(points) - 4
        errors.append(np.abs(np.linalg.norm(points - 0.5, axis=1) - 0.3).max())
    assert errors[1] < errors[0] / 3  # second order: 4x, slack for the pre-asymptotic coarse grid


def test_nothing_crossed_gives_an_empty_surface():
    xyz, tets = _cube_tets(2)
    points, triangles, _, _ = marching_tets(xyz, tets, np.ones(len(xyz)))
    assert points.shape == (0, 3) and triangles.shape == (0, 3)


def test_the_edge_table_and_the_sort_give_the_same_surface(monkeypatch):
    """Crossed edges are numbered through a table of flags where the lattice is local (here: points
    within 92 of each other) and by np.unique otherwise: the same points, triangles and edges."""
    xyz, tets = _cube_tets(8)
    values = np.linalg.norm(xyz - 0.5, axis=1) - 0.3
    dense = marching_tets(xyz, tets, values)
    monkeypatch.setattr(midsurface, "DENSE_EDGE_FLAGS", 0)
    for by_table, by_sort in zip(dense, marching_tets(xyz, tets, values)):
        assert np.array_equal(by_table, by_sort)


# Brent's safeguard makes the steps at least halve every two steps (ratio <= 1/sqrt 2), so after a
# step below tol the root is within tol / (1 - 1/sqrt 2) ~ 3.4 tol
ROOT_BOUND = 3.5


def test_edge_roots_find_known_roots_to_their_tolerance():
    """Roots r on [0, 1] of a smooth function (inverse quadratic interpolation: a few evaluations),
    of a steep one whose chord is far off (the bisection safeguard), and of segments that end on the
    root (never evaluated). Only the segments not yet converged are evaluated again."""
    rng = np.random.default_rng(5)
    r = rng.uniform(0.02, 0.98, 300)
    tol = 1e-10
    for function, most in ((lambda s, r: (s - r) * (1 + s * s), 6), (lambda s, r: np.tanh(40 * (s - r)), 60)):
        calls = []

        def value_at(index, s, function=function):
            calls.append(len(index))
            return function(s, r[index])

        s = edge_roots(value_at, function(0.0, r), function(1.0, r), tol=tol)
        assert np.abs(s - r).max() < ROOT_BOUND * tol
        assert len(calls) <= most and calls == sorted(calls, reverse=True)
    ends = edge_roots(lambda index, s: pytest.fail("a root at an end needs no evaluation"),
                      np.array([0.0, 1.0]), np.array([-1.0, 0.0]))
    assert ends.tolist() == [0.0, 1.0]


def test_the_middle_surface_lies_on_the_discrete_v3_zero(monkeypatch):
    """The isosurface's points are V3 = 0 to round-off, evaluated in the elements they came from
    (sphere R = 30, h = 15 µm, order 3, one layer: the roots along the curved lattice edges)."""
    from workbench import scene_from_dict
    from workbench.pipeline import StageCache, run_scene

    residuals = []

    def recording(value_at, v_start, v_end, **options):
        roots = edge_roots(value_at, v_start, v_end, **options)
        residuals.append(np.abs(value_at(np.arange(len(roots)), roots)).max())
        return roots

    monkeypatch.setattr(midsurface, "edge_roots", recording)
    scene = scene_from_dict({"kind": "sphere", "order": 3, "geometry": {"R": 30.0, "h": 15.0},
                             "mesh": {"min_layers": 1}, "needs": ["middle_surface"]})
    summary = run_scene(scene, StageCache(), progress=False).summary()
    # V3 runs from -h/2 to h/2 (15 µm) over ~4 lattice edges: a root to 3.5e-10 of an edge is V3 to
    # ~1.3e-9 at most (the superlinear steps give round-off: 1e-14, measured)
    assert residuals and residuals[0] < 1.3e-9
    assert summary["mid_surface"]["mean_drift_over_h"] == pytest.approx(0.125, rel=2e-3)  # closed form h/(4R)


@pytest.mark.parametrize("compress", [False, True])
def test_vtu_files_read_back_exactly(tmp_path, compress):
    pv = pytest.importorskip("pyvista")
    xyz, tets = _cube_tets(3)
    rng = np.random.default_rng(1)
    fields = {"scalar": rng.normal(size=len(xyz)), "vector": rng.normal(size=(len(xyz), 3))}
    path = write_vtu(tmp_path / "cube.vtu", xyz, tets, fields, compress=compress)
    grid = pv.read(path)
    assert np.array_equal(np.asarray(grid.points), xyz)
    assert np.array_equal(grid.cells.reshape(-1, 5)[:, 1:], tets)
    assert set(grid.celltypes) == {pv.CellType.TETRA}
    for name, values in fields.items():
        assert np.array_equal(np.asarray(grid.point_data[name]), values)
    assert grid.volume == pytest.approx(1.0, rel=1e-12)  # positively oriented tetrahedra fill the cube
    # triangles too, and the pyvista view of the same arrays
    points, triangles, _, _ = marching_tets(xyz, tets, xyz[:, 2] - 0.5)
    surface = pv.read(write_vtu(tmp_path / "plane.vtu", points, triangles, {}, compress=compress))
    assert surface.area == pytest.approx(1.0, rel=1e-12)
    assert SampledGrid(xyz, tets, fields).to_pyvista().volume == pytest.approx(1.0, rel=1e-12)


def test_vtu_refuses_what_it_cannot_write(tmp_path):
    xyz, tets = _cube_tets(1)
    with pytest.raises(ValueError, match=r"\(k, 3\) triangles or \(k, 4\) tetrahedra"):
        write_vtu(tmp_path / "bad.vtu", xyz, tets[:, :2])
    with pytest.raises(ValueError, match="point field 'f' has 3 values for 8 points"):
        write_vtu(tmp_path / "bad.vtu", xyz, tets, {"f": np.zeros(3)})


def test_the_lattice_of_a_mesh_is_kept_until_the_mesh_is_curved_again():
    """The middle surface and the drawing of one run share one lattice (read-only); curving or
    refining the mesh gives a new one."""
    from netgen.csg import unit_cube
    from ngsolve import Mesh

    from workbench.sampling import subdivided_tets

    mesh = Mesh(unit_cube.GenerateMesh(maxh=0.5))
    mesh.Curve(2)
    first = subdivided_tets(mesh, 1)
    assert subdivided_tets(mesh, 1) is first
    assert not any(array.flags.writeable for array in first)
    assert subdivided_tets(mesh, 2) is not first
    mesh.Curve(3)
    again = subdivided_tets(mesh, 1)
    assert again is not first
    assert np.array_equal(again[1], first[1]) and np.allclose(again[0], first[0])  # (straight faces)
    mesh.ngmesh.Refine()
    assert len(subdivided_tets(mesh, 1)[1]) == 8 * len(first[1])
