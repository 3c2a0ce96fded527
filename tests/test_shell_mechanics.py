"""The shell stage (docs/theory.md §6): the Scordelis-Lo roof against its published deflection, the
convergence in the order, the electric geometry against the exact one, the 3D solid reference, and
bad supports refused before any meshing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench import scene_from_dict
from workbench.errors import MechanicsError, SceneError
from workbench.pipeline import StageCache, run_scene
from workbench.scene import load_scene

ROOF = {"kind": "cylinder_panel", "needs": ["shell_mechanics"],
        "geometry": {"R": 25.0, "L": 50.0, "h": 0.25, "half_angle": 40.0},
        "shell": {"geometry": "exact", "E": 4.32e8, "nu": 0.0, "load_per": "area", "weight": 90.0,
                  "direction": [0.0, -1.0, 0.0], "elements": [8, 8], "order": 4,
                  "supports": {"z-": "diaphragm", "z+": "diaphragm"},
                  "points": {"free_edge_midpoint_deflection": [1.0, 0.0]}}}
REFERENCE = 0.3024  # MacNeal & Harder (1985)


def roof(**shell):
    data = {**ROOF, "shell": {**ROOF["shell"], **shell}}
    return run_scene(scene_from_dict(data), StageCache(), progress=False)


def deflection(res) -> float:
    return res.summary()["shell"]["free_edge_midpoint_deflection"]


def test_scordelis_lo_scene_matches_the_published_deflection():
    res = run_scene(load_scene("geometries/scordelis_lo.toml"), StageCache(), progress=False)
    w = deflection(res)
    # the Reissner-Mindlin roof converges to 0.3015 (n = 16, p = 6: benchmarks/results/shell.json),
    # 0.3 % under the reference; 8 x 8 at p = 4 is 1e-3 from that: 0.6 % leaves a factor 1.5
    assert abs(w / REFERENCE - 1) < 6e-3, w
    # the free edge moves down, the crown up (the roof's classic deformed shape)
    assert w > 0
    assert res.outputs["shell_mechanics"].displacement(np.array([[0.0, 0.0]]))[0, 1] > 0


@pytest.mark.slow  # 22 s on CI (its p = 6 reference); the default suite keeps the roof scene's published
# deflection and the plate's closed-form rates at p = 2, 3, 4
def test_scordelis_lo_converges_with_the_order():
    reference = deflection(roof(elements=[8, 8], order=6))
    errors = [abs(deflection(roof(elements=[4, 4], order=p)) / reference - 1) for p in (2, 3, 4)]
    # measured 0.74, 1.4e-2, 9.6e-5: each order gains well over a factor 10 on this coarse mesh;
    # one-sided, a factor 5 per order
    assert errors[1] < errors[0] / 5 and errors[2] < errors[1] / 5, errors


@pytest.mark.slow  # 42 s on CI (two runs of the patch scene): a check of a constant, not of a path
def test_drilling_spring_does_not_move_the_shell(monkeypatch):
    import workbench.shell_mechanics as sm
    patch = load_scene("geometries/shell_weight.toml", overrides=['needs=["shell_mechanics"]', 'shell.geometry="exact"'])

    def deflections():
        patch_w = run_scene(patch, StageCache(), progress=False).summary()["shell"]["max_deflection"]
        return patch_w, deflection(roof(elements=[8, 8], order=4))

    before = deflections()
    monkeypatch.setattr(sm, "DRILLING_SPRING", sm.DRILLING_SPRING / 100)
    after = deflections()
    # the thick patch: measured 5e-7 (the spring's bias, ~ its size); the thin roof: 6.3e-5, round-off
    # of its stiffness (condition ~1e10), 1/16 of its 1e-3 discretization error at 8 x 8, p = 4
    assert abs(after[0] / before[0] - 1) < 1e-5
    assert abs(after[1] / before[1] - 1) < 2e-4


def test_a_shell_free_to_move_under_its_load_is_refused():
    with pytest.raises(MechanicsError, match="free to move"):
        roof(elements=[4, 4], order=2, supports={})


def test_electric_geometry_of_the_panel_matches_the_exact_one():
    # a thicker panel (h = 2.5) keeps its 3D mesh small; its potentials are exact in closed form, so
    # the electric middle surface, basis and curvature (Eqs. 20, 31) differ from the exact ones only by
    # the finite-element error of V1, V2, V3
    from workbench.shell_mechanics import parameter_mesh, surface_geometry_electric, surface_geometry_exact
    data = {**ROOF, "order": 4, "needs": ["face_potentials", "thickness_potential"],
            "geometry": {**ROOF["geometry"], "h": 2.5}, "mesh": {"min_layers": 1}}
    scene = scene_from_dict(data)
    res = run_scene(scene, StageCache(), progress=False)
    xi = np.random.default_rng(1).uniform(-0.95, 0.95, size=(50, 2))
    exact = surface_geometry_exact(scene.geometry.parametric_surface(), xi)
    pots = res.potentials
    electric = surface_geometry_electric(res.mesh.mesh, (pots["V1"], pots["V2"], pots["thickness"]), xi,
                                         exact["X"] + 0.3)
    R = scene.geometry.R
    # V3 = 0 lies on r0 = sqrt(Ri Re), 2e-3 h inside R: compare with that radius
    r0 = math.sqrt((R - 1.25) * (R + 1.25))
    assert np.abs(np.linalg.norm(electric["X"][:, :2], axis=1) - r0).max() < 1e-5 * R
    assert np.abs(electric["n"] - exact["n"]).max() < 1e-4   # measured 5.6e-5: the FE error of grad V3 at p = 4
    scale = r0 / R   # the tangents of the r0 cylinder
    assert np.abs(electric["a1"] - scale * exact["a1"]).max() < 1e-4 * np.abs(exact["a1"]).max()
    # d n0 / d xi from the Hessian of V3, one order less accurate than grad V3: measured 1.4e-3
    assert np.abs(electric["n1"] - exact["n1"]).max() < 3e-3
    assert parameter_mesh((2, 3), ("a", "b", "c", "d")).ne == 6


@pytest.mark.slow  # 30 s; the plate against the 3D solid keeps shell-vs-solid in the default suite
def test_shell_weight_scene_against_the_3d_solid():
    res = run_scene(load_scene("geometries/shell_weight.toml"), StageCache(), progress=False)
    s = res.summary()["shell"]
    c = s["shell_vs_solid"]
    assert c["points_outside_mesh"] == 0
    # measured rel_l2 1.4e-2 and 7.5e-3 at the solid's largest deflection for t/R = 0.2 (a thick
    # shell: the Mindlin kinematics and plane stress are the model error); a factor 2 of slack
    assert c["rel_l2"] < 3e-2 and c["rel_difference_at_max"] < 1.5e-2, c
    # the weight pulls the free edges inward (along -x): a positive deflection, largest there
    assert s["max_deflection"] > 0 and abs(abs(s["max_deflection_at"][0]) - 1) < 0.01
    assert s["free_edge_midpoint_deflection"] > s["centre_deflection"] > 0


@pytest.mark.parametrize("shell, message", [
    ({"supports": {"top": "clamped"}}, "face 'top' is not a lateral face"),
    ({"supports": {"z-": "glued"}}, "each face takes one of"),
    ({"order": 7}, "shell.order = 7"),
    ({"elements": [0, 4]}, "shell.elements"),
    ({"direction": [0, 0, 0]}, "shell.direction"),
    ({"nu": 0.5}, "shell.nu = 0.5"),
    ({"geometry": "analytic"}, "shell.geometry = 'analytic'"),
    ({"points": {"p": [2.0, 0.0]}}, "shell.points.p"),
])
def test_bad_shell_input_is_refused_before_meshing(shell, message):
    with pytest.raises(SceneError, match=message):
        scene_from_dict({**ROOF, "shell": {**ROOF["shell"], **shell}})


def test_symmetry_needs_a_coordinate_plane_and_the_solid_no_simple_support():
    patch = {"kind": "patch", "needs": ["shell_mechanics"], "shell": {"supports": {"theta+": "symmetry"}}}
    with pytest.raises(SceneError, match="needs a face in a coordinate plane"):
        scene_from_dict(patch)
    patch = {"kind": "patch", "needs": ["solid_reference"], "shell": {"supports": {"z-": "simply_supported"}}}
    with pytest.raises(SceneError, match="no 3D-solid counterpart"):
        scene_from_dict(patch)


def test_run_writes_the_deformed_shell(tmp_path):
    """`workbench run` writes the middle surface with u0 (VTU) and the deformed picture (the scene's
    viz.png); the file's displacement is the solution's."""
    import json

    pv = pytest.importorskip("pyvista")
    from workbench.cli import main

    assert main(["run", "geometries/scordelis_lo.toml", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())["shell"]
    grid = pv.read(tmp_path / "scordelis_lo_shell.vtu")
    # 8 x 8 quadrilaterals, a 4 x 4 lattice in each: 33^2 points, 2 triangles per lattice cell
    assert grid.n_points == 33 ** 2 and grid.n_cells == 2 * 32 ** 2
    u = np.asarray(grid.point_data["u0"])
    # the lattice holds the free edges' midpoints (V1 = +-1, V2 = 0), where the deflection is read
    mid = np.argmin(np.linalg.norm(np.asarray(grid.points) - np.array([25 * math.sin(math.radians(40)),
                                                                         25 * math.cos(math.radians(40)), 0]),
                                   axis=1))
    assert -u[mid, 1] == pytest.approx(summary["free_edge_midpoint_deflection"], rel=1e-6)
    # the lattice's largest |u0| and the quadrature points' largest agree to the lattice's spacing
    assert np.linalg.norm(u, axis=1).max() == pytest.approx(summary["max_displacement"], rel=1e-2)
    png = tmp_path / "scordelis_lo_shell.png"
    assert png.stat().st_size > 20_000   # a drawn surface, not an empty frame (measured 87 kB)


def test_nice_scale_is_the_1_2_5_number_below():
    from workbench.viz import nice_scale
    assert [nice_scale(v) for v in (7.3, 10.0, 0.034, 1.9)] == [5.0, 10.0, 0.02, 1.0]


PLATE = {"kind": "slab", "needs": ["shell_mechanics"], "geometry": {"Lx": 100.0, "Ly": 100.0, "h": 10.0},
         "shell": {"geometry": "exact", "E": 1e4, "nu": 0.3, "load_per": "area", "weight": 1.0,
                   "direction": [0, 0, -1], "supports": {f: "diaphragm" for f in ("x-", "x+", "y-", "y+")}}}


def _rigid_energies(data, X, order, n=4):
    """Rayleigh quotient U.AU / U.U and |AU| / |U| of the six rigid motions (u0 = c + w ^ X,
    theta = w, interpolated) and of a bending field, on the unsupported shell."""
    from ngsolve import CF, Cross, GridFunction, InnerProduct, TaskManager, x, y

    from workbench.shell_mechanics import shell_forms
    scene = scene_from_dict({**data, "shell": {**data["shell"], "supports": {}}})
    forms = shell_forms(scene.geometry, scene.shell, "exact", (n, n), order)
    with TaskManager():
        forms.a.Assemble()
    modes = {}
    for k, name in enumerate("xyz"):
        e = CF(tuple(float(k == j) for j in range(3)))
        modes["t" + name] = (e, CF((0, 0, 0)))
        modes["r" + name] = (Cross(e, X), e)
    modes["bending"] = (CF((0, 0, (1 - x * x) * (1 - y * y))), CF((0, 0, 0)))
    out = {}
    for name, (u, theta) in modes.items():
        g = GridFunction(forms.fes)
        for c in range(3):
            g.components[c].Set(u[c])
            g.components[3 + c].Set(theta[c])
        Au = g.vec.CreateVector()
        Au.data = forms.a.mat * g.vec
        out[name] = (InnerProduct(Au, g.vec) / InnerProduct(g.vec, g.vec), Au.Norm() / g.vec.Norm())
    return out


def test_rigid_motions_give_no_strain_and_no_reaction():
    from ngsolve import CF, cos, sin, x, y
    # the plate: every rigid motion is linear in (V1, V2), so the space holds it exactly
    plate = _rigid_energies(PLATE, CF((50 * x, 50 * y, 0)), order=4)
    bend_energy, bend_force = plate.pop("bending")
    for name, (energy, force) in plate.items():
        # measured <= 1.2e-15 and 2e-12 of the bending field's: round-off
        assert abs(energy) < 1e-12 * bend_energy and force < 1e-9 * bend_force, name
    # the curved panel: translations are exact; the rotations' w ^ X (trigonometric in V1) is
    # interpolated, so their energy falls with the order (measured 2.1e-2 at p = 2, 1.4e-8 at p = 4)
    phi0 = math.radians(40.0)
    panel = {"kind": "cylinder_panel", "needs": ["shell_mechanics"],
             "geometry": {"R": 25.0, "L": 20.0, "h": 2.0, "half_angle": 40.0},
             "shell": {"geometry": "exact", "E": 1e4, "nu": 0.3}}
    X = CF((25 * sin(phi0 * x), 25 * cos(phi0 * x), 10 * y))
    low, high = _rigid_energies(panel, X, order=2), _rigid_energies(panel, X, order=4)
    for name in ("tx", "ty", "tz"):
        assert abs(high[name][0]) < 1e-12 * high["bending"][0], name
    for name in ("rx", "ry", "rz"):
        assert high[name][0] < 1e-4 * low[name][0] and high[name][0] < 1e-10 * high["bending"][0], name


def _plate_error(h, order, n, points):
    data = {**PLATE, "geometry": {**PLATE["geometry"], "h": h},
            "shell": {**PLATE["shell"], "elements": [n, n], "order": order}}
    scene = scene_from_dict(data)
    solution = run_scene(scene, StageCache(), progress=False).outputs["shell_mechanics"]
    w = solution.displacement(points) @ scene.shell.unit_direction
    exact = scene.geometry.exact_plate_deflection(1e4, 0.3, 1.0, points * 50.0, t=h)
    return math.sqrt(np.mean((w - exact) ** 2) / np.mean(exact ** 2))


@pytest.mark.parametrize("order", [2, 3, 4])
def test_plate_converges_to_the_closed_form_at_the_expected_rate(order):
    """The hard simply supported square plate under a uniform load (t/L = 0.1: shear matters), against
    Navier's series with the Kirchhoff-Mindlin relation; the RMS deflection error at 400 random
    points should fall like h^(p+1). Measured rates 8 -> 16: 3.43, 4.14, 4.61; the slack grows with
    the order (Firedrake's convention), p + 1 - p/4."""
    points = np.random.default_rng(0).uniform(-1, 1, (400, 2))
    coarse, fine = _plate_error(10.0, order, 4, points), _plate_error(10.0, order, 8, points)
    assert math.log2(coarse / fine) > order + 1 - order / 4, (coarse, fine)
    # and the error itself (measured 7.1e-4, 2.1e-5, 8.8e-7 at 8 x 8)
    assert fine < {2: 1.5e-3, 3: 5e-5, 4: 2e-6}[order]


@pytest.mark.slow  # 27 s on CI (two 3D solids); notebook 07 and the scene's shell-vs-solid bound stay
def test_plate_shell_approaches_the_3d_solid_as_it_thins():
    """The hard simply supported plate (t/L = 0.1, 0.05) against the 3D solid of the same body:
    the Reissner-Mindlin model error of the deflection falls like (t/L)^2 in the interior. Measured
    rel. L2 5.4e-4, 1.6e-4 (a rate of 1.73; 1.83 with quartic solids: the solid is resolved to ~4 %
    of the difference); one-sided, a rate above 1.5."""
    differences = []
    for h, maxh in ((10.0, 12.5), (5.0, 8.0)):
        data = {"kind": "slab", "order": 2, "needs": ["solid_reference"], "geometry": {"Lx": 100.0, "Ly": 100.0, "h": h},
                "mesh": {"maxh": maxh, "min_layers": 1},
                "shell": {**PLATE["shell"], "elements": [8, 8], "order": 4, "solid_order": 3}}
        res = run_scene(scene_from_dict(data), StageCache(), progress=False)
        differences.append(res.summary()["shell"]["shell_vs_solid"]["rel_l2"])
    assert differences[1] < 3e-4 and math.log2(differences[0] / differences[1]) > 1.5, differences


def test_line_load_on_a_cantilever_plate_is_the_timoshenko_beam():
    """A plate clamped on x- with a line load along its free edge x+ and nu = 0 bends cylindrically:
    the tip deflection is Timoshenko's P L^3 / (3 E I) + P L / (k G A), cubic in x, so p >= 3
    reproduces it (measured 1.6e-12 at 4 x 1, p = 3; 3.0e-3 at 8 x 2, p = 2), the same across the width."""
    L, b, h, E, q = 100.0, 20.0, 2.0, 1e4, 0.01
    data = {"kind": "slab", "needs": ["shell_mechanics"], "geometry": {"Lx": L, "Ly": b, "h": h},
            "shell": {"geometry": "exact", "E": E, "nu": 0.0, "weight": 0.0, "direction": [0, 0, -1],
                      "elements": [4, 1], "order": 3, "supports": {"x-": "clamped"},
                      "line_loads": {"x+": [0.0, 0.0, -q]}, "points": {"tip": [1.0, 0.0]}}}
    res = run_scene(scene_from_dict(data), StageCache(), progress=False)
    P, inertia, area, G = q * b, b * h ** 3 / 12, b * h, E / 2
    exact = P * L ** 3 / (3 * E * inertia) + P * L / (5 / 6 * G * area)
    tip = -res.outputs["shell_mechanics"].displacement(np.array([[1.0, -1.0], [1.0, 0.0], [1.0, 1.0]]))[:, 2]
    assert np.abs(tip / exact - 1).max() < 1e-9   # round-off of the clamped plate's stiffness
    assert res.summary()["shell"]["tip"] == pytest.approx(exact, rel=1e-9)


def test_point_loads_are_reciprocal():
    """Maxwell-Betti on the curved roof: the displacement at B along F_B under F_A equals the
    displacement at A along F_A under F_B (the point force is the work of F on u0(xi) through the same
    shape functions that evaluate u0 there: the discrete system is symmetric)."""
    a, b = (0.3, -0.2), (-0.5, 0.6)
    # no z-component: the diaphragms leave the roof free to slide along z (such a load is refused)
    fa, fb = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.3, 0.0])

    def response(at, force, probe):
        res = roof(elements=[4, 4], order=4, weight=0.0, point_loads={"F": [*at, *force]})
        return res.outputs["shell_mechanics"].displacement(np.array([probe]))[0]

    ab = response(a, fa, b) @ fb
    ba = response(b, fb, a) @ fa
    assert abs(ab) > 0 and ab == pytest.approx(ba, rel=1e-8)


@pytest.mark.parametrize("shell, needs, message", [
    ({"point_loads": {"P": [1.5, 0.0, 0.0, 0.0, -1.0]}}, ["shell_mechanics"], "shell.point_loads.P"),
    ({"line_loads": {"top": [0.0, 0.0, -1.0]}}, ["shell_mechanics"], "shell.line_loads: face 'top'"),
    ({"line_loads": {"theta+": [0.0, -1.0]}}, ["shell_mechanics"], "shell.line_loads.theta\\+"),
    ({"point_loads": {"P": [0.0, 0.0, 0.0, 0.0, -1.0]}}, ["solid_reference"], "no finite 3D-solid solution"),
])
def test_bad_concentrated_loads_are_refused_before_meshing(shell, needs, message):
    with pytest.raises(SceneError, match=message):
        scene_from_dict({**ROOF, "needs": needs, "shell": {**ROOF["shell"], **shell}})
