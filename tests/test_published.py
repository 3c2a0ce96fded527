"""Every number README and benchmarks/results publish is recomputed here and compared with what was
published, with a stated tolerance (scikit-fem's examples are the model). The benchmark tables are
the fixtures: rerunning a benchmark re-baselines its test. Rows that take long run with
``pytest -m slow``; each benchmark keeps cheap rows in the default suite.

Tolerances: the meshes are deterministic (Netgen with the same parameters) and the solves direct or
converged to 1e-12, so a recomputed discrete quantity agrees with the published one to ~1e-9
relative; errors against a reference are compared to 1 % of their own size (an error of 1e-8 is
the difference of two numbers ~1e4 and carries rounding at 1e-12 relative)."""
import csv
import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from workbench import load_scene
from workbench.pipeline import StageCache, run_scene

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
GEOMETRIES = ROOT / "geometries"


def benchmark(name):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def published(name):
    return json.loads((RESULTS / f"{name}.json").read_text())


# ---------------------------------------------------------------------------------------------
# README

def test_readme_default_scene():
    """README: the default scene is quartic on one layer (curvature safety 1.5, one optimization
    pass, nothing folds): 70 596 dofs, capacitance error 2.3e-7 against the benchmark's reference
    (benchmarks/results/thickness.json), as benchmarks/results/mesh_optimization.json's row of one
    pass says."""
    scene = load_scene(GEOMETRIES / "ellipsoid.toml", ["needs=['thickness_potential']"])
    res = run_scene(scene, StageCache())
    c_ref = published("thickness")["reference"]["capacitance"]
    assert scene.order == 4 and res.mesh.layers["median"] == 1
    assert res.mesh.generation == {"curvature_safety": 1.5, "regenerations": 0}
    assert res.mesh.quality["inverted_elements"] == 0
    row = next(r for r in published("mesh_optimization")["rows"] if r["optimize_steps"] == scene.mesh.optimize_steps)
    assert scene.mesh.optimize_steps == 1 and res.mesh.mesh.ne == row["elements"]
    assert res.thickness_potential.ndof == row["errors"]["4"]["ndof"] == 70596
    error = abs(res.thickness_potential.capacitance / c_ref - 1)
    # (the same mesh and solve: only the CG's stopping point differs between runs, ~1e-12)
    assert error == pytest.approx(row["errors"]["4"]["capacitance_rel_error"], rel=1e-4)
    dofs = f"{res.thickness_potential.ndof:,}".replace(",", " ")
    assert f"{dofs} dofs, capacitance\nerror {error:.1e}".replace("e-0", "e-") in (ROOT / "README.md").read_text()


# ---------------------------------------------------------------------------------------------
# benchmarks/results/thickness.json: capacitance error against wall time


def _thickness_rows(cheap: bool):
    rows = published("thickness")["rows"]
    return [r for r in rows if (r["ndof"] <= 60_000) == cheap]


def _check_thickness_row(row):
    bench = benchmark("thickness")
    scene = bench.scene_for(bench.mesh_of(row["mesh"]), row["order"], row["solver"])
    res = run_scene(scene, StageCache())
    tp = res.thickness_potential
    assert tp.ndof == row["ndof"] and res.mesh.ne == row["ne"]
    c_ref = published("thickness")["reference"]["capacitance"]
    assert tp.capacitance == pytest.approx(row["capacitance"], rel=1e-9)
    assert abs(tp.capacitance / c_ref - 1) == pytest.approx(row["rel_error"], rel=0.01, abs=1e-12)


@pytest.mark.parametrize("row", _thickness_rows(True), ids=lambda r: f"{r['mesh']} p{r['order']} {r['solver']}")
def test_thickness_benchmark_row(row):
    _check_thickness_row(row)


@pytest.mark.slow
@pytest.mark.parametrize("row", _thickness_rows(False), ids=lambda r: f"{r['mesh']} p{r['order']} {r['solver']}")
def test_thickness_benchmark_large_row(row):
    _check_thickness_row(row)


# ---------------------------------------------------------------------------------------------
# benchmarks/results/deformations.json: electric against analytic elementary deformations


