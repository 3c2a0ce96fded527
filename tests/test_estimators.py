"""ZZ estimator, Dörfler marking, adaptive refinement on curved geometry, the study runner."""
import math

import numpy as np
import pytest

from conftest import rate
from workbench import scene_from_dict
from workbench.estimators import adaptive_solve, dorfler_mark, zz_estimator
from workbench.estimators import true_h1_error
from workbench.meshing import mesh_scene
from workbench.potentials import solve_laplace

SPHERE = {"kind": "sphere", "geometry": {"R": 1.0, "h": 0.5}, "mesh": {"maxh": 0.25, "min_layers": 1}}


def sphere_solve(order, level):
    data = dict(SPHERE, order=order)
    data["mesh"] = dict(SPHERE["mesh"], refinements=level)
    scene = scene_from_dict(data)
    mr = mesh_scene(scene)
    sol = solve_laplace(mr.mesh, order, {"outer": 0.25, "inner": -0.25}, scene.solver)
    return scene, mr.mesh, sol


# p = 2 (27 s) runs with -m slow: p = 1 keeps the check in the default suite
@pytest.mark.parametrize("order", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_estimator_converges_like_the_true_error(order):
    est, err = [], []
    for level in (1, 2):
        scene, mesh, sol = sphere_solve(order, level)
        est.append(zz_estimator(sol, mesh, order)[0])
        err.append(true_h1_error(sol, scene.geometry.exact_thickness_potential(), mesh, order))
    # measured: p=1 estimate rate 0.76 vs true 0.88; p=2 1.79 vs 1.79
    assert abs(rate(*est) - rate(*err)) < 0.3
    for e, t in zip(est, err):
        assert 0.3 <= e / t <= 3


def test_dorfler_marks_the_bulk():
    local = np.array([5.0, 1.0, 3.0, 1.0])
    assert dorfler_mark(local, 0.5).tolist() == [True, False, False, False]
    assert dorfler_mark(local, 0.8).tolist() == [True, False, True, False]
    assert dorfler_mark(local, 1.0).all()


@pytest.mark.slow  # 29 s; the default suite keeps the adaptive loop's fold and hp tests
def test_adaptive_loop_keeps_geometry_curved_and_efficiency_bounded():
    scene = scene_from_dict(dict(SPHERE, order=2))
    exact = scene.geometry.exact_thickness_potential()
    rows = adaptive_solve(scene, lambda m, _orders: solve_laplace(m, 2, {"outer": 0.25, "inner": -0.25}, scene.solver),
                          exact=exact, max_steps=3, progress=lambda *_: None)
    volume = 4 / 3 * math.pi * (1.25 ** 3 - 0.75 ** 3)
    assert len(rows) == 3
    for r in rows:
        # curved P2 geometry: volume error ~1e-5 (straight P1 faces: 1e-2); Refine() alone would
        # leave the new elements straight and the error would climb to the polyhedral level
        assert abs(r["volume"] / volume - 1) < 5e-5
        assert r["curved_inverted_elements"] == 0
        assert 0.9 <= r["efficiency"] <= 1.5  # the equilibrated flux: an upper bound, p-robust
    errors = [r["error_h1"] for r in rows]
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert rows[-1]["ndof"] > rows[0]["ndof"]


def test_study_cli_writes_table_plot_and_verdict(tmp_path):
    """The CLI's study: every strategy's rows in study.csv, the plot and the verdict. With the
    equilibrated estimator's fast variant (12 s against 31 s with the default one, measured on one
    thread; the default estimator's efficiency is the tests' below)."""
    import csv
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "study", "geometries/sphere_study.toml",
                           "--set", "study.levels=[0, 1]", "--set", "study.orders=[1, 2]",
                           "--set", "study.max_steps=2", "--set", "study.estimator='equilibrated_fast'",
                           "--out", str(tmp_path)], cwd=root,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "fastest" in proc.stdout
    with (tmp_path / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["strategy"] for r in rows} == {"h", "p", "adaptive", "hp"}
    for col in ("ndof", "wall_s", "mesh_s", "assemble_s", "solve_s", "estimate_s", "estimate", "error_h1",
                "efficiency"):
        assert col in rows[0]
    assert (tmp_path / "error_vs_cost.png").stat().st_size > 10_000


