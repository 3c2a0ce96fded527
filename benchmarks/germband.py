"""What limits the germ band extension (issue #11; docs/theory.md §7.4): the posterior tip of the
band against the active extension, one curve per material and, for the neo-Hookean material, two
with the tissue outside the band softer (mechanics.passive_stiffness r = 0.3 and 0.1: how much of
the extension the surrounding tissue takes back), each run until its solver stops, and why it
stopped (classified as in benchmarks/furrow.py); the softest tissue's path on to alpha_z = 2, for
the active extension at which the band itself doubles; and the default scene's own path (that tissue,
alpha_z = 1.8 with det Fa = 1: the band doubled).

Every curve is a load path on the GBE bean (geometries/gbe_bean.toml: reduced form, P2, one layer,
vitelline contact and a hard yolk: the paper's constraints; the paper's uniform tissue unless the
curve softens it) ramped to alpha_z = 1.0 (the band's cells doubled along AP) with alpha_theta =
-0.5 (halved across: det Fa = 1) in ``STEPS`` increments, or further in increments of the same
size. At every converged state: the posterior tip (its z in % egg length from the posterior pole
and its shift in µm), the band's own elongation (its apical ventral midline's change of length)
beside the elongation its active strain alone asks for (workbench.morphogenesis.band_elongation),
min det F, the yolk pressure and the lowest eigenvalue of the constrained tangent
(workbench.stability, mu h^2/E: > 0 stable).

    python benchmarks/germband.py [CURVE ...]     # svk, neo_hookean, neo_hookean_passive_0.3, _0.1, _0.1_to_alpha_z_2,
                                                  # default_scene_alpha_z_1.8
    python benchmarks/germband.py --replay        # the tables from results/germband.json

Prints one table per curve and a summary; writes benchmarks/results/germband.json (merged per curve).
"""
from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # furrow.py beside it, also when loaded by the tests

from furrow import classify, selection, stored_curves, traced_path  # noqa: E402
RESULTS = HERE / "results"
SCENE = HERE.parent / "geometries" / "gbe_bean.toml"
ALPHA_Z, ALPHA_THETA = 1.0, -0.5
STEPS = 10
# halving down to 1/64 of the path, as the furrow's curves
# (and the paper's uniform tissue, which the scene itself no longer has)
BASE = [f"amplitudes.alpha_z={ALPHA_Z}", f"amplitudes.alpha_theta={ALPHA_THETA}", f"mechanics.steps={STEPS}",
        "mechanics.min_step=0.015625", "mechanics.passive_stiffness=1"]
# and what the tissue around the band takes back: the same neo-Hookean path with the tissue outside
# the band softer (mechanics.passive_stiffness, E(x) = E (chi + r (1 - chi)))
CURVES = {"svk": ["mechanics.material='svk'"], "neo_hookean": ["mechanics.material='neo_hookean'"],
          **{f"neo_hookean_passive_{r:g}": ["mechanics.material='neo_hookean'", f"mechanics.passive_stiffness={r:g}"]
             for r in (0.3, 0.1)}}
# how far the band's cells must extend for the band itself to double: the softest tissue's path on
# to alpha_z = 2 (alpha_theta = -2/3: det Fa = 1 at the end), in load steps of the same size
CURVES["neo_hookean_passive_0.1_to_alpha_z_2"] = CURVES["neo_hookean_passive_0.1"] + [
    "amplitudes.alpha_z=2.0", f"amplitudes.alpha_theta={-2 / 3!r}", f"mechanics.steps={2 * STEPS}"]
# and the default scene's own path (geometries/gbe_bean.toml): the same soft tissue on to alpha_z =
# 1.8 with alpha_theta = -alpha_z / (1 + alpha_z) (det Fa = 1 at every state), in load steps of the
# same size
DEFAULT_ALPHA_Z = 1.8
CURVES[f"default_scene_alpha_z_{DEFAULT_ALPHA_Z:g}"] = CURVES["neo_hookean_passive_0.1"] + [
    f"amplitudes.alpha_z={DEFAULT_ALPHA_Z!r}", f"amplitudes.alpha_theta={-DEFAULT_ALPHA_Z / (1 + DEFAULT_ALPHA_Z)!r}",
    f"mechanics.steps={round(DEFAULT_ALPHA_Z * STEPS)}"]
# The curves that say what limits the band were traced with NGSolve's contact rule (order 2p), before
# the scene took the finer one (mechanics.contact_quadrature_bonus = 8, docs/theory.md §7.8): they
# keep it, so that they reproduce as stored (the rule moves the band by 0.3 %, not what stops it);
# the default scene's own curve runs the scene's rule
for _name in CURVES:
    if not _name.startswith("default_scene"):
        CURVES[_name] = ["mechanics.contact_quadrature_bonus=0"] + CURVES[_name]


