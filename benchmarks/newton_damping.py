"""Where the Newton iterations of a load path go: the damping of the first load step (issue #11, speed).

Every load step starts from a converged state; the first one from the reference configuration, where
every point of the outer surface touches the vitelline membrane (g = 0, in the middle of the contact
stiffness ramp, docs/theory.md §7). There Newton's update changes the contact set of most of the
surface at once, the damping on the residual norm (mechanics.MAX_DAMPING halvings while |r| grows)
accepts many short steps, and the first step takes two to three times the iterations of the others.

Runs each morphogenesis scene's load path (the GBE's on the paper's uniform tissue: ``OVERRIDES``)
twice in one process, one after the other: with the damping (the default) and without it (the
full Newton update always, ``MAX_DAMPING = 0``), and reports the Newton iterations of every step,
the output the quadrature check follows (VFI depth, GBE tip shift: the equilibria must agree), the
load path's wall time and the residual norms of the first two steps. The undamped form is a measurement, not an option of the stage: the path's own cut-back
(halving the load increment) is then its only globalization.
Prints the table, writes benchmarks/results/newton_damping.json.

    python benchmarks/newton_damping.py
"""
from __future__ import annotations

import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SCENES = [ROOT / "geometries" / name for name in ("vfi_bean.toml", "vfi_bean_hard_yolk.toml", "gbe_bean.toml")]
# the GBE as it was measured: the paper's uniform tissue at alpha_z = 1 in 10 steps (the scene's
# defaults before its band was made to double and it took the finer contact rule; benchmarks/germband.py,
# curve neo_hookean, the same path)
OVERRIDES = {"gbe_bean": ["mechanics.passive_stiffness=1", "amplitudes.alpha_z=1.0", "amplitudes.alpha_theta=-0.5",
                          "mechanics.steps=10", "mechanics.contact_quadrature_bonus=0"],
             # the folded furrow as it was measured, with NGSolve's contact rule (before the scene
             # took mechanics.contact_quadrature_bonus = 4: what the damping does is not the rule's)
             "vfi_bean": ["mechanics.contact_quadrature_bonus=0"]}
VARIANTS = {"damped": None, "undamped": 0}  # None: the module's own MAX_DAMPING


def run(scene, upstream, damping) -> dict:
    from workbench import mechanics
    from workbench.morphogenesis import QUADRATURE_OUTPUT
    default = mechanics.MAX_DAMPING
    used = default if damping is None else damping
    mechanics.MAX_DAMPING = used
    try:
        problem = mechanics.build_problem(upstream.mesh.mesh, upstream.active, scene,
                                          targets=scene.active_targets(), normal=upstream.frames.normal)
        t0 = time.perf_counter()
        path = mechanics.solve_load_path(problem, progress=False)
        wall = time.perf_counter() - t0
    finally:
        mechanics.MAX_DAMPING = default
    measure, name = QUADRATURE_OUTPUT[scene.active.kind]
    its = [s["newton_iterations"] for s in path.steps[1:]]
    return {"scene": scene.name, "max_damping": used,
            "iterations": sum(its), "iterations_per_step": its, "output": name, "value": measure(problem, scene)[name],
            "load_path_s": wall, "steps": len(its),
            # the residual norm at each iteration of the first two steps: where the two differ
            "residuals_first_steps": [s["residuals"] for s in path.steps[1:3]]}


def main() -> None:
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene
    rows = []
    for path in SCENES:
        overrides = OVERRIDES.get(path.stem, [])
        scene = load_scene(path, overrides)
        upstream = run_scene(load_scene(path, ['needs=["thickness_potential", "frames", "active_strain"]'] + overrides),
                             StageCache(), progress=False)
        for variant, damping in VARIANTS.items():
            row = dict(run(scene, upstream, damping), variant=variant, overrides=overrides)
            rows.append(row)
            print(f"{scene.name} {variant}: {row['iterations']} its, {row['load_path_s']:.1f} s", flush=True)
    print(f"{'scene':>18} {'variant':>9} {'its':>4} {'first step':>10} {'other steps':>24} {'output':>24} "
          f"{'path s':>7}")
    for r in rows:
        print(f"{r['scene']:>18} {r['variant']:>9} {r['iterations']:>4} {r['iterations_per_step'][0]:>10} "
              f"{' '.join(map(str, r['iterations_per_step'][1:])):>24} {r['value']:>24.15g} {r['load_path_s']:>7.1f}")
    RESULTS.mkdir(exist_ok=True)
    out = {"benchmark": "newton_damping", "machine": platform.node(), "rows": rows}
    (RESULTS / "newton_damping.json").write_text(json.dumps(out, indent=1))
    print(f"wrote {RESULTS / 'newton_damping.json'}")


if __name__ == "__main__":
    main()
