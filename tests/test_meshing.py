"""Meshing: layers, curving, and curved elements that do not fold (issue 12).

A coarse mesh of a curved shell can hold tetrahedra whose curved face bulges through the element:
its map folds (det J < 0) and the geometry error stops falling with the order, before and after a
refinement. The mesher regenerates such a base mesh with a larger curvature safety; these tests
hold it to the curving rate."""
import math
from pathlib import Path

import pytest

from conftest import rate
from workbench import scene_from_dict
from workbench.meshing import (boundary_vertices, curved_quality, generate_mesh, mesh_scene, shape_quality,
                               uniform_refine)

ROOT = Path(__file__).resolve().parents[1]
SPHERE75 = {"kind": "sphere", "geometry": {"R": 75.0, "h": 15.0}, "mesh": {"min_layers": 1}}


def volume_errors(data, orders):
    """{order: (unrefined, refined once)} relative volume errors of the scene's (regenerated) base
    mesh, curved at each order."""
    from ngsolve import CF, Integrate
    scene = scene_from_dict(dict(data, order=max(orders)))
    base = mesh_scene(scene)  # the checked, possibly regenerated, base mesh at the highest order
    cs = base.generation["curvature_safety"]
    mesh, _ = generate_mesh(scene, cs)
    exact = scene.geometry.exact_volume()
    out = {}
    for order in orders:
        mesh.Curve(order)
        out[order] = [abs(Integrate(CF(1), mesh, order=2 * order + 2) / exact - 1)]
    refined = uniform_refine(mesh)
    for order in orders:
        refined.Curve(order)
        assert curved_quality(refined, order)["inverted_elements"] == 0
        out[order].append(abs(Integrate(CF(1), refined, order=2 * order + 2) / exact - 1))
    return out


def test_folded_elements_are_found_and_regenerated_away():
    """The 324-tet default sphere mesh folds one element at order 4 (measured); kept, it stalls
    at 1.8e-6; regenerated (curvature safety 2 -> 3, 762 tets) it reaches 8e-7 and nothing folds."""
    from ngsolve import CF, Integrate
    kept = mesh_scene(scene_from_dict(dict(SPHERE75, order=4, mesh={"min_layers": 1, "curving": "keep"})))
    assert kept.quality["inverted_elements"] >= 1 and kept.quality["min_jacobian_ratio"] < 0
    assert kept.generation == {"curvature_safety": 2.0, "regenerations": 0}
    fixed = mesh_scene(scene_from_dict(dict(SPHERE75, order=4)))
    assert fixed.quality["inverted_elements"] == 0 and fixed.quality["min_jacobian_ratio"] > 0.1
    assert fixed.generation["regenerations"] >= 1 and fixed.generation["curvature_safety"] > 2.0
    exact = 4 / 3 * math.pi * (82.5 ** 3 - 67.5 ** 3)
    errors = [abs(Integrate(CF(1), m.mesh, order=10) / exact - 1) for m in (kept, fixed)]
    assert errors[1] < errors[0]


@pytest.mark.parametrize("kind, data, target", [
    ("sphere", SPHERE75, 1e-11),
    # the ellipsoid (the library's curvature safety 2): 41 s on CI, under -m slow; the sphere and the
    # bean keep the rate in the default suite
    pytest.param("ellipsoid", {"kind": "ellipsoid", "mesh": {"min_layers": 1}}, 1e-11, marks=pytest.mark.slow),
    ("bean", {"kind": "bean", "mesh": {"min_layers": 1}}, None),
])
def test_refined_curved_volume_falls_at_the_curving_rate(kind, data, target):
    """Refining never makes the curved geometry worse: at every order 2..6 the refined volume error
    is below the unrefined one by the curving rate 2^(p+1) (one-sided, slack 0.5; measured rates
    3.9-7.9 on the sphere, e.g. 2.4e-9 -> 9.8e-12 at p = 6)."""
    orders = (2, 3, 4, 5, 6) if kind != "bean" else (2, 3, 4)
    errors = volume_errors(data, orders)
    for order, (coarse, fine) in errors.items():
        assert fine < coarse, (order, coarse, fine)
        assert rate(coarse, fine) >= order + 1 - 0.5, (order, coarse, fine)
    if target is not None:
        assert errors[6][1] <= target