def curve_scene(overrides: list[str]):
    """The scene a curve runs: gbe_bean.toml with ``BASE`` and the curve's ``overrides``, up to the
    active strain (the benchmark traces the load path itself)."""
    from workbench.scene import load_scene
    return load_scene(SCENE, ['needs=["thickness_potential", "frames", "active_strain"]'] + BASE + overrides)


def stopped(rows: list[dict], error: str, scene) -> str:
    """Why a curve of ``scene`` stopped (furrow.classify), from its first increment and its target."""
    end = scene.active_targets()["alpha_z"]
    return classify(rows, error, 1.0 / scene.mechanics.steps, name="alpha_z", end=end)


def run_curve(label: str, overrides: list[str], upstream_cache) -> dict:
    from workbench import mechanics
    from workbench.morphogenesis import germ_band
    from workbench.pipeline import run_scene

    scene = curve_scene(overrides)
    res = run_scene(scene, upstream_cache, progress=False)
    problem = mechanics.build_problem(res.mesh.mesh, res.active, scene, targets=scene.active_targets(),
                                      normal=res.frames.normal)

    steps, reason, wall = traced_path(problem, lambda p: germ_band(p, scene))
    posterior, anterior = scene.geometry.egg_extent()
    length = anterior - posterior
    rows = [{"load": s["load"], "alpha_z": s["amplitudes"]["alpha_z"], "alpha_theta": s["amplitudes"]["alpha_theta"],
             "tip_percent_el": float(s["posterior_tip_percent_el"]), "tip_shift_um": s["posterior_tip_shift_um"],
             "tip_shift_percent_el": 100 * s["posterior_tip_shift_um"] / length,
             "band_length_um": s["band_length_um"], "band_elongation_percent": s["band_elongation_percent"],
             "band_free_elongation_percent": s["band_free_elongation_percent"],
             "min_det_F": s["min_det_F"], "lowest_h2_over_E": s["lowest_h2_over_E"],
             "yolk_pressure_Pa": s.get("yolk_pressure_Pa"), "newton_iterations": s["newton_iterations"]}
            for s in steps]
    end = scene.active_targets()["alpha_z"]
    return {"curve": label, "overrides": overrides, "ndof": problem.fes.ndof, "rows": rows,
            "stopped": stopped(rows, reason, scene),
            "error": reason, "wall_s": wall, "end_alpha_z": rows[-1]["alpha_z"], "target_alpha_z": end}


def print_curve(c: dict) -> None:
    print(f"\n{c['curve']} ({c['ndof']} dofs, {c['wall_s']:.0f} s): {c['stopped']}")
    print(f"{'alpha_z':>8} {'alpha_th':>8} {'tip %EL':>8} {'shift um':>9} {'shift %EL':>9} {'min detF':>8} "
          f"{'band %':>7} {'free %':>7} {'mu h2/E':>10} {'p yolk Pa':>9} {'its':>4}")
    for r in c["rows"]:
        print(f"{r['alpha_z']:>8.4f} {r['alpha_theta']:>8.4f} {r['tip_percent_el']:>8.2f} {r['tip_shift_um']:>9.2f} "
              f"{r['tip_shift_percent_el']:>9.2f} {r['min_det_F']:>8.3f} {r.get('band_elongation_percent', float('nan')):>7.2f} "
              f"{r.get('band_free_elongation_percent', float('nan')):>7.2f} {r['lowest_h2_over_E']:>10.3g} "
              f"{r['yolk_pressure_Pa']:>9.3g} {r['newton_iterations']:>4}")


def main() -> None:
    from workbench.pipeline import StageCache
    names = selection(CURVES, "curves")
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / "germband.json"
    stored, curves = stored_curves(path)
    cache = StageCache()  # the mesh, V3 and frames once for both curves
    for name in names:
        curves[name] = run_curve(name, CURVES[name], cache)
        print_curve(curves[name])
        path.write_text(json.dumps({"benchmark": "germband", "machine": platform.node(), "scene": "gbe_bean",
                                    "alpha_z": ALPHA_Z, "alpha_theta": ALPHA_THETA, "steps": STEPS,
                                    "curves": list(curves.values())}, indent=1))
    if not names:
        for c in curves.values():
            c["stopped"] = stopped(c["rows"], c["error"], curve_scene(c["overrides"]))
            print_curve(c)
        path.write_text(json.dumps({**stored, "curves": list(curves.values())}, indent=1))
    print(f"\n{'curve':>24} {'stopped':>52} {'alpha_z':>8} {'tip shift um':>12} {'%EL':>6} {'band %':>7} {'wall s':>7}")
    for c in curves.values():
        last = c["rows"][-1]
        print(f"{c['curve']:>24} {c['stopped'][:52]:>52} {last['alpha_z']:>8.4f} {last['tip_shift_um']:>12.2f} "
              f"{last['tip_shift_percent_el']:>6.2f} {last.get('band_elongation_percent', float('nan')):>7.2f} "
              f"{c['wall_s']:>7.0f}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
