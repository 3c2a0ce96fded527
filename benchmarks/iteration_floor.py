"""What bounds the morphogenesis stage's Newton iteration and its default load path from below on
this machine (issue #11: <= 0.15 s per iteration at about 15 000 dofs on 2 cores, the default VFI
path in <= 20 s).

1. The parts every iteration with a new tangent pays, on the default VFI scene's Newton matrix
   (geometries/vfi_bean.toml: P2, one layer, 15 161 dofs) at its reference state; K is its
   displacement block without the global multipliers, the block the bordered solve factorizes
   (docs/theory.md §7.6). The pattern does not change along the path, so neither does the cost of
   factorizing it. Each timing is the best of ``--repeats`` in one process:
   - NGSolve's sparse Cholesky: the first factorization (ordering, symbolic and numeric), then the
     numbers again in the same pattern (``Update``: what each Newton iteration pays), serial and
     under the task manager with 1 and 2 threads, and one back-substitution;
   - MKL PARDISO when ``pypardiso`` is installed (symmetric indefinite, mtype -2, the upper
     triangle): the analysis, the numeric factorization, one solve and its relative residual;
   - the linearization (``problem.linearize``) and one residual (``problem.residual``).
2. The scene's whole load path (8 steps) with a new tangent at every Newton iteration (the
   default) and with the chord iteration (``mechanics.tangent_reuse``: the tangent and its
   factorization kept while each whole step cuts the residual by that factor, docs/theory.md §7.5)
   at 0.5 and 0.25: Newton iterations, tangents, wall seconds, seconds per iteration, the depth.

    python benchmarks/iteration_floor.py [--repeats N] [--no-paths]

Prints the tables and writes benchmarks/results/iteration_floor.json.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SCENE = ROOT / "geometries" / "vfi_bean.toml"
GOAL_S = 0.15  # issue #11: seconds per Newton iteration at about 15 000 dofs
GOAL_PATH_S = 20.0  # issue #11: the default VFI load path
CHORD = (0.0, 0.5, 0.25)  # mechanics.tangent_reuse: 0 a new tangent at every iteration


def best(f, repeats: int) -> float:
    """The shortest of ``repeats`` calls of f, in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def ngsolve_rows(mat, inner, repeats: int) -> list[dict]:
    import ngsolve
    from ngsolve import TaskManager

    t0 = time.perf_counter()
    factor = mat.Inverse(inner, inverse="sparsecholesky")
    first = time.perf_counter() - t0
    rows = [{"library": "NGSolve sparsecholesky", "phase": "first factorization (ordering, symbolic, numeric)",
             "threads": 1, "task_manager": False, "seconds": first}]
    rows.append({"library": "NGSolve sparsecholesky", "phase": "numeric factorization (Update)", "threads": 1,
                 "task_manager": False, "seconds": best(factor.Update, repeats)})
    for threads in (1, 2):
        ngsolve.SetNumThreads(threads)
        with TaskManager():
            rows.append({"library": "NGSolve sparsecholesky", "phase": "numeric factorization (Update)",
                         "threads": threads, "task_manager": True, "seconds": best(factor.Update, repeats)})
    rhs, out = mat.CreateColVector(), mat.CreateColVector()
    rhs.SetRandom()
    with TaskManager():
        def back_substitution():
            out.data = factor * rhs
        rows.append({"library": "NGSolve sparsecholesky", "phase": "back-substitution", "threads": 2,
                     "task_manager": True, "seconds": best(back_substitution, repeats)})
    return rows


def pardiso_rows(mat, inner, repeats: int) -> list[dict]:
    """MKL PARDISO on the same K, or one row saying it is not installed."""
    try:
        import pypardiso
    except ImportError:
        return [{"library": "MKL PARDISO", "phase": "not installed (pip install pypardiso)", "seconds": None}]
    import numpy as np
    import scipy.sparse as sp

    rows_, cols, vals = mat.COO()
    A = sp.csr_matrix((np.asarray(vals), (np.asarray(rows_), np.asarray(cols))), shape=(mat.height, mat.width))
    keep = np.flatnonzero(np.array([inner[i] for i in range(len(inner))]))
    K = A[keep][:, keep]
    upper = sp.triu(K, format="csr")
    b = np.random.default_rng(0).random(K.shape[0])
    solver = pypardiso.PyPardisoSolver(mtype=-2)  # real symmetric indefinite (LDL^T with pivoting)

    def phase(number):
        def run():
            solver.set_phase(number)
            return solver._call_pardiso(upper, b)
        return run
    analysis = best(phase(11), 1)  # (the analysis once: a second one would start from its own result)
    numeric = best(phase(22), repeats)
    solve = best(phase(33), repeats)
    x = phase(33)()
    residual = float(np.linalg.norm(K @ x - b) / np.linalg.norm(b))
    version = getattr(pypardiso, "__version__", "?")
    return [{"library": f"MKL PARDISO (pypardiso {version})", "phase": "analysis (ordering, symbolic)", "seconds": analysis},
            {"library": f"MKL PARDISO (pypardiso {version})", "phase": "numeric factorization", "seconds": numeric},
            {"library": f"MKL PARDISO (pypardiso {version})", "phase": "solve", "seconds": solve,
             "relative_residual": residual}]


