"""Mesh convergence of the morphogenesis outputs (issue 5): the invagination depth of the default
VFI load path (geometries/vfi_bean.toml) and the posterior tip of the default GBE path
(geometries/gbe_bean.toml), on the scene's mesh at P2, the same mesh at P3 (p-refinement) and one
uniform refinement at P2 (h-refinement, each tetrahedron into 8). The digits two levels share are
the digits the closing note states.

    python benchmarks/morphogenesis_convergence.py [vfi_bean] [gbe_bean]

Prints a table and writes benchmarks/results/morphogenesis_convergence.json.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
GEOMETRIES = HERE.parent / "geometries"
QOI = {"vfi_bean": "invagination_depth_um", "gbe_bean": "posterior_tip_percent_el"}
LEVELS = [("P2, scene mesh", []),
          ("P3, scene mesh", ["order=3", "mechanics.order=3"]),
          ("P2, refined once", ["mesh.refinements=1"])]


def main(names):
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    rows = []
    print(f"{'scene':9s} {'discretization':18s} {'ndof':>7s} {'tets':>6s} {'Newton':>6s} {'wall s':>7s}  quantity")
    for name in names:
        for label, overrides in LEVELS:
            t0 = time.perf_counter()
            scene = load_scene(GEOMETRIES / f"{name}.toml", overrides)
            results = run_scene(scene, cache=StageCache(), progress=True)
            s = results.summary()
            row = {"scene": name, "discretization": label, "overrides": overrides, "ne": results.mesh.ne,
                   "ndof": s["ndof_mechanics"], "completed": s["completed"],
                   "newton": s["newton_iterations_total"], "qoi_name": QOI[name], "qoi": s.get(QOI[name]),
                   "max_volume_rel_error": s.get("max_volume_rel_error"), "min_det_F": s["min_det_F"],
                   "wall_s": time.perf_counter() - t0}
            rows.append(row)
            print(f"{name:9s} {label:18s} {row['ndof']:7d} {row['ne']:6d} {row['newton']:6d} {row['wall_s']:7.1f}  "
                  f"{QOI[name]} = {row['qoi']:.5g}" + ("" if row["completed"] else "  (stopped early)"))
            sys.stdout.flush()
        base = [r for r in rows if r["scene"] == name]
        ref = base[-1]["qoi"]
        for r in base:
            r["rel_diff_to_refined"] = abs(r["qoi"] / ref - 1)
        print(f"{name:9s} relative difference to the refined mesh: "
              + ", ".join(f"{r['discretization']} {r['rel_diff_to_refined']:.2e}" for r in base[:-1]))
    out = HERE / "results" / "morphogenesis_convergence.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    previous = json.loads(out.read_text()) if out.exists() else []
    out.write_text(json.dumps([r for r in previous if r["scene"] not in names] + rows, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:] or list(QOI))