@pytest.mark.parametrize("level", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_deformations_benchmark(level):
    from workbench.deformations import compare_with_analytic
    bench = benchmark("deformations")
    rows = [r for r in published("deformations")["rows"] if r["level"] == level]
    scene = bench.scene_for(level)
    res = run_scene(scene, StageCache())
    got = compare_with_analytic(res.deformations, res.mesh.mesh, scene.geometry, bench.AMPLITUDES)
    assert len(got) == len(rows) and res.mesh.ne == rows[0]["ne"]
    for new, old in zip(got, rows):
        assert (new["deformation"], new["alpha"]) == (old["deformation"], old["alpha"])
        assert new["F_rel_L2"] == pytest.approx(old["F_rel_L2"], rel=1e-6)
        assert new["u_rel_L2"] == pytest.approx(old["u_rel_L2"], rel=1e-6)


# ---------------------------------------------------------------------------------------------
# benchmarks/results/sweeps/*.csv: the Fig. 5 sweeps


def _sweep_rows(name):
    with (RESULTS / "sweeps" / f"{name}.csv").open() as fh:
        return list(csv.DictReader(fh))


# (all three under -m slow: the default suite's time; tests/test_sweeps.py runs sweeps by default)
@pytest.mark.parametrize("name", [pytest.param("sphere_kh", marks=pytest.mark.slow),
                                  pytest.param("torus_kh", marks=pytest.mark.slow),
                                  pytest.param("ellipsoid_bh", marks=pytest.mark.slow)])
def test_sweep_benchmark(name, tmp_path):
    from workbench.sweeps import load_sweep, run_point
    sweep = load_sweep(GEOMETRIES / "sweeps" / f"{name}.toml")
    published_rows = {r["id"]: r for r in _sweep_rows(name)}
    assert set(published_rows) == {p["id"] for p in sweep["points"]}
    for point in sweep["points"]:
        old = published_rows[point["id"]]
        new = run_point(sweep["base"], point, str(tmp_path))
        assert new["status"] == old["status"] == "ok"
        assert new["ndof"] == int(old["ndof"])
        for key in ("capacitance", "kappa_h"):
            assert new[key] == pytest.approx(float(old[key]), rel=1e-9)
        for key in ("max_drift_over_h", "mean_drift_over_h", "max_normal_angle_deg"):
            # isosurface points from marching tetrahedra + roots along the lattice edges: deterministic
            assert new[key] == pytest.approx(float(old[key]), rel=1e-6)


# ---------------------------------------------------------------------------------------------
# morphogenesis: benchmarks/results/morphogenesis_convergence.json and stability.json


def test_readme_morphogenesis_convergence_numbers_are_the_benchmarks():
    """README's accuracy table and docs/theory.md §7.7, read back from morphogenesis_convergence.json:
    the folded furrow at the scene's 14-point bulk quadrature converged to 5 % in the quadrature, in
    p and in h; with NGSolve's 4 points the P2 default a third too shallow and P3 / the refined
    mesh short of the converged depth; the hard-yolk rows (NGSolve's rule) as published; the doubled
    GBE band converged to 5 % in p and in the quadrature (its refinement not run)."""
    rows = {(r["scene"], r["discretization"]): r for r in published("morphogenesis_convergence")}
    q = ", NGSolve's quadrature"
    scene = [rows[("vfi_bean", d)] for d in ("P2, scene mesh", "P2, quadrature +2", "P3, folds made finer locally",
                                             "P2, refined once")]
    assert [r["quadrature_bonus"] for r in scene] == [2, 4, 2, 2] and all(r["completed"] for r in scene)
    # the scene's contact rule (25 points per triangle): the surface within the tolerance at every level
    vfi_scene = load_scene(GEOMETRIES / "vfi_bean.toml")
    assert {r["contact_quadrature_bonus"] for r in scene} == {vfi_scene.mechanics.contact_quadrature_bonus} == {4}
    assert all(r["contact"]["max_penetration_um"] < 5e-3 * vfi_scene.geometry.h for r in scene)
    assert [round(r["qoi"], 1) for r in scene] == [28.8, 29.1, 28.2, 28.4]
    assert [r["ne"] for r in scene] == [2524, 2524, 2564, 20192] and scene[3]["ndof"] == 100982
    assert round(scene[0]["rel_diff_to_refined"], 3) == 0.017 and round(scene[2]["rel_diff_to_refined"], 3) == 0.007
    # the scene's quadrature check against the whole path at order +2 (README, docs/theory.md §7.7)
    check, finer = scene[0]["quadrature_check"], scene[1]["qoi"]
    assert check["quadrature_bonus"] == 4 and check["value"] == pytest.approx(scene[0]["qoi"], rel=1e-12)
    quoted = (f"{check['value']:.2f} → {check['value'] + check['change']:.2f} µm ({100 * check['relative_change']:+.2f} %) "
              f"| {finer:.2f} µm ({100 * (finer / scene[0]['qoi'] - 1):+.2f} %) |")
    assert f"| `vfi_bean.toml` | 14 points | {quoted}" in (ROOT / "docs/theory.md").read_text(), quoted
    assert (f"moves the depth {100 * check['relative_change']:+.2f} % ({check['value']:.2f} → "
            f"{check['value'] + check['change']:.2f} µm; the whole path at 24 points gives {finer:.2f} µm)") in \
        " ".join((ROOT / "README.md").read_text().split())
    assert all(r["rel_diff_to_refined"] < 0.05 for r in scene)  # the issue's bar
    assert abs(scene[1]["qoi"] / scene[0]["qoi"] - 1) < 0.01  # the quadrature converged (measured 0.9 %)
    # README's and docs/theory.md §7.8's account of the scene's contact rule: K = 0's path (contact_ramp.json)
    # against the scene's K = 4, and how far the surface goes beyond the membrane at each level
    nm = [round(1e3 * r["contact"]["max_penetration_um"]) for r in scene]
    readme_lines = (ROOT / "README.md").read_text()
    points = round(1e3 * scene[0]["contact"]["max_penetration_quadrature_um"])
    assert (f"the surface goes {nm[0]} nm beyond the membrane on the lattice and {points} nm at the quadrature points "
            f"(75 nm allowed), {nm[2]} nm at P3 and {nm[3]} nm on the mesh refined once") in " ".join((ROOT / "README.md").read_text().split())
    assert f"1.92 h deep, the surface at most {nm[0]} nm beyond the membrane; solves V3 only |" in readme_lines
    before = next(r for r in published("contact_ramp")["rows"] if r["scene"] == "vfi_bean" and r["ramp_over_h"] == 1e-4
                  and r.get("contact_quadrature_bonus") == 0 and r.get("penetration_lattice") == 8)
    assert (f"The depth moved from {before['invagination_depth_um']:.3f} to {scene[0]['qoi']:.3f} µm "
            f"({100 * (scene[0]['qoi'] / before['invagination_depth_um'] - 1):+.3f} %) and the path from "
            f"{before['iterations']} to {scene[0]['newton']} Newton iterations; P3 (the folds made finer locally) ends at "
            f"{scene[2]['qoi']:.3f} µm and the refined mesh at {scene[3]['qoi']:.3f} µm. The surface goes {nm[0]}, "
            f"{nm[2]} and {nm[3]} nm beyond the membrane on the lattice at P2, P3 and refined once"
            ) in " ".join((ROOT / "docs/theory.md").read_text().split())
    ngsolve = [rows[("vfi_bean", d + q)] for d in ("P2, scene mesh", "P3", "P3, folds made finer locally",
                                                     "P2, refined once")]
    assert [r["quadrature_bonus"] for r in ngsolve] == [0, 0, 0, 0]
    assert {r["contact_quadrature_bonus"] for r in ngsolve} == {0}  # NGSolve's rules, bulk and contact
    assert [round(r["qoi"], 1) for r in ngsolve] == [19.3, 26.6, 27.0, 25.6]
    assert [r["ne"] for r in ngsolve] == [2524, 5466, 2564, 20192]
    # every NGSolve-rule level is below the converged depth; the default one by a third
    assert all(r["qoi"] < scene[3]["qoi"] for r in ngsolve) and ngsolve[0]["qoi"] < 0.7 * scene[3]["qoi"]
    readme = (ROOT / "README.md").read_text()
    theory = (ROOT / "docs/theory.md").read_text()
    for line in ("| P2, the scene's mesh (the default) | 14 points | 28.8 µm (1.92 h) |",
                 "| the same, 24 points | 24 points | 29.1 µm |",
                 "46 166 dofs) | 24 points | 28.2 µm |", "| P2 refined once (1.0e5 dofs) | 14 points | 28.4 µm |",
                 "| P2, the scene's mesh | NGSolve's 4 | 19.3 µm |",
                 "| P3 on the regenerated mesh (14 points) / P2 refined once (4 points) | NGSolve's | 26.6 / 25.6 µm |",
                 "the default within 1.7 % of the refined mesh, P3 within 0.7 %"):
        assert line in readme, line
    for line in ("| the same | order 6, 24 points (b = 4) | 29.1 µm (+0.9 %) |", "| the same | 14 points (b = 2) | 28.4 µm |",
                 "| the same | order 6, 24 points (b = 2) | 28.2 µm |"):
        assert line in theory, line
    hard = [rows[("vfi_bean_hard_yolk", d)] for d in ("P2, scene mesh", "P3", "P2, refined once")]
    assert [round(r["qoi"], 3) for r in hard] == [0.648, 0.699, 0.714] and {r["quadrature_bonus"] for r in hard} == {0}
    # the doubled band (gbe_bean.toml): the band's elongation in p and in the quadrature, the tip beside it
    gbe = [rows[("gbe_bean", d)] for d in ("P2, scene mesh", "P2, quadrature +2", "P3, folds made finer locally",
                                           "P2, refined once")]
    assert all(r["completed"] for r in gbe) and [r["quadrature_bonus"] for r in gbe] == [0, 2, 0, 0]
    # every row with the scene's contact rule (49 points per triangle)
    assert {r["contact_quadrature_bonus"] for r in gbe} == {load_scene(GEOMETRIES / "gbe_bean.toml").mechanics.contact_quadrature_bonus}
    assert all(r["qoi_name"] == "band_elongation_percent" and r["qoi"] > 100 for r in gbe)
    assert all(r["max_volume_rel_error"] < 1e-8 and r["min_det_F"] > 0.7 for r in gbe)  # the hard yolk held
    assert gbe[2]["ndof"] == 46166 and gbe[3]["ndof"] == 100982 and gbe[3]["ne"] == 8 * gbe[0]["ne"]
    band = [r["qoi"] for r in gbe]
    shift = [r["also"]["posterior_tip_shift_um"] for r in gbe]
    assert abs(band[2] / band[0] - 1) < 0.05 and abs(band[1] / band[0] - 1) < 0.05  # the issue's bar
    # in h (the refined mesh) and in p: the band within 5 % of the refined mesh (all within 1.1 %), and
    # the tip at the scene's quadrature (P2 3.6 %; the finer quadrature's P2 tip is 5.2 % further), P3 closer
    assert all(r["rel_diff_to_refined"] < 0.05 for r in gbe)
    assert all(gbe[i]["also_rel_diff_to_refined"]["posterior_tip_shift_um"] < 0.05 for i in (0, 2, 3))
    assert gbe[2]["rel_diff_to_refined"] < gbe[0]["rel_diff_to_refined"]
    # the refined mesh holds the surface closer to the membrane (docs/theory.md §7.8)
    assert gbe[3]["contact"]["max_penetration_um"] < 0.5 * gbe[0]["contact"]["max_penetration_um"]
    check = gbe[0]["quadrature_check"]
    assert check["output"] == "posterior_tip_shift_um" and check["value"] == pytest.approx(shift[0], rel=1e-12)
    joined = " ".join(readme.split())
    predicted = check["value"] + check["change"]

    def further(value):  # how much further the tip moves than at P2, in %
        return f"{100 * (value / shift[0] - 1):.1f} % further"
    assert (f"Its check moves the tip shift from {shift[0]:.2f} to {predicted:.2f} µm ({further(predicted)}), and the "
            f"whole path at 14 points gives {shift[1]:.2f} µm ({further(shift[1])}) and moves the band's elongation "
            f"from {band[0]:.2f} % to {band[1]:.2f} % ({100 * (band[1] / band[0] - 1):.1f} %). At P3 (the folds made "
            f"finer locally, 46 166 dofs) the band lengthens {band[2]:.2f} %, {100 * (band[2] / band[0] - 1):.1f} % "
            f"more than at P2, and the tip shift is {shift[2]:.2f} µm ({100 * (1 - shift[2] / shift[0]):.1f} % less)"
            ).replace("-", "−") in joined
    fine = gbe[3]
    assert (f"Refined once (1.0e5 dofs) the band lengthens {band[3]:.2f} % and the tip shift is {shift[3]:.2f} µm: P2 "
            f"is within {100 * gbe[0]['rel_diff_to_refined']:.1f} % of it (the tip within "
            f"{100 * gbe[0]['also_rel_diff_to_refined']['posterior_tip_shift_um']:.1f} %), P3 within "
            f"{100 * gbe[2]['rel_diff_to_refined']:.1f} % ({100 * gbe[2]['also_rel_diff_to_refined']['posterior_tip_shift_um']:.2f} %)"
            ).replace("-", "−") in joined
    assert (f"The refined mesh also brings the surface to {1e3 * fine['contact']['max_penetration_um']:.0f} nm beyond the "
            f"membrane ({1e3 * gbe[0]['contact']['max_penetration_um']:.0f} nm on the scene's mesh; "
            f"{1e3 * fine['contact']['max_penetration_quadrature_um']:.0f} nm at the quadrature points)") in joined
    assert (f"refined once, the surface goes {1e3 * fine['contact']['max_penetration_um']:.0f} nm beyond the membrane on "
            f"the lattice and {1e3 * fine['contact']['max_penetration_quadrature_um']:.0f} nm at the quadrature points "
            f"({1e3 * gbe[0]['contact']['max_penetration_um']:.0f} and "
            f"{1e3 * gbe[0]['contact']['max_penetration_quadrature_um']:.0f} nm on the scene's mesh); at P3 (the folds "
            f"made finer locally) {1e3 * gbe[2]['contact']['max_penetration_um']:.0f} and "
            f"{1e3 * gbe[2]['contact']['max_penetration_quadrature_um']:.0f} nm") in " ".join(theory.split())
    assert (f"The doubled GBE band is converged with it ({band[0]:.2f} / {band[2]:.2f} % at P2 / P3, and "
            f"{band[1]:.2f} % with 14 points; {band[3]:.2f} % on the mesh refined once)") in " ".join(theory.split())
    assert (f"| `gbe_bean.toml` | 4 points | tip shift {shift[0]:.2f} → {predicted:.2f} µm ({further(predicted)}) | "
            f"{shift[1]:.2f} µm ({further(shift[1])}) |").replace("-", "−") in theory


@pytest.mark.slow
@pytest.mark.parametrize("row", published("morphogenesis_convergence"), ids=lambda r: f"{r['scene']} {r['discretization']}")
def test_morphogenesis_convergence_row(row):
    scene = load_scene(GEOMETRIES / f"{row['scene']}.toml", row["overrides"])
    s = run_scene(scene, StageCache(), progress=False).summary()
    assert s["ndof_mechanics"] == row["ndof"] and s["completed"] == row["completed"]
    # Newton to |du.r| < 1e-16 E |Omega|: the equilibrium to ~1e-8 relative; the contact set may settle
    # in another iteration count, so the quantity is compared to 1e-5
    assert s[row["qoi_name"]] == pytest.approx(row["qoi"], rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("row", published("stability"), ids=lambda r: r["case"])
def test_stability_row(row):
    bench = benchmark("stability")
    new = bench.run_case(row["case"], row["scene"], row["overrides"])
    assert new["converged"] == row["converged"]
    assert new["final_load"] == pytest.approx(row["final_load"], rel=1e-9)
    if "qoi" in row:
        name, value = row["qoi"].split(" = ")
        assert new["qoi"].split(" = ")[0] == name
        assert float(new["qoi"].split(" = ")[1]) == pytest.approx(float(value), rel=1e-3)  # printed to 4 digits


# ---------------------------------------------------------------------------------------------
# performance: benchmarks/results/scaling.json, run_vs_script.json, mpi.json (their timings are the
# benchmarks' business; what is recomputed here is what the timed runs computed)


def _scaling_rows(cheap: bool):
    # the default suite recomputes the 1.4e4-dof rows; the 9.7e4 (3 s each) and 7.2e5 ones run with -m slow
    return [r for r in published("scaling")["rows"] if (r["ndof"] <= 20_000) == cheap]


@pytest.mark.parametrize("row", _scaling_rows(True), ids=lambda r: f"{r['variant']} {r['ndof']}")
def test_scaling_benchmark_row(row):
    """The same dofs and capacitance (CG to 1e-12: 1e-9 relative); the iteration count of a
    preconditioner is its own signature (+-2: the threaded assembly sums in another order)."""
    bench = benchmark("scaling")
    solver = {key: row[key] for key in ("wirebasket", "coarse", "method") if key in row}
    mesh = {key: row[key] for key in ("smooth_refined",) if key in row}
    res = run_scene(bench.scene_for(row["refinements"], solver, mesh=mesh), StageCache(), progress=False)
    tp = res.thickness_potential
    assert tp.ndof == row["ndof"]
    assert tp.capacitance == pytest.approx(row["capacitance"], rel=1e-9)
    assert abs(tp.iterations - row["iterations"]) <= 2


def test_readme_scaling_numbers_are_the_benchmarks():
    """README's scaling bullet and docs/performance.md, read back from scaling.json (one run): the
    walls and memory at 7.2e5 and 5.6e6 dofs, the iterations per refinement and the exponents."""
    data = published("scaling")
    rows = {(r["variant"], r["ndof"]): r for r in data["rows"]}
    fits = data["exponents"]
    readme, doc = (ROOT / "README.md").read_text(), (ROOT / "docs/performance.md").read_text()
    mid, top = 723372, 5562550
    assert f"7.2e5 dofs in {rows['vertices', mid]['wall_s']:.1f} s" in readme
    assert f"instead of {rows['edges', mid]['wall_s']:.1f} s" in readme
    assert f"in {rows['vertices', top]['wall_s']:.0f} s and {rows['vertices', top]['peak_rss_mb'] / 1000:.1f} GB" in readme
    assert f"{rows['schwarz', top]['wall_s']:.0f} s and {rows['schwarz', top]['peak_rss_mb'] / 1000:.1f} GB" in readme
    for name, quoted in (("schwarz", "21, 33, 45, 59"), ("vertices", "30, 60, 83, 150")):
        assert ", ".join(str(r["iterations"]) for r in data["rows"] if r["variant"] == name) == quoted
        assert quoted in readme
    flat = " ".join(readme.split())
    smooth = "schwarz, smoothed"
    assert (f"ndof^{fits['schwarz']['assemble_s']:.2f} with Schwarz ({fits[smooth]['assemble_s']:.2f} smoothed, "
            f"{fits['vertices']['assemble_s']:.2f} with BDDC), the solve like ndof^{fits['schwarz']['solve_s']:.2f} "
            f"({fits[smooth]['solve_s']:.2f} smoothed, {fits['vertices']['solve_s']:.2f} with BDDC)") in flat
    # the smoothed meshes (mesh.smooth_refined = 1): fewer iterations, a smaller error, no fold
    smoothed = [r for r in data["rows"] if r["variant"] == smooth]
    big, nested = smoothed[-1], rows["schwarz", top]
    assert ", ".join(str(r["iterations"]) for r in smoothed) in flat
    assert (f"the solve at 5.6e6 dofs {big['solve_s']:.0f} s instead of {nested['solve_s']:.0f} s, and a 7x smaller "
            f"capacitance error ({big['capacitance_rel_error']:.1e} against {nested['capacitance_rel_error']:.1e})") in flat
    assert round(nested["capacitance_rel_error"] / big["capacitance_rel_error"]) == 7
    assert big["inverted_elements"] == 0 < nested["inverted_elements"]
    assert f"({nested['inverted_elements']} on the nested mesh)" in flat
    assert (f"costs {big['mesh_s'] - nested['mesh_s']:.0f} s of the mesh's {big['mesh_s']:.0f} s there, so the whole "
            f"run is {big['wall_s']:.0f} s against {nested['wall_s']:.0f} s") in flat
    per_iteration = [r["solve_s"] / r["iterations"] for r in smoothed[-2:]]
    assert (f"{per_iteration[1] / per_iteration[0]:.1f}x for {smoothed[-1]['ndof'] / smoothed[-2]['ndof']:.1f}x "
            "the dofs") in flat
    both = {name: rows[name, top]["assemble_s"] + rows[name, top]["solve_s"] for name in ("schwarz", "vertices")}
    assert f"takes {both['schwarz']:.0f} s against {both['vertices']:.0f} s for BDDC" in doc
    assert not data["goal"]["met"]


@pytest.mark.slow
@pytest.mark.parametrize("row", [r for r in _scaling_rows(False) if r["ndof"] < 1e6],
                         ids=lambda r: f"{r['variant']} {r['ndof']}")
def test_scaling_benchmark_large_row(row):
    test_scaling_benchmark_row(row)


class _Rows(list):
    """A queue stand-in for a benchmark's one-process function: keeps what it puts."""

    def put(self, row):
        self.append(row)


@pytest.mark.parametrize("row", [pytest.param(r, marks=pytest.mark.slow) if r["ndof"] > 1e5 else r
                                 for r in published("solve_bandwidth")["rows"] if r["ndof"] < 1e6],
                         ids=lambda r: f"{r['ndof']}")
def test_solve_bandwidth_row(row):
    """The same mesh, matrix and patch blocks (counts are exact: the smoothing is deterministic) and
    CG's iterations (+-2: the threaded assembly sums in another order) as benchmarked."""
    rows = _Rows()
    benchmark("solve_bandwidth").one_level(row["refinements"], rows)
    new = rows[0]
    for key in ("ndof", "coupling_dofs", "ne", "matrix_entries", "blocks", "block_entries"):
        assert new[key] == row[key], key
    assert new["face_vertex_share"] == pytest.approx(row["face_vertex_share"], rel=1e-12)
    assert abs(new["iterations"] - row["iterations"]) <= 2


def test_solve_bandwidth_findings():
    """docs/performance.md's table and README's reading, from solve_bandwidth.json: the patch blocks
    cost their entries (a level bandwidth, the same exponent), their entries per dof grow as the
    vertices leave the faces, the matrix-vector product's bandwidth falls."""
    data = published("solve_bandwidth")
    rows, fits = data["rows"], data["exponents"]
    doc, readme = (ROOT / "docs/performance.md").read_text(), " ".join((ROOT / "README.md").read_text().split())
    for r in rows:
        assert (f"| {r['ndof']:,} | {100 * r['face_vertex_share']:.1f} % | {r['matrix_entries_per_dof']:.1f} | "
                f"{r['block_entries_per_dof']:.1f} | {1e3 * r['matvec_s']:.2f} | {r['matvec_gb_s']:.1f} | "
                f"{1e3 * r['patches_s']:.2f} | {r['patches_gb_s']:.1f} | {1e3 * r['amg_s']:.2f} | "
                f"{1e3 * r['preconditioner_s']:.2f} | {r['iterations']} | {r['per_iteration_s']:.3f} |"
                ).replace(",", " ") in doc
    two = data["bandwidth"]["threads_2"]
    assert (f"This machine streams {two['copy_gb_s']:.1f} GB/s (NGSolve's vector copy; triad {two['triad_gb_s']:.1f}, "
            f"inner product {two['dot_gb_s']:.1f}") in " ".join(doc.split())
    assert (f"the patch blocks {fits['patches_s']:.2f} and their entries {fits['block_entries']:.2f}; the "
            f"matrix-vector product {fits['matvec_s']:.2f} (its entries {fits['matrix_entries']:.2f}); the AMG cycle "
            f"{fits['amg_s']:.2f}; the whole preconditioner {fits['preconditioner_s']:.2f}; the time per iteration "
            f"{fits['per_iteration_s']:.2f}; the iterations {fits['iterations']:.2f}; the solve {fits['solve_s']:.2f}"
            ) in " ".join(doc.split())
    top3 = sorted(rows, key=lambda r: r["ndof"])[-3:]
    # the patch blocks read their entries at a level rate (within 20 %: the VM's noise of one run)
    rates = [r["patches_gb_s"] for r in top3]
    assert max(rates) / min(rates) < 1.2
    assert abs(fits["patches_s"] - fits["block_entries"]) < 0.05
    assert [r["block_entries_per_dof"] for r in top3] == sorted(r["block_entries_per_dof"] for r in top3)
    assert [r["face_vertex_share"] for r in rows] == sorted((r["face_vertex_share"] for r in rows), reverse=True)
    assert [r["matvec_gb_s"] for r in top3] == sorted((r["matvec_gb_s"] for r in top3), reverse=True)
    big = top3[-1]
    share = big["patches_s"] / big["preconditioner_s"]
    assert (f"the patch blocks, {100 * share:.0f} % of the preconditioner at 5.6e6 dofs, read their entries at a level "
            f"{min(rates):.0f}-{max(rates):.0f} GB/s, and their entries grow like ndof^{fits['block_entries']:.2f} "
            f"({big['block_entries_per_dof']:.0f} per dof at 5.6e6, {top3[0]['block_entries_per_dof']:.0f} at 9.7e4)"
            ) in readme
    assert f"({100 * big['face_vertex_share']:.0f} % of them on the faces at 5.6e6 dofs)" in readme
    assert f"slows from {top3[0]['matvec_gb_s']:.1f} to {big['matvec_gb_s']:.1f} GB/s" in readme
    assert f"They are {100 * share:.0f} % of the preconditioner at 5.6e6 dofs" in " ".join(doc.split())


def _condition_rows(cheap: bool):
    # the default suite recomputes the rows below 2e4 dofs (a second each); the larger ones run with -m slow
    return [r for r in published("schwarz_condition")["rows"] if (r["ndof"] <= 20_000) == cheap]


@pytest.mark.parametrize("row", _condition_rows(True),
                         ids=lambda r: f"{r['geometry']} {r['mesh']} {r['refinements']} {r['coarse']}")
def test_schwarz_condition_benchmark_row(row):
    """The same dofs and shapes; the condition number as benchmarked and CG's iterations (+-2).
    Lanczos starts from a random vector: on one matrix its estimate varied by 0.5 % between runs
    (3.97 and 3.99 on the same cube mesh, measured), and with the threaded H1-AMG by 3.7 % (11.47
    and 11.90 on the twice-refined ellipsoid), so 6 %. On the smoothed twice-refined ellipsoid its
    smallest eigenvalue converges worse: 4.57 to 5.23 in eight estimates on the same mesh, either
    coarse solve (measured), so 15 % there and on the other smoothed shells."""
    bench = benchmark("schwarz_condition")
    mesh, dirichlet = bench.case_mesh(row["geometry"], row["mesh"], row["refinements"])
    assert bench.shape_quality(mesh) == pytest.approx((row["quality_min"], row["quality_median"]), rel=1e-9)
    new, = bench.measure(mesh, dirichlet, (row["coarse"],))
    assert new["ndof"] == row["ndof"]
    spread = 0.15 if row["geometry"] == "ellipsoid" and row["mesh"] in ("smoothed", "moved") else 0.06
    assert new["kappa"] == pytest.approx(row["kappa"], rel=spread)
    assert abs(new["iterations"] - row["iterations"]) <= 2


@pytest.mark.slow
@pytest.mark.parametrize("row", [r for r in _condition_rows(False) if r["ndof"] < 1e6],
                         ids=lambda r: f"{r['geometry']} {r['mesh']} {r['refinements']} {r['coarse']}")
def test_schwarz_condition_benchmark_large_row(row):
    test_schwarz_condition_benchmark_row(row)


def test_schwarz_condition_findings():
    """docs/performance.md's reading of schwarz_condition.json: the AMG is not what grows (the exact
    coarse solve gives the same kappa and iterations), the condition number grows under refinement,
    red or by bisection, and on the cube a mesh generated at the same size keeps it."""
    rows = published("schwarz_condition")["rows"]
    doc = (ROOT / "docs/performance.md").read_text()

    def pick(geometry, mesh, coarse):
        return sorted((r for r in rows if (r["geometry"], r["mesh"], r["coarse"]) == (geometry, mesh, coarse)),
                      key=lambda r: r["refinements"])

    amg, exact = pick("ellipsoid", "refined", "h1amg"), pick("ellipsoid", "refined", "sparsecholesky")
    for a, e in zip(amg, exact):
        # (the AMG's estimate varies by 3.7 % between runs, see above)
        assert a["kappa"] == pytest.approx(e["kappa"], rel=0.06) and abs(a["iterations"] - e["iterations"]) <= 2
    refined, generated = pick("cube", "refined", "sparsecholesky"), pick("cube", "generated", "sparsecholesky")
    bisected = pick("cube", "bisected", "sparsecholesky")  # (NGSolve's bisection: nested too, and it grows too)
    assert all(b["kappa"] > 1.1 * a["kappa"] for series in (refined, bisected) for a, b in zip(series, series[1:]))
    assert all(b["kappa"] < 1.1 * a["kappa"] for a, b in zip(generated, generated[1:]))
    # Netgen's volume optimization of the refined meshes (a new connectivity): kappa nearly flat
    shell, cube = pick("ellipsoid", "optimized", "h1amg"), pick("cube", "optimized", "sparsecholesky")
    assert shell[-1]["kappa"] < 0.5 * amg[-1]["kappa"] and shell[-1]["iterations"] < amg[-1]["iterations"]
    assert all(o["kappa"] < r["kappa"] for o, r in zip(cube[1:], refined[1:]))
    # one pass of Netgen's swaps and moves after each refinement (mesh.smooth_refined = 1), and the
    # moves alone (the nested connectivity kept): on the shell the moves do most of it
    smoothed, moved = pick("ellipsoid", "smoothed", "h1amg"), pick("ellipsoid", "moved", "h1amg")
    cube_smoothed, cube_moved = pick("cube", "smoothed", "sparsecholesky"), pick("cube", "moved", "sparsecholesky")
    assert smoothed[-1]["kappa"] < moved[-1]["kappa"] < 0.5 * amg[-1]["kappa"]
    assert [r["ndof"] for r in moved] == [r["ndof"] for r in amg]  # (no element added or removed)
    assert cube_smoothed[-1]["kappa"] < cube_moved[-1]["kappa"] < refined[-1]["kappa"]
    assert cube_smoothed[-1]["kappa"] > generated[-1]["kappa"]  # (on the cube the nesting is what is left)
    for series in (exact, refined, generated, bisected, shell, cube, smoothed, cube_smoothed, moved, cube_moved):
        assert ", ".join(f"{r['kappa']:.1f}" for r in series) in doc
    for series in (smoothed, cube_smoothed, moved, cube_moved):
        assert ", ".join(str(r["iterations"]) for r in series) in doc
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"condition number is then {smoothed[-1]['kappa']:.1f} instead of {amg[-1]['kappa']:.1f}" in readme
    last, before = shell[-1], amg[-1]
    flat = " ".join(doc.split())
    assert (f"The solve takes {last['solve_s']:.2f} s instead of {before['solve_s']:.2f} s. But the optimization costs "
            f"more than it saves at this size: the mesh takes {last['mesh_s']:.2f} s instead of {before['mesh_s']:.2f} s") in flat
    # ... and a better mesh: a lower capacitance error with fewer dofs, no folded curved element
    assert last["capacitance_rel_error"] < before["capacitance_rel_error"] and last["ndof"] < before["ndof"]
    assert last["inverted_elements"] == 0 < before["inverted_elements"]
    one_pass = smoothed[-1]
    assert one_pass["inverted_elements"] == 0 and one_pass["capacitance_rel_error"] < before["capacitance_rel_error"]
    whole = {k: r["mesh_s"] + r["setup_s"] + r["solve_s"] for k, r in (("smoothed", one_pass), ("refined", before))}
    assert (f"κ {one_pass['kappa']:.1f}, {one_pass['iterations']} iterations, the capacitance error "
            f"{one_pass['capacitance_rel_error']:.1e}, no folded element, and the whole (mesh with the smoothing and "
            f"the curving at each level, set-up, solve) {whole['smoothed']:.1f} s against {whole['refined']:.1f} s") in flat
    assert (f"The capacitance error of V3 at order 3 is {last['capacitance_rel_error']:.1e} instead of "
            f"{before['capacitance_rel_error']:.1e} with the fewer dofs") in flat


@pytest.mark.parametrize("row", published("refined_smoothing")["rows"],
                         ids=lambda r: f"{r['refinements']} refinements p{r['order']} smooth {r['smooth_refined']}")
def test_refined_smoothing_row(row):
    """The same elements, folded elements and volume error (to 1e-6 of itself: the same mesh,
    integrated again) as benchmarked."""
    new = benchmark("refined_smoothing").row(row["refinements"], row["order"], row["smooth_refined"])
    assert new["ne"] == row["ne"] and new["inverted_elements"] == row["inverted_elements"]
    assert new["volume_rel_error"] == pytest.approx(row["volume_rel_error"], rel=1e-6)


def test_refined_smoothing_table_is_the_benchmark():
    """docs/performance.md's table of volume errors, read back from refined_smoothing.json."""
    rows = published("refined_smoothing")["rows"]
    doc = (ROOT / "docs/performance.md").read_text()
    by = {(r["refinements"], r["order"], r["smooth_refined"]): r for r in rows}

    def e(r):  # the table's format: 4.9e-5
        mantissa, exponent = f"{r['volume_rel_error']:.1e}".split("e")
        return f"{mantissa}e{int(exponent)}"

    for refinements, order, _ in [k for k in by if k[2] == 0]:
        nested, smoothed = by[refinements, order, 0], by[refinements, order, 1]
        assert smoothed["volume_rel_error"] < nested["volume_rel_error"] / 10
        assert smoothed["inverted_elements"] < nested["inverted_elements"]
        assert (f"| {refinements} | {order} | {e(nested)} | {nested['inverted_elements']} | {e(smoothed)} | "
                f"{smoothed['inverted_elements']} |") in doc
    twice = by[2, 4, 0], by[2, 4, 1]
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"removes the {twice[0]['inverted_elements']} folded curved elements and the volume error's floor of "
            f"{twice[0]['volume_rel_error']:.1e}: {twice[1]['volume_rel_error']:.1e} at order 4") in readme


def test_run_vs_script_outputs(tmp_path):
    """The timed default run wrote VTU files of these sizes (raw binary: the size is the grid's), and
    the bare script computes the default scene's capacitance."""
    import subprocess
    import sys
    files = published("run_vs_script")["files_bytes"]
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "run", "geometries/ellipsoid.toml", "--out",
                           str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("ellipsoid.vtu", "ellipsoid_mid.vtu"):
        assert (tmp_path / name).stat().st_size == files[name]
    assert not (tmp_path / "ellipsoid.png").exists()
    # (on the run's mesh: the default scene's single optimization pass)
    script = subprocess.run([sys.executable, "benchmarks/bare_v3_script.py", "--optimize-steps", "1"], cwd=ROOT,
                            capture_output=True, text=True, timeout=300)
    assert script.returncode == 0, script.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert f"ndof {summary['ndof']}" in script.stdout
    assert float(script.stdout.split("capacitance ")[1].split()[0]) == pytest.approx(summary["capacitance"], rel=1e-9)




def test_readme_default_run_numbers_are_the_benchmarks():
    """README's and docs/performance.md's default-run numbers, read back from run_vs_script.json
    (the timings are the benchmark's, measured in one run; the ratio is its own median over the
    script's median), and notebook 01's thickness slider from notebook_latency.json."""
    readme = (ROOT / "README.md").read_text()
    performance = (ROOT / "docs" / "performance.md").read_text()
    data = published("run_vs_script")
    rows = {r["variant"]: r for r in data["rows"]}
    run, bare = rows["workbench run"], rows["bare script"]
    assert run["wall_ratio"] == pytest.approx(run["median_wall_s"] / bare["median_wall_s"], rel=1e-12)
    assert not data["goal"]["met"] and data["goal"]["wall_ratio"] == run["wall_ratio"]
    assert (f"{run['median_wall_s']:.2f} s and {run['peak_rss_mib']:.0f} MiB\n  against "
            f"{bare['median_wall_s']:.2f} s and {bare['peak_rss_mib']:.0f} MiB") in readme
    assert f"a wall ratio of {run['wall_ratio']:.2f}" in readme
    same_mesh = rows["bare script, the run's mesh (--optimize-steps 1)"]
    assert f"{run['median_wall_s'] / same_mesh['median_wall_s']:.2f} against the script on\n  the run's own mesh" in readme
    assert f"takes the ratio to {rows['workbench run, viz.subdivision=1']['wall_ratio']:.2f}" in readme
    assert f"`--png` adds {rows['workbench run --png']['median_wall_s'] - run['median_wall_s']:.1f} s" in readme
    stages = data["workbench_stage_median_s"]
    flat = " ".join(readme.split())  # (README's lines joined)
    assert f"the middle surface ({stages['middle_surface']:.2f} s on this machine), the files ({stages['output']:.2f} s)" in flat
    direct = rows["workbench run, solver.method=direct"]
    assert (f"with the sparse Cholesky the run took {direct['median_wall_s']:.2f} s and {direct['peak_rss_mib']:.0f} MiB "
            f"(ratio {direct['wall_ratio']:.2f};") in flat
    assert f"medians of {data['repeats']} alternating runs" in flat
    for name, row in rows.items():
        assert (f"| {name} | {row['median_wall_s']:.2f} | {row['min_wall_s']:.2f} | {row['peak_rss_mib']:.0f} | "
                f"{row['wall_ratio']:.2f} | {row['memory_ratio']:.2f} |") in performance
    assert ", ".join(f"{k} {v:.3f}" for k, v in stages.items()) in performance
    import statistics
    thickness = [r for r in published("notebook_latency")["rows"] if r["notebook"] == "01_thickness_potential.ipynb"]
    fresh = [r for r in thickness if r["solve_s"] > 0]  # (h = 10 was solved before the moves: a cache hit)
    runs = len({r["run"] for r in thickness})
    assert runs >= 3 and len(fresh) == 3 * runs  # (medians of several runs: one run's moves may take 2x another's)
    keys = ("solve_s", "solve_and_view_s", "readout_s", "picture_s")
    median = {v: {k: statistics.median(r[k] for r in fresh if r["value"] == v) for k in keys}
              for v in ("20.0", "12.5", "17.5")}
    spread = {v: {k: (min(r[k] for r in fresh if r["value"] == v), max(r[k] for r in fresh if r["value"] == v))
                  for k in keys[:2]} for v in median}
    for v, m in median.items():  # docs/performance.md's table
        (lo, hi), (vlo, vhi) = spread[v]["solve_s"], spread[v]["solve_and_view_s"]
        assert (f"| {float(v):g} | {m['solve_s']:.2f} ({lo:.2f}-{hi:.2f}) | {m['solve_and_view_s']:.2f} ({vlo:.2f}-{vhi:.2f}) | "
                f"{m['readout_s']:.2f} | {m['picture_s']:.2f} |") in performance
    assert f"Medians of {runs} runs (`--runs {runs}`" in performance
    others = [median["20.0"], median["17.5"]]
    def span(key):  # "a-b", or "a" where the two moves round alike
        low, high = sorted(f"{m[key]:.1f}" for m in others)
        return low if low == high else f"{low}-{high}"

    folded = median["12.5"]  # (its curved elements fold: made finer there)
    assert (f"re-solve {span('solve_s')} s in the kernel, {span('solve_and_view_s')} s with the 3D update, "
            f"{folded['solve_s']:.2f} s ({folded['solve_and_view_s']:.2f} s with it) where a thinner shell's curved "
            f"elements fold and the mesh is made finer there, `mesh.curving = \"local\"`: within the 1.5 s goal "
            f"in the kernel, not with the 3D update where the elements fold, medians of {runs} runs") in flat
    # (README: the goal met in the kernel's median at every move; with the 3D update everywhere but
    # where the elements fold)
    assert all(m["solve_s"] <= 1.5 for m in median.values())
    assert folded["solve_and_view_s"] > 1.5 and all(m["solve_and_view_s"] <= 1.5 for m in others)
    slowest = max(fresh, key=lambda r: r["solve_s"])
    assert (f"the slowest of the {len(fresh)} moves took {slowest['solve_s']:.2f} s in the kernel, "
            f"{max(r['solve_and_view_s'] for r in fresh):.2f} s with the 3D update") in " ".join(performance.split())
    # benchmarks/parallel_meshing.py: docs/performance.md's table, the same mesh both ways
    meshing = published("parallel_meshing")["rows"]
    assert {r["condition"] for r in meshing} == {"quiet", "one busy process"} and all(r["same_mesh"] for r in meshing)
    for r in meshing:
        tets = f"{r['elements']:,}".replace(",", " ")
        assert (f"| {r['condition']} | {r['mesh']} | {tets} | {r['parallel_s']:.2f} | {r['serial_s']:.2f} | "
                f"{r['parallel_over_serial']:.2f} |") in performance, r
    def ratios(condition, bean):
        return [r["parallel_over_serial"] for r in meshing if (r["condition"] == "quiet") == (condition == "quiet")
                and ("bean" in r["mesh"]) == bean]
    small_quiet, (bean_quiet,) = ratios("quiet", False), ratios("quiet", True)
    small_busy, (bean_busy,) = ratios("busy", False), ratios("busy", True)
    # the default (on) wins where meshing takes long, both ways, and loses at most 0.5 s elsewhere
    assert bean_quiet < 1 and bean_busy < 1
    assert all(r["parallel_s"] - r["serial_s"] < 0.5 for r in meshing)
    doc = " ".join(performance.split())
    assert (f"On a quiet machine the task manager takes {min(small_quiet):.2f}-{max(small_quiet):.2f} of the serial time "
            f"on the three ~5 000-tet meshes and {bean_quiet:.2f} on the bean's 43 000. With one busy process beside it, "
            f"{min(small_busy):.2f}-{max(small_busy):.2f} on the small meshes") in doc
    assert f"and {bean_busy:.2f} on the bean" in doc
    assert (f"{min(small_quiet):.2f}-{max(small_quiet):.2f} of the serial time on ~5 000 tets and {bean_quiet:.2f} on "
            f"the bean's 43 000 on a quiet machine, {min(small_busy):.2f}-{max(small_busy):.2f} and {bean_busy:.2f} "
            "beside a busy process") in flat

def test_the_middle_surface_lattice_table():
    """docs/performance.md's table of the middle surface on 1, 2 and 3 subdivisions, recomputed on
    the sphere R = 30, h = 15 µm (order 3; the meshes and solves deterministic: the printed
    digits): the error of the mean drift against its closed form falls with the subdivision, and 2
    (the default) is within 0.2 %."""
    from workbench import scene_from_dict
    doc = (ROOT / "docs" / "performance.md").read_text()
    errors = {}
    for sub in (3, 2, 1):
        scene = scene_from_dict({"kind": "sphere", "order": 3, "geometry": {"R": 30.0, "h": 15.0},
                                 "mesh": {"min_layers": 1}, "viz": {"subdivision": sub}, "needs": ["middle_surface"]})
        summary = run_scene(scene, StageCache(), progress=False).summary()
        mean, exact = summary["mid_surface"]["mean_drift_over_h"], scene.geometry.exact_mean_drift_over_h()
        errors[sub] = abs(mean / exact - 1)
        name = f"{sub} (the default)" if sub == 2 else str(sub)
        assert (f"| {name} | {mean:.6f} | {100 * errors[sub]:.2f} % | {summary['normal_angle_deg']['mean']:.3f} |"
                in doc), sub
    assert errors[3] < errors[2] < 2e-3 < errors[1]


def test_the_max_normal_angle_grows_with_the_lattice():
    """docs/theory.md §8 (Fig. 5): the max angle of n0 is a max over the surface's vertices and grows
    with the subdivision, the mean settles and the max drift stays (the sphere_kh point R = 60 µm,
    recomputed: deterministic meshes and solves, the printed digits)."""
    theory = " ".join((ROOT / "docs" / "theory.md").read_text().split())
    scene = load_scene(GEOMETRIES / "sphere.toml", ["order=3", "mesh.min_layers=2", "mesh.maxh=30.0", "geometry.R=60.0",
                                                    "geometry.h=15.0", "needs=['middle_surface']"])
    cache, angles, drifts = StageCache(), [], []
    for sub in (1, 2, 3, 4):
        middle = run_scene(scene.replace(viz=dataclasses.replace(scene.viz, subdivision=sub)), cache,
                           progress=False).middle_surface
        angles.append(middle.normal_angle_deg)
        drifts.append(middle.drift["max_drift_over_h"])
    maxima = ", ".join(f"{a['max']:.2f}°" for a in angles)
    means = ", ".join(f"{a['mean']:.3f}°" for a in angles[:2]) + ", " + ", ".join(f"{a['mean']:.4f}°" for a in angles[2:])
    assert f"`sphere_kh` (order 3) {maxima} at 1–4 subdivisions" in theory
    assert f"settles ({means})" in theory
    assert all(f"{d:.4f} h" == f"{drifts[0]:.4f} h" for d in drifts) and f"stays at {drifts[0]:.4f} h" in theory
    assert angles[3]["max"] > angles[2]["max"] > angles[1]["max"] and angles[3]["mean"] < angles[1]["mean"]


def _mesh_optimization_table_row(r):
    tets = f"{r['elements']:,}".replace(",", " ")
    if r["generation"]["regenerations"]:
        tets += f" (generated {r['generation']['regenerations'] + 1} times)"
    errors = [f"{e['capacitance_rel_error']:.2e}" if "capacitance_rel_error" in e else "not solved"
              for e in (r["errors"][str(p)] for p in (2, 3, 4, 5))]
    name = f"{r['optimize_steps']} (Netgen's)" if r["optimize_steps"] == 3 else str(r["optimize_steps"])
    return f"| {name} | {r['generate_s']:.3f} | {tets} | {r['min_jacobian_ratio']:.3f} | " + " | ".join(errors) + " |"


def test_mesh_optimization_numbers_are_the_benchmarks():
    """docs/performance.md's table and the default scene's comment, read back from
    mesh_optimization.json: one pass meshes faster than Netgen's three at an error no larger than
    1.05x theirs at any order (P4: 2.31e-7 against 2.29e-7), and none folds the curved elements."""
    data = published("mesh_optimization")
    rows = {r["optimize_steps"]: r for r in data["rows"]}
    performance = (ROOT / "docs" / "performance.md").read_text()
    comment = " ".join(line.lstrip("# ") for line in (GEOMETRIES / "ellipsoid.toml").read_text().splitlines()
                       if line.startswith("#"))
    for r in rows.values():
        assert _mesh_optimization_table_row(r) in performance, r["optimize_steps"]
    one, three, none = rows[1], rows[3], rows[0]
    assert one["generate_s"] < 0.8 * three["generate_s"]
    for p in ("2", "3", "4", "5"):
        assert one["errors"][p]["capacitance_rel_error"] <= 1.05 * three["errors"][p]["capacitance_rel_error"], p
        assert one["errors"][p]["generation"]["regenerations"] == 0
        assert (f"P{p} {one['errors'][p]['capacitance_rel_error']:.{3 if p == '4' else 2}g} / "
                f"{three['errors'][p]['capacitance_rel_error']:.{3 if p == '4' else 2}g}").replace("e-0", "e-") in comment
    def tets(n):
        return f"{n:,}".replace(",", " ")
    assert (f"the mesh in {one['generate_s']:.2f} s instead of {three['generate_s']:.2f} s, "
            f"{tets(one['elements'])} tetrahedra instead of {tets(three['elements'])}") in comment
    assert none["generation"]["regenerations"] > 0 and all("not_solved" in e for e in none["errors"].values())
    assert f"up to {tets(none['elements'])} tetrahedra" in comment
    ratio = one["generate_s"] / three["generate_s"]
    assert f"{ratio:.2f}x the meshing time, the same error" in " ".join((ROOT / "README.md").read_text().split())
    assert (f"The mesh takes {one['generate_s']:.2f} s instead of {three['generate_s']:.2f} s\n  ({ratio:.2f}x)"
            in performance)
    # notebook 01's slider: one pass never generates the mesh again where three do not
    for entry in data["slider"]:
        assert entry["1"]["regenerations"] <= entry["3"]["regenerations"], entry["h_um"]


@pytest.mark.slow
def test_mesh_optimization_rows_recomputed():
    """mesh_optimization.json's meshes (the same Netgen parameters: the same tetrahedra) and its P2
    and P3 errors on one, two and three passes (the solves converged: 1 % of the error)."""
    bench = benchmark("mesh_optimization")
    from workbench.meshing import mesh_scene
    scene = load_scene(GEOMETRIES / "ellipsoid.toml", ["needs=['thickness_potential']"])
    c_ref = published("thickness")["reference"]["capacitance"]
    for r in published("mesh_optimization")["rows"]:
        if r["optimize_steps"] == 0:
            continue  # (five Netgen runs, 19 s: its count is the 4-regeneration path's, checked above)
        at_steps = bench.with_steps(scene, r["optimize_steps"])
        assert mesh_scene(at_steps).mesh.ne == r["elements"]
        for p in ("2", "3"):
            res = run_scene(at_steps.replace(order=int(p)), StageCache(), progress=False)
            assert res.thickness_potential.ndof == r["errors"][p]["ndof"]
            error = abs(res.thickness_potential.capacitance / c_ref - 1)
            assert error == pytest.approx(r["errors"][p]["capacitance_rel_error"], rel=0.01)


# ---------------------------------------------------------------------------------------------
# benchmarks/results/surfaces.json: the Table 1 ellipsoid from triangulated surfaces


def _check_surfaces_row(row, tmp_path):
    bench = benchmark("surfaces")
    files, edge, count = bench.write_surfaces(row["subdivisions"], str(tmp_path))
    assert (edge, count) == (pytest.approx(row["median_edge_um"], rel=1e-12), row["triangles"])
    got = bench.run({**files, "h": bench.H}, "surfaces", row["curved"])
    c_ref = published("surfaces")["reference_csg"]["capacitance"]
    assert got["ne"] == row["ne"] and got["ndof"] == row["ndof"]
    assert got["capacitance"] == pytest.approx(row["capacitance"], rel=1e-9)
    assert abs(got["capacitance"] / c_ref - 1) == pytest.approx(row["capacitance_rel_error"], rel=0.01)
    for key in ("boundary_to_exact_um", "mean_drift_over_h", "n0_angle_max_deg"):
        assert got[key] == pytest.approx(row[key], rel=0.01), key


def _surfaces_rows(cheap: bool):
    # the k = 3 curved row in the default suite (4 s), the others under -m slow
    return [r for r in published("surfaces")["rows"] if (r["subdivisions"] == 3 and r["curved"]) == cheap]


@pytest.mark.parametrize("row", _surfaces_rows(True), ids=lambda r: f"k{r['subdivisions']} curved={r['curved']}")
def test_surfaces_benchmark_row(row, tmp_path):
    _check_surfaces_row(row, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("row", _surfaces_rows(False), ids=lambda r: f"k{r['subdivisions']} curved={r['curved']}")
def test_surfaces_benchmark_other_row(row, tmp_path):
    _check_surfaces_row(row, tmp_path)


def test_readme_surfaces_table_is_the_benchmark():
    """README's accuracy table of the triangulated Table 1 ellipsoid, read back from surfaces.json
    (two significant digits, the drift to 3 decimals, the angle to 0.01°)."""
    data = published("surfaces")
    readme = (ROOT / "README.md").read_text()

    def two(x):
        return np.format_float_positional(x, precision=2, fractional=False, unique=False).rstrip(".")

    def exp(x):
        mantissa, exponent = f"{x:.1e}".split("e")
        return f"{mantissa}e{int(exponent)}"

    ref = data["reference_csg"]
    assert (f"| mean drift/h (CSG {ref['mean_drift_over_h']:.4f}) | max n0 angle (CSG "
            f"{ref['n0_angle_max_deg']:.2f}°) |") in readme
    rows = {(r["subdivisions"], r["curved"]): r for r in data["rows"]}
    for k in (2, 3, 4, 5):
        curved, straight = rows[k, True], rows[k, False]
        triangles = f"{curved['triangles']:,}".replace(",", " ")
        assert (f"| {triangles} | {two(curved['median_edge_um'])} µm | {exp(curved['capacitance_rel_error'])} | "
                f"{exp(straight['capacitance_rel_error'])} | {two(curved['boundary_to_exact_um'])} µm | "
                f"{curved['mean_drift_over_h']:.3f} | {curved['n0_angle_max_deg']:.2f}° |") in readme, k


def test_surfaces_benchmark_reference():
    """The CSG run the table is measured against is the README default scene's mesh and order."""
    ref = published("surfaces")["reference_csg"]
    thickness_ref = published("thickness")["reference"]["capacitance"]
    assert abs(ref["capacitance"] / thickness_ref - 1) == pytest.approx(2.29e-7, rel=0.01)


# ---------------------------------------------------------------------------------------------
# morphogenesis: benchmarks/results/furrow.json (what limits the ventral furrow)

def _furrow_curve(label):
    return next(c for c in published("furrow")["curves"] if c["curve"] == label)


def test_readme_furrow_numbers_are_the_benchmarks():
    """README's and docs/theory.md §7.4's furrow numbers, read back from furrow.json: the paper's
    model (contact + hard yolk) stable and shallow, K = 10 Pa folded past 1 h, K = 100 Pa shallow,
    contact alone stopped at a limit point."""
    hard = _furrow_curve("svk contact+yolk")
    best = max(hard["rows"], key=lambda r: r["depth_um"])
    assert round(best["depth_um"], 1) == 2.2 and round(best["apical_shortening_percent"]) == 52
    assert min(r["lowest_h2_over_E"] for r in hard["rows"]) > 5e-3  # no instability to pass
    soft = _furrow_curve("svk contact+yolk K=10 Pa")
    assert soft["stopped"] == "completed" and round(soft["rows"][-1]["depth_over_h"], 2) == 1.29
    assert all(r["lowest_h2_over_E"] > 0 for r in soft["rows"])
    assert round(_furrow_curve("svk contact+yolk K=100 Pa")["max_depth_over_h"], 2) == 0.34
    contact = _furrow_curve("svk contact")
    assert contact["stopped"].startswith("limit point")
    assert round(contact["max_depth_over_h"], 1) == 1.8
    # the hard yolk, not SVK, holds the furrow: neo-Hookean completes, stable and shallower still
    neo = _furrow_curve("neo-Hookean contact+yolk")
    assert neo["stopped"] == "completed" and neo["end_shortening_percent"] == pytest.approx(60.0)
    assert round(neo["rows"][-1]["depth_um"], 2) == 0.76 and round(neo["max_depth_over_h"], 2) == 0.05
    assert min(r["lowest_h2_over_E"] for r in neo["rows"][1:]) > 6.5e-3
    neo_contact = _furrow_curve("neo-Hookean contact")
    assert neo_contact["stopped"].startswith("limit point") and "-0.0627" in neo_contact["stopped"]
    assert round(neo_contact["max_depth_over_h"], 2) == 1.22 and round(neo_contact["end_shortening_percent"]) == 46
    # neither constraint alone holds it: the hard yolk without the membrane folds it, stable
    yolk = _furrow_curve("svk yolk")
    best = max(yolk["rows"], key=lambda r: r["depth_over_h"])
    assert yolk["stopped"] == "completed" and round(best["depth_over_h"], 2) == 1.31
    assert round(best["apical_shortening_percent"], 1) == 52.5 and min(r["lowest_h2_over_E"] for r in yolk["rows"]) > 1.5e-3
    free = _furrow_curve("svk free")
    assert free["stopped"] == "completed" and round(free["max_depth_over_h"], 2) == 6.05
    # apico-basal elongation with both: the region stays at the surface (outward by at most 0.13 µm)
    ab = [_furrow_curve(f"svk contact+yolk alpha_ab={a}") for a in ("0.25", "0.5")]
    assert [c["stopped"] for c in ab] == ["inversion", "Newton budget"]
    assert [round(c["end_shortening_percent"]) for c in ab] == [48, 40]
    assert all(-0.13 <= r["depth_um"] <= 1e-9 for c in ab for r in c["rows"])
    # the 14-point bulk quadrature (docs/theory.md §7.7): the default scene's path folds half as deep
    # again, every state stable; the hard yolk still holds the furrow at the surface
    accurate = _furrow_curve("svk contact+yolk K=10 Pa, quadrature +2")
    assert accurate["stopped"] == "completed"
    # the default scene's path: its yolk, its bulk and contact rules (vfi_bean.toml)
    default = load_scene(GEOMETRIES / "vfi_bean.toml").mechanics
    assert accurate["overrides"][-3:] == [f"mechanics.yolk_bulk_modulus={default.yolk_bulk_modulus}",
                                          f"mechanics.quadrature_bonus={default.quadrature_bonus}",
                                          f"mechanics.contact_quadrature_bonus={default.contact_quadrature_bonus}"]
    assert round(accurate["rows"][-1]["depth_um"], 1) == 28.8 and round(accurate["rows"][-1]["depth_over_h"], 2) == 1.92
    assert round(accurate["rows"][-1]["yolk_pressure_Pa"] / 10.0, 3) == 0.067  # |dV|/V0 = p/K
    assert min(r["lowest_h2_over_E"] for r in accurate["rows"]) > 4e-3
    assert accurate["rows"][-1]["depth_um"] > 1.4 * soft["rows"][-1]["depth_um"]
    neo_accurate = _furrow_curve("neo-Hookean contact+yolk, quadrature +2")
    assert neo_accurate["stopped"] == "completed" and round(neo_accurate["rows"][-1]["depth_um"], 2) == 0.96
    assert round(neo_accurate["max_depth_over_h"], 3) == 0.064


def _newton_row(scene, variant):
    return next(r for r in published("newton")["rows"] if r["scene"] == scene and r["variant"] == variant)


def test_readme_newton_numbers_are_the_benchmarks():
    """README's Newton speed table, read back from newton.json (the timings are the benchmark's,
    measured in one run; what a test can check is that README quotes them and that every variant
    solves the same problem: the same iterations, the depth to 1e-12 relative)."""
    hard, folded = "vfi_bean_hard_yolk", "vfi_bean"
    rows = [r for r in published("newton")["rows"] if r["scene"] == hard]
    # (the hard yolk has NGSolve's quadrature already: its last variant repeats the default)
    assert {r["variant"] for r in rows} == {"umfpack", "cached", "bordered", "in_assembly", "closed_form",
                                            "closed_form_ngsolve_quadrature"}
    assert {r["iterations"] for r in rows} == {44} and {r["quadrature_bonus"] for r in rows} == {0}
    assert max(r["depth_um"] for r in rows) - min(r["depth_um"] for r in rows) < 1e-12 * rows[0]["depth_um"]
    fast, symbolic, whole = (_newton_row(hard, v) for v in ("closed_form", "bordered", "umfpack"))
    readme = (ROOT / "README.md").read_text()

    def cells(row):
        p = row["per_iteration_s"]
        return (f"{row['iterations']} | {row['seconds_per_iteration']:.2f} ({p['linearize']:.2f}, {p['factorize']:.2f})"
                f" | {row['load_path_s']:.1f} s |")
    assert cells(fast) in readme and cells(_newton_row(folded, "closed_form")) in readme
    assert cells(_newton_row(folded, "closed_form_ngsolve_quadrature")) in readme
    for scene in (hard, folded):  # the previous default, the bulk evaluated inside NGSolve's assembly
        assert f"| closed form inside the assembly, bordered | {cells(_newton_row(scene, 'in_assembly'))}" in readme
    assert f"| 44 | {symbolic['seconds_per_iteration']:.2f} ({symbolic['per_iteration_s']['linearize']:.2f}, " in readme
    assert f"| 44 | {whole['seconds_per_iteration']:.2f} | {whole['load_path_s']:.1f} s |" in readme
    default = _newton_row(folded, "closed_form")
    ngsolve = _newton_row(folded, "closed_form_ngsolve_quadrature")
    assert default["quadrature_bonus"] == 2 and ngsolve["quadrature_bonus"] == 0
    assert (default["iterations"], ngsolve["iterations"]) == (73, 69)
    assert round(default["load_path_s"] / ngsolve["load_path_s"], 2) == 1.08
    assert "The 14-point quadrature now costs 1.08x per\npath" in readme
    theory = " ".join((ROOT / "docs" / "theory.md").read_text().split())
    assert (f"the matrix takes {default['per_iteration_s']['linearize']:.2f} s against "
            f"{ngsolve['per_iteration_s']['linearize']:.2f} s, and the path 1.08x the time") in theory
    performance = " ".join((ROOT / "docs" / "performance.md").read_text().split())
    lin = default["per_iteration_s"]["linearize"] / ngsolve["per_iteration_s"]["linearize"]
    assert f"the points (the section below), {lin:.2f}x and 1.08x (newton.json)" in performance
    before = {scene: _newton_row(scene, "in_assembly")["load_path_s"] for scene in (hard, folded)}
    assert (f"the folded furrow goes from {before[folded]:.1f} to {default['load_path_s']:.1f} s "
            f"({before[folded] / default['load_path_s']:.2f}x) and the hard yolk from {before[hard]:.1f} to "
            f"{fast['load_path_s']:.1f} s ({before[hard] / fast['load_path_s']:.2f}x;") in performance
    assert f"took the path from {before[folded]:.1f} to {default['load_path_s']:.1f} s in one run" in theory
    assert round(ngsolve["depth_um"], 1) == 19.3 and round(default["depth_um"], 1) == 28.8
    assert default["depth_um"] == pytest.approx(_newton_row(folded, "bordered")["depth_um"], rel=1e-12)
    assert default["depth_um"] == pytest.approx(_newton_row(folded, "in_assembly")["depth_um"], rel=1e-12)
    speed_up = published("newton")["speed_up_closed_form"]
    assert (round(speed_up[hard], 1), round(speed_up[folded], 1)) == (3.6, 7.0)
    at_points = published("newton")["speed_up_at_points"]
    assert (round(at_points[hard], 2), round(at_points[folded], 2)) == (1.17, 1.52)
    assert "folded path is 1.52x faster than inside the assembly, and the hard-yolk path\n1.17x" in readme
    # the machine factor README states: the same UMFPACK and in-assembly paths as the earlier table
    in_assembly = _newton_row(hard, "in_assembly")
    assert (round(whole["load_path_s"], 1), round(in_assembly["load_path_s"], 1)) == (168.6, 36.5)
    assert "44.8 s there and 168.6 s here, the same closed form inside the assembly 12.9 s\nand 36.5 s" in readme
    factors = (round(in_assembly["load_path_s"] / 12.9, 1), round(whole["load_path_s"] / 44.8, 1))
    assert f"a VM {factors[0]}–{factors[1]}x slower" in readme
    # README's estimate for the earlier machine: the default folded path divided by the two factors
    assert (f"{default['load_path_s'] / factors[1]:.0f}–{default['load_path_s'] / factors[0]:.0f} s by the two ratios"
            in " ".join(readme.split()))


def test_the_iteration_floor_is_the_benchmarks():
    """README's and docs/performance.md's floor under a Newton iteration, read back from
    iteration_floor.json: the fastest factorization of K alone (NGSolve's or MKL PARDISO's) above
    the issue's 0.15 s per iteration, and the chord iteration's path faster than full Newton's but
    not within 20 s, at the same depth (Newton's tolerance: 1e-8 relative)."""
    floor = published("iteration_floor")
    rows = {(r["library"].split(" (")[0], r["phase"], r.get("threads"), r.get("task_manager")): r["seconds"]
            for r in floor["rows"]}
    ngsolve = rows[("NGSolve sparsecholesky", "numeric factorization (Update)", 2, True)]
    pardiso = rows[("MKL PARDISO", "numeric factorization", None, None)]
    assert floor["fastest_factorization_s"] == min(ngsolve, pardiso, rows[("NGSolve sparsecholesky",
                                                                             "numeric factorization (Update)", 1, False)])
    assert floor["fastest_factorization_s"] > floor["goal_s"]  # the budget is spent before the linearization
    assert floor["iteration_floor_s"] > 4 * floor["goal_s"]
    full, chord, _ = floor["load_paths"]
    assert (full["tangent_reuse"], chord["tangent_reuse"]) == (0.0, 0.5)
    assert full["tangents"] == full["iterations"] and chord["tangents"] < chord["iterations"]
    assert chord["depth_um"] == pytest.approx(full["depth_um"], rel=1e-8)
    assert full["load_path_s"] > chord["load_path_s"] > floor["goal_path_s"]
    # the default path is the default scene's (its iterations are the convergence row's)
    p2 = next(r for r in published("morphogenesis_convergence") if r["scene"] == "vfi_bean"
              and r["discretization"] == "P2, scene mesh")
    assert full["iterations"] == p2["newton"] and full["depth_um"] == pytest.approx(p2["qoi"], rel=1e-8)
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"NGSolve's takes {ngsolve:.3f} s and MKL PARDISO's {pardiso:.3f} s, so an iteration with a new tangent "
            f"costs at least {floor['iteration_floor_s']:.2f} s") in readme
    assert (f"takes the default VFI path in {chord['load_path_s']:.1f} s instead of {full['load_path_s']:.1f} s "
            f"({chord['tangents']} tangents in {chord['iterations']} iterations, the same depth to 8 digits), still "
            f"{chord['load_path_s'] / floor['goal_path_s']:.1f}x the 20 s goal") in readme
    performance = (ROOT / "docs/performance.md").read_text()
    for r in floor["load_paths"]:
        assert (f"| {r['iterations']} | {r['tangents']} | {r['load_path_s']:.1f} | {r['seconds_per_iteration']:.3f} | "
                f"{r['depth_um']:.4f} |") in performance
    for r in floor["rows"]:
        assert f"| {r['library']} | {r['phase']} |" in performance and f"| {r['seconds']:.3f} |" in performance
    joined = " ".join(performance.split())
    assert f"At least {floor['iteration_floor_s']:.2f} s per iteration: the fastest factorization ({floor['fastest_factorization_s']:.3f} s)" in joined
    assert (f"The chord at 0.5 takes {chord['load_path_s'] / full['load_path_s']:.2f}x full Newton's time, the same "
            f"depth to 8 digits. It is still {chord['load_path_s'] / floor['goal_path_s']:.1f}x the 20 s goal") in joined
    assert f"On this VM it gains nothing: {pardiso:.3f} s against {ngsolve:.3f} s" in joined


def test_newton_damping_finding():
    """docs/performance.md's first-step table, read back from newton_damping.json: with and without
    the damping each scene reaches the same equilibrium (Newton to 1e-16 E|Omega| both ways: 1e-12
    relative), only the first two steps differ, the damped paths are newton.json's default ones, and
    the reading quoted (which rule wins where, the plateau, the rises, the hard yolk's slow tail)."""
    rows = published("newton_damping")["rows"]
    doc = " ".join((ROOT / "docs" / "performance.md").read_text().split())  # (its lines joined)
    by = {(r["scene"], r["variant"]): r for r in rows}
    scenes = ("vfi_bean", "vfi_bean_hard_yolk", "gbe_bean")
    for scene in scenes:
        damped, undamped = by[(scene, "damped")], by[(scene, "undamped")]
        assert undamped["value"] == pytest.approx(damped["value"], rel=1e-12)
        assert damped["iterations_per_step"][2:] == undamped["iterations_per_step"][2:]
        for r, label in ((damped, "halvings (the default)"), (undamped, "none")):
            its = r["iterations_per_step"]
            shown = f"`{scene}.toml`" + (" at r = 1, α_z = 1" if scene == "gbe_bean" else "")  # (the GBE's pinned path)
            assert (f"| {shown} | {label} | {r['iterations']} | {its[0]} | {' '.join(map(str, its[1:]))} "
                    f"| {r['load_path_s']:.1f} |") in doc, (scene, label)
    for scene in scenes[:2]:
        assert by[(scene, "damped")]["iterations"] == _newton_row(scene, "closed_form")["iterations"]
    gain = [by[(s, "undamped")]["iterations"] - by[(s, "damped")]["iterations"] for s in scenes]
    assert gain == [-6, 6, -5] and "6 and 5 iterations fewer, 6 more" in doc

    def first_step(scene, variant):
        return by[(scene, variant)]["residuals_first_steps"][0]

    plateau = [r for r in first_step("vfi_bean", "damped") if 1.0e3 <= r < 1.5e3]
    assert f"between 1.0e3 and 1.5e3 for {len(plateau)} iterations" in doc

    def rise(residuals):  # the largest growth of the residual over an earlier iterate's
        return max(b / a for i, a in enumerate(residuals) for b in residuals[i + 1:])
    assert (f"to {int(rise(first_step('gbe_bean', 'undamped')))}x its value on the GBE, "
            f"{round(rise(first_step('vfi_bean', 'undamped')), -1):.0f}x on the furrow and "
            f"{round(rise(first_step('vfi_bean_hard_yolk', 'undamped')), -1):.0f}x on the hard yolk") in doc
    tail = first_step("vfi_bean_hard_yolk", "undamped")[-9:-2]  # (the last two: the quadratic end)
    assert f"({', '.join(f'{r:.2g}' for r in tail)} in its first step)" in doc
    share = by[("vfi_bean", "damped")]["iterations_per_step"][0] / by[("vfi_bean", "damped")]["iterations"]
    assert f"{round(100 * share)} % of the folded furrow's" in doc
    readme = " ".join((ROOT / "README.md").read_text().split())
    folded = by[("vfi_bean", "damped")]
    assert (f"{folded['iterations_per_step'][0]} of the folded path's {folded['iterations']}" in readme
            and f"Without the damping it takes {by[('vfi_bean', 'undamped')]['iterations_per_step'][0]}, "
                f"but the hard-yolk path then needs {gain[1]} more" in readme)


def test_readme_slider_numbers_are_the_benchmarks():
    """README's notebook-06 slider numbers, read back from notebook_latency.json and
    live_answer.json: three half-step moves, one warm increment each, the chord iteration's 8-10
    Newton iterations with 2-3 tangents, readouts within the issue's 5 s; in one process the chord
    0.63x full Newton's median, the same depths; docs/theory.md §7.5's per-move medians."""
    import re
    import statistics
    rows = [r for r in published("notebook_latency")["rows"] if r["notebook"] == "06_morphogenesis.ipynb"]
    assert len(rows) == 3 and all("in 1 increment(s)" in r["readout"] for r in rows)
    its = sorted(int(re.search(r"(\d+) Newton its \((\d+) tangents\)", r["readout"]).group(1)) for r in rows)
    tangents = sorted(int(re.search(r"Newton its \((\d+) tangents\)", r["readout"]).group(1)) for r in rows)
    readme = " ".join((ROOT / "README.md").read_text().split())
    readouts = ", ".join(f"{r['readout_s']:.1f}" for r in rows[:-1]) + f" and {rows[-1]['readout_s']:.1f} s"
    solve = [r["solve_s"] for r in rows]
    assert (f"in one increment of {its[0]}–{its[-1]} iterations with {tangents[0]}–{tangents[-1]} tangents: "
            f"{readouts} from the move to the new readout in Chromium ({min(solve):.1f}–{max(solve):.1f} s of it in "
            f"the kernel's solve") in readme
    assert max(r["readout_s"] for r in rows) <= 5.0  # the issue's goal
    live = published("live_answer")
    medians = live["median_s"]
    assert (f"the chord answers in {medians['chord']:.2f} s (median) against {medians['newton']:.2f} s with a new "
            f"tangent at every iteration (6 in 6), {live['chord_over_newton']:.2f}x") in readme
    assert live["chord_over_newton"] < 0.9
    assert f"the load path from the start takes {live['load_path_s']:.0f} s" in readme
    theory = " ".join((ROOT / "docs/theory.md").read_text().split())
    moves = sorted({r["alpha_ac"] for r in live["rows"]})  # (-0.065, -0.055)
    median = {(v, a): statistics.median(r["seconds"] for r in live["rows"] if r["variant"] == v and r["alpha_ac"] == a)
              for v in ("chord", "newton") for a in moves}
    chord_tangents = [next(r["tangents"] for r in live["rows"] if r["variant"] == "chord" and r["alpha_ac"] == a)
                      for a in moves]
    chord_its = {r["iterations"] for r in live["rows"] if r["variant"] == "chord"}
    assert len(chord_its) == 1
    assert (f"{chord_tangents[0]} and {chord_tangents[1]} tangents in {chord_its.pop()} iterations instead of 6 in 6, "
            f"{median[('chord', moves[0])]:.2f} and {median[('chord', moves[1])]:.2f} s instead of "
            f"{median[('newton', moves[0])]:.2f} and {median[('newton', moves[1])]:.2f} s (medians)") in theory
    for alpha in moves:
        answers = [r for r in live["rows"] if r["alpha_ac"] == alpha]
        depths = [r["depth_um"] for r in answers]
        assert max(depths) - min(depths) < 1e-6 * abs(depths[0])  # the same equilibrium ("7 digits")
        chord = [r for r in answers if r["variant"] == "chord"]
        newton = [r for r in answers if r["variant"] == "newton"]
        assert all(r["tangents"] == r["iterations"] == 6 for r in newton)
        assert all(r["tangents"] < r["iterations"] for r in chord)  # tangents kept


def test_readme_notebook_03_slider_numbers_are_the_benchmarks():
    """README's benchmark list quotes notebook 03's amplitude sliders from notebook_latency.json:
    the medians of the 3D view in the kernel and of the picture in the page per slider, and the
    range of Fig. 2's time in the kernel over the moves."""
    latency = published("notebook_latency")
    medians = [v for k, v in latency["summary"].items() if k.startswith("03_elementary_deformations.ipynb")]
    rows = [r for r in latency["rows"] if r["notebook"] == "03_elementary_deformations.ipynb"]
    assert len(medians) == 2 and {m["kernel_measure"] for m in medians} == {"view_s"} and len(rows) == 6
    kernel = sorted(m["kernel_median_s"] for m in medians)
    picture = sorted(m["picture_median_s"] for m in medians)
    figure = [r["figure_s"] for r in rows]
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"notebook 03's amplitude sliders {kernel[0]:.2f}–{kernel[1]:.2f} s in the kernel for the 3D view "
            f"({min(figure):.2f}–{max(figure):.2f} s for Fig. 2) and {picture[0]:.1f}–{picture[1]:.1f} s to the "
            f"picture in the page") in readme


