"""The user's own shell (kind = "surfaces"): triangulated surfaces read, checked, meshed by Netgen's
STL route and run through the stages. Exact cases first (a triangulated sphere shell against the
closed-form capacitance, and its rate as the triangles shrink), then every defect a file can have,
each refused before meshing with the file and the defect named."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from workbench import scene_from_dict, trisurface as ts
from workbench.errors import GeometryError
from workbench.shells.sphere import SphereShell

ROOT = Path(__file__).resolve().parents[1]
R, H = 40.0, 15.0  # the sphere of tests/test_shells.py's SMALL set


def write(path: Path, surface: ts.TriSurface) -> str:
    """The surface as a file of the suffix's format (binary where the format has it; PLY's indices are 32-bit)."""
    import meshio
    mesh = meshio.Mesh(surface.points, [("triangle", surface.triangles.astype(np.int32))])
    if path.suffix == ".obj":
        meshio.write(str(path), mesh)
    else:
        meshio.write(str(path), mesh, binary=True)
    return str(path)


def sphere(radius: float, subdivisions: int) -> ts.TriSurface:
    return ts.ellipsoid_surface((radius,) * 3, subdivisions)


def sphere_files(tmp_path: Path, subdivisions: int, suffix: str = ".stl") -> dict:
    return {"outer": write(tmp_path / f"outer{subdivisions}{suffix}", sphere(R + H / 2, subdivisions)),
            "inner": write(tmp_path / f"inner{subdivisions}{suffix}", sphere(R - H / 2, subdivisions))}


def scene(geometry: dict, order: int = 3, needs=("thickness_potential",), **extra):
    return scene_from_dict({"kind": "surfaces", "order": order, "needs": list(needs), "geometry": geometry,
                            "mesh": {"min_layers": 1}, **extra})


def capacitance(geometry: dict, order: int = 3) -> tuple[float, dict]:
    from workbench import run_scene
    summary = run_scene(scene(geometry, order), progress=False).summary()
    return summary["capacitance"], summary["mesh"]


# ---- exact cases ---------------------------------------------------------------------------------


def test_sphere_shell_from_triangles_converges_to_the_closed_form_capacitance(tmp_path):
    """C = 4 pi Ri Re / h^2 (docs/theory.md §8). The vertices lie on the spheres, so the input's error
    is the chord sag, relative e^2 / (8 R^2) for an edge e: C is off by about that much (Ri and Re
    shrink by the same fraction, which C = 4 pi Ri Re / h^2 feels once) and it falls 4x per
    subdivision (e halves); the curved mesh lies within the sag of the triangles."""
    exact = SphereShell(R=R, h=H).exact_capacitance()
    errors = []
    for k in (3, 4):
        c, mesh = capacitance(sphere_files(tmp_path, k))
        errors.append(abs(c / exact - 1))
        edge = sphere(R + H / 2, k).edge_length
        sag = edge ** 2 / (8 * (R + H / 2) ** 2)
        assert errors[-1] < 2 * sag, (k, errors[-1], sag)
        # Netgen curves onto its smoothed STL surface: within one sag of the given triangles
        assert mesh["surface_deviation"]["max_distance_um"] < edge ** 2 / (8 * (R + H / 2)) * 1.5
    # an h^2 input error: 4x per subdivision, one-sided with slack for the FE error underneath
    assert errors[0] / errors[1] > 3.0, errors


def test_one_surface_and_its_offset_make_the_same_shell(tmp_path):
    """surface + h: the outer sphere offset inward by h along smoothed normals is the inner sphere
    to the triangulation's sag, so both routes give the closed form to the same accuracy."""
    outer = write(tmp_path / "outer.ply", sphere(R + H / 2, 3))
    exact = SphereShell(R=R, h=H).exact_capacitance()
    c_offset, _ = capacitance({"surface": outer, "h": H})
    c_two, _ = capacitance(sphere_files(tmp_path, 3))
    sag = sphere(R + H / 2, 3).edge_length ** 2 / (8 * (R + H / 2) ** 2)
    assert abs(c_offset / exact - 1) < 2 * sag
    assert abs(c_offset / c_two - 1) < sag