def test_smoothness_ratio_separates_a_kink_from_smooth_parts():
    """u = |x - 1/2| at p = 3: linear (r_T = 0) on elements away from the kink (GridFunction.Set
    averages shared dofs, so only elements a layer away are clean), r_T of order one on the elements
    it crosses; an analytic u has small r_T everywhere. The hp loop bisects r_T >= 0.5 and raises the
    order below."""
    from types import SimpleNamespace

    from netgen.csg import unit_cube
    from ngsolve import GridFunction, H1, IfPos, Mesh, VOL, exp, grad, x, y, z

    from workbench.estimators import smoothness_ratio

    mesh = Mesh(unit_cube.GenerateMesh(maxh=0.25))
    orders = np.full(mesh.ne, 3)

    def ratio_of(u):
        gf = GridFunction(H1(mesh, order=3))
        gf.Set(u)
        return smoothness_ratio(SimpleNamespace(gradient=grad(gf)), mesh, orders)

    kink = ratio_of(IfPos(x - 0.5, x - 0.5, 0.5 - x))
    xs = np.array([[mesh[v].point[0] for v in el.vertices] for el in mesh.Elements(VOL)])
    crossing = (xs.min(axis=1) < 0.5 - 1e-9) & (xs.max(axis=1) > 0.5 + 1e-9)
    far = np.abs(xs - 0.5).min(axis=1) > 0.3  # beyond the elements sharing dofs with crossing ones
    assert crossing.sum() > 10 and far.sum() > 10
    assert np.all(kink[far] == 0)
    assert np.median(kink[crossing]) > 0.5
    smooth = ratio_of(exp(x + y / 2 + z))
    assert np.median(smooth) < 0.25  # r_T ~ h |u'''|/|u''| / p: small on a resolved analytic u


def test_hp_loop_raises_orders_on_the_smooth_sphere():
    scene = scene_from_dict(dict(SPHERE, order=2))
    exact = scene.geometry.exact_thickness_potential()
    rows = adaptive_solve(scene, lambda m, orders: solve_laplace(m, 2, {"outer": 0.25, "inner": -0.25},
                                                                  scene.solver, element_orders=orders),
                          exact=exact, max_steps=3, hp=True, progress=lambda *_: None)
    volume = 4 / 3 * math.pi * (1.25 ** 3 - 0.75 ** 3)
    # V3 is analytic: every marked element is p-refined, none bisected (measured r_T < 0.3)
    assert [r["h_refined"] for r in rows[:-1]] == [0, 0]
    assert all(r["p_refined"] > 0 for r in rows[:-1])
    assert [r["order"] for r in rows] == [2, 3, 4]
    assert rows[-1]["mean_order"] > rows[0]["mean_order"]
    errors = [r["error_h1"] for r in rows]
    assert all(b < a for a, b in zip(errors, errors[1:]))
    for r in rows:
        assert 0.3 <= r["efficiency"] <= 3
        assert abs(r["volume"] / volume - 1) < 5e-5  # curved at the highest order, never straight


@pytest.mark.slow  # 45 s; Vθ's estimator at every order stays in the default suite (test below)
def test_theta_study_against_the_exact_angle():
    """V_theta = theta on a slit shell of revolution with open poles: the study runner's true error
    falls under h-refinement (rate ~ p = 2) and under adaptive steps."""
    from workbench.studies import convergence_study

    scene = scene_from_dict({"kind": "ellipsoid", "order": 2,
                             "geometry": {"a": 2.0, "b": 1.0, "c": 1.0, "h": 0.5, "slit": True, "pole_cut": 0.7},
                             "mesh": {"maxh": 0.25, "min_layers": 1},
                             "study": {"kind": "all", "potential": "theta", "levels": [0, 1], "max_steps": 2}})
    # two adaptive steps (7 012 -> 20 907 dofs, error 0.062 -> 0.026, measured); a third (71 386
    # dofs) costs 25 s of equilibrated estimate and shows nothing more
    rows = convergence_study(scene, ("h", "adaptive"), progress=lambda *_: None)
    h = [r for r in rows if r["strategy"] == "h"]
    assert rate(h[0]["error_h1"], h[1]["error_h1"]) > 1.5
    adaptive = [r["error_h1"] for r in rows if r["strategy"] == "adaptive"]
    assert all(b < a for a, b in zip(adaptive, adaptive[1:]))
    for r in rows:
        assert 0.3 <= r["efficiency"] <= 3
        assert "capacitance" not in r  # a quantity of V3 only


