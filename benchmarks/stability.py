"""Stability report of the morphogenesis stage (issue 5): one row per case, converged or not,
Newton iterations, how far the surface goes beyond the vitelline membrane (on the lattice with the
vertices, and at the contact's quadrature points: docs/theory.md §7.8), the quantity of interest,
wall time. Base case: geometries/vfi_bean_hard_yolk.toml
(reduced VFI, SVK, contact, yolk volume) with 4 load steps; the default VFI load path's time and
where it goes is the first row.

    python benchmarks/stability.py            # all cases (~20 min on 2 cores)
    python benchmarks/stability.py locking    # one group: default, locking, penalty, inversion,
                                              # materials, thin, ellipsoid

Prints a table and writes benchmarks/results/stability.json (one record per case).
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PROGRESS = "--quiet" not in sys.argv
GEOMETRIES = HERE.parent / "geometries"

BASE = ["mechanics.steps=4"]
# the GBE bean at the moderate amplitudes, the paper's SVK and its uniform tissue (the scene's
# defaults before issue #11)
# (with NGSolve's contact rule, as measured before the scene took the finer one: docs/theory.md §7.8)
GBE_MODERATE = ["amplitudes.alpha_theta=-0.2", "amplitudes.alpha_z=0.25", "mechanics.material='svk'",
                "mechanics.penalty=0.0", "mechanics.passive_stiffness=1", "mechanics.contact_quadrature_bonus=0"]
# stress cases: the default min_step (1/256) allows 8 halvings of 25 Newton iterations each; 1/32
# stops a case that cannot converge in minutes. The Newton budget stays at 25: the first increment
# from the undeformed state needs 14 iterations even at alpha_ac = -0.004 (the contact set settles;
# measured), so a budget of 12-15 turned converging cases into failures.
GUARD = ["mechanics.min_step=0.03125"]
CASES = {
    "default": [("vfi_bean_hard_yolk default path (6 steps)", "vfi_bean_hard_yolk", [])],
    "locking": [(f"nu={nu} {form}", "vfi_bean_hard_yolk", BASE + [f"mechanics.nu={nu}", f"mechanics.formulation='{form}'"])
                for nu in (0.45, 0.49, 0.499) for form in ("displacement", "mixed")],
    # a stiff penalty may need more halvings while the contact set settles: min_step 1/64
    "penalty": [(f"penalty {k:g} E/h", "vfi_bean_hard_yolk", BASE + ["mechanics.min_step=0.015625", f"mechanics.penalty={k * 100 / 15}"])
                for k in (1, 10, 100, 1000, 10000)],
    "inversion": [("alpha_ac -0.13 (det Fa -> 0.025)", "vfi_bean_hard_yolk",
                   ["amplitudes.alpha_ac=-0.13", "mechanics.steps=4", "mechanics.min_step=0.03"])],
    "materials": [(f"{mat} alpha_ac -0.035", "vfi_bean_hard_yolk", BASE + GUARD + [f"mechanics.material='{mat}'", "amplitudes.alpha_ac=-0.035"])
                  for mat in ("svk", "neo_hookean")],
    "thin": [("thin bean h=4 (h/b=0.05)", "vfi_bean_hard_yolk", BASE + GUARD + ["geometry.h=4.0", "amplitudes.alpha_ac=-0.1"])],
    # the frame's poles: the openings moved from 0.95 a to 0.965 a (inner rim radius 13.6 -> 6.8 µm;
    # 0.97 a is the inner tip, refused), where the angle potential's gradient grows like 1/(distance
    # to the axis); and a thin slit ellipsoid (h/b = 0.05)
    "poles": [("gbe_ellipsoid poles at 0.965 a", "gbe_ellipsoid", BASE + GUARD + ["geometry.pole_cut=0.965"]),
              ("vfi_ellipsoid thin h=3.75 (h/b=0.05)", "vfi_ellipsoid", BASE + GUARD + ["geometry.h=3.75"])],
    "ellipsoid": [("vfi_ellipsoid full form", "vfi_ellipsoid", BASE),
                  ("gbe_bean reduced", "gbe_bean", GBE_MODERATE + BASE),
                  ("gbe_ellipsoid full form", "gbe_ellipsoid", BASE)],
}


def run_case(label, scene_name, overrides):
    from workbench.errors import WorkbenchError
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    t0 = time.perf_counter()
    row = {"case": label, "scene": scene_name, "overrides": overrides}
    try:
        scene = load_scene(GEOMETRIES / f"{scene_name}.toml", overrides)
        results = run_scene(scene, cache=StageCache(), progress=PROGRESS)
    except WorkbenchError as exc:  # refused before solving
        row.update(converged=False, error=str(exc), wall_s=time.perf_counter() - t0)
        return row
    s = results.summary()
    m = results.morphogenesis
    row.update(converged=s["completed"], final_load=s["final_load"], newton=s["newton_iterations_total"],
               steps=len(s["steps"]) - 1, cutbacks=sum(st["cutbacks"] for st in s["steps"]),
               ndof=s["ndof_mechanics"], min_det_F=s["min_det_F"],
               max_volume_rel_error=s.get("max_volume_rel_error"), max_penetration_um=s.get("max_penetration_um"),
               # (the lattice's maximum, with the vertices, and the contact's quadrature points': docs/theory.md §7.8)
               max_penetration_quadrature_um=s.get("max_penetration_quadrature_um"),
               yolk_pressure_Pa=s.get("yolk_pressure_Pa"), degenerate_fraction=s.get("degenerate_fraction"),
               timings={k: v for k, v in s["timings"].items()}, wall_s=time.perf_counter() - t0)
    for key in ("invagination_depth_um", "posterior_tip_percent_el"):
        if key in s:
            row["qoi"] = f"{key} = {s[key]:.4g}"
    if m.error is not None:
        path = m.error.last_converged.save(Path(tempfile.mkdtemp()) / "last_converged.npz")
        from workbench.mechanics import load_state
        reloaded = load_state(path)  # the saved state loads back
        row["error"] = str(m.error)
        row["last_converged_load"] = reloaded.load
        row["saved_state"] = str(path)
    return row


def main(groups):
    rows = []
    print(f"{'case':36s} {'conv':>5s} {'load':>6s} {'Newton':>6s} {'cuts':>4s} {'ndof':>7s} "
          f"{'min detF':>8s} {'pen. um':>8s} {'at q.p.':>8s} {'wall s':>7s}  quantity of interest")
    for group in groups:
        for label, scene_name, overrides in CASES[group]:
            row = run_case(label, scene_name, overrides)
            row["group"] = group
            rows.append(row)
            if "newton" in row:
                pen, held = (float("nan") if row[k] is None else row[k]
                             for k in ("max_penetration_um", "max_penetration_quadrature_um"))
                print(f"{label:36s} {str(row['converged']):>5s} {row['final_load']:6.3f} {row['newton']:6d} "
                      f"{row['cutbacks']:4d} {row['ndof']:7d} {row['min_det_F']:8.4f} "
                      f"{pen:8.2e} {held:8.2e} {row['wall_s']:7.1f}  {row.get('qoi', '')}")
            if "error" in row:
                print(f"{'':36s} stopped: {row['error'][:160]}")
            sys.stdout.flush()
    out = HERE / "results" / "stability.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    previous = json.loads(out.read_text()) if out.exists() else []
    keep = [r for r in previous if r.get("group") not in groups]
    out.write_text(json.dumps(keep + rows, indent=1))
    return rows


if __name__ == "__main__":
    main([a for a in sys.argv[1:] if not a.startswith("--")] or list(CASES))