def test_thickness_zero_is_measured_and_paths_resolve_against_the_scene_file(tmp_path):
    import tomllib  # noqa: F401  (the scene file below is TOML)

    from workbench.scene import load_scene
    files = sphere_files(tmp_path, 3, ".obj")
    (tmp_path / "shell.toml").write_text(
        f'kind = "surfaces"\n[geometry]\nouter = "{Path(files["outer"]).name}"\ninner = "{Path(files["inner"]).name}"\n')
    s = load_scene(tmp_path / "shell.toml")
    assert Path(s.geometry.outer).is_absolute() and Path(s.geometry.outer).exists()
    # the median distance from the inner vertices to the outer triangles: h less the sag of the outer
    edge = sphere(R + H / 2, 3).edge_length
    assert s.geometry.h == pytest.approx(H, abs=edge ** 2 / (8 * (R + H / 2)) * 1.01)
    assert s.geometry.h <= H  # the outer triangles lie inside the outer sphere


def test_polar_cuts_give_named_faces_and_the_axial_potential(tmp_path):
    """pole_cut < 1: both surfaces cut by z = +-pole_cut R, the rings closed: faces pole-, pole+ on
    the planes, and V_z (= z on them, Eq. 28) solves; the V_z = z identity holds on a sphere shell
    cut by two planes only approximately (a Laplace solution, not z), so the check is on the faces."""
    from ngsolve import CF, Integrate, ds, z

    from workbench import run_scene
    geometry = dict(sphere_files(tmp_path, 3), pole_cut=0.8, h=H)
    results = run_scene(scene(geometry, order=2, needs=("thickness_potential", "axial_potential")), progress=False)
    mesh = results.mesh.mesh
    assert set(mesh.GetBoundaries()) == {"outer", "inner", "pole-", "pole+"}
    z_minus, z_plus = results.scene.geometry.pole_z
    assert z_plus == pytest.approx(0.8 * R) and z_minus == pytest.approx(-0.8 * R)
    for face, z0 in (("pole+", z_plus), ("pole-", z_minus)):
        region = mesh.Boundaries(face.replace("+", r"\+"))  # a regular expression
        area = Integrate(CF(1) * ds(definedon=region), mesh)
        assert Integrate((z - z0) ** 2 * ds(definedon=region), mesh) / area < 1e-20  # flat, on the plane
        # the ring between the cut circles: pi (Re^2 - Ri^2) at the plane's height
        ring = math.pi * (((R + H / 2) ** 2 - z0 ** 2) - ((R - H / 2) ** 2 - z0 ** 2))
        assert area == pytest.approx(ring, rel=0.02)  # the cut polygons' sag
    vz = results.potentials["z"].gf
    assert Integrate((vz - z) ** 2 * ds(definedon=mesh.Boundaries(r"pole\+")), mesh) < 1e-16


def test_fixed_orientations_are_reported(tmp_path):
    inverted = write(tmp_path / "outer.stl", sphere(R + H / 2, 2).flipped())
    mixed = sphere(R - H / 2, 2)
    t = mixed.triangles.copy()
    t[::3] = t[::3, ::-1]  # every third triangle turned over
    inner = write(tmp_path / "inner.stl", ts.TriSurface(points=mixed.points, triangles=t))
    s = scene({"outer": inverted, "inner": inner, "h": H})
    notes = " ".join(s.geometry.prepared().notes)
    assert "the normals pointed inwards; the orientation was inverted" in notes
    assert "reoriented consistently" in notes
    assert s.geometry.prepared().outer.volume > 0 and s.geometry.prepared().inner.volume > 0


# ---- bad input: the file and the defect named, before meshing ----------------------------------


def _open(surface):
    return ts.TriSurface(points=surface.points, triangles=surface.triangles[3:])


def _degenerate(surface):
    t = surface.triangles.copy()
    p = surface.points.copy()
    p[t[0, 2]] = p[t[0, 0]]  # two corners at one point: merged, a triangle with a repeated vertex
    return ts.TriSurface(points=p, triangles=t)


def _self_intersecting(surface):
    p = surface.points.copy()
    top = int(np.argmax(p[:, 2]))
    p[top] = [0.0, 0.0, -1.5 * p[top, 2]]  # the north pole pulled down through the south side
    return ts.TriSurface(points=p, triangles=surface.triangles)


def _two_pieces(surface):
    n = len(surface.points)
    return ts.TriSurface(points=np.concatenate([surface.points, surface.points + 500.0]),
                         triangles=np.concatenate([surface.triangles, surface.triangles + n]))