def test_study_records_the_mid_surface_drift_per_step():
    """study.quantities = ["midsurface_drift"]: each row carries the drift of V3 = 0 from the sphere of
    radius R; the closed form is drift/h = h / (4 R) = 0.125 here (mid radius 2 Ri Re / (Ri + Re))."""
    from workbench.studies import convergence_study

    # (the fast variant of the equilibrated estimator: the drift, not the estimate, is measured here)
    scene = scene_from_dict(dict(SPHERE, order=2, study={"kind": "h", "levels": [0, 1], "estimator": "equilibrated_fast",
                                                           "quantities": ["midsurface_drift"]}))
    rows = convergence_study(scene, ("h",), progress=lambda *_: None)
    for r in rows:
        assert r["measure_s"] > 0
        assert r["signed_mean_drift_over_h"] < 0  # V3 = 0 lies inside the geometric middle
    # measured 0.118 (coarse), 0.124 (refined): the FE error of the isosurface shrinks
    assert abs(rows[-1]["mean_drift_over_h"] - 0.125) < abs(rows[0]["mean_drift_over_h"] - 0.125)
    assert abs(rows[-1]["mean_drift_over_h"] - 0.125) < 0.01


def test_theta_after_bisection_beats_the_coarse_mesh():
    """Bisecting every element of the slit Table 1 ellipsoid (openings at 0.965 a, inner rim radius
    6.8 µm) must lower the true V_theta error. With the lifting's forcing integrated by the default
    rule it rose instead (0.92 -> 1.46, measured); with the shared +2 quadrature it falls to 0.70."""
    from workbench.estimators import refine_marked
    from workbench.studies import study_problem

    # the mesh this regression was measured on: curvature safety 1, kept as generated (folds nothing at
    # order 2 before the bisection; regenerated, it is finer and its bisected children fold at the rims)
    scene = scene_from_dict({"kind": "ellipsoid", "order": 2,
                             "geometry": {"slit": True, "pole_cut": 0.965},
                             "mesh": {"curvature_safety": 1.0, "min_layers": 1, "curving": "keep"},
                             "study": {"potential": "theta"}})
    solve, exact = study_problem(scene)
    mesh = mesh_scene(scene).mesh
    coarse = true_h1_error(solve(mesh, 2), exact, mesh, 2)
    refine_marked(mesh, np.ones(mesh.ne, dtype=bool), 2)
    fine = true_h1_error(solve(mesh, 2), exact, mesh, 2)
    assert fine < 0.85 * coarse  # measured 0.76 (Netgen's uniform refinement: 0.42)


# small versions of the three problems of the efficiency table (benchmarks/estimators.py)
EFFICIENCY_CASES = {
    "sphere": {"kind": "sphere", "geometry": {"R": 1.0, "h": 0.5}, "mesh": {"maxh": 0.35, "min_layers": 1}},
    "prolate": {"kind": "prolate", "geometry": {"a": 2.0, "b": 1.0, "h": 0.5}, "mesh": {"maxh": 0.5, "min_layers": 1}},
    "theta": {"kind": "ellipsoid", "geometry": {"a": 2.0, "b": 1.0, "c": 1.0, "h": 0.5, "slit": True, "pole_cut": 0.7},
              "mesh": {"maxh": 0.5, "min_layers": 1}, "study": {"potential": "theta"}},
}


# (the prolate and V_theta shells at orders 1-4 run with -m slow: 14 and 17 s, and the default suite
# is near its 10 min; the sphere keeps the p-robustness check in it)
@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c != "sphere" else c
                                  for c in sorted(EFFICIENCY_CASES)])
@pytest.mark.parametrize("orders", [(1, 2, 3, 4), pytest.param((5, 6), marks=pytest.mark.slow)])
def test_equilibrated_estimator_holds_at_every_order(case, orders):
    """The equilibrated flux's efficiency eta / |V - V_h| stays within [0.5, 2] for p = 1..6 (the ZZ
    recovery's grows with p); measured 1.00-1.02 on these meshes at every order. Prager-Synge makes
    eta an upper bound up to the geometry error of the curved domain, so the efficiency is also at
    least ~1 (0.85 allows the geometry and quadrature errors on these coarse meshes). Orders 5 and 6
    take ~1 min (a broken H(div) of order 6 per element) and run with -m slow."""
    from workbench.estimators import equilibrated_estimator
    from workbench.studies import study_problem
    efficiencies = []
    for order in orders:
        scene = scene_from_dict(dict(EFFICIENCY_CASES[case], order=order))
        mesh = mesh_scene(scene).mesh
        solve, exact = study_problem(scene)
        sol = solve(mesh, order)
        eta, local = equilibrated_estimator(sol, mesh, order)
        assert len(local) == mesh.ne and (local >= 0).all()
        efficiencies.append(eta / true_h1_error(sol, exact, mesh, order))
    assert all(0.85 <= e <= 2.0 for e in efficiencies), efficiencies