def _germband_curve(label):
    return next(c for c in published("germband")["curves"] if c["curve"] == label)


def test_readme_germband_numbers_are_the_benchmarks():
    """README's and docs/theory.md §7.4's germ-band numbers, read back from germband.json: SVK stops
    short of alpha_z = 1 with its lowest eigenvalue falling to 0 (a limit point), neo-Hookean
    reaches it with every state stable, the posterior tip shifted 34 µm (6.6 % EL) towards the pole."""
    svk = _germband_curve("svk")
    assert svk["stopped"].startswith("limit point") and svk["end_alpha_z"] < 1.0
    neo = _germband_curve("neo_hookean")
    assert neo["stopped"] == "completed" and neo["end_alpha_z"] == pytest.approx(1.0, rel=1e-12)
    assert all(r["lowest_h2_over_E"] > 0 for r in neo["rows"])
    last = neo["rows"][-1]
    assert round(last["tip_shift_um"]) == -34 and round(last["tip_shift_percent_el"], 1) == -6.6
    assert round(last["tip_percent_el"], 1) == 5.5 and round(neo["rows"][0]["tip_percent_el"], 1) == 12.1
    assert f"{max(r['lowest_h2_over_E'] for r in svk['rows'][1:]):.1e}" == "6.6e-03"
    assert f"{svk['rows'][-1]['lowest_h2_over_E']:.1e}" == "3.0e-03" and svk["end_alpha_z"] == pytest.approx(0.975)
    assert "alpha_z ~1.02" in svk["stopped"]
    # the band's own elongation against what its cells ask for (README, docs/theory.md §7.4)
    assert round(last["band_elongation_percent"], 1) == 31.3 and round(last["band_free_elongation_percent"], 1) == 86.1
    assert round(neo["rows"][0]["band_length_um"]) == 204 and round(last["band_length_um"]) == 269
    peak = max(svk["rows"], key=lambda r: r["band_elongation_percent"])
    assert round(peak["band_elongation_percent"], 1) == 19.1 and peak["alpha_z"] == pytest.approx(0.85)
    assert round(svk["rows"][-1]["band_elongation_percent"], 1) == 18.6
    assert round(svk["rows"][-1]["band_free_elongation_percent"], 1) == 83.9
    readme, theory = (ROOT / "README.md").read_text(), (ROOT / "docs/theory.md").read_text()
    assert all(q in readme for q in ("lengthens 31.3 %", "from 204 to 269 µm", "86.1 %", "SVK peaks at 19.1 %"))
    assert "18.6 % (83.9 %); at most 19.1 %, at α_z = 0.85" in theory and "31.3 % (86.1 %): 204 → 269 µm" in theory