def _non_manifold(surface):
    """A translated copy whose first edge is glued onto the original's: that edge has 4 triangles."""
    n = len(surface.points)
    copy = surface.triangles + n
    a, b = surface.triangles[0, :2]
    copy = np.where(copy == a + n, a, np.where(copy == b + n, b, copy))
    other = surface.points + np.array([2 * surface.points[:, 0].max(), 0, 0])
    return ts.TriSurface(points=np.concatenate([surface.points, other]),
                         triangles=np.concatenate([surface.triangles, copy]))


DEFECTS = [
    ("open", _open, r"not closed: 9 boundary edges around 1 hole, one near"),
    ("degenerate", _degenerate, "degenerate triangles"),
    ("self-intersecting", _self_intersecting, "intersects itself"),
    ("two pieces", _two_pieces, "has 2 separate pieces"),
    ("non-manifold", _non_manifold, "not manifold"),
]


@pytest.mark.parametrize("name, make, text", DEFECTS, ids=[d[0] for d in DEFECTS])
def test_a_defective_outer_surface_is_named_with_its_defect(name, make, text, tmp_path, meshing_guard):
    outer = write(tmp_path / "bad_outer.stl", make(sphere(R + H / 2, 2)))
    inner = write(tmp_path / "inner.stl", sphere(R - H / 2, 2))
    with pytest.raises(GeometryError, match=text) as info:
        scene({"outer": outer, "inner": inner, "h": H})
    assert "bad_outer.stl" in str(info.value)


@pytest.mark.parametrize("inner_of, text", [
    (lambda: sphere(R - H / 2, 2).points + np.array([200.0, 0, 0]), "is not inside geometry.outer"),
    (lambda: sphere(R + H, 2).points, "the two look swapped"),
    (lambda: sphere(R + H / 2 + 1.0, 2).points * np.array([1, 1, 0.9]), "intersects geometry.outer"),
], ids=["outside", "swapped", "crossing"])
def test_inner_must_lie_inside_outer(inner_of, text, tmp_path, meshing_guard):
    outer = write(tmp_path / "outer.stl", sphere(R + H / 2, 2))
    inner = write(tmp_path / "inner.stl", ts.TriSurface(points=inner_of(), triangles=sphere(1, 2).triangles))
    with pytest.raises(GeometryError, match=text):
        scene({"outer": outer, "inner": inner, "h": H})


def test_surfaces_that_touch_are_refused(tmp_path, meshing_guard):
    inner = sphere(R - H / 2, 2)
    p = inner.points.copy()
    top = int(np.argmax(p[:, 2]))
    p[top, 2] = R + H / 2 - 1e-4  # the inner pole within 0.1 nm of the outer one (which is a vertex)
    outer = write(tmp_path / "outer.stl", sphere(R + H / 2, 2))
    path = write(tmp_path / "inner.stl", ts.TriSurface(points=p, triangles=inner.triangles))
    with pytest.raises(GeometryError, match=r"touches geometry.outer .* near \(0, 0, 47.5\)"):
        scene({"outer": outer, "inner": path, "h": H})


def test_units_unreadable_and_missing_files_are_named(tmp_path, meshing_guard):
    files = sphere_files(tmp_path, 2)
    with pytest.raises(GeometryError, match=r"1.645e\+05 µm across .* 329x an embryo .* set geometry.scale \(e.g. scale = 0.001\)"):
        scene(dict(files, scale=1000.0, h=H))  # a file in mm read as µm... the other way round
    for suffix, text in ((".ply", "cannot be read as a surface mesh"), (".stl", "holds no triangles")):
        garbage = tmp_path / f"scan{suffix}"
        garbage.write_bytes(b"\x00\x13 not a mesh at all" * 7)
        with pytest.raises(GeometryError, match=rf"geometry.outer = '.*scan\{suffix}': {text}"):
            scene({"outer": str(garbage), "inner": files["inner"], "h": H})
    with pytest.raises(GeometryError, match=r"geometry.inner = '.*nowhere.ply': no such file"):
        scene({"outer": files["outer"], "inner": str(tmp_path / "nowhere.ply"), "h": H})


def test_parameters_are_checked_before_the_files(tmp_path, meshing_guard):
    files = sphere_files(tmp_path, 2)
    for geometry, text in ((dict(files, surface=files["outer"], h=H), "either both surfaces"),
                           ({"outer": files["outer"], "h": H}, "geometry.inner is missing"),
                           ({}, "needs files"),
                           ({"surface": files["outer"]}, "needs geometry.h"),
                           (dict(files, pole_cut=0.2), "geometry.pole_cut = 0.2"),
                           (dict(files, scale=-1.0), "geometry.scale = -1.0")):
        with pytest.raises(GeometryError, match=text):
            scene(geometry)


