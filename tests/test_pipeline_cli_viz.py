"""Pipeline caching, the CLI, and drawing."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench import load_scene, scene_from_dict
from workbench.pipeline import StageCache, run_scene

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"kind": "sphere", "order": 2, "geometry": {"R": 100.0, "h": 15.0}, "mesh": {"min_layers": 1}}


def test_scene_computes_only_what_it_needs():
    cache = StageCache()
    res = run_scene(scene_from_dict(dict(SMALL, needs=["thickness_potential"])), cache)
    assert res.thickness_potential is not None
    assert res.frames is None and res.middle_surface is None
    assert dict(cache.computed) == {"mesh": 1, "thickness_potential": 1}


def test_amplitude_change_reuses_mesh_and_potential():
    cache = StageCache()
    scene = scene_from_dict(dict(SMALL, needs=["middle_surface"], amplitudes={"alpha_el": 0.1}))
    first = run_scene(scene, cache)
    again = run_scene(scene.replace(amplitudes=(("alpha_el", 0.3),)), cache)
    assert dict(cache.computed) == {"mesh": 1, "thickness_potential": 1, "frames": 1, "middle_surface": 1}
    assert again.thickness_potential is first.thickness_potential
    assert all(again.cached.values())
    # a frame option re-uses the solved potential but rebuilds the frames
    run_scene(scene.replace(frames=type(scene.frames)(kind="paper")), cache)
    assert cache.computed["thickness_potential"] == 1 and cache.computed["frames"] == 2
    # a thickness change re-meshes and re-solves
    run_scene(scene.replace(geometry=type(scene.geometry)(R=100.0, h=10.0)), cache)
    assert cache.computed["mesh"] == 2 and cache.computed["thickness_potential"] == 2


def test_grid_follows_curved_elements_with_positive_tets():
    from workbench.viz import to_pyvista
    res = run_scene(scene_from_dict(dict(SMALL, order=3)), StageCache())
    from ngsolve import CF, Integrate
    volume = Integrate(CF(1), res.mesh.mesh)
    straight = to_pyvista(res.mesh.mesh, {"V3": res.thickness_potential.gf}, subdivision=0)
    curved = to_pyvista(res.mesh.mesh, {"V3": res.thickness_potential.gf}, subdivision=2)
    sizes = curved.compute_cell_sizes(length=False, area=False)["Volume"]
    assert sizes.min() > 0  # consistent orientation: every sub-tetrahedron positive
    # subdividing the curved elements recovers the curved volume (chords of the elements' maps)
    exact_shell = 4 / 3 * np.pi * (107.5 ** 3 - 92.5 ** 3)
    assert abs(sizes.sum() - volume) < 0.1 * abs(straight.volume - volume)
    assert abs(volume / exact_shell - 1) < 1e-3
    assert np.ptp(curved.point_data["V3"]) == pytest.approx(15.0, rel=1e-6)


def test_render_png_offscreen(tmp_path):
    from workbench.viz import render, result_grid
    res = run_scene(scene_from_dict(dict(SMALL, needs=["middle_surface"])), StageCache())
    image = render(result_grid(res), surface=res.middle_surface.surface, vectors="n0", path=tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 10_000
    assert image.ndim == 3 and image.std() > 5  # not a blank frame


def cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "workbench.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_cli_run_writes_summary_and_vtu_and_draws_only_when_asked(tmp_path):
    out = tmp_path / "run"
    proc = cli("run", "geometries/sphere.toml", "--set", "order=2", "--set", "mesh.min_layers=1",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "capacitance" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    for key in ("ndof", "order", "timings", "capacitance", "mid_surface", "normal_angle_deg",
                "degenerate_fraction"):
        assert key in summary
    assert summary["order"] == 2
    assert set(summary["mid_surface"]) >= {"max_drift_over_h", "mean_drift_over_h"}
    assert set(summary["normal_angle_deg"]) == {"max", "mean"}
    assert summary["timings"]["total"] >= summary["timings"]["solve"] > 0
    assert not (out / "sphere.png").exists()  # the scene does not ask for a picture (viz.png)
    import pyvista
    grid = pyvista.read(out / "sphere.vtu")
    assert {"V3", "n0", "V1", "V2"} <= set(grid.point_data.keys())
    # V3 = +-h/2 on the faces (h = 15): the file holds the solution, not just a shape
    assert grid.point_data["V3"].max() == pytest.approx(7.5, abs=1e-9)
    assert grid.point_data["V3"].min() == pytest.approx(-7.5, abs=1e-9)
    mid = pyvista.read(out / "sphere_mid.vtu")
    # one closed triangulated sphere: Euler's V - E + F = 2 with E = 3F/2 gives F = 2V - 4
    assert mid.n_points == summary["points"] and mid.n_cells == 2 * mid.n_points - 4
    assert {"n0", "drift_over_h"} <= set(mid.point_data.keys())
    assert abs(mid.area / summary["area"] - 1) < 1e-12
    proc = cli("run", "geometries/sphere.toml", "--set", "order=2", "--set", "mesh.min_layers=1", "--png",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert (out / "sphere.png").stat().st_size > 10_000
    assert str(out / "sphere.png") in json.loads((out / "summary.json").read_text())["files"]


@pytest.mark.parametrize("args, text", [
    (["run", "geometries/ellipsoid.toml", "--set", "geometry.h=-2"], "geometry.h = -2.0"),
    (["run", "geometries/ellipsoid.toml", "--set", "geometry.q=1"], "unknown key 'q'"),
    (["run", "geometries/nothing.toml"], "does not exist"),
    (["run", "geometries/ellipsoid.toml", "--set", "order"], "expected KEY=VALUE"),
])
def test_cli_invalid_input_exits_cleanly(args, text):
    proc = cli(*args)
    assert proc.returncode == 2
    assert text in proc.stderr
    assert "Traceback" not in proc.stderr


def test_two_dimensional_annulus_draws(tmp_path):
    """The 2D path: triangles of the curved annulus, counter-clockwise, with V3 and V_theta."""
    from workbench.viz import render, result_grid, write_vtu
    res = run_scene(load_scene(ROOT / "geometries" / "annulus_appendix.toml"), StageCache())
    grid = result_grid(res)
    assert {"V3", "Vtheta"} <= set(grid.point_data.keys())
    area = grid.compute_cell_sizes(length=False, volume=False)["Area"]
    assert area.min() > 0 and abs(area.sum() / (np.pi * (1 - 0.81)) - 1) < 1e-5  # curved order 2
    write_vtu(grid, tmp_path / "a.vtu")
    assert render(grid, path=tmp_path / "a.png").std() > 5
    assert abs(res.slit_jump["min"] - 2 * np.pi) < 1e-5


def test_load_path_frame_titles_read_out_the_state():
    """A frame's title says what the state measures: the furrow's depth, or the germ band's tip
    shift and elongation beside its cells' own; a state without a record (a stopped path) nothing."""
    from workbench.cli import _frame_readout
    assert _frame_readout({"invagination_depth_um": 19.276, "invagination_depth_over_h": 1.2851}) == \
        ", depth 19.3 µm (1.29 h)"
    assert _frame_readout({"posterior_tip_shift_um": -34.19, "band_elongation_percent": 31.33,
                           "band_free_elongation_percent": 86.07}) == \
        ", tip -34.2 µm, band +31.3 % (its cells: +86.1 %)"
    assert _frame_readout({"invagination_depth_um": 0.6484, "invagination_depth_over_h": 0.0432}) == \
        ", depth 0.648 µm (0.04 h)"
    assert _frame_readout({}) == ""
