"""The amplitude slider's answer in the kernel (issue #11: <= 5 s in notebook 06), full Newton
against the chord iteration (docs/theory.md §7.5).

Solves the default VFI load path (geometries/vfi_bean.toml) once, then answers alpha_ac half a
load step past a solved state (morphogenesis.LivePath, one warm-started increment), alternately
with a new tangent at every Newton iteration (LIVE_TANGENT_REUSE = 0) and with the chord iteration
(the tangent kept while each step halves the residual), a fresh LivePath each time so that every
answer starts from the same solved state. Reports per answer the wall seconds, Newton iterations,
tangents assembled and factorized, and the depth, and the medians and their ratio (one process,
nothing else running).

    python benchmarks/live_answer.py [--repeats 3] [--threads 2]

Prints a table and writes benchmarks/results/live_answer.json.
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTPUT = ROOT / "benchmarks" / "results" / "live_answer.json"
SCENE = ROOT / "geometries" / "vfi_bean.toml"
MOVES = (-0.065, -0.055)  # half a load step (0.01 /µm) past the path's states at -0.06 and -0.05
VARIANTS = {"newton": 0.0, "chord": None}  # None: the module's LIVE_TANGENT_REUSE


def main(repeats: int, threads: int) -> None:
    import ngsolve

    from workbench import morphogenesis
    from workbench.morphogenesis import LivePath
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    ngsolve.SetNumThreads(threads)
    chord = morphogenesis.LIVE_TANGENT_REUSE
    t0 = time.perf_counter()
    results = run_scene(load_scene(SCENE), cache=StageCache(), progress=False)
    path_s = time.perf_counter() - t0
    rows = []
    print(f"load path (the scene's, from the start): {path_s:.1f} s")
    print(f"{'variant':>7} {'alpha_ac':>8} {'s':>6} {'its':>4} {'tangents':>8}  depth µm")
    try:
        for repeat in range(repeats):
            for variant, reuse in VARIANTS.items():
                morphogenesis.LIVE_TANGENT_REUSE = chord if reuse is None else reuse
                live = LivePath(results)
                for alpha in MOVES:
                    scene = load_scene(SCENE, [f"amplitudes.alpha_ac={alpha}"])
                    t = time.perf_counter()
                    answer = live.solve(scene)
                    seconds = time.perf_counter() - t
                    newton = answer.path.problem.timings["newton"]
                    row = {"variant": variant, "tangent_reuse": morphogenesis.LIVE_TANGENT_REUSE, "repeat": repeat,
                           "alpha_ac": alpha, "seconds": seconds, "iterations": newton["iterations"],
                           "tangents": newton["tangents"], "increments": answer.increments,
                           "depth_um": answer.record["invagination_depth_um"],
                           "per_phase_s": {k: newton[k] for k in ("residual", "linearize", "factorize", "solve")}}
                    rows.append(row)
                    print(f"{variant:>7} {alpha:>8g} {seconds:6.2f} {row['iterations']:>4} {row['tangents']:>8}  "
                          f"{row['depth_um']:.6f}", flush=True)
    finally:
        morphogenesis.LIVE_TANGENT_REUSE = chord
    medians = {v: statistics.median(r["seconds"] for r in rows if r["variant"] == v) for v in VARIANTS}
    ratio = medians["chord"] / medians["newton"]
    print(f"\nmedian s: newton {medians['newton']:.2f}, chord {medians['chord']:.2f}; ratio {ratio:.2f}")
    OUTPUT.parent.mkdir(exist_ok=True)
    OUTPUT.write_text(json.dumps({"benchmark": "live_answer", "machine": platform.node(), "threads": threads,
                                  "scene": SCENE.name, "ndof": results.morphogenesis.problem.fes.ndof,
                                  "load_path_s": path_s, "chord_tangent_reuse": chord, "rows": rows,
                                  "median_s": medians, "chord_over_newton": ratio,
                                  "goal_s": 5.0, "met": medians["chord"] <= 5.0}, indent=1))
    print(f"wrote {OUTPUT}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    main(args.repeats, args.threads)