def test_readme_softer_passive_tissue_numbers_are_the_benchmarks():
    """README's and docs/theory.md §7.4's band with the tissue around it softer (r = 0.3, 0.1), read
    back from germband.json: it lengthens more as r falls, every state stable, the tip at r = 0.1
    at the posterior pole."""
    readme, theory = (ROOT / "README.md").read_text(), (ROOT / "docs/theory.md").read_text()
    uniform = _germband_curve("neo_hookean")["rows"][-1]["band_elongation_percent"]
    ends = {}
    for r, band, shift, percent, tip, lowest in ((0.3, "49.3", "50.3", "9.8", "2.4", "1.7e-03"),
                                                (0.1, "64.9", "60.2", "11.7", "0.45", "5.7e-04")):
        curve = _germband_curve(f"neo_hookean_passive_{r:g}")
        assert curve["stopped"] == "completed" and curve["overrides"][-1] == f"mechanics.passive_stiffness={r:g}"
        last = curve["rows"][-1]
        ends[r] = last["band_elongation_percent"]
        assert f"{last['band_elongation_percent']:.1f}" == band and f"{-last['tip_shift_um']:.1f}" == shift
        assert f"{-last['tip_shift_percent_el']:.1f}" == percent
        assert f"{last['tip_percent_el']:.{len(tip) - 2}f}" == tip
        assert f"{min(row['lowest_h2_over_E'] for row in curve['rows']):.1e}" == lowest
        assert f"{band} % (86.1 %)" in theory and f"−{shift} µm ({percent} % EL), to {tip} % EL" in theory
        assert f"μ h²/E ≥ {float(lowest):.1e}".replace("e-0", "e-") in theory
    assert uniform < ends[0.3] < ends[0.1] < 86.1
    assert ("lengthens 49.3 % at r = 0.3 and\n64.9 % at r = 0.1" in readme
            and "moves 60.2 µm and stands at 0.45 % EL" in readme)