@pytest.mark.slow  # 18 s: the default suite is near its 10 min; the curving-rate tests stay in it
def test_sphere_normal_angle_falls_with_the_order_on_a_refined_mesh():
    """n0 = grad V3 / |grad V3| against e_r on the V3 = 0 surface of the two-layer sphere (refined
    once): the largest angle falls with p (measured 6.8 / 10.3 / 9.8 deg at p = 4 / 3 / 6 on the
    folded mesh this replaces)."""
    from workbench.pipeline import StageCache, run_scene
    angles = []
    for order in (2, 3, 4, 5):
        scene = scene_from_dict(dict(SPHERE75, order=order, needs=["middle_surface"], mesh={"min_layers": 2}))
        res = run_scene(scene, StageCache())
        assert res.mesh.refinements == 1 and res.mesh.quality["inverted_elements"] == 0
        angles.append(res.middle_surface.normal_angle_deg["max"])
    assert all(b < a for a, b in zip(angles, angles[1:])), angles
    assert angles[-1] < 0.05


@pytest.mark.slow
def test_table1_capacitance_refined_once_at_order_5():
    """The Table 1 shell refined once at p = 5 against the thickness benchmark's reference
    (benchmarks/results/thickness.json): below 5e-9 (it stalled at 7.7e-8 on folded elements)."""
    import json
    from pathlib import Path
    from workbench.pipeline import StageCache, run_scene
    ref = json.loads((Path(__file__).resolve().parents[1] / "benchmarks/results/thickness.json").read_text())
    c_ref = ref["reference"]["capacitance"]
    scene = scene_from_dict({"kind": "ellipsoid", "order": 5, "needs": ["thickness_potential"],
                             "mesh": {"curvature_safety": 1.0, "min_layers": 1, "refinements": 1}})
    res = run_scene(scene, StageCache())
    assert res.mesh.quality["inverted_elements"] == 0
    assert abs(res.thickness_potential.capacitance / c_ref - 1) < 5e-9


def test_layers_through_the_thickness():
    scene = scene_from_dict(dict(SPHERE75, order=2, mesh={"min_layers": 2}))
    res = mesh_scene(scene)
    assert res.refinements == 1 and res.layers["median"] >= 2
    one = mesh_scene(scene_from_dict(dict(SPHERE75, order=2)))
    assert one.refinements == 0 and one.layers["median"] == 1
    assert res.ne == 8 * one.ne  # the same base mesh (order 2 folds nothing), each tet into 8


def test_a_shell_netgen_gives_up_on_is_meshed_finer_and_netgen_says_nothing(capfd):
    """The Table 1 ellipsoid at h = 5 µm (notebook 01's thinnest slider value): Netgen's surface
    mesher fails at curvature safety 1.5 (measured) and prints ' ERROR: Problem in Surface mesh
    generation' on the process's stdout; the mesher retries at 1.5 x 1.5 = 2.25, which meshes, and
    the console line stays out of the terminal."""
    scene = scene_from_dict({"kind": "ellipsoid", "order": 2, "geometry": {"h": 5.0},
                             "mesh": {"min_layers": 1, "curvature_safety": 1.5}})  # (ellipsoid.toml's)
    result = mesh_scene(scene)
    assert result.generation["netgen_failed_at_curvature_safety"] == [1.5]
    assert result.generation["curvature_safety"] == pytest.approx(2.25)
    assert result.quality["inverted_elements"] == 0
    out, err = capfd.readouterr()
    assert "ERROR" not in out and "ERROR" not in err


def test_netgen_failing_at_every_curvature_safety_names_them_and_quotes_netgen(monkeypatch):
    import os

    from workbench import meshing
    from workbench.errors import MeshingError, NetgenFailure

    def failing(shell, params, restrictions):
        os.write(1, b" ERROR: Problem in Surface mesh generation\n")  # as Netgen's C++ code does
        raise RuntimeError("meshing failed")

    monkeypatch.setattr(meshing, "_netgen", failing)
    scene = scene_from_dict({"kind": "sphere", "geometry": {"R": 75.0, "h": 15.0}, "mesh": {"curvature_safety": 1.5}})
    with pytest.raises(NetgenFailure) as info:
        mesh_scene(scene)
    message = str(info.value)
    assert isinstance(info.value, MeshingError)  # callers catching the general class still do
    # the default 1.5, then x 1.5 at each of the MAX_REGENERATIONS retries
    tried = [1.5 * meshing.CURVATURE_SAFETY_STEP ** k for k in range(meshing.MAX_REGENERATIONS + 1)]
    assert "tried mesh.curvature_safety = " + ", ".join(f"{c:.4g}" for c in tried) in message
    assert "Netgen printed: ERROR: Problem in Surface mesh generation" in message
    assert info.value.curvature_safety == pytest.approx(tried[-1])