def test_an_estimate_that_would_not_fit_in_memory_is_refused_and_the_study_goes_on(monkeypatch):
    """V_theta has no Dirichlet face: its equilibration's facet system must be factorized, whose
    memory outgrows the machine (2.2M facet dofs passed 21 GB, measured). Above the bound the row
    keeps its solve and true error, says why it has no estimate, and the adaptive loop stops."""
    import tempfile
    from pathlib import Path

    import workbench.estimators as estimators
    from workbench.studies import convergence_study, write_csv

    monkeypatch.setattr(estimators, "FACET_DIRECT_MAX", 1)  # every facet system is too large
    scene = scene_from_dict({"kind": "ellipsoid", "order": 1,
                             "geometry": {"a": 2.0, "b": 1.0, "c": 1.0, "h": 0.5, "slit": True, "pole_cut": 0.7},
                             "mesh": {"maxh": 0.5, "min_layers": 1},
                             "study": {"kind": "all", "potential": "theta", "levels": [0], "max_steps": 2}})
    rows = convergence_study(scene, ("h", "adaptive"), progress=lambda *_: None)
    assert [r["strategy"] for r in rows] == ["h"]  # the adaptive loop has nothing to mark without an estimate
    assert math.isnan(rows[0]["estimate"]) and "no Dirichlet face" in rows[0]["estimate_note"]
    assert rows[0]["error_h1"] > 0
    from workbench.errors import BudgetError
    from workbench.potentials import angular_potential
    mr = mesh_scene(scene)
    with pytest.raises(BudgetError, match=r"facet system has \d+ dofs"):
        estimators.estimate("equilibrated", angular_potential(scene, mesh=mr), mr.mesh, 1)
    write_csv(rows, Path(tempfile.mkdtemp()) / "study.csv")  # a row with a note writes


def test_smoothness_ratio_from_three_projections_is_the_one_from_every_degree():
    """smoothness_ratio projects each element onto its own degrees p-1, p-2, p-3 only; with every
    element projected onto every degree 0..p_max-1 (its definition, module docstring) the ratios are
    the same: the projections are nested, so c_k needs no other degree."""
    from ngsolve import GridFunction, InnerProduct, Integrate, VectorL2

    from workbench.estimators import smoothness_ratio

    scene, mesh, _ = sphere_solve(2, 0)
    rng = np.random.default_rng(3)
    orders = rng.integers(2, 6, mesh.ne)  # 2..5, mixed neighbours
    sol = solve_laplace(mesh, 2, {"outer": 0.25, "inner": -0.25}, scene.solver, element_orders=orders)
    p_max = int(orders.max())
    c, previous = [], None
    for k in range(p_max):
        gk = GridFunction(VectorL2(mesh, order=k))
        gk.Set(sol.gradient)
        d = gk if previous is None else gk - previous
        c.append(np.sqrt(np.maximum(np.asarray(Integrate(InnerProduct(d, d), mesh, element_wise=True,
                                                         order=2 * p_max)), 0.0)))
        previous = gk
    c = np.array(c)
    idx = np.arange(mesh.ne)
    reference = c[orders - 1, idx] / c[orders - 2, idx]
    ratio = smoothness_ratio(sol, mesh, orders)
    # round-off of the projections (measured 6e-12 on 6 806 tets); the marking compares with 0.5
    assert np.allclose(ratio, reference, rtol=1e-8, atol=1e-12)
    assert np.median(reference) > 1e-3  # ratios of real parts, not round-off set to zero


def test_a_variable_order_space_from_its_most_common_order_is_the_one_from_its_largest():
    """variable_order_space creates the space at the order most nodes have and sets only the others
    (one Python call per node is the cost); the space and the solution are those of the largest
    order lowered node by node."""
    from ngsolve import CELL, EDGE, FACE, H1, NodeId

    from workbench.potentials import node_orders, variable_order_space

    scene, mesh, _ = sphere_solve(2, 0)
    orders = np.where(np.arange(mesh.ne) % 7 == 0, 5, 2)
    fes = variable_order_space(H1, mesh, 2, orders)
    assert fes.ndof > H1(mesh, order=2).ndof  # created at order 2 (the most common), raised to 5
    nodes = node_orders(mesh, orders)
    lowered = H1(mesh, order=5)
    for kind, node in (("cell", CELL), ("edge", EDGE), ("face", FACE)):
        for nr, p in enumerate(nodes[kind].tolist()):
            lowered.SetOrder(NodeId(node, nr), p)
    lowered.Update()
    assert fes.ndof == lowered.ndof
    assert all(fes.GetOrder(NodeId(CELL, i)) == lowered.GetOrder(NodeId(CELL, i)) for i in range(mesh.ne))
    assert all(fes.GetOrder(NodeId(FACE, i)) == lowered.GetOrder(NodeId(FACE, i)) for i in range(mesh.nface))


