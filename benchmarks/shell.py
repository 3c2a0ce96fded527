"""The shell stage measured (issue #13; docs/theory.md §6): error against run time.

1. Scordelis-Lo roof (geometries/scordelis_lo.toml): the free-edge midpoint deflection against the
   reference 0.3024 (MacNeal & Harder 1985) for n x n quadrilaterals on the whole roof and order p.
2. Locking: the same roof with t/R from 0.2 to 0.005 (the load scaled by (t/0.25)^3 so the deflection
   stays of order 1); the error of coarse meshes against n = 16, p = 6 of the same thickness. A locking
   element's error grows as t/R falls.
3. Shell against solid (geometries/shell_weight.toml, the patch of Table 1 under its own weight): the
   electric shell's middle-surface displacement against the 3D solid as the thickness falls, and the
   electric geometry against the exact one.
4. The hard simply supported square plate (L = 100) under a uniform load: the shell against Navier's
   closed form (with the Kirchhoff-Mindlin relation) in mesh and order, and against the 3D solid as
   t/L falls (the model error, expected ~ (t/L)^2).

Prints the tables, writes benchmarks/results/shell.json.

    python benchmarks/shell.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
REFERENCE = 0.3024


def run(path: str, **changes):
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import apply_overrides, read_toml, scene_from_dict

    data = read_toml(Path(path), "scene")
    overrides = [f"{k.replace('__', '.')}={json.dumps(v)}" for k, v in changes.items()]
    scene = scene_from_dict(apply_overrides(data, overrides), name=Path(path).stem)
    t0 = time.perf_counter()
    res = run_scene(scene, StageCache(), progress=False)
    return res.summary()["shell"], time.perf_counter() - t0


PLATE = {"kind": "slab", "order": 2, "geometry": {"Lx": 100.0, "Ly": 100.0, "h": 10.0}, "mesh": {"min_layers": 1},
         "shell": {"geometry": "exact", "E": 1e4, "nu": 0.3, "load_per": "area", "weight": 1.0,
                   "direction": [0, 0, -1], "supports": {f: "diaphragm" for f in ("x-", "x+", "y-", "y+")}}}


def plate_rows(quick: bool):
    import numpy as np

    from workbench import scene_from_dict
    from workbench.pipeline import StageCache, run_scene

    points = np.random.default_rng(0).uniform(-1, 1, (400, 2))
    closed = []
    for p in (2, 3, 4):
        for n in (4, 8) if quick else (2, 4, 8, 16):
            data = {**PLATE, "needs": ["shell_mechanics"], "shell": {**PLATE["shell"], "elements": [n, n], "order": p}}
            scene = scene_from_dict(data)
            t0 = time.perf_counter()
            sol = run_scene(scene, StageCache(), progress=False).outputs["shell_mechanics"]
            w = sol.displacement(points) @ scene.shell.unit_direction
            exact = scene.geometry.exact_plate_deflection(1e4, 0.3, 1.0, points * 50.0)
            closed.append({"order": p, "n": n, "ndof": sol.ndof, "wall_s": time.perf_counter() - t0,
                           "rel_error": float(np.sqrt(np.mean((w - exact) ** 2) / np.mean(exact ** 2)))})
    solid = []
    cases = ((10.0, 12.5, 3), (5.0, 8.0, 3)) if quick else \
        ((20.0, 12.5, 3), (10.0, 12.5, 3), (5.0, 8.0, 3), (10.0, 12.5, 4), (5.0, 8.0, 4), (2.5, 5.0, 3))
    for h, maxh, solid_order in cases:
        data = {**PLATE, "needs": ["solid_reference"], "geometry": {**PLATE["geometry"], "h": h},
                "mesh": {"maxh": maxh, "min_layers": 1},
                "shell": {**PLATE["shell"], "elements": [8, 8], "order": 4, "solid_order": solid_order}}
        t0 = time.perf_counter()
        s = run_scene(scene_from_dict(data), StageCache(), progress=False).summary()["shell"]
        c = s["shell_vs_solid"]
        solid.append({"t_over_L": h / 100.0, "solid_order": solid_order, "solid_ndof": s["solid"]["ndof"],
                      "rel_l2": c["rel_l2"], "rel_difference_at_max": c["rel_difference_at_max"],
                      "wall_s": time.perf_counter() - t0})
    return closed, solid


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rows (a smoke run)")
    args = parser.parse_args()
    root = Path(__file__).resolve().parent.parent
    roof = str(root / "geometries" / "scordelis_lo.toml")
    patch = str(root / "geometries" / "shell_weight.toml")
    out = {"machine": platform.platform(), "reference": REFERENCE}

    rows = []
    for p in (2, 4) if args.quick else (2, 3, 4, 6):
        for n in (4, 8) if args.quick else (4, 8, 16):
            s, wall = run(roof, shell__elements=[n, n], shell__order=p)
            w = s["free_edge_midpoint_deflection"]
            rows.append({"n": n, "order": p, "ndof": s["ndof"], "deflection": w, "ratio": w / REFERENCE,
                         "wall_s": wall})
    out["scordelis_lo"] = rows
    print("Scordelis-Lo roof: free-edge midpoint deflection (reference 0.3024)")
    print(f"{'n':>4} {'p':>3} {'ndof':>8} {'deflection':>11} {'w/w_ref':>8} {'wall s':>7}")
    for r in rows:
        print(f"{r['n']:>4} {r['order']:>3} {r['ndof']:>8} {r['deflection']:>11.5f} {r['ratio']:>8.4f} {r['wall_s']:>7.2f}")

    rows = []
    for t_over_R in (0.2, 0.02, 0.005) if args.quick else (0.2, 0.05, 0.02, 0.01, 0.005):
        t = 25.0 * t_over_R
        load = 90.0 * (t / 0.25) ** 3
        base = dict(geometry__h=t, shell__weight=load)
        ref, _ = run(roof, shell__elements=[16, 16], shell__order=6, **base)
        w_ref = ref["free_edge_midpoint_deflection"]
        for p, n in ((2, 8), (4, 4), (4, 8)):
            s, wall = run(roof, shell__elements=[n, n], shell__order=p, **base)
            rows.append({"t_over_R": t_over_R, "n": n, "order": p, "reference": w_ref,
                         "deflection": s["free_edge_midpoint_deflection"],
                         "rel_error": abs(s["free_edge_midpoint_deflection"] / w_ref - 1), "wall_s": wall})
    out["locking"] = rows
    print("\nLocking: relative error of the free-edge deflection against n = 16, p = 6 of the same t")
    print(f"{'t/R':>6} {'n':>3} {'p':>3} {'rel. error':>11} {'wall s':>7}")
    for r in rows:
        print(f"{r['t_over_R']:>6} {r['n']:>3} {r['order']:>3} {r['rel_error']:>11.2e} {r['wall_s']:>7.2f}")

    rows = []
    for h in (15.0, 10.0) if args.quick else (20.0, 15.0, 10.0, 7.5):
        s, wall = run(patch, geometry__h=h)
        e, _ = run(patch, geometry__h=h, shell__geometry="exact", needs=["shell_mechanics"])
        c = s["shell_vs_solid"]
        rows.append({"h": h, "t_over_R": h / 75.0, "max_deflection": s["max_deflection"],
                     "solid_max_deflection": c["solid_max_deflection"], "rel_l2": c["rel_l2"],
                     "rel_difference_at_max": c["rel_difference_at_max"],
                     "exact_geometry_max_deflection": e["max_deflection"],
                     "electric_vs_exact": abs(s["max_deflection"] / e["max_deflection"] - 1),
                     "solid_ndof": s["solid"]["ndof"], "wall_s": wall})
    out["shell_vs_solid"] = rows
    print("\nShell (electric geometry) against the 3D solid, Table 1 patch under its own weight")
    print(f"{'h':>5} {'shell max':>10} {'solid max':>10} {'rel L2':>8} {'at max':>8} {'el/exact-1':>10} {'solid dofs':>10} {'wall s':>7}")
    for r in rows:
        print(f"{r['h']:>5} {r['max_deflection']:>10.4f} {r['solid_max_deflection']:>10.4f} {r['rel_l2']:>8.2e} "
              f"{r['rel_difference_at_max']:>8.2e} {r['electric_vs_exact']:>10.2e} {r['solid_ndof']:>10} {r['wall_s']:>7.1f}")
    rows = plate_rows(args.quick)
    out["plate_closed_form"], out["plate_vs_solid"] = rows
    print("\nHard simply supported plate, t/L = 0.1: RMS deflection error against the closed form")
    print(f"{'p':>3} {'n':>3} {'rel. error':>11} {'wall s':>7}")
    for r in out["plate_closed_form"]:
        print(f"{r['order']:>3} {r['n']:>3} {r['rel_error']:>11.2e} {r['wall_s']:>7.2f}")
    print("\nPlate: the shell against the 3D solid as it thins")
    print(f"{'t/L':>6} {'solid p':>7} {'solid dofs':>10} {'rel. L2':>9} {'at max':>9} {'wall s':>7}")
    for r in out["plate_vs_solid"]:
        print(f"{r['t_over_L']:>6} {r['solid_order']:>7} {r['solid_ndof']:>10} {r['rel_l2']:>9.2e} "
              f"{r['rel_difference_at_max']:>9.2e} {r['wall_s']:>7.1f}")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "shell.json").write_text(json.dumps(out, indent=1))
    print(f"\nwrote {RESULTS / 'shell.json'}")


if __name__ == "__main__":
    main()
