"""What limits the ventral furrow (issue #11; docs/theory.md §7.4): the invagination depth against the
apical constriction, one curve per model, each run until its solver stops, and why it stopped.

Every curve is a load path on the VFI bean (geometries/vfi_bean_hard_yolk.toml: reduced form, P2, one layer)
ramped to ``alpha_ac = -0.08 /µm`` (apical circumferential shortening alpha_ac h/2 = 60 %, the top of
the biological 50-60 %) in ``STEPS`` increments. At every converged state: the depth (inward
displacement of the apical ventral midline; rigid translation pinned: by the membrane with contact,
by multipliers without), min det F, the yolk pressure, and the lowest eigenvalue of the constrained
tangent stiffness (workbench.stability, mu h^2/E: > 0 stable). Why a curve stopped:
- "limit point": Newton fails while the lowest eigenvalue falls to 0: below half its largest value
  on the curve, and its linear extrapolation from the last two states vanishes within one nominal
  increment (1/STEPS) of the last converged load (Newton's basin shrinks as the tangent turns
  singular, so it fails a little before the singular point);
- "inversion": an element's det F <= 0;
- "Newton budget": no convergence in mechanics.newton_maxit at every halved increment, with the
  tangent still positive definite;

Groups (each a list of curves):
  constraints   SVK, halving (the paper's model as given): contact +-, yolk +-
  materials     neo-Hookean, halving: contact + yolk, contact
  yolk          contact + a compressible yolk, K = 10, 100, 1000 Pa
  apicobasal    contact + hard yolk + apico-basal elongation alpha_ab = 0.25, 0.5
  spin          contact +- yolk with the rotation about the AP axis left free
  quadrature    the default scene's curve (K = 10 Pa) and neo-Hookean with the hard yolk, with the
                bulk quadrature of geometries/vfi_bean.toml (mechanics.quadrature_bonus = 2: 14
                points per tetrahedron; every other curve has NGSolve's 4, docs/theory.md §7.7)

    python benchmarks/furrow.py [GROUP|CURVE ...]   # all groups: ~1 h on 2 cores; a curve by its label
    python benchmarks/furrow.py --replay         # the tables from results/furrow.json

Prints one table per curve and a summary table; writes benchmarks/results/furrow.json (merged per
curve, so groups can be run separately).
"""
from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
SCENE = HERE.parent / "geometries" / "vfi_bean_hard_yolk.toml"
ALPHA_END = -0.08
STEPS = 8
# halving down to 1/64 of the path: enough to locate a limit point to 1.5 % of the amplitude
BASE = [f"amplitudes.alpha_ac={ALPHA_END}", f"mechanics.steps={STEPS}", "mechanics.min_step=0.015625"]
CURVES = {
    "constraints": [("svk contact+yolk", [], True, True), ("svk contact", [], True, False),
                    ("svk yolk", [], False, True), ("svk free", [], False, False)],
    "materials": [("neo-Hookean contact+yolk", ["mechanics.material='neo_hookean'"], True, True),
                  ("neo-Hookean contact", ["mechanics.material='neo_hookean'"], True, False)],
    "yolk": [(f"svk contact+yolk K={K:g} Pa", [f"mechanics.yolk_bulk_modulus={K}"], True, True)
             for K in (10.0, 100.0, 1000.0)],
    "apicobasal": [(f"svk contact+yolk alpha_ab={a:g}", [f"amplitudes.alpha_ab={a}"], True, True)
                   for a in (0.25, 0.5)],
    # the spin about the AP axis left free (the stage's choice before it was pinned on the bean)
    "spin": [("svk contact, spin free", ["mechanics.fix_rotation='none'"], True, False),
             ("svk contact+yolk, spin free", ["mechanics.fix_rotation='none'"], True, True)],
    # the default scene's path (geometries/vfi_bean.toml: its yolk, bulk and contact rules)
    "quadrature": [("svk contact+yolk K=10 Pa, quadrature +2",
                    ["mechanics.yolk_bulk_modulus=10.0", "mechanics.quadrature_bonus=2",
                     "mechanics.contact_quadrature_bonus=4"], True, True),
                   ("neo-Hookean contact+yolk, quadrature +2",
                    ["mechanics.material='neo_hookean'", "mechanics.quadrature_bonus=2"], True, True)],
}


def classify(rows: list[dict], reason: str, increment: float, name: str = "alpha_ac", end: float = ALPHA_END) -> str:
    """Why a curve stopped (module docstring); ``rows`` have "load" and "lowest_h2_over_E", the
    limit point is quoted as the amplitude ``name`` whose value at load 1 is ``end``."""
    if not reason:
        return "completed"
    if "inverted" in reason:
        return "inversion"
    if len(rows) >= 3:
        (a0, m0), (a1, m1) = [(r["load"], r["lowest_h2_over_E"]) for r in rows[-2:]]
        largest = max(r["lowest_h2_over_E"] for r in rows[1:])
        if m1 < m0 and a1 > a0 and m1 < 0.5 * largest:
            zero = a1 + m1 * (a1 - a0) / (m0 - m1)
            if zero < a1 + increment:
                return f"limit point (lowest eigenvalue -> 0 at {name} ~{zero * end:.4f})"
    return "Newton budget"


