"""How the V3 solve scales with the number of dofs, and which BDDC coarse space makes it scale.

The Table 1 ellipsoid at order 3 on the curvature-safety-1 base mesh (one layer, curved elements
kept as they are: this measures cost, not accuracy), refined uniformly 0..3 times: 1.4e4 to 5.7e6
dofs. Every row runs in a fresh process (its peak memory is its own) through the workbench's own
V3 stage with CG + BDDC, for each coarse space:

- ``edges``: vertices and edges in the wirebasket, its coarse problem factorized (NGSolve's
  default, and the workbench's before);
- ``vertices`` (the workbench's default at order 3): the vertices only, factorized;
- ``vertices, h1amg``: the vertices only, the coarse problem by NGSolve's H1 AMG;
- ``schwarz``: not BDDC but ``solver.method = "cg+schwarz"``, the two-level additive Schwarz
  preconditioner (vertex-patch blocks and an H1-AMG coarse correction on the P1 dofs), set up
  with the assembly;
- ``schwarz, smoothed``: the same on meshes smoothed after each refinement
  (``mesh.smooth_refined = 1``: one pass of Netgen's face swaps and node moves; its time is in
  the mesh column).

Prints the table (ndof, seconds per phase, iterations, peak memory) and the fitted exponents
(seconds ~ ndof^k over the three largest sizes of each variant), writes
benchmarks/results/scaling.json. Goal (issue #17): assembly with the preconditioner set-up and the
solve grow like ndof^1.1 or better to >= 5e6 dofs.

    python benchmarks/scaling.py [--max-refinements 3] [--skip-old-above 1000000]
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
# (name, solver keys, mesh keys)
VARIANTS = [("edges", {"wirebasket": "edges", "coarse": "default"}, {}),
            ("vertices", {"wirebasket": "vertices", "coarse": "default"}, {}),
            ("vertices, h1amg", {"wirebasket": "vertices", "coarse": "h1amg"}, {}),
            ("schwarz", {"method": "cg+schwarz"}, {}),
            ("schwarz, smoothed", {"method": "cg+schwarz"}, {"smooth_refined": 1})]


def scene_for(refinements: int, solver: dict, maxh: float = 1e10, mesh: dict | None = None):
    from workbench import scene_from_dict
    return scene_from_dict({"kind": "ellipsoid", "order": 3, "needs": ["thickness_potential"],
                            "geometry": {"a": 250.0, "b": 75.0, "c": 75.0, "h": 15.0},
                            "mesh": {"curvature_safety": 1.0, "maxh": maxh, "min_layers": 1, "refinements": refinements,
                                     "curving": "keep", "max_elements": 1e7, **(mesh or {})},
                            "solver": {"method": "cg+bddc", **solver}})


def one_run(refinements: int, solver: dict, mesh: dict, queue) -> None:
    import resource

    import ngsolve
    from workbench.pipeline import StageCache, run_scene

    ngsolve.SetNumThreads(2)
    scene = scene_for(refinements, solver, mesh=mesh)
    t0 = time.perf_counter()
    res = run_scene(scene, StageCache(), progress=False)
    wall = time.perf_counter() - t0
    tp = res.thickness_potential
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    # what the mesh gives: the capacitance error against benchmarks/results/thickness.json's
    # reference, the curved elements that fold (the mesh stage's check)
    reference = json.loads((RESULTS / "thickness.json").read_text())["reference"]["capacitance"]
    queue.put({"refinements": refinements, "ndof": tp.ndof, "ne": res.mesh.ne, "mesh_s": res.timings["mesh"],
               "assemble_s": res.timings["assemble"], "solve_s": res.timings["solve"],
               "capacitance_s": res.timings["capacitance"], "wall_s": wall, "iterations": tp.iterations,
               "capacitance": tp.capacitance, "residual": tp.residual, "peak_rss_mb": peak,
               "capacitance_rel_error": abs(tp.capacitance / reference - 1),
               "inverted_elements": res.mesh.quality["inverted_elements"]})


def run_isolated(target, *args) -> dict:
    """What ``target(*args, queue)`` puts into its queue, run in a fresh (spawned) process: its peak
    memory is its own."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, queue))
    proc.start()
    while True:
        try:
            row = queue.get(timeout=5)
            break
        except Exception:  # queue.Empty: still running, or died
            if not proc.is_alive():
                raise SystemExit(f"{target.__name__}{args} died (exit {proc.exitcode})")
    proc.join()
    return row


