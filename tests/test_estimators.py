"""ZZ estimator, Dörfler marking, adaptive refinement on curved geometry, the study runner."""
import math

import numpy as np
import pytest

from conftest import rate
from workbench import scene_from_dict
from workbench.estimators import adaptive_solve, dorfler_mark, zz_estimator
from workbench.exact import exact_thickness_potential
from workbench.geometry import mesh_scene
from workbench.potentials import solve_laplace

SPHERE = {"kind": "sphere", "geometry": {"R": 1.0, "h": 0.5}, "mesh": {"maxh": 0.25, "min_layers": 1}}


def sphere_solve(order, level):
    data = dict(SPHERE, order=order)
    data["mesh"] = dict(SPHERE["mesh"], refinements=level)
    scene = scene_from_dict(data)
    mr = mesh_scene(scene)
    sol = solve_laplace(mr.mesh, order, {"outer": 0.25, "inner": -0.25}, scene.solver)
    return scene, mr.mesh, sol


def true_h1(sol, mesh, exact, order):
    from ngsolve import InnerProduct, Integrate
    e = sol.gradient - exact[1]
    return math.sqrt(Integrate(InnerProduct(e, e), mesh, order=2 * order + 4))


@pytest.mark.parametrize("order", [1, 2])
def test_estimator_converges_like_the_true_error(order):
    est, err = [], []
    for level in (1, 2):
        scene, mesh, sol = sphere_solve(order, level)
        est.append(zz_estimator(sol, mesh, order)[0])
        err.append(true_h1(sol, mesh, exact_thickness_potential(scene.geometry), order))
    # measured: p=1 estimate rate 0.76 vs true 0.88; p=2 1.79 vs 1.79
    assert abs(rate(*est) - rate(*err)) < 0.3
    for e, t in zip(est, err):
        assert 0.3 <= e / t <= 3


def test_dorfler_marks_the_bulk():
    local = np.array([5.0, 1.0, 3.0, 1.0])
    assert dorfler_mark(local, 0.5).tolist() == [True, False, False, False]
    assert dorfler_mark(local, 0.8).tolist() == [True, False, True, False]
    assert dorfler_mark(local, 1.0).all()


def test_adaptive_loop_keeps_geometry_curved_and_efficiency_bounded():
    scene = scene_from_dict(dict(SPHERE, order=2))
    exact = exact_thickness_potential(scene.geometry)
    mr = mesh_scene(scene)
    rows = adaptive_solve(mr.mesh, 2, lambda m: solve_laplace(m, 2, {"outer": 0.25, "inner": -0.25}, scene.solver),
                          exact=exact, max_steps=4, progress=lambda *_: None)
    volume = 4 / 3 * math.pi * (1.25 ** 3 - 0.75 ** 3)
    assert len(rows) == 4
    for r in rows:
        # curved P2 geometry: volume error ~1e-5 (straight P1 faces: 1e-2); Refine() alone would
        # leave the new elements straight and the error would climb to the polyhedral level
        assert abs(r["volume"] / volume - 1) < 5e-5
        assert 0.3 <= r["efficiency"] <= 3
    errors = [r["error_h1"] for r in rows]
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert rows[-1]["ndof"] > rows[0]["ndof"]


def test_study_cli_writes_table_plot_and_verdict(tmp_path):
    import csv
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "study", "geometries/sphere_study.toml",
                           "--set", "study.levels=[0, 1]", "--set", "study.orders=[1, 2, 3]",
                           "--set", "study.max_steps=2", "--out", str(tmp_path)], cwd=root,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "fastest" in proc.stdout
    with (tmp_path / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["strategy"] for r in rows} == {"h", "p", "adaptive"}
    for col in ("ndof", "wall_s", "mesh_s", "assemble_s", "solve_s", "estimate_s", "estimate", "error_h1",
                "efficiency"):
        assert col in rows[0]
    assert (tmp_path / "error_vs_cost.png").stat().st_size > 10_000
