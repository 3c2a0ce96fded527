"""The Newton iteration of the morphogenesis stage, phase by phase (issue #11 item 4; docs/theory.md §7).

The hard-yolk VFI load path (geometries/vfi_bean_hard_yolk.toml: P2, one layer, 6 steps, contact
and the yolk volume) run four ways in one process, alternating:
- ``umfpack``: NGSolve's symbolic Hessian of the energy with Fa^-1 and det Fa re-evaluated inside
  the automatic differentiation, UMFPACK on the whole matrix with the multipliers;
- ``cached``: the same, Fa^-1 and det Fa cached per integration point (ngsolve.fem.CacheCF);
- ``bordered``: cached, and the bordered solve (sparse Cholesky of the displacement block, a Schur
  complement for the multipliers): the stage before the closed-form tangent;
- ``in_assembly``: the residual and its tangent dP/dF in closed form, both evaluated inside NGSolve's
  assembly of the nonlinear form (the tangent cached per point, but the integrand evaluated once per
  pair of gradient components), the rigid-mode term assembled once; bordered (the default until
  mechanics.BULK_AT_POINTS);
- ``closed_form``: the same closed forms, the residual as a linear form with the stress cached per
  point and the tangent read from D written at the integration points (docs/theory.md §7.6); the
  default.
All four refactorize K in place from one Newton iteration to the next (its ordering kept) and use
the polynomial form of the volume flux. The default (folded) VFI path (geometries/vfi_bean.toml:
8 steps to 60 % apical shortening, yolk K = 10 Pa, the bulk quadrature at order 4, 14 points per
tetrahedron: mechanics.quadrature_bonus = 2; with NGSolve's contact rule, ``PINNED``) is run with
the default, with ``bordered`` for the comparison, and with the default at NGSolve's own quadrature
(``closed_form_ngsolve_quadrature``: order 2, 4 points, docs/theory.md §7.7) for what the accurate
quadrature costs. The hard-yolk scene
has NGSolve's quadrature already, so there that variant repeats ``closed_form``: the run-to-run
spread of one configuration in the same run. For each: the depth (the variants agree to round-off), Newton iterations, the
seconds per iteration in residual, linearization, factorization and solve, and the load path's
wall time; the speed-up is against ``bordered`` on the same path.
Prints the table, writes benchmarks/results/newton.json.

    python benchmarks/newton.py [--repeat N]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
SCENE = Path(__file__).resolve().parents[1] / "geometries" / "vfi_bean_hard_yolk.toml"
VARIANTS = {"umfpack": {"cache": False, "solver": "umfpack", "tangent": "symbolic"},
            "cached": {"cache": True, "solver": "umfpack", "tangent": "symbolic"},
            "bordered": {"cache": True, "solver": "bordered", "tangent": "symbolic"},
            "in_assembly": {"cache": True, "solver": "bordered", "tangent": "closed_form", "at_points": False},
            "closed_form": {"cache": True, "solver": "bordered", "tangent": "closed_form"}}
DEFAULT = "closed_form"
# the default (folded) VFI path as well: the default against the symbolic tangent
FOLDED = Path(__file__).resolve().parents[1] / "geometries" / "vfi_bean.toml"
FOLDED_VARIANTS = ("bordered", "in_assembly", "closed_form", "closed_form_ngsolve_quadrature")
# the folded path with NGSolve's contact rule (order 2p), as it was measured before the scene took
# mechanics.contact_quadrature_bonus = 4: the variants differ in the bulk's tangent, not the contact's
PINNED = {FOLDED: ["mechanics.contact_quadrature_bonus=0"]}
# the folded path at NGSolve's quadrature (bonus 0): the default's tangent and solver
VARIANTS["closed_form_ngsolve_quadrature"] = dict(VARIANTS["closed_form"], quadrature_bonus=0)


def run(variant: str, upstream) -> dict:
    from workbench import mechanics
    from workbench.morphogenesis import invagination_depth

    options = VARIANTS[variant]
    mechanics.CACHE_ACTIVE_STRAIN = options["cache"]
    mechanics.LINEAR_SOLVER = options["solver"]
    mechanics.TANGENT = options["tangent"]
    mechanics.BULK_AT_POINTS = options.get("at_points", True)
    try:
        scene, res = upstream
        if "quadrature_bonus" in options:
            scene = dataclasses.replace(scene, mechanics=dataclasses.replace(
                scene.mechanics, quadrature_bonus=options["quadrature_bonus"]))
        problem = mechanics.build_problem(res.mesh.mesh, res.active, scene, targets=scene.active_targets(),
                                          normal=res.frames.normal)
        t0 = time.perf_counter()
        path = mechanics.solve_load_path(problem, progress=False)
        wall = time.perf_counter() - t0
    finally:
        mechanics.CACHE_ACTIVE_STRAIN, mechanics.LINEAR_SOLVER, mechanics.TANGENT = True, "bordered", "closed_form"
        mechanics.BULK_AT_POINTS = True
    n = problem.timings["newton"]
    its = n["iterations"]
    return {"variant": variant, "scene": scene.name, "quadrature_bonus": scene.mechanics.quadrature_bonus,
            "contact_quadrature_bonus": scene.mechanics.contact_quadrature_bonus,
            "ndof": problem.fes.ndof, "iterations": its,
            "load_path_s": wall,
            "depth_um": invagination_depth(problem, scene)["invagination_depth_um"],
            "per_iteration_s": {k: n[k] / its for k in ("residual", "linearize", "factorize", "solve")},
            "seconds_per_iteration": wall / its, "fallbacks": n["fallbacks"], "steps": len(path.steps) - 1}


def main() -> None:
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1, help="alternating rounds (the best of each is kept)")
    args = parser.parse_args()
    upstream = {}
    for path in (SCENE, FOLDED):
        scene = load_scene(path, ['needs=["thickness_potential", "frames", "active_strain"]'] + PINNED.get(path, []))
        upstream[scene.name] = (scene, run_scene(scene, StageCache(), progress=False))
    plan = [(name, v) for name in upstream for v in (VARIANTS if name == "vfi_bean_hard_yolk" else FOLDED_VARIANTS)]
    best: dict = {}
    for _ in range(args.repeat):
        for name, variant in plan:
            row = run(variant, upstream[name])
            if (name, variant) not in best or row["load_path_s"] < best[(name, variant)]["load_path_s"]:
                best[(name, variant)] = row
            print(f"{name} {variant}: {row['load_path_s']:.1f} s", flush=True)
    rows = list(best.values())
    print(f"{'scene':>18} {'variant':>30} {'ndof':>6} {'its':>4} {'depth um':>10} {'residual':>9} "
          f"{'linearize':>10} {'factorize':>10} {'solve':>7} {'s/it':>6} {'path s':>7} {'speed-up':>8}")
    for r in rows:
        p = r["per_iteration_s"]
        base = best[(r["scene"], "bordered")]  # the symbolic tangent, bordered
        print(f"{r['scene']:>18} {r['variant']:>30} {r['ndof']:>6} {r['iterations']:>4} "
              f"{r['depth_um']:>10.6f} {p['residual']:>9.3f} {p['linearize']:>10.3f} {p['factorize']:>10.3f} "
              f"{p['solve']:>7.3f} {r['seconds_per_iteration']:>6.3f} {r['load_path_s']:>7.1f} "
              f"{base['load_path_s'] / r['load_path_s']:>8.2f}")
    RESULTS.mkdir(exist_ok=True)
    hard = "vfi_bean_hard_yolk"
    out = {"benchmark": "newton", "machine": platform.node(), "scenes": list(upstream), "rows": rows,
           "speed_up_load_path": best[(hard, "umfpack")]["load_path_s"] / best[(hard, DEFAULT)]["load_path_s"],
           "speed_up_closed_form": {name: best[(name, "bordered")]["load_path_s"] / best[(name, DEFAULT)]["load_path_s"]
                                    for name in upstream},
           "speed_up_at_points": {name: best[(name, "in_assembly")]["load_path_s"] / best[(name, DEFAULT)]["load_path_s"]
                                  for name in upstream},
           "goal_seconds_per_iteration": 0.15, "goal_default_path_s": 20.0}
    (RESULTS / "newton.json").write_text(json.dumps(out, indent=1))
    print(f"wrote {RESULTS / 'newton.json'}")


if __name__ == "__main__":
    main()