def test_readme_doubled_band_numbers_are_the_benchmarks():
    """README's and docs/theory.md §7.4's doubled band, read back from germband.json: on the softest
    tissue (r = 0.1) on to alpha_z = 2 the band's own elongation crosses 100 % between alpha_z = 1.5
    and 1.6, every state stable, min det F >= 0.75, and its tip reaches the pole and comes back
    (its z grows again past it)."""
    readme = " ".join((ROOT / "README.md").read_text().split())
    theory = (ROOT / "docs/theory.md").read_text()
    curve = _germband_curve("neo_hookean_passive_0.1_to_alpha_z_2")
    assert curve["stopped"] == "completed" and curve["target_alpha_z"] == 2.0
    by = {round(r["alpha_z"], 4): r for r in curve["rows"]}
    assert by[1.5]["band_elongation_percent"] < 100 < by[1.6]["band_elongation_percent"]
    last, pole = curve["rows"][-1], min(curve["rows"], key=lambda r: r["tip_percent_el"])
    assert round(pole["alpha_z"], 4) == 1.1 and last["tip_percent_el"] > 50 * pole["tip_percent_el"]
    assert last["alpha_theta"] == pytest.approx(-2 / 3, rel=1e-12)
    quoted = (f"lengthens {by[1.5]['band_elongation_percent']:.1f} % at α_z = 1.5 and "
              f"{by[1.6]['band_elongation_percent']:.1f} % at α_z = 1.6 "
              f"({last['band_elongation_percent']:.1f} % at 2, against its cells' "
              f"{last['band_free_elongation_percent']:.1f} %)")
    assert quoted in readme
    lowest = min(r["lowest_h2_over_E"] for r in curve["rows"])
    assert f"(μ h²/E ≥ {lowest:.1e})".replace("e-0", "e-") in readme and lowest > 0
    assert min(r["min_det_F"] for r in curve["rows"]) >= 0.75 and "min det F stays at or above 0.75" in readme
    assert (f"reaches the posterior pole ({pole['tip_percent_el']:.2f} % EL at α_z = 1.1)" in readme
            and f"to {last['tip_percent_el']:.1f} % EL at α_z = 2" in readme)
    assert (f"| to the pole ({pole['tip_percent_el']:.2f} % EL at α_z = 1.1), then back to "
            f"{last['tip_percent_el']:.1f} % EL ({last['tip_shift_um']:.1f} µm) | "
            f"{by[1.6]['band_elongation_percent']:.1f} % at α_z = 1.6, {last['band_elongation_percent']:.1f} % at 2 "
            f"({last['band_free_elongation_percent']:.1f} %) | completed, μ h²/E ≥ {lowest:.1e}".replace("e-0", "e-")
            .replace("(-", "(−") in theory)