def traced_path(problem, measure) -> tuple[list, str, float]:
    """The load path with ``measure(problem)`` and the lowest constrained eigenvalue at every
    converged state: (its steps, why it stopped or "", its wall time)."""
    from workbench import mechanics
    from workbench.errors import MechanicsError
    from workbench.stability import constrained_eigenvalues

    def extra(p):
        return {**measure(p), "lowest_h2_over_E": constrained_eigenvalues(p, count=2)["lowest_h2_over_E"]}

    t0 = time.perf_counter()
    try:
        return mechanics.solve_load_path(problem, progress=True, extra=extra).steps, "", time.perf_counter() - t0
    except MechanicsError as exc:
        return exc.history, str(exc), time.perf_counter() - t0


def run_curve(label: str, overrides: list[str], contact: bool, volume: bool, upstream_cache) -> dict:
    from workbench import mechanics
    from workbench.morphogenesis import invagination_depth
    from workbench.pipeline import run_scene
    from workbench.scene import load_scene

    scene = load_scene(SCENE, ['needs=["thickness_potential", "frames", "active_strain"]'] + BASE + overrides)
    res = run_scene(scene, upstream_cache, progress=False)
    problem = mechanics.build_problem(res.mesh.mesh, res.active, scene, targets=scene.active_targets(), contact=contact,
                                      volume=volume, normal=res.frames.normal)

    steps, reason, wall = traced_path(problem, lambda p: invagination_depth(p, scene))
    h = scene.geometry.h
    rows = [{"load": s["load"], "alpha_ac": s["amplitudes"]["alpha_ac"],
             "apical_shortening_percent": -100 * s["amplitudes"]["alpha_ac"] * h / 2,
             "depth_um": s["invagination_depth_um"], "depth_over_h": s["invagination_depth_over_h"],
             "min_det_F": s["min_det_F"], "lowest_h2_over_E": s["lowest_h2_over_E"],
             "yolk_pressure_Pa": s.get("yolk_pressure_Pa"), "newton_iterations": s["newton_iterations"],
             "mean_displacement_um": s["mean_displacement_um"]}
            for s in steps]
    return {"curve": label, "overrides": overrides, "contact": contact, "yolk": volume, "ndof": problem.fes.ndof,
            "rows": rows, "stopped": classify(rows, reason, 1.0 / STEPS), "error": reason,
            "wall_s": wall, "max_depth_over_h": max(r["depth_over_h"] for r in rows),
            "end_shortening_percent": rows[-1]["apical_shortening_percent"]}


def print_curve(c: dict) -> None:
    print(f"\n{c['curve']} ({c['ndof']} dofs, {c['wall_s']:.0f} s): {c['stopped']}")
    print(f"{'alpha_ac':>9} {'apical %':>8} {'depth um':>9} {'depth/h':>8} {'min detF':>8} {'mu h2/E':>10} "
          f"{'p yolk Pa':>9} {'its':>4}")
    for r in c["rows"]:
        p = r["yolk_pressure_Pa"]
        print(f"{r['alpha_ac']:>9.4f} {r['apical_shortening_percent']:>8.1f} {r['depth_um']:>9.2f} "
              f"{r['depth_over_h']:>8.3f} {r['min_det_F']:>8.3f} {r['lowest_h2_over_E']:>10.3g} "
              f"{'' if p is None else f'{p:.3g}':>9} {r['newton_iterations']:>4}")


def selection(known, what: str) -> list[str]:
    """The ``what`` (groups, curves) named on the command line, all if none, none with --replay
    (the tables again from the stored curves, re-classified)."""
    if "--replay" in sys.argv:
        return []
    names = [a for a in sys.argv[1:] if not a.startswith("-")] or list(known)
    unknown = set(names) - set(known)
    if unknown:
        raise SystemExit(f"unknown {what} {sorted(unknown)}; known: {', '.join(known)}")
    return names


def stored_curves(path: Path) -> tuple[dict, dict]:
    """The stored results (or none) and their curves by name: a run merges into them per curve."""
    stored = json.loads(path.read_text()) if path.exists() else {"curves": []}
    return stored, {c["curve"]: c for c in stored["curves"]}


def main() -> None:
    from workbench.pipeline import StageCache
    # groups or single curves by their labels
    names = selection(list(CURVES) + [c[0] for curves in CURVES.values() for c in curves], "groups or curves")
    todo = [(group, c) for group, curves in CURVES.items() for c in curves if group in names or c[0] in names]
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / "furrow.json"
    stored, curves = stored_curves(path)
    cache = StageCache()  # the mesh, V3 and frames once for all curves
    for group, (label, overrides, contact, volume) in todo:
        curve = run_curve(label, overrides, contact, volume, cache)
        curve["group"] = group
        curves[label] = curve
        print_curve(curve)
        path.write_text(json.dumps({"benchmark": "furrow", "machine": platform.node(), "scene": "vfi_bean_hard_yolk",
                                    "alpha_end": ALPHA_END, "steps": STEPS,
                                    "curves": list(curves.values())}, indent=1))
    if not todo:
        for c in curves.values():
            c["stopped"] = classify(c["rows"], c["error"], 1.0 / STEPS)
            print_curve(c)
        path.write_text(json.dumps({**stored, "curves": list(curves.values())}, indent=1))
    print(f"\n{'curve':>42} {'stopped':>48} {'max depth/h':>11} {'at apical %':>11} {'wall s':>7}")
    for c in curves.values():
        best = max(c["rows"], key=lambda r: r["depth_over_h"])
        print(f"{c['curve']:>42} {c['stopped'][:48]:>48} {best['depth_over_h']:>11.3f} "
              f"{best['apical_shortening_percent']:>11.1f} {c['wall_s']:>7.0f}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
