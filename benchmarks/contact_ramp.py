"""The contact ramp's width against the Newton iterations (issue #11, speed; docs/theory.md §7.8).

The membrane's pressure switches on over |g| < ramp (``mechanics.contact_ramp``, default 1e-4 h =
1.5 nm on the bean). At the contact pressures of these scenes (1-2 Pa against a penalty of
100-200 E/h) the tissue then works inside that 3 nm band, while one Newton update moves the
surface by micrometres: the update pushes points that are free (no contact stiffness in the
tangent) deep through the membrane, the residual grows, and the damping accepts an eighth or a
sixteenth of the update, iteration after iteration (measured on the GBE's first load step: 3-4
halvings at every one of 39 iterations, the touching area falling by about 1 % per iteration). A
wider ramp makes the tangent right over a wider band; the price is that the tissue rests about a
ramp's width inside the membrane (``contact_mean_gap_um``: the gap where the membrane pushes,
weighted by its pressure).

Runs each default morphogenesis scene's own load path once per ramp on the same mesh (one
process, one after the other) and reports the Newton iterations, the cut-backs, the load path's
wall time, the scene's outputs, the penetration, the mean gap in contact, min det F and the
volume error. The penetration is the surface's furthest (its vertices included) and, beside it,
at the contact's quadrature points, where the penalty acts (docs/theory.md §7.8).

    python benchmarks/contact_ramp.py [SCENE ...] [--ramps 1e-4,1e-3,5e-3] [--threads N]
                                      [--contact-rule vertices] [--contact-bonus K] [--lattice N]
                                      [--penalty-factor F]

Prints a table and writes benchmarks/results/contact_ramp.json (rows merged by scene, ramp, contact
rule and bonus, and lattice). Two measurements of a fix for the surface bulging beyond the membrane
between the default rule's points: ``--contact-rule vertices`` integrates the contact term with a
rule that has the triangles' vertices among its points (mechanics.CONTACT_RULE), ``--contact-bonus
K`` with NGSolve's rule of order 2p + K (mechanics.contact_quadrature_bonus; without it K = 0, whatever
the scene has: the rows compare rules, each row names its K). ``--lattice N``: the
penetration measured on N points per edge (mechanics.PENETRATION_LATTICE; a finer rule needs a
finer lattice to be seen between its points).
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
OUTPUT = RESULTS / "contact_ramp.json"
SCENES = ("vfi_bean", "gbe_bean")
RAMPS_OVER_H = (1e-4, 1e-3, 5e-3)  # the first is mechanics.CONTACT_RAMP, the default
# what each scene's row reports of its end state
OUTPUTS = {"vfi": ("invagination_depth_um",),
           "gbe": ("band_elongation_percent", "posterior_tip_shift_um", "posterior_tip_percent_el")}


def run(path: Path, ramp_over_h: float, upstream, rule: str = "gauss", bonus: int = 0, penalty_factor: float = 1.0) -> dict:
    from workbench import mechanics
    from workbench.errors import MechanicsError
    from workbench.morphogenesis import germ_band, invagination_depth
    from workbench.scene import load_scene

    plain = load_scene(path)
    h = plain.geometry.h
    penalty = mechanics.contact_penalty(plain.mechanics, plain.geometry) * penalty_factor
    scene = load_scene(path, [f"mechanics.contact_ramp={ramp_over_h * h!r}", f"mechanics.contact_quadrature_bonus={bonus}",
                              f"mechanics.penalty={penalty!r}"])
    measure = invagination_depth if scene.active.kind == "vfi" else germ_band
    default, mechanics.CONTACT_RULE = mechanics.CONTACT_RULE, rule
    try:
        problem = mechanics.build_problem(upstream.mesh.mesh, upstream.active, scene,
                                          targets=scene.active_targets(), normal=upstream.frames.normal)
        t0 = time.perf_counter()
        error = None
        try:
            steps = mechanics.solve_load_path(problem, progress=False).steps
        except MechanicsError as exc:
            steps, error = exc.history, str(exc)
        wall = time.perf_counter() - t0
    finally:
        mechanics.CONTACT_RULE = default
    end = steps[-1]
    outputs = measure(problem, scene)
    row = {"scene": scene.name, "ramp_over_h": ramp_over_h, "contact_rule": rule, "ramp_um": ramp_over_h * h,
           "contact_quadrature_bonus": bonus, "penetration_lattice": mechanics.PENETRATION_LATTICE,
           "penalty_factor": penalty_factor, "penalty_Pa_per_um": penalty,
           "ndof": problem.fes.ndof, "load": end["load"], "error": error,
           "iterations": sum(s["newton_iterations"] for s in steps[1:]),
           "iterations_per_step": [s["newton_iterations"] for s in steps[1:]],
           "cutbacks": sum(s["cutbacks"] for s in steps[1:]), "load_path_s": wall,
           "max_penetration_um": max(s["max_penetration_um"] for s in steps),
           "max_penetration_quadrature_um": max(s["max_penetration_quadrature_um"] for s in steps),
           "furthest_point_um": max(steps, key=lambda s: s["max_penetration_um"])["furthest_point_um"],
           "contact_mean_gap_um": end["contact_mean_gap_um"],
           "contact_fraction": end["contact_fraction"],
           "min_det_F": min(s["min_det_F"] for s in steps),
           "max_volume_rel_error": max(s.get("volume_rel_error", 0.0) for s in steps)}
    row.update({name: outputs[name] for name in OUTPUTS[scene.active.kind]})
    return row


def key(row) -> tuple:
    """A row's identity: scene, ramp, contact rule and its bonus, penetration lattice, penalty
    factor (rows before these were recorded: gauss, 0, 4, 1)."""
    return (row["scene"], row["ramp_over_h"], row.get("contact_rule", "gauss"), row.get("contact_quadrature_bonus", 0),
            row.get("penetration_lattice", 4), row.get("penalty_factor", 1.0))


def main(names, ramps, threads: int, rule: str = "gauss", lattice: int | None = None, bonus: int = 0,
         penalty_factor: float = 1.0) -> None:
    import ngsolve

    from workbench import mechanics

    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    ngsolve.SetNumThreads(threads)
    if lattice is not None:
        mechanics.PENETRATION_LATTICE = lattice
    old = json.loads(OUTPUT.read_text())["rows"] if OUTPUT.exists() else []
    rows = []
    for name in names:
        path = ROOT / "geometries" / f"{name}.toml"
        upstream = run_scene(load_scene(path, ['needs=["thickness_potential", "frames", "active_strain"]']),
                             StageCache(), progress=False)
        for ramp in ramps:
            row = run(path, ramp, upstream, rule, bonus, penalty_factor)
            rows.append(row)
            shown = ", ".join(f"{k} {row[k]:.4g}" for k in OUTPUTS["vfi" if name.startswith("vfi") else "gbe"])
            print(f"{name} ramp {ramp:g} h, contact rule {rule} +{bonus}, penalty x{penalty_factor:g}: {row['iterations']} its, {row['cutbacks']} cut-backs, "
                  f"{row['load_path_s']:.1f} s, {shown}", flush=True)
    print(f"\n{'scene':>10} {'ramp/h':>7} {'nm':>6} {'its':>4} {'cut':>3} {'path s':>7} {'mean gap nm':>11} "
          f"{'pen. nm':>8} {'at q.p.':>8} {'min detF':>8}  outputs")
    for r in rows:
        outs = " ".join(f"{k}={r[k]:.5g}" for k in OUTPUTS["vfi" if r["scene"].startswith("vfi") else "gbe"])
        print(f"{r['scene']:>10} {r['ramp_over_h']:>7g} {1e3 * r['ramp_um']:>6.1f} {r['iterations']:>4} "
              f"{r['cutbacks']:>3} {r['load_path_s']:>7.1f} {1e3 * r['contact_mean_gap_um']:>11.1f} "
              f"{1e3 * r['max_penetration_um']:>8.1f} {1e3 * r['max_penetration_quadrature_um']:>8.1f} "
              f"{r['min_det_F']:>8.4f}  {outs}")
    keys = {key(r) for r in rows}
    merged = [r for r in old if key(r) not in keys] + rows
    RESULTS.mkdir(exist_ok=True)
    OUTPUT.write_text(json.dumps({"benchmark": "contact_ramp", "machine": platform.node(), "threads": threads,
                                  "rows": merged}, indent=1))
    print(f"wrote {OUTPUT}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=list(SCENES))
    parser.add_argument("--ramps", default=",".join(f"{r:g}" for r in RAMPS_OVER_H),
                        help="ramp half-widths in units of h, comma-separated")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--contact-rule", default="gauss", choices=("gauss", "vertices"),
                        help="the contact term's rule (mechanics.CONTACT_RULE)")
    parser.add_argument("--contact-bonus", type=int, default=0,
                        help="the contact rule's order above 2p (mechanics.contact_quadrature_bonus; default 0, not the scene's)")
    parser.add_argument("--lattice", type=int, default=None,
                        help="points per edge of the lattice the penetration is measured on (default: mechanics.PENETRATION_LATTICE)")
    parser.add_argument("--penalty-factor", type=float, default=1.0, help="the scene's contact penalty times this")
    args = parser.parse_args()
    main(args.scenes, [float(r) for r in args.ramps.split(",")], args.threads, args.contact_rule, args.lattice,
         args.contact_bonus, args.penalty_factor)