def test_readme_default_gbe_scene_numbers_are_the_benchmarks():
    """README's and docs/theory.md §7.4's default GBE scene, read back from germband.json (curve
    default_scene_alpha_z_1.8, the scene's own path: tests/test_morphogenesis.py runs the scene
    against it): the band doubles, det Fa = 1 at the end, every state stable, the tip over the pole;
    and the iterations per load step README quotes for each tissue."""
    readme = " ".join((ROOT / "README.md").read_text().split())
    theory = (ROOT / "docs/theory.md").read_text()
    curve = _germband_curve("default_scene_alpha_z_1.8")
    scene = load_scene(GEOMETRIES / "gbe_bean.toml")
    bench = benchmark("germband")
    # the curve is the scene's path: the same scene but for the benchmark's floor on the halvings,
    # which this path never reaches (its smallest increment is above both floors)
    rows = curve["rows"]
    same_floor = [f"mechanics.min_step={scene.mechanics.min_step!r}"]
    assert load_scene(GEOMETRIES / "gbe_bean.toml", bench.BASE + curve["overrides"] + same_floor) == scene
    smallest = min(b["load"] - a["load"] for a, b in zip(rows, rows[1:]))
    assert smallest > max(scene.mechanics.min_step, load_scene(GEOMETRIES / "gbe_bean.toml", bench.BASE).mechanics.min_step)
    last, pole = rows[-1], min(rows, key=lambda r: r["tip_percent_el"])
    assert curve["stopped"] == "completed" and (1 + last["alpha_z"]) * (1 + last["alpha_theta"]) == pytest.approx(1.0)
    doubled = next(r for r in rows if r["band_elongation_percent"] > 100)
    before = rows[rows.index(doubled) - 1]
    lowest = min(r["lowest_h2_over_E"] for r in rows)
    assert lowest > 0 and min(r["min_det_F"] for r in rows) >= 0.76
    quoted = (f"The band lengthens {last['band_elongation_percent']:.1f} %, from {rows[0]['band_length_um']:.0f} to "
              f"{last['band_length_um']:.0f} µm (its cells alone {last['band_free_elongation_percent']:.1f} %); it passes "
              f"100 % at α_z = {doubled['alpha_z']:.2f} ({doubled['band_elongation_percent']:.1f} %). Its tip moves "
              f"{-pole['tip_shift_um']:.1f} µm to the posterior pole ({pole['tip_percent_el']:.2f} % EL at α_z = "
              f"{pole['alpha_z']:.2f}) and then over it, onto the dorsal side: its z ends at {last['tip_percent_el']:.1f} % EL, "
              f"{-last['tip_shift_um']:.1f} µm ({-last['tip_shift_percent_el']:.1f} % EL) from where it started. Every "
              f"state is stable (μ h²/E ≥ {lowest:.1e}), min det F stays at or above 0.76").replace("e-0", "e-")
    assert quoted in readme
    total = sum(r["newton_iterations"] for r in rows)
    uniform = sum(r["newton_iterations"] for r in _germband_curve("neo_hookean")["rows"])
    assert (f"The path takes {total} Newton iterations, {total / uniform:.1f}x the {uniform} of the uniform "
            f"tissue's path to α_z = 1") in readme
    assert (f"({pole['tip_percent_el']:.2f} % EL at α_z = {pole['alpha_z']:.2f}), then back to {last['tip_percent_el']:.2f} % EL "
            f"({last['tip_shift_um']:.1f} µm) | {doubled['band_elongation_percent']:.1f} % at α_z = {doubled['alpha_z']:.2f}, "
            f"{last['band_elongation_percent']:.1f} % at 1.8 ({last['band_free_elongation_percent']:.1f} %) | completed, "
            f"μ h²/E ≥ {lowest:.1e} |").replace("e-0", "e-").replace("(-", "(−") in theory
    assert (f"between α_z = {before['alpha_z']:.2f} ({before['band_elongation_percent']:.1f} %) and "
            f"{doubled['alpha_z']:.2f} ({doubled['band_elongation_percent']:.1f} %)") in " ".join(theory.split())

    def after_first(label):  # the range of Newton iterations over the load steps after the first
        its = [r["newton_iterations"] for r in _germband_curve(label)["rows"][2:]]
        return f"{min(its)} to {max(its)}"
    assert (f"{after_first('neo_hookean')} at r = 1, {after_first('neo_hookean_passive_0.3')} at r = 0.3, "
            f"{after_first('neo_hookean_passive_0.1')} at r = 0.1 (germband.json") in readme
    performance = " ".join((ROOT / "docs/performance.md").read_text().split())
    assert (f"{after_first('neo_hookean')} iterations at r = 1, {after_first('neo_hookean_passive_0.3')} at r = 0.3 "
            f"and {after_first('neo_hookean_passive_0.1')} at r = 0.1") in performance
    assert (f"The default scene takes {after_first('default_scene_alpha_z_1.8')} after its first, "
            f"{sum(r['newton_iterations'] for r in rows)} in all") in performance