# the slit Table 1 shell with openings at 0.965 a: its scene mesh (6 806 tets, curvature safety 1.5
# after one regeneration) folds 8 elements curved at order 3 and none at 2, 4, 5, 6 (measured)
TIGHT_THETA = {"kind": "ellipsoid", "order": 2, "geometry": {"slit": True, "pole_cut": 0.965},
               "mesh": {"curvature_safety": 1.0, "min_layers": 1}, "study": {"potential": "theta"}}


@pytest.mark.slow  # 24 s on CI; the fold repairs of tests/test_meshing.py stay in the default suite
def test_a_geometry_an_order_higher_saves_a_mesh_that_folds_at_the_elements_order():
    from workbench.meshing import curve_without_folds, curved_quality
    from workbench.studies import convergence_study

    scene = scene_from_dict(dict(TIGHT_THETA, study=dict(TIGHT_THETA["study"], orders=[2, 3])))
    mesh = mesh_scene(scene).mesh
    mesh.Curve(3)
    assert curved_quality(mesh, 3)["inverted_elements"] > 0  # the case this is for
    assert curve_without_folds(mesh, 3) == 4
    assert curved_quality(mesh, 4)["inverted_elements"] == 0
    assert curve_without_folds(mesh, 3, highest=3) is None  # nothing above allowed: no way out
    # uniform p keeps the scene's mesh (before: generated again fold-free at every order, 38 678 tets)
    rows = convergence_study(scene, ("p",), progress=lambda *_: None)
    assert [r["geometry_order"] for r in rows] == [2, 4]
    assert {r["ne"] for r in rows} == {mesh.ne}
    assert all(r["curved_inverted_elements"] == 0 for r in rows)
    assert rows[1]["error_h1"] < 0.5 * rows[0]["error_h1"]  # measured 0.64 -> 0.18


def test_hp_keeps_the_parent_mesh_where_bisected_children_fold():
    """With nothing judged smooth (threshold 1e-6) the hp loop bisects every marked element; on the
    tight openings the 42 bisected rim elements fold at geometry orders 2, 3 and 4 (measured). It
    then keeps the parent mesh and raises those elements' orders instead of meshing the shell again
    (a new mesh loses the orders)."""
    from workbench.studies import study_problem

    scene = scene_from_dict(TIGHT_THETA)
    solve, exact = study_problem(scene)
    rows = adaptive_solve(scene, lambda m, orders: solve(m, 2, orders), exact=exact, hp=True, max_steps=2,
                          smooth_threshold=1e-6, estimator="equilibrated_fast", progress=lambda *_: None)
    first, second = rows
    assert first["h_refined"] > 0 and first["p_refined"] == 0
    assert second["bisections_undone"] == 1 and second["remeshes"] == 0
    assert second["ne"] == first["ne"] and second["order"] == 3 and second["ndof"] > first["ndof"]
    assert second["curved_inverted_elements"] == 0
    assert second["error_h1"] < first["error_h1"]  # measured 0.639 -> 0.453


def test_the_verdict_also_compares_at_the_smallest_error_two_strategies_reached():
    """Uniform h stopping after two levels fixes the common target at its coarse error; the verdict
    then also names the fastest at the smallest error two strategies reached (p's here)."""
    from workbench.studies import verdict

    def rows(strategy, points):
        return [{"strategy": strategy, "error_h1": e, "wall_s": t} for e, t in points]

    study = (rows("h", [(0.6, 1.0), (0.24, 4.0)]) + rows("p", [(0.6, 1.0), (0.18, 2.6), (7.5e-3, 22.3)])
             + rows("hp", [(0.6, 1.1), (0.26, 1.9), (8.4e-2, 3.5), (3.2e-3, 17.1), (1.4e-3, 28.7)]))
    text = verdict(study)
    assert text.startswith("to the true H1 error 2.400e-01 (the smallest every strategy reached): p is fastest")
    assert text.endswith("to 7.500e-03 (the smallest two strategies reached): hp is fastest (hp 17.10 s, p 22.30 s)")