def exponent(rows: list[dict], key: str) -> float:
    """Least-squares slope of log(rows[key]) against log(ndof) over the three largest rows."""
    top = sorted(rows, key=lambda r: r["ndof"])[-3:]
    if len(top) < 2:
        return math.nan
    xs = [math.log(r["ndof"]) for r in top]
    ys = [math.log(r[key]) for r in top]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--max-refinements", type=int, default=3)
    parser.add_argument("--skip-old-above", type=float, default=1e6,
                        help="do not run the edge wirebasket above this many dofs (its coarse factor grows "
                             "superlinearly: 4.2 GB and 52 s at 1.6e6 dofs, measured)")
    args = parser.parse_args()
    rows = []
    print(f"{'variant':18s} {'ndof':>9s} {'mesh s':>7s} {'assemble+BDDC s':>16s} {'solve s':>8s} {'its':>4s} "
          f"{'wall s':>7s} {'peak MB':>8s} {'C error':>8s} {'folds':>5s}", flush=True)
    for name, solver, mesh in VARIANTS:
        for refinements in range(args.max_refinements + 1):
            previous = [r for r in rows if r["variant"] == name]
            if previous and name.startswith("edges") and previous[-1]["ndof"] * 7.4 > args.skip_old_above:
                print(f"{name:18s} (larger sizes not run: above {args.skip_old_above:.0e} dofs)", flush=True)
                break
            row = dict(run_isolated(one_run, refinements, solver, mesh), variant=name, **solver, **mesh)
            rows.append(row)
            print(f"{name:18s} {row['ndof']:9d} {row['mesh_s']:7.2f} {row['assemble_s']:16.2f} "
                  f"{row['solve_s']:8.2f} {row['iterations']:4d} {row['wall_s']:7.2f} {row['peak_rss_mb']:8.0f} "
                  f"{row['capacitance_rel_error']:8.1e} {row['inverted_elements']:5d}", flush=True)
    fits = {}
    for name, _, _ in VARIANTS:
        mine = [r for r in rows if r["variant"] == name]
        fits[name] = {key: exponent(mine, key) for key in ("assemble_s", "solve_s", "wall_s", "peak_rss_mb")}
        fits[name]["largest_ndof"] = max(r["ndof"] for r in mine)
    print("\nexponents k in seconds ~ ndof^k (three largest sizes):")
    for name, fit in fits.items():
        print(f"  {name:18s} assemble+BDDC {fit['assemble_s']:.2f}, solve {fit['solve_s']:.2f}, "
              f"wall {fit['wall_s']:.2f}, memory {fit['peak_rss_mb']:.2f} (up to {fit['largest_ndof']:.3g} dofs)")
    met_by = [name for name, fit in fits.items()
              if fit["largest_ndof"] >= 5e6 and fit["assemble_s"] <= 1.1 and fit["solve_s"] <= 1.1]
    met = bool(met_by)
    print(f"goal ndof^1.1 or better to >= 5e6 dofs: {'met by ' + ', '.join(met_by) if met else 'NOT met by any'}")
    largest = {name: max((r for r in rows if r["variant"] == name), key=lambda r: r["ndof"]) for name, _, _ in VARIANTS}
    print("at the largest size: " + ", ".join(f"{name} {r['assemble_s'] + r['solve_s']:.1f} s ({r['ndof']:.3g} dofs)"
                                               for name, r in largest.items()))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "scaling.json").write_text(json.dumps(
        {"machine": platform.platform(), "cpus": os.cpu_count(), "threads": 2, "rows": rows, "exponents": fits,
         "goal": {"exponent_max": 1.1, "ndof_min": 5e6, "met": met}}, indent=2))


if __name__ == "__main__":
    main()