def test_an_offset_that_folds_is_refused(tmp_path, meshing_guard):
    """An inward offset by more than the radius of curvature turns triangles over."""
    outer = write(tmp_path / "outer.stl", sphere(20.0, 2))
    with pytest.raises(GeometryError, match=r"the inward offset by h = 30 µm folds over"):
        scene({"surface": outer, "h": 30.0})


# ---- the sample scene ---------------------------------------------------------------------------


def test_the_segmented_sample_runs_v3_frames_and_middle_surface():
    """geometries/segmented_bean.toml's shell (the load path is the slow test below), the numbers
    README quotes: the capacitance 0.19 % below the CSG bean's at the same order (the segmentation
    moved the surfaces by its noise, 0.5 µm, and its smoothing; meshes are deterministic, so to 1 % of
    that difference), the curved faces within 0.5 µm of the triangles, the middle surface within h/5
    of the nominal one (as far from either surface)."""
    from workbench import run_scene
    from workbench.scene import load_scene
    s = load_scene(ROOT / "geometries" / "segmented_bean.toml",
                   ['needs=["thickness_potential", "frames", "middle_surface"]'])
    summary = run_scene(s, progress=False).summary()
    bean = run_scene(scene_from_dict({"kind": "bean", "order": 2, "needs": ["thickness_potential"],
                                      "mesh": {"min_layers": 1}}), progress=False).summary()
    assert summary["capacitance"] / bean["capacitance"] - 1 == pytest.approx(-0.00187, rel=0.01)
    assert summary["mid_surface"]["max_drift_over_h"] < 0.2
    assert summary["mesh"]["surface_deviation"]["max_distance_um"] < 0.5
    assert summary["mesh"]["quality"]["inverted_elements"] == 0


@pytest.mark.slow
def test_the_segmented_sample_runs_every_stage_it_lists(tmp_path):
    from workbench.cli import main
    assert main(["run", str(ROOT / "geometries" / "segmented_bean.toml"), "--out", str(tmp_path)]) == 0
    import json
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] and summary["min_det_F"] > 0
    assert summary["max_volume_rel_error"] < 1e-8


# ---- a labelled volume mesh ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def labelled_sphere():
    """Netgen's straight mesh of the CSG sphere shell as arrays: points, tets, boundary triangles and
    their face names (the CSG run of the same shell is the reference)."""
    from workbench.meshing import mesh_scene
    csg = scene_from_dict({"kind": "sphere", "order": 1, "geometry": {"R": R, "h": H}, "mesh": {"min_layers": 1}})
    ngm = mesh_scene(csg).mesh.ngmesh
    surface = ngm.Elements2D().NumPy()
    names = np.array([ngm.FaceDescriptor(int(i)).bcname for i in surface["index"]])
    return (csg, ngm.Coordinates().copy(), ngm.Elements3D().NumPy()["nodes"][:, :4].astype(np.int64) - 1,
            surface["nodes"][:, :3].astype(np.int64) - 1, names)


def _write_volume(path: Path, points, tets, triangles, markers, key="gmsh:physical"):
    import meshio
    data = {key: [np.zeros(len(tets), dtype=np.int32), markers.astype(np.int32)]}
    if key == "gmsh:physical":
        data["gmsh:geometrical"] = data[key]
    mesh = meshio.Mesh(points, [("tetra", tets), ("triangle", triangles)], cell_data=data)
    if path.suffix == ".msh":
        meshio.write(str(path), mesh, file_format="gmsh22", binary=False)
    else:
        meshio.write(str(path), mesh)
    return str(path)