@pytest.mark.slow
@pytest.mark.parametrize("label", [c["curve"] for c in published("germband")["curves"]])
def test_germband_benchmark_curve(label):
    """A curve of benchmarks/germband.py recomputed: the same path to the Newton tolerance."""
    bench = benchmark("germband")
    row = _germband_curve(label)
    new = bench.run_curve(label, bench.CURVES[label], StageCache())
    assert [r["load"] for r in new["rows"]] == pytest.approx([r["load"] for r in row["rows"]], rel=1e-12)
    assert [r["tip_shift_um"] for r in new["rows"]] == pytest.approx([r["tip_shift_um"] for r in row["rows"]],
                                                                      rel=1e-5, abs=1e-6)
    assert ([r["band_elongation_percent"] for r in new["rows"]]
            == pytest.approx([r["band_elongation_percent"] for r in row["rows"]], rel=1e-5, abs=1e-6))
    assert new["stopped"] == row["stopped"]


@pytest.mark.slow
@pytest.mark.parametrize("label", [c["curve"] for c in published("furrow")["curves"]])
def test_furrow_benchmark_curve(label):
    """A curve of benchmarks/furrow.py recomputed: the same path (deterministic mesh, same steps) to
    the Newton tolerance; depths compared to 1e-5 as in the convergence rows above."""
    bench = benchmark("furrow")
    row = _furrow_curve(label)
    group = next(g for g, curves in bench.CURVES.items() if any(c[0] == label for c in curves))
    label_, overrides, contact, volume = next(c for c in bench.CURVES[group] if c[0] == label)
    new = bench.run_curve(label_, overrides, contact, volume, StageCache())
    assert [r["load"] for r in new["rows"]] == pytest.approx([r["load"] for r in row["rows"]], rel=1e-12)
    assert [r["depth_um"] for r in new["rows"]] == pytest.approx([r["depth_um"] for r in row["rows"]], rel=1e-5, abs=1e-6)


# ---------------------------------------------------------------------------------------------
# error against run time (benchmarks/error_vs_time.py): goal G-P3 on the hardest scene

def _error_vs_time_scene(name, strategies, max_steps=None):
    """The benchmark's study of scene ``name``, for ``strategies`` only (and at most ``max_steps``
    adaptive steps), recomputed."""
    from workbench import scene_from_dict
    from workbench.studies import convergence_study

    bench = benchmark("error_vs_time")
    study = dict(bench.STUDY, kind="all", **bench.EXTRA.get(name, {}))
    if max_steps is not None:
        study["max_steps"] = max_steps
    scene = scene_from_dict(dict(bench.SCENES[name], study=study))
    return convergence_study(scene, strategies, progress=lambda *_: None)


def _check_study_rows(new, stored):
    assert [r["ndof"] for r in new] == [r["ndof"] for r in stored]
    assert [r["order"] for r in new] == [r["order"] for r in stored]
    for a, b in zip(new, stored):
        # the same meshes and orders; the true error of a direct (hp: condensed) solve to 1e-9
        assert a["error_h1"] == pytest.approx(b["error_h1"], rel=1e-6)


@pytest.mark.slow  # 18 s; the default suite reads the G-P3 table back (test_g_p3_*) and keeps near its 10 min
def test_g_p3_hp_rows_of_the_tight_theta_scene():
    """The hp rows of error_vs_time.json on the hardest scene, up to the first one below the
    relative energy error 1e-6 (step 3, 43 739 dofs), recomputed: the same dofs, orders and errors."""
    stored = [r for r in published("error_vs_time")["ellipsoid_theta_tight"]["rows"] if r["strategy"] == "hp"]
    new = _error_vs_time_scene("ellipsoid_theta_tight", ("hp",), max_steps=4)
    _check_study_rows(new, stored[:4])
    assert new[-1]["error_h1"] ** 2 / new[-1]["energy"] <= 1e-6


@pytest.mark.slow  # uniform p to order 7 (445 039 dofs): ~3 min with its estimates
def test_g_p3_uniform_p_rows_of_the_tight_theta_scene():
    stored = [r for r in published("error_vs_time")["ellipsoid_theta_tight"]["rows"] if r["strategy"] == "p"]
    _check_study_rows(_error_vs_time_scene("ellipsoid_theta_tight", ("p",)), stored)


def test_g_p3_verdict_follows_the_stored_rows():
    """The G-P3 table of error_vs_time.json (and README's quote of it) is what the stored rows give:
    hp against the uniform strategy that reaches each target first."""
    bench = benchmark("error_vs_time")
    report = published("error_vs_time")["ellipsoid_theta_tight"]
    times = bench.time_to(report["rows"])
    assert times == report["time_to"]
    assert bench.g_p3(times) == report["g_p3"]
    g = report["g_p3"]["1e-06"]
    assert g["met"] and g["best_uniform"] == "p"
    readme = (ROOT / "README.md").read_text()
    hp, p = times["hp"]["1e-06"], times["p"]["1e-06"]
    quote = (f"{hp['ndof']:,} dofs in {hp['wall_s']:.1f} s against uniform p's {p['ndof']:,} in "
             f"{p['wall_s']:.1f} s").replace(",", " ")
    text = " ".join(readme.split())
    assert quote in text
    far = report["time_to"]
    assert (f"to 1e-8 with {far['hp']['1e-08']['ndof']:,} dofs in {far['hp']['1e-08']['wall_s']:.1f} s against "
            f"{far['p']['1e-08']['ndof']:,} in {far['p']['1e-08']['wall_s']:.1f} s").replace(",", " ") in text
    ratios = {t: report["g_p3"][t] for t in ("1e-04", "1e-06", "1e-08")}
    assert (f"({ratios['1e-06']['dof_ratio']:.1f}x fewer dofs, {ratios['1e-06']['time_ratio']:.1f}x faster)"
            f"") in text
    assert f"({ratios['1e-08']['dof_ratio']:.1f}x, {ratios['1e-08']['time_ratio']:.1f}x)" in text
    # at 1e-4 the verdict hangs on which uniform strategy comes first: README says so
    near, p_near = ratios["1e-04"], far["p"]["1e-04"]
    assert near["met"] and near["best_uniform"] == "h"
    p_dofs = f"{p_near['ndof']:,}".replace(",", " ")
    assert (f"at 1e-4 too in this run ({near['dof_ratio']:.1f}x fewer dofs than uniform h, {near['time_ratio']:.1f}x "
            f"faster), but only because h reached it {p_near['wall_s'] - far['h']['1e-04']['wall_s']:.1f} s before p, "
            f"whose {p_dofs} dofs are {p_near['ndof'] / far['hp']['1e-04']['ndof']:.1f}x hp's") in text
    assert p_near["ndof"] < 3 * far["hp"]["1e-04"]["ndof"]  # (against p: not met)


def test_readme_error_vs_time_verdicts_are_the_benchmark():
    """README's verdicts on the smooth scenes: uniform h or p first at every target, the times p
    needs to 1e-6, hp's dof and time ratios there, and adaptive h's dofs against uniform h."""
    text = " ".join((ROOT / "README.md").read_text().split())
    report = published("error_vs_time")
    smooth = ("ellipsoid", "bean", "ellipsoid_theta")
    for name in smooth:
        for target, g in report[name]["g_p3"].items():
            assert g is None or not g["met"]
            if g is not None and target != "1e-04":
                assert g["best_uniform"] == "p"
    p_times = [report[n]["time_to"]["p"]["1e-06"]["wall_s"] for n in smooth]
    assert (f"p reaches 1e-6 on the Table 1 ellipsoid in {p_times[0]:.1f} s, on the bean in {p_times[1]:.1f} s "
            f"and for Vθ at openings 0.95 a in {p_times[2]:.1f} s") in text
    dofs = [report[n]["g_p3"]["1e-06"]["dof_ratio"] for n in smooth]
    times = [1 / report[n]["g_p3"]["1e-06"]["time_ratio"] for n in smooth]
    assert (f"hp needs {min(dofs):.1f}-{max(dofs):.1f}x fewer dofs there but {min(times):.1f}-{max(times):.1f}x "
            "the time") in text
    adaptive = [report[n]["dof_ratio_over_h"]["adaptive"]["ratio"] for n in report]
    assert f"it needs {min(adaptive):.2f}-{max(adaptive):.2f}x the dofs of uniform h" in text


def _solver_choice_row_text(r):
    return (f"| {r['scene']} | {r['order']} | {r['refinements']} | {r['ndof']:,} | {r['layers']:.0f} | "
            f"{r['direct_s']:.2f} | {r['iterative_s']:.2f} ({r['iterative']}) | {r['direct_over_iterative']:.2f} | "
            f"{r['auto_picks']} |").replace(",", " ")


def test_solver_choice_threshold():
    """benchmarks/results/solver_choice.json against the code's default: the benchmark ran with
    today's ``solver.auto_threshold``, and on every case ``auto``'s pick costs at most 25 % (this
    machine's run-to-run noise is 10-20 %; the two methods of a case alternate in one process) or
    0.1 s (the price of a wrong pick below the threshold) over the faster method; docs/performance.md's
    table is that file's."""
    from workbench.potentials import choose_method
    from workbench.scene import SolverSpec

    data = published("solver_choice")
    assert data["auto_threshold"] == SolverSpec().auto_threshold
    doc = (ROOT / "docs" / "performance.md").read_text()
    for r in data["rows"]:
        pick = choose_method(SolverSpec(), r["ndof"], r["order"])
        assert pick == r["auto_picks"]
        cost = r["direct_s"] if pick == "direct" else r["iterative_s"]
        assert cost <= 1.25 * min(r["direct_s"], r["iterative_s"]) + 0.1, r
        # the same discrete problem both ways: CG to 1e-12 relative residual
        assert r["capacitance_iterative"] == pytest.approx(r["capacitance_direct"], rel=1e-10)
        assert _solver_choice_row_text(r) in doc, r
    rows = data["rows"]
    two = [r["direct_over_iterative"] for r in rows if round(r["layers"]) == 2 and r["ndof"] >= 6e4]
    (four,) = [r for r in rows if round(r["layers"]) == 4]
    # "on one layer the two are level from 7e4 dofs": within this machine's noise (10 %) there
    assert all(0.9 <= r["direct_over_iterative"] <= 1.1 for r in rows if round(r["layers"]) == 1 and 6e4 <= r["ndof"] < 1e5)
    small = max(abs(r["direct_s"] - r["iterative_s"]) for r in rows if r["ndof"] <= SolverSpec().auto_threshold)
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"on two layers CG is {min(two):.1f}-{max(two):.1f}x faster from 7e4 dofs, on four "
            f"{four['direct_over_iterative']:.1f}x at {four['ndof']:.1e} dofs; below 5e4 dofs either choice is "
            f"within {small:.2f} s").replace("e+05", "e5") in readme


