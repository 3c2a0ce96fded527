"""Netgen's mesh-optimization passes (``mesh.optimize_steps``: optsteps2d and optsteps3d) on the
Table 1 shell: what each number of passes costs and what it changes in V3 (docs/performance.md).

For 0, 1, 2 and 3 passes (3 is Netgen's default): the default scene's mesh generation (Netgen
alone, ``--repeats`` times, the settings alternated; medians), its elements and its curved
quality, and the capacitance error at orders 2 to 5 against the reference of
benchmarks/results/thickness.json, of the whole run at that order (whose mesh stage may generate
the mesh again where curved elements fold; a mesh of more than ``SOLVE_MAX_ELEMENTS`` is not
solved, a run over ``SOLVE_LIMIT_S`` is stopped, both recorded). Then notebook 01's thickness slider (order 3,
``mesh.curving = "local"``) at every h it offers, with 1 and 3 passes: whether the first mesh
folds and is generated again, and the mesh stage's seconds.

    python benchmarks/mesh_optimization.py [--repeats 5]

Prints the tables and writes benchmarks/results/mesh_optimization.json.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
STEPS = (0, 1, 2, 3)
ORDERS = (2, 3, 4, 5)
# a run that takes longer than this is stopped and recorded as such (the default scene's, at every
# order and pass count that keeps its mesh, takes under 10 s)
SOLVE_LIMIT_S = 120.0
# nor is V3 solved on a mesh the mesh stage ends with more elements than this, 10x Netgen's
# default mesh of the scene (with no optimization pass its curved elements fold, and the mesh is
# generated again and again: 307 538 tets at order 2, measured, where CG + Schwarz ran past 120 s)
SOLVE_MAX_ELEMENTS = 50_000
SLIDER_H = (5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0, 22.5, 25.0, 27.5, 30.0)  # notebook 01's slider


def with_steps(scene, steps: int):
    return scene.replace(mesh=dataclasses.replace(scene.mesh, optimize_steps=steps))


def main(repeats: int) -> None:
    from workbench import runtime
    from workbench.errors import WorkbenchError
    from workbench.meshing import mesh_scene
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    c_ref = json.loads((RESULTS / "thickness.json").read_text())["reference"]["capacitance"]
    scene = load_scene(ROOT / "geometries" / "ellipsoid.toml", ["needs=['thickness_potential']"])
    generate = {steps: [] for steps in STEPS}
    meshed = {}
    for _ in range(repeats):  # alternated, so that the machine's drifts hit every setting alike
        for steps in STEPS:
            meshed[steps] = mesh_scene(with_steps(scene, steps))
            generate[steps].append(meshed[steps].timings["generate"])
    rows = []
    for steps in STEPS:
        m = meshed[steps]  # the default scene's mesh stage (order 4)
        row = {"optimize_steps": steps, "generate_s": statistics.median(generate[steps]),
               "generate_all_s": generate[steps], "elements": m.mesh.ne, "generation": m.generation,
               "min_jacobian_ratio": m.quality["min_jacobian_ratio"],
               "inverted_elements": m.quality["inverted_elements"], "errors": {}}
        for order in ORDERS:
            at_order = with_steps(scene, steps).replace(order=order)
            # the mesh stage first, into the cache the run then takes it from (recorded even if the
            # solve fails, and meshed once)
            cache = StageCache()
            meshed_only = run_scene(at_order.replace(needs=("mesh",)), cache, progress=False)
            checked, mesh_s = meshed_only.mesh, meshed_only.timings["total"]
            if checked.mesh.ne > SOLVE_MAX_ELEMENTS:
                row["errors"][str(order)] = {"not_solved": f"the mesh stage ends with {checked.mesh.ne} tets",
                                             "elements": checked.mesh.ne, "generation": checked.generation}
                print(f"  passes {steps}, P{order}: {checked.mesh.ne} tets ({checked.generation['regenerations']} "
                      "regenerations), not solved", flush=True)
                continue
            try:
                with runtime.budget(SOLVE_LIMIT_S):
                    res = run_scene(at_order, cache, progress=False)
            except WorkbenchError as exc:  # (recorded: what a user of that setting would meet)
                row["errors"][str(order)] = {"failed": f"{type(exc).__name__}: {exc}", "elements": checked.mesh.ne,
                                             "generation": checked.generation}
            else:
                row["errors"][str(order)] = {"ndof": res.thickness_potential.ndof, "elements": checked.mesh.ne,
                                             "generation": checked.generation,
                                             "method": res.thickness_potential.method,
                                             "capacitance_rel_error": abs(res.thickness_potential.capacitance / c_ref - 1),
                                             "run_s": mesh_s + res.timings["total"]}  # (its mesh stage included)
            print(f"  passes {steps}, P{order}: {checked.mesh.ne} tets ({checked.generation['regenerations']} "
                  f"regenerations), " + (row["errors"][str(order)].get("failed") or
                                        f"error {row['errors'][str(order)]['capacitance_rel_error']:.2e}"), flush=True)
        rows.append(row)
        print(f"passes {steps}: generate {row['generate_s']:.3f} s, {row['elements']} tets, min det J ratio "
              f"{row['min_jacobian_ratio']:.3f}; error " + ", ".join(
                  f"P{p} {e['capacitance_rel_error']:.2e}" if "capacitance_rel_error" in e
                  else f"P{p} {e.get('failed') or e['not_solved']}"
                  for p, e in row["errors"].items()), flush=True)
    live = scene.replace(order=3, mesh=dataclasses.replace(scene.mesh, curving="local"))
    slider = []
    for h in SLIDER_H:
        entry = {"h_um": h}
        for steps in (1, 3):
            result = mesh_scene(with_steps(live.replace(geometry=dataclasses.replace(live.geometry, h=h)), steps))
            entry[str(steps)] = {"elements": result.mesh.ne, "regenerations": result.generation["regenerations"],
                                 "mesh_s": sum(result.timings.values()), "generation": result.generation}
        slider.append(entry)
        print(f"slider h = {h:4.1f} µm: " + "; ".join(
            f"{s} pass{'es' if s != '1' else ''}: {entry[s]['elements']} tets, {entry[s]['regenerations']} "
            f"regenerations, {entry[s]['mesh_s']:.2f} s" for s in ("1", "3")), flush=True)
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "mesh_optimization.json"
    out.write_text(json.dumps({"benchmark": "mesh_optimization", "machine": platform.node(), "repeats": repeats,
                               "reference_capacitance": c_ref, "rows": rows, "slider": slider}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    main(parser.parse_args().repeats)