def path_rows(res, scene) -> list[dict]:
    """The scene's load path from the start, once per mechanics.tangent_reuse (a fresh problem each)."""
    import dataclasses

    from workbench import mechanics
    from workbench.morphogenesis import invagination_depth
    rows = []
    for reuse in CHORD:
        chord = scene.replace(mechanics=dataclasses.replace(scene.mechanics, tangent_reuse=reuse))
        problem = mechanics.build_problem(res.mesh.mesh, res.active, chord, targets=chord.active_targets(),
                                          normal=res.frames.normal)
        t0 = time.perf_counter()
        path = mechanics.solve_load_path(problem, progress=False)
        wall = time.perf_counter() - t0
        n = problem.timings["newton"]
        rows.append({"tangent_reuse": reuse, "load": path.steps[-1]["load"], "iterations": n["iterations"],
                     "tangents": n["tangents"], "load_path_s": wall, "seconds_per_iteration": wall / n["iterations"],
                     "phases_s": {k: n[k] for k in ("residual", "linearize", "factorize", "solve")},
                     "depth_um": invagination_depth(problem, scene)["invagination_depth_um"]})
        print(f"tangent reuse {reuse}: {n['iterations']} iterations, {n['tangents']} tangents, {wall:.1f} s", flush=True)
    return rows


def main(repeats: int, paths: bool) -> None:
    import ngsolve
    from ngsolve import BitArray, TaskManager

    from workbench import mechanics
    from workbench.pipeline import StageCache, run_scene
    from workbench.scene import load_scene

    scene = load_scene(SCENE, ['needs=["thickness_potential", "frames", "active_strain"]'])
    res = run_scene(scene, StageCache(), progress=False)
    problem = mechanics.build_problem(res.mesh.mesh, res.active, scene, targets=scene.active_targets(),
                                      normal=res.frames.normal)
    ngsolve.SetNumThreads(2)
    with TaskManager():
        mat = problem.linearize()
        r = problem.w.vec.CreateVector()
        linearize = best(problem.linearize, repeats)
        residual = best(lambda: problem.residual(r), repeats)
    inner = BitArray(problem.fes.FreeDofs())
    for d in mechanics._multiplier_dofs(problem):
        inner[d] = False
    nnz = len(mat.COO()[0])
    rows = ngsolve_rows(mat, inner, repeats) + pardiso_rows(mat, inner, repeats)  # (ends at 2 threads)
    rows += [{"library": "workbench", "phase": "linearization (problem.linearize)", "threads": 2, "seconds": linearize},
             {"library": "workbench", "phase": "residual (problem.residual)", "threads": 2, "seconds": residual}]
    print(f"{scene.name}: {problem.fes.ndof} dofs, K {inner.NumSet()} x {inner.NumSet()}, Newton matrix {nnz} nonzeros")
    print(f"{'library':>34} {'phase':>52} {'threads':>7} {'s':>7}")
    for row in rows:
        s = "" if row["seconds"] is None else f"{row['seconds']:.3f}"
        print(f"{row['library']:>34} {row['phase']:>52} {row.get('threads', ''):>7} {s:>7}")
    update = min(r["seconds"] for r in rows if r["phase"] == "numeric factorization (Update)")
    factorizations = [r["seconds"] for r in rows if "numeric factorization" in r["phase"] and r["seconds"] is not None]
    floor = min(factorizations) + linearize + residual
    print(f"one iteration with a new tangent, at least: {floor:.3f} s (the fastest factorization "
          f"{min(factorizations):.3f} + linearization {linearize:.3f} + residual {residual:.3f}); goal {GOAL_S} s")
    load_paths = path_rows(res, scene) if paths else []
    if load_paths:
        print(f"{'tangent reuse':>13} {'its':>4} {'tangents':>8} {'path s':>7} {'s/it':>6} {'depth um':>10}")
        for r in load_paths:
            print(f"{r['tangent_reuse']:>13} {r['iterations']:>4} {r['tangents']:>8} {r['load_path_s']:>7.1f} "
                  f"{r['seconds_per_iteration']:>6.3f} {r['depth_um']:>10.4f}")
        print(f"goal: the default path in {GOAL_PATH_S} s")
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "iteration_floor.json"
    out.write_text(json.dumps({"benchmark": "iteration_floor", "machine": platform.node(), "scene": scene.name,
                               "ndof": problem.fes.ndof, "K_size": inner.NumSet(), "newton_matrix_nonzeros": nnz,
                               "repeats": repeats, "rows": rows, "ngsolve_update_s": update,
                               "fastest_factorization_s": min(factorizations),
                               "iteration_floor_s": floor, "goal_s": GOAL_S,
                               "load_paths": load_paths, "goal_path_s": GOAL_PATH_S}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-paths", action="store_true", help="the parts only, not the load paths")
    args = parser.parse_args()
    main(args.repeats, not args.no_paths)