def test_local_sizes_at_folded_elements_remove_the_folds_at_a_fraction_of_the_elements():
    """The Table 1 ellipsoid at h = 12.5 µm, order 3: two curved elements fold on the curvature
    safety 1.5 mesh (4 863 tets, measured). ``regenerate`` meshes it again at 2.25 (11 202 tets);
    ``local`` asks for a third of the size at the folded elements only and ends fold-free with a few
    more elements than the base mesh."""
    data = {"kind": "ellipsoid", "order": 3, "geometry": {"h": 12.5},
            "mesh": {"min_layers": 1, "curvature_safety": 1.5, "curving": "local"}}
    base, _ = generate_mesh(scene_from_dict(data))
    base.Curve(3)
    assert curved_quality(base, 3)["inverted_elements"] > 0
    result = mesh_scene(scene_from_dict(data))
    assert result.quality["inverted_elements"] == 0
    assert result.generation["curvature_safety"] == 1.5  # no global change of the sizes
    assert result.generation["local_sizes_at_folds"] >= 2
    assert base.ne <= result.mesh.ne < 1.1 * base.ne


@pytest.mark.parametrize("data", [SPHERE75, {"kind": "bean", "mesh": {"min_layers": 1}}], ids=["sphere", "bean"])
def test_the_task_manager_gives_netgen_the_same_mesh(data, monkeypatch):
    """meshing.PARALLEL_MESHING (Netgen's optimization on NGSolve's task manager, or not) changes the
    mesher's speed only: the same points, to the last bit, and the same elements
    (benchmarks/parallel_meshing.py measures the speed both ways)."""
    import numpy as np

    from workbench import meshing
    meshes = {}
    for parallel in (True, False):
        monkeypatch.setattr(meshing, "PARALLEL_MESHING", parallel)
        mesh, _ = generate_mesh(scene_from_dict(dict(data, order=2)))
        meshes[parallel] = (np.array([p.point for p in mesh.vertices]),
                            sorted(tuple(sorted(v.nr for v in el.vertices)) for el in mesh.Elements()))
    assert np.array_equal(meshes[True][0], meshes[False][0]) and meshes[True][1] == meshes[False][1]


def test_optimize_steps_are_netgens_optimization_passes():
    """mesh.optimize_steps is Netgen's optsteps2d and optsteps3d: 3, Netgen's default, gives the mesh
    of Netgen called without them; 1 (the default scene's) and 0 the meshes of Netgen called with
    them, point for point, and other meshes than 3's (benchmarks/mesh_optimization.py measures what
    that changes in V3)."""
    import numpy as np
    from ngsolve import Mesh, TaskManager

    def arrays(mesh):
        return (np.array([p.point for p in mesh.vertices]),
                sorted(tuple(sorted(v.nr for v in el.vertices)) for el in mesh.Elements()))

    ours = {}
    for steps in (0, 1, 3):
        scene = scene_from_dict(dict(SPHERE75, order=2, mesh=dict(SPHERE75["mesh"], optimize_steps=steps)))
        ours[steps] = arrays(generate_mesh(scene)[0])
        params = scene.geometry.mesh_parameters(scene.mesh.maxh, scene.mesh.curvature_safety)
        if steps != 3:
            params.update(optsteps2d=steps, optsteps3d=steps)
        with TaskManager():
            netgen = arrays(Mesh(scene.geometry.csg().GenerateMesh(**params)))
        assert np.array_equal(ours[steps][0], netgen[0]) and ours[steps][1] == netgen[1], steps
    for steps in (0, 1):
        assert len(ours[steps][0]) != len(ours[3][0]) or not np.array_equal(ours[steps][0], ours[3][0]), steps


def surface_and_interior_points(mesh):
    """(points on the boundary faces, the others), each sorted lexicographically: comparable
    between two meshes that number the same points otherwise."""
    import numpy as np

    points = np.array([v.point for v in mesh.vertices])
    on_surface = boundary_vertices(mesh)
    interior = np.setdiff1d(np.arange(len(points)), on_surface)
    return [points[i][np.lexsort(points[i].T[::-1])] for i in (on_surface, interior)]