@pytest.mark.parametrize("case", [0, 6], ids=["ellipsoid p2", "bean p2"])
def test_solver_choice_cheap_rows(case):
    """The cheap rows of solver_choice.json recomputed (direct): the same ndof, layers and capacitance."""
    from workbench.meshing import mesh_scene
    from workbench.potentials import thickness_potential

    module = benchmark("solver_choice")
    label, data, order, refinements = module.CASES[case]
    row = published("solver_choice")["rows"][case]
    assert (row["scene"], row["order"], row["refinements"]) == (label, order, refinements)
    scene = module.scene_for(data, order, refinements, "direct")
    mesh = mesh_scene(scene)
    solution = thickness_potential(scene, mesh=mesh)
    assert solution.ndof == row["ndof"] and mesh.layers["median"] == pytest.approx(row["layers"], rel=1e-9)
    assert solution.capacitance == pytest.approx(row["capacitance_direct"], rel=1e-9)


def test_the_contact_ramp_numbers_are_the_benchmarks():
    """README's and docs/theory.md §7.8's contact-ramp table and penetrations, read back from
    contact_ramp.json (benchmarks/contact_ramp.py: the default scenes' own paths, one process): a
    wider ramp takes fewer iterations, the GBE's outputs unchanged to 4 digits, and the default
    scenes' surfaces go further beyond the membrane at their vertices than at the quadrature
    points."""
    readme = " ".join((ROOT / "README.md").read_text().split())
    theory = (ROOT / "docs/theory.md").read_text()
    rows = {(r["scene"], r["ramp_over_h"]): r for r in published("contact_ramp")["rows"]
            if r.get("contact_rule", "gauss") == "gauss" and "penetration_lattice" not in r}  # (the ramp table's)
    vfi, vfi_wide = rows[("vfi_bean", 1e-4)], rows[("vfi_bean", 1e-3)]
    gbe, gbe_wide = rows[("gbe_bean", 1e-4)], rows[("gbe_bean", 1e-3)]
    assert (f"1e-3 h takes {gbe_wide['iterations']} iterations instead of {gbe['iterations']} and "
            f"{gbe_wide['load_path_s']:.0f} s instead of {gbe['load_path_s']:.1f} s") in readme
    assert f"on the folded furrow {vfi_wide['iterations']} instead of {vfi['iterations']}" in readme
    assert gbe_wide["band_elongation_percent"] == pytest.approx(gbe["band_elongation_percent"], rel=1e-4)
    assert gbe_wide["posterior_tip_shift_um"] == pytest.approx(gbe["posterior_tip_shift_um"], rel=1e-3)
    for scene in ("vfi_bean", "gbe_bean"):
        its = [rows[(scene, r)]["iterations"] for r in (1e-4, 1e-3, 5e-3)]
        assert its == sorted(its, reverse=True) and its[0] > its[-1], its
    assert (f"the folded furrow by {1e3 * vfi['max_penetration_um']:.0f} nm "
            f"({1e3 * vfi['max_penetration_quadrature_um']:.0f} nm at the quadrature points)") in readme
    assert (f"the doubled germ band by up to {gbe['max_penetration_um']:.2f} µm at vertices near its posterior end "
            f"({1e3 * gbe['max_penetration_quadrature_um']:.0f} nm at the quadrature points)") in readme
    tolerance = 5e-3 * load_scene(GEOMETRIES / "gbe_bean.toml").geometry.h
    for row in (vfi, gbe):
        assert row["max_penetration_quadrature_um"] <= tolerance < row["max_penetration_um"]
    for (scene, ramp), r in rows.items():
        label = {"vfi_bean": "`vfi_bean.toml`", "gbe_bean": "`gbe_bean.toml`"}[scene]
        first = f"| {label} | " if ramp == 1e-4 else "| | "
        ramp_text = {1e-4: "1e-4 h (default)", 1e-3: "1e-3 h", 5e-3: "5e-3 h"}[ramp]
        line = (f"{first}{ramp_text} | {r['iterations']} | {r['cutbacks']} | {r['load_path_s']:.1f} |")
        assert line in theory, line
        pen = f"{1e3 * r['max_penetration_um']:.1f} nm" if scene == "vfi_bean" else f"{1e3 * r['max_penetration_um']:.0f} nm"
        gap = f"{1e3 * r['contact_mean_gap_um']:+.1f}".replace("-", "−")  # (the docs' minus sign)
        assert (f"{gap} nm | {pen} | "
                f"{1e3 * r['max_penetration_quadrature_um']:.1f} nm |".replace("| 0.0 nm |", "| 0 |")) in theory, (scene, ramp)
    # the vertex rule's rows: its own points held closer, the surface between them further out
    for r in published("contact_ramp")["rows"]:
        if r.get("contact_rule") != "vertices":
            continue
        base = rows[(r["scene"], r["ramp_over_h"])]
        assert r["max_penetration_quadrature_um"] < base["max_penetration_quadrature_um"]
        assert r["max_penetration_um"] > base["max_penetration_um"] and r["iterations"] > base["iterations"]
        label = {"vfi_bean": "`vfi_bean.toml`", "gbe_bean": "`gbe_bean.toml`"}[r["scene"]]
        pen = (f"{1e3 * r['max_penetration_um']:.1f} nm" if r["scene"] == "vfi_bean"
               else f"{1e3 * r['max_penetration_um']:.0f} nm")
        line = (f"| {label} | {r['iterations']} | {r['cutbacks']} | {r['load_path_s']:.1f} | ")
        assert line in theory and f"| {1e3 * r['max_penetration_quadrature_um']:.1f} nm | {pen} |" in theory, r["scene"]


def test_the_contact_rule_numbers_are_the_benchmarks():
    """docs/theory.md §7.8's table of the finer contact rule (mechanics.contact_quadrature_bonus) and
    README's sentences, read back from contact_ramp.json: the default rows again on the lattice of 8
    give the ramp table's maxima; with more points the quadrature points see what the lattice sees
    (the VFI within the tolerance), the GBE takes fewer iterations, its remaining peak at one point
    on the posterior pole at 10x the penalty; the outputs within 0.35 % (band) and 0.8 % (tip)."""
    import math

    theory = (ROOT / "docs/theory.md").read_text()
    readme = " ".join((ROOT / "README.md").read_text().split())
    all_rows = published("contact_ramp")["rows"]
    table = {(r["scene"], r["ramp_over_h"]): r for r in all_rows if "penetration_lattice" not in r and "contact_rule" not in r}
    rows = {(r["scene"], r["contact_quadrature_bonus"], r["penalty_factor"]): r for r in all_rows
            if r.get("penetration_lattice") == 8 and r["contact_rule"] == "gauss" and r["ramp_over_h"] == 1e-4}
    assert set(rows) == {("vfi_bean", 0, 1.0), ("vfi_bean", 4, 1.0), ("vfi_bean", 8, 1.0), ("gbe_bean", 0, 1.0),
                         ("gbe_bean", 8, 1.0), ("gbe_bean", 8, 2.5), ("gbe_bean", 8, 5.0), ("gbe_bean", 8, 10.0)}
    tolerance = 5e-3 * load_scene(GEOMETRIES / "gbe_bean.toml").geometry.h
    for scene in ("vfi_bean", "gbe_bean"):  # the finer lattice finds the same maxima at the order-2p rule
        assert rows[(scene, 0, 1.0)]["max_penetration_um"] == pytest.approx(table[(scene, 1e-4)]["max_penetration_um"],
                                                                            rel=1e-9)
        assert rows[(scene, 0, 1.0)]["iterations"] == table[(scene, 1e-4)]["iterations"]
    vfi = [rows[("vfi_bean", k, 1.0)] for k in (0, 4, 8)]
    pens = [r["max_penetration_um"] for r in vfi]
    assert pens == sorted(pens, reverse=True) and pens[0] > tolerance > pens[2]
    assert vfi[2]["max_penetration_um"] < 1.1 * vfi[2]["max_penetration_quadrature_um"]  # the points see the peak
    assert vfi[0]["max_penetration_um"] > 4 * vfi[0]["max_penetration_quadrature_um"]  # ... the order-2p ones do not
    assert all(r["invagination_depth_um"] == pytest.approx(vfi[0]["invagination_depth_um"], rel=2e-4) for r in vfi)
    gbe, finer, stiffer = rows[("gbe_bean", 0, 1.0)], rows[("gbe_bean", 8, 1.0)], rows[("gbe_bean", 8, 10.0)]
    assert finer["iterations"] < 0.8 * gbe["iterations"] and finer["cutbacks"] == 0
    assert finer["max_penetration_quadrature_um"] > tolerance > stiffer["max_penetration_quadrature_um"]
    assert stiffer["max_penetration_um"] < finer["max_penetration_um"] < 0.5 * gbe["max_penetration_um"]
    wide = next(r for r in all_rows if r["scene"] == "gbe_bean" and r.get("contact_quadrature_bonus") == 8
                and r["ramp_over_h"] == 1e-3)  # the ramp's gain is the finer rule's already
    assert wide["iterations"] >= finer["iterations"] - 5
    assert (f"with the GBE's finer contact rule (below) a wider ramp gains nothing ({wide['iterations']} iterations "
            f"instead of {finer['iterations']})") in readme
    # the GBE scene runs the finer rule (its published paths with it: germband.json, the convergence rows)
    assert load_scene(GEOMETRIES / "gbe_bean.toml").mechanics.contact_quadrature_bonus == finer["contact_quadrature_bonus"]
    assert f"at K = 8 and 1e-3 h the path takes {wide['iterations']} iterations and {wide['load_path_s']:.1f} s" in \
        " ".join(theory.split())
    # the GBE's penalty between 1x and 10x: the quadrature points' peak falls to the tolerance at 5x
    # (75.4 nm against 75 nm, measured), the lattice's less (the mesh's), Newton takes more iterations
    ladder = [rows[("gbe_bean", 8, f)] for f in (1.0, 2.5, 5.0, 10.0)]
    points = [r["max_penetration_quadrature_um"] for r in ladder]
    lattice = [r["max_penetration_um"] for r in ladder]
    its = [r["iterations"] for r in ladder]
    assert points == sorted(points, reverse=True) and lattice == sorted(lattice, reverse=True) and its == sorted(its)
    assert points[2] == pytest.approx(tolerance, rel=0.02) and points[3] < tolerance < points[1]
    assert lattice[3] / lattice[0] > points[3] / points[0]  # the lattice's falls less
    joined_theory = " ".join(theory.split())
    assert (f"the quadrature points' peak falls from {1e3 * points[0]:.0f} nm at 200 E/h to {1e3 * points[1]:.0f}, "
            f"{1e3 * points[2]:.0f} and {1e3 * points[3]:.0f} nm at 500, 1000 and 2000 E/h (the tolerance is 75 nm: "
            f"1000 E/h just misses it), at {its[0]}, {its[1]}, {its[2]} and {its[3]} Newton iterations") in joined_theory
    assert (f"The lattice's maximum falls less ({', '.join(f'{1e3 * v:.0f}' for v in lattice)} nm)") in joined_theory
    assert max(abs(r["band_elongation_percent"] / ladder[0]["band_elongation_percent"] - 1) for r in ladder) < 1e-3
    assert max(abs(r["posterior_tip_shift_um"] / ladder[0]["posterior_tip_shift_um"] - 1) for r in ladder) < 2.5e-3
    assert (f"5x the penalty brings the points to {1e3 * points[2]:.0f} nm and 10x to {1e3 * points[3]:.0f} nm, in "
            f"{100 * (its[2] / its[0] - 1):.0f} % and {100 * (its[3] / its[0] - 1):.0f} % more Newton iterations; what "
            f"stays beyond the membrane between them, {1e3 * lattice[2]:.0f} and {1e3 * lattice[3]:.0f} nm") in readme
    x, y, z = stiffer["furthest_point_um"]
    assert z < -230 and math.hypot(x, y) < 25  # on the posterior pole (the outer surface's end at -242.5 µm)
    for r in (finer, stiffer):
        assert abs(r["band_elongation_percent"] / gbe["band_elongation_percent"] - 1) < 0.0035
        assert abs(r["posterior_tip_shift_um"] / gbe["posterior_tip_shift_um"] - 1) < 0.008
    for r in vfi + [gbe] + ladder:
        pen = f"{1e3 * r['max_penetration_um']:.1f} nm" if r["scene"] == "vfi_bean" else f"{1e3 * r['max_penetration_um']:.0f} nm"
        line = f"| {r['iterations']} | {r['cutbacks']} | {r['load_path_s']:.1f} | "
        cells = f"| {1e3 * r['max_penetration_quadrature_um']:.1f} nm | {pen} |"
        assert line in theory and cells in theory, (r["scene"], r["contact_quadrature_bonus"], line, cells)
    assert (f"the folded furrow goes {1e3 * vfi[1]['max_penetration_um']:.0f} nm beyond the membrane, within the "
            f"tolerance, in {vfi[1]['iterations']} Newton iterations ({vfi[0]['iterations']} at NGSolve's rule) and the "
            f"same time, and at 8 (49 points) {1e3 * vfi[2]['max_penetration_um']:.0f} nm in {vfi[2]['iterations']} "
            f"iterations") in readme
    assert abs(vfi[1]["load_path_s"] / vfi[0]["load_path_s"] - 1) < 0.05  # "the same time" (measured -1 %)
    # the VFI scene runs K = 4, within the tolerance (its published paths with it: the convergence rows)
    assert load_scene(GEOMETRIES / "vfi_bean.toml").mechanics.contact_quadrature_bonus == vfi[1]["contact_quadrature_bonus"]
    assert vfi[1]["max_penetration_um"] < tolerance
    assert (f"germ band goes {1e3 * finer['max_penetration_um']:.0f} nm ({1e3 * finer['max_penetration_quadrature_um']:.0f} nm "
            f"at the quadrature points, where a stiffer penalty is needed) in {finer['iterations']} iterations instead of "
            f"{gbe['iterations']}, {gbe['load_path_s'] / finer['load_path_s']:.1f}x faster; at 10x the penalty what is "
            f"left, {1e3 * stiffer['max_penetration_um']:.0f} nm") in readme