@pytest.mark.parametrize("suffix, key", [(".msh", "gmsh:physical"), (".vtu", "marker")])
def test_a_labelled_volume_mesh_is_used_as_it_is(suffix, key, tmp_path, labelled_sphere):
    """The CSG sphere shell's straight mesh, written with markers outer = 7, inner = 3 and read back:
    the same elements, the same faces, the same capacitance as the CSG run on that mesh (to round-off:
    nothing is remeshed), and a measured h (0) equal to the thickness to the chord sag."""
    from workbench import run_scene
    csg, points, tets, triangles, names = labelled_sphere
    markers = np.where(names == "outer", 7, 3)
    path = _write_volume(tmp_path / f"shell{suffix}", points, tets, triangles, markers, key)
    imported = run_scene(scene({"volume": path, "faces": {"outer": 7, "inner": 3}, "h": H}, order=1), progress=False)
    reference = run_scene(csg, progress=False)
    assert imported.mesh.mesh.ne == reference.mesh.mesh.ne
    assert set(imported.mesh.mesh.GetBoundaries()) == {"outer", "inner"}
    assert imported.summary()["capacitance"] == pytest.approx(reference.summary()["capacitance"], rel=1e-12)
    measured = scene({"volume": path, "faces": {"outer": 7, "inner": 3}}).geometry
    # the inner vertices (on the inner sphere) against the outer chords: h less the chord sag
    # e^2 / (8 Re), which on this coarse mesh (edges up to ~20 µm) is up to ~1 µm
    outer = triangles[names == "outer"]
    edges = np.linalg.norm(points[outer] - points[np.roll(outer, 1, axis=1)], axis=2)
    sag = edges.max() ** 2 / (8 * (R + H / 2))
    assert H - sag <= measured.h <= H


def test_bad_volume_meshes_are_named(tmp_path, labelled_sphere, meshing_guard):
    _, points, tets, triangles, names = labelled_sphere
    markers = np.where(names == "outer", 7, 3)
    good = _write_volume(tmp_path / "shell.msh", points, tets, triangles, markers)
    with pytest.raises(GeometryError, match=r"faces maps inner = 4, but its triangles carry the markers \{3: \d+, 7: \d+\}"):
        scene({"volume": good, "faces": {"outer": 7, "inner": 4}, "h": H})
    with pytest.raises(GeometryError, match="needs the marker of the 'inner' face"):
        scene({"volume": good, "faces": {"outer": 7}, "h": H})
    holey = _write_volume(tmp_path / "holey.msh", points, tets, triangles[5:], markers[5:])
    with pytest.raises(GeometryError, match=r"holey.msh': 5 boundary triangles carry no marker"):
        scene({"volume": holey, "faces": {"outer": 7, "inner": 3}, "h": H})
    surface_only = write(tmp_path / "outer.stl", sphere(R, 2))
    with pytest.raises(GeometryError, match="outer.stl': holds no tetrahedra"):
        scene({"volume": surface_only, "faces": {"outer": 7, "inner": 3}, "h": H})
    turned = tets.copy()
    turned[::2] = turned[::2][:, [1, 0, 2, 3]]
    fixed = _write_volume(tmp_path / "turned.msh", points, turned, triangles, markers)
    s = scene({"volume": fixed, "faces": {"outer": 7, "inner": 3}, "h": H})
    assert any("negatively oriented and were turned" in note for note in s.geometry.prepared().notes)
    with pytest.raises(GeometryError, match="give one of the three"):
        scene({"volume": good, "outer": good, "faces": {"outer": 7, "inner": 3}, "h": H})


def test_layers_come_from_finer_meshes_not_refinement(tmp_path):
    """Netgen's STL geometry cannot be refined (the new boundary points land wrongly: a sphere
    shell's volume 5x after one Refine), so mesh.min_layers = 2 generates finer meshes (maxh / 1.5^k)
    until two layers span the thickness; studies that refine are refused before meshing."""
    from workbench.errors import SceneError
    from workbench.meshing import mesh_scene
    files = sphere_files(tmp_path, 2)
    s = scene_from_dict({"kind": "surfaces", "order": 1, "geometry": dict(files, h=H), "mesh": {"min_layers": 2}})
    meshed = mesh_scene(s)
    assert meshed.layers["median"] >= 2 and meshed.refinements == 0
    assert meshed.generation["maxh_um"] < H  # finer than the one-layer mesh (maxh capped at h)
    from ngsolve import CF, Integrate
    volume = Integrate(CF(1), meshed.mesh)
    polyhedra = sphere(R + H / 2, 2).volume - sphere(R - H / 2, 2).volume
    assert volume == pytest.approx(polyhedra, rel=0.02)  # straight elements on the given polyhedra
    with pytest.raises(SceneError, match="study.kind = 'adaptive' refines the mesh"):
        scene_from_dict({"kind": "surfaces", "geometry": dict(files, h=H), "study": {"kind": "adaptive"}})