def test_smoothing_after_refinement_moves_only_interior_points_and_removes_the_folds():
    """mesh.smooth_refined = 1 (Netgen's face swaps and node moves after each refinement) on the
    324-tet sphere refined twice at order 3: the surfaces' points are the nested mesh's, the
    interior points move, the worst tetrahedron gets rounder. The nested mesh's flattened
    tetrahedra at the curved faces fold when curved (28, measured) and hold its volume error at
    4.5e-5 (the geometry-error floor of a refined coarse mesh); smoothed, none folds and the error
    is 1.9e-7 (6.9e-10 at order 4, measured). The V3 capacitance stays within the nested mesh's
    error of the exact one, and the same scene gives the same mesh again."""
    import numpy as np
    from ngsolve import CF, Integrate

    from workbench.pipeline import StageCache, run_scene

    def run(passes):
        data = dict(SPHERE75, order=3, needs=["thickness_potential"],
                    mesh=dict(SPHERE75["mesh"], refinements=2, curving="keep", smooth_refined=passes))
        scene = scene_from_dict(data)
        return scene, run_scene(scene, StageCache(), progress=False)

    scene, nested = run(0)
    _, smoothed = run(1)
    _, again = run(1)
    a, b = nested.mesh.mesh, smoothed.mesh.mesh
    # (the swaps after the first refinement change its edges, so the second numbers its new
    # points otherwise: compare the points, not their numbers)
    (surface_a, interior_a), (surface_b, interior_b) = surface_and_interior_points(a), surface_and_interior_points(b)
    assert np.array_equal(surface_a, surface_b)
    assert len(interior_a) == len(interior_b) and not np.array_equal(interior_a, interior_b)
    assert shape_quality(b)[0] > 1.2 * shape_quality(a)[0]
    exact_volume = scene.geometry.exact_volume()
    volume_errors = [abs(Integrate(CF(1), m, order=8) / exact_volume - 1) for m in (a, b)]
    assert nested.mesh.quality["inverted_elements"] > 10 and volume_errors[0] > 1e-5  # (28, 4.5e-5)
    assert smoothed.mesh.quality["inverted_elements"] == 0 and volume_errors[1] < 1e-6  # (1.9e-7)
    exact = scene.geometry.exact_capacitance()
    errors = [abs(r.thickness_potential.capacitance / exact - 1) for r in (nested, smoothed)]
    assert errors[1] < 2 * errors[0]  # (the same points, other interior ones: an error of the same size)
    assert np.array_equal(*(np.array([v.point for v in m.vertices]) for m in (b, again.mesh.mesh)))


def test_smoothed_refinements_keep_the_capacitance_rate_the_nested_ones_lose():
    """The V3 capacitance of the 324-tet sphere at order 2, refined 0, 1, 2 times: an energy, so its
    error falls like h^(2p) = h^4 where the curved geometry keeps up. Smoothed after each
    refinement the observed rates are 4.29 and 3.93 (measured); nested, the second refinement's
    folded curved elements make the error grow (1.20e-3, 9.13e-5, 2.34e-4). One-sided, with 0.5 of
    slack for the pre-asymptotic first step; docs/performance.md quotes the errors."""
    from workbench.pipeline import StageCache, run_scene

    def errors(passes):
        out = []
        for refinements in (0, 1, 2):
            scene = scene_from_dict(dict(SPHERE75, order=2, needs=["thickness_potential"],
                                         mesh=dict(SPHERE75["mesh"], refinements=refinements, curving="keep",
                                                   smooth_refined=passes)))
            res = run_scene(scene, StageCache(), progress=False)
            out.append(abs(res.thickness_potential.capacitance / scene.geometry.exact_capacitance() - 1))
        return out

    smoothed, nested = errors(1), errors(0)
    assert all(rate(a, b) > 4 - 0.5 for a, b in zip(smoothed, smoothed[1:])), smoothed
    assert nested[2] > nested[1] and smoothed[2] < nested[2] / 10, nested
    doc = (ROOT / "docs" / "performance.md").read_text()
    for series in (nested, smoothed):
        assert ", ".join(f"{e:.2e}" for e in series) in doc


def test_smoothing_keeps_the_points_on_edges_and_openings():
    """The half ellipsoid with its polar opening (a cut plane: surface edges, points on them),
    refined once: smoothed, the same points on every face and edge and the same curved volume
    (to 1e-12); its one folded curved element is gone (measured: 1 nested, 0 smoothed)."""
    import dataclasses

    import numpy as np
    from ngsolve import CF, Integrate

    from workbench import load_scene

    scene = load_scene(ROOT / "geometries" / "half_ellipsoid.toml")
    out = {}
    for passes in (0, 1):
        mr = mesh_scene(scene.replace(mesh=dataclasses.replace(scene.mesh, refinements=1, smooth_refined=passes,
                                                                   curving="keep")))
        out[passes] = (surface_and_interior_points(mr.mesh)[0], Integrate(CF(1), mr.mesh, order=2 * scene.order + 2),
                       mr.quality["inverted_elements"])
    assert np.array_equal(out[0][0], out[1][0])
    assert out[1][1] == pytest.approx(out[0][1], rel=1e-12)
    assert out[1][2] <= out[0][2]
