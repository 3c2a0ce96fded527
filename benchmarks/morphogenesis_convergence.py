"""Mesh convergence of the morphogenesis outputs (issues 5, 11): the invagination depth of the
default VFI load path (geometries/vfi_bean.toml, folded) and of the paper's hard-yolk path
(vfi_bean_hard_yolk.toml), and the band's elongation of the default GBE path (gbe_bean.toml, with
its posterior tip beside it, ``also``): on the
scene's mesh at P2, at P3 (p-refinement; on the scene's mesh unless P3 curving folds one of its
elements, then on the finer mesh the mesher regenerates, mesh.curving = regenerate: the table
gives the tetrahedra), at P3 with mesh.curving = local (only the folded elements made finer) and
one uniform refinement at P2 (h-refinement, each tetrahedron into 8), and at P2 with the bulk
quadrature two orders higher than the scene's (``p2_quadrature``: is the scene's rule converged?).
Each row records the bulk quadrature it ran with (``mechanics.quadrature_bonus``, docs/theory.md
§7.7) and the contact's (``mechanics.contact_quadrature_bonus``, §7.8); ``--ngsolve-quadrature``
runs the levels with NGSolve's own rules (bulk and contact at bonus 0) instead of the scene's, as
a series of its own (the label says so, and each series has its own refined row).
The digits two levels share are the digits the closing note states.

    python benchmarks/morphogenesis_convergence.py [SCENE ...] [--levels p2,p3,refined] [--ngsolve-quadrature]

Prints a table and writes benchmarks/results/morphogenesis_convergence.json.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
GEOMETRIES = HERE.parent / "geometries"
QOI = {"vfi_bean": "invagination_depth_um", "vfi_bean_hard_yolk": "invagination_depth_um",
       "gbe_bean": "band_elongation_percent"}
# recorded beside the quantity (``also``): where the GBE's posterior tip ends and how far it moved
ALSO = {"gbe_bean": ("posterior_tip_shift_um", "posterior_tip_percent_el")}
CONTACT = ("max_penetration_um", "max_penetration_quadrature_um", "triangles_beyond_tolerance")
LEVELS = {"p2": ("P2, scene mesh", []),
          "p3": ("P3", ["order=3", "mechanics.order=3"]),
          # P3 where the folded elements are made finer only (not the whole mesh regenerated)
          "p3_local": ("P3, folds made finer locally", ["order=3", "mechanics.order=3", "mesh.curving='local'"]),
          "refined": ("P2, refined once", ["mesh.refinements=1"]),
          "p2_quadrature": ("P2, quadrature +2", [])}  # (the scene's bonus + 2: added in main)
NGSOLVE_QUADRATURE = ", NGSolve's quadrature"


def series(label: str) -> str:
    """The quadrature series a row belongs to: '' (the scene's) or NGSOLVE_QUADRATURE."""
    return NGSOLVE_QUADRATURE if label.endswith(NGSOLVE_QUADRATURE) else ""


def main(names, levels, ngsolve_quadrature=False):
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    rows = []
    print(f"{'scene':18s} {'discretization':40s} {'ndof':>7s} {'tets':>6s} {'Newton':>6s} {'wall s':>7s}  quantity")
    for name in names:
        scene_bonus = 0 if ngsolve_quadrature else load_scene(GEOMETRIES / f"{name}.toml").mechanics.quadrature_bonus
        for level in levels:
            label, overrides = LEVELS[level]
            overrides = list(overrides)
            bonus = scene_bonus
            if level == "p2_quadrature":
                bonus += 2
            if ngsolve_quadrature or level == "p2_quadrature":
                overrides.append(f"mechanics.quadrature_bonus={bonus}")
            if ngsolve_quadrature:  # NGSolve's contact rule too (order 2p), as the series was measured
                overrides.append("mechanics.contact_quadrature_bonus=0")
            if ngsolve_quadrature:
                label += NGSOLVE_QUADRATURE
            t0 = time.perf_counter()
            scene = load_scene(GEOMETRIES / f"{name}.toml", overrides)
            results = run_scene(scene, cache=StageCache(), progress=True)
            s = results.summary()
            row = {"scene": name, "discretization": label, "overrides": overrides, "ne": results.mesh.ne,
                   "ndof": s["ndof_mechanics"], "completed": s["completed"],
                   "newton": s["newton_iterations_total"], "qoi_name": QOI[name], "qoi": s.get(QOI[name]),
                   "max_volume_rel_error": s.get("max_volume_rel_error"), "min_det_F": s["min_det_F"],
                   "quadrature_bonus": scene.mechanics.quadrature_bonus,
                   "contact_quadrature_bonus": scene.mechanics.contact_quadrature_bonus,
                   "wall_s": time.perf_counter() - t0,
                   "also": {k: float(s[k]) for k in ALSO.get(name, ()) if s.get(k) is not None},
                   "quadrature_check": s.get("quadrature_check"),
                   # how far the surface goes beyond the membrane, the path's maximum: on the lattice
                   # with the vertices and at the contact's quadrature points (docs/theory.md §7.8)
                   "contact": {k: max(st[k] for st in s["steps"]) for k in CONTACT if k in s["steps"][-1]}}
            rows.append(row)
            print(f"{name:18s} {label:40s} {row['ndof']:7d} {row['ne']:6d} {row['newton']:6d} {row['wall_s']:7.1f}  "
                  f"{QOI[name]} = {row['qoi']:.5g}" + "".join(f", {k} = {v:.5g}" for k, v in row["also"].items())
                  + "".join(f", {k} = {row['contact'][k]:.3g}" for k in CONTACT[:2] if k in row["contact"])
                  + ("" if row["completed"] else "  (stopped early)"))
            sys.stdout.flush()
    out = HERE / "results" / "morphogenesis_convergence.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    previous = json.loads(out.read_text()) if out.exists() else []
    done = {(r["scene"], r["discretization"]) for r in rows}
    merged = [r for r in previous if (r["scene"], r["discretization"]) not in done] + rows
    order = {label: i for i, (label, _) in enumerate(LEVELS.values())}
    merged.sort(key=lambda r: (list(QOI).index(r["scene"]), series(r["discretization"]) != "",
                               order.get(r["discretization"].removesuffix(NGSOLVE_QUADRATURE), 9)))
    for name in names:
        for suffix in ("", NGSOLVE_QUADRATURE):
            base = [r for r in merged if r["scene"] == name and series(r["discretization"]) == suffix]
            refined = LEVELS["refined"][0] + suffix
            ref_row = next((r for r in base if r["discretization"] == refined), None)
            if ref_row is None:
                continue
            for r in base:
                r["rel_diff_to_refined"] = abs(r["qoi"] / ref_row["qoi"] - 1)
                if r.get("also") and ref_row.get("also"):
                    r["also_rel_diff_to_refined"] = {k: abs(v / ref_row["also"][k] - 1) for k, v in r["also"].items()
                                                     if k in ref_row["also"]}
            print(f"{name:18s} relative difference to the refined mesh{suffix}: "
                  + ", ".join(f"{r['discretization']} {r['rel_diff_to_refined']:.2e}" for r in base
                              if r["discretization"] != refined))
    out.write_text(json.dumps(merged, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    args = sys.argv[1:]
    ngsolve_quadrature = "--ngsolve-quadrature" in args
    args = [a for a in args if a != "--ngsolve-quadrature"]
    levels = list(LEVELS)
    if "--levels" in args:
        i = args.index("--levels")
        levels = args[i + 1].split(",")
        args = args[:i] + args[i + 2:]
        unknown = set(levels) - set(LEVELS)
        if unknown:
            raise SystemExit(f"unknown levels {sorted(unknown)}; known: {', '.join(LEVELS)}")
    main(args or list(QOI), levels, ngsolve_quadrature)
