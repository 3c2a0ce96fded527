"""What one iteration of the Schwarz solve costs at each size, and why it grows faster than the dofs
(issue #17: the V3 solve grows like ndof^1.17 on the smoothed meshes of benchmarks/scaling.py,
where 1.1 is the goal).

The scaling benchmark's ``schwarz, smoothed`` scene (the Table 1 ellipsoid at order 3, curvature
safety 1, one layer, refined 0..3 times with ``mesh.smooth_refined = 1``), each size in a fresh
process. On each, the condensed matrix and the workbench's own two-level Schwarz preconditioner
(:func:`workbench.potentials.schwarz_preconditioner`); each piece of a CG iteration is timed alone
(best of 7 after one warm-up, 2 threads): the matrix-vector product, the patch blocks (block Jacobi
on the vertex patches), the H1-AMG cycle on the P1 dofs, the whole preconditioner and an inner
product; then one CG solve as the workbench runs it (its iterations and seconds per iteration).

What the pieces have to read:
- the matrix: its entries, 12 bytes each (the value and a column number);
- the patch blocks: every entry of their dense inverses, 8 bytes each; their number per dof
  (the sum of the squared block sizes over the dofs) is set by the mesh: an interior vertex of
  the shell has a larger patch than one on its faces, and refining the one-layer shell moves
  most vertices into its interior (the share of vertices on the faces is in the table).

Bytes over seconds gives each piece's effective bandwidth, to compare with what this machine
streams: NGSolve's own vector copy, triad and inner product on 1e8 doubles (best of 5, 1 and 2
threads). A piece whose bandwidth stays level while its entries per dof grow costs more per dof
because of the mesh, not the machine; one whose bandwidth falls is the memory hierarchy (caches,
TLB). Prints the table and the exponents (seconds ~ ndof^k over the three largest sizes), writes
benchmarks/results/solve_bandwidth.json (about 4 min on 2 cores, 9 GB at the largest size).

    python benchmarks/solve_bandwidth.py [--max-refinements 3]
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
ORDER = 3
DIRICHLET = "outer|inner"
MATRIX_ENTRY_BYTES = 12  # a double and a 32-bit column number
BLOCK_ENTRY_BYTES = 8  # a double of a block's dense inverse
REPEATS = 7


def _scaling():
    spec = importlib.util.spec_from_file_location("scaling", Path(__file__).resolve().parent / "scaling.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def best_seconds(apply, repeats: int = REPEATS) -> float:
    """The fastest of ``repeats`` calls of ``apply`` after one warm-up (the machine's noise is one-sided)."""
    apply()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        apply()
        times.append(time.perf_counter() - t0)
    return min(times)


def machine_bandwidth(n: int = 100_000_000) -> dict:
    """GB/s of NGSolve's vector copy (16 bytes per entry), triad y = a + 3 b (24) and inner product
    (16), with 1 and 2 threads."""
    import ngsolve
    from ngsolve import BaseVector, InnerProduct, TaskManager

    a, b, c = BaseVector(n), BaseVector(n), BaseVector(n)
    a[:], b[:], c[:] = 1.0, 2.0, 0.0
    result = {"entries": n}
    for threads in (1, 2):
        ngsolve.SetNumThreads(threads)
        with TaskManager():
            copy = best_seconds(lambda: setattr(c, "data", a), 5)
            triad = best_seconds(lambda: setattr(c, "data", a + 3.0 * b), 5)
            dot = best_seconds(lambda: InnerProduct(a, b), 5)
        result[f"threads_{threads}"] = {"copy_gb_s": 16 * n / copy / 1e9, "triad_gb_s": 24 * n / triad / 1e9,
                                        "dot_gb_s": 16 * n / dot / 1e9}
    ngsolve.SetNumThreads(2)
    return result


def face_vertex_share(mesh) -> float:
    """The share of the mesh's vertices that lie on its boundary faces."""
    from workbench.meshing import boundary_vertices

    return len(boundary_vertices(mesh)) / mesh.nv


def one_level(refinements: int, queue) -> None:
    import ngsolve
    from ngsolve import BilinearForm, GridFunction, H1, InnerProduct, Projector, TaskManager, dx, grad
    from ngsolve.krylovspace import CGSolver

    from workbench.meshing import mesh_scene
    from workbench.potentials import schwarz_preconditioner

    ngsolve.SetNumThreads(2)
    scene = _scaling().scene_for(refinements, {"method": "cg+schwarz"}, mesh={"smooth_refined": 1})
    mesh = mesh_scene(scene).mesh
    with TaskManager():
        fes = H1(mesh, order=ORDER, dirichlet=DIRICHLET)
        u, v = fes.TnT()
        a = BilinearForm(grad(u) * grad(v) * dx, condense=True).Assemble()
        t0 = time.perf_counter()
        pre = schwarz_preconditioner(a, fes, mesh, DIRICHLET)
        setup = time.perf_counter() - t0
        blocks = pre.blocks
        block_entries = sum(len(block) ** 2 for block in blocks)
        coupling = sum(fes.FreeDofs(coupling=True))
        x = a.mat.CreateColVector()
        x.FV().NumPy()[:] = np.random.default_rng(0).standard_normal(len(x))
        y = x.CreateVector()
        r_low, x_low = pre.coarse_inverse.CreateColVector(), pre.coarse_inverse.CreateColVector()
        r_low.data = x[0:pre.low_dofs]
        seconds = {"matvec": best_seconds(lambda: setattr(y, "data", a.mat * x)),
                   "patches": best_seconds(lambda: setattr(y, "data", pre.patches * x)),
                   "amg": best_seconds(lambda: setattr(x_low, "data", pre.coarse_inverse * r_low)),
                   "preconditioner": best_seconds(lambda: pre.Mult(x, y)),
                   "inner_product": best_seconds(lambda: InnerProduct(x, y))}
        # one solve as the workbench runs it (potentials.solve_laplace: the same operators, tolerance)
        gf = GridFunction(fes)
        half = scene.geometry.h / 2
        gf.Set(mesh.BoundaryCF({"outer": half, "inner": -half}), definedon=mesh.Boundaries(DIRICHLET))
        proj = Projector(fes.FreeDofs(coupling=True), True)
        r = x.CreateVector()
        r.data = -a.mat * gf.vec
        r.data += a.harmonic_extension_trans * r
        r.data = proj * r
        solver = CGSolver(a.mat, proj @ pre @ proj, tol=scene.solver.tol, maxiter=scene.solver.maxsteps)
        t0 = time.perf_counter()
        y.data = solver * r
        solve = time.perf_counter() - t0
    queue.put({"refinements": refinements, "ndof": fes.ndof, "coupling_dofs": int(coupling), "ne": mesh.ne,
               "face_vertex_share": face_vertex_share(mesh), "matrix_entries": int(a.mat.nze),
               "blocks": len(blocks), "block_entries": int(block_entries),
               "block_entries_per_dof": block_entries / fes.ndof, "matrix_entries_per_dof": a.mat.nze / fes.ndof,
               "setup_s": setup, **{f"{k}_s": s for k, s in seconds.items()},
               "matvec_gb_s": MATRIX_ENTRY_BYTES * a.mat.nze / seconds["matvec"] / 1e9,
               "patches_gb_s": BLOCK_ENTRY_BYTES * block_entries / seconds["patches"] / 1e9,
               "iterations": solver.iterations, "solve_s": solve, "per_iteration_s": solve / solver.iterations})


def _machine(queue) -> None:
    queue.put(machine_bandwidth())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--max-refinements", type=int, default=3)
    args = parser.parse_args()
    scaling = _scaling()
    machine = scaling.run_isolated(_machine)
    print("machine (NGSolve vectors of 1e8 doubles, GB/s): " + "; ".join(
        f"{t} thread{'s' if t > 1 else ''}: copy {machine[f'threads_{t}']['copy_gb_s']:.1f}, "
        f"triad {machine[f'threads_{t}']['triad_gb_s']:.1f}, dot {machine[f'threads_{t}']['dot_gb_s']:.1f}"
        for t in (1, 2)), flush=True)
    print(f"{'ndof':>9s} {'faces %':>7s} {'A/dof':>6s} {'P/dof':>6s} {'matvec ms':>9s} {'GB/s':>5s} "
          f"{'patches ms':>10s} {'GB/s':>5s} {'AMG ms':>7s} {'pre ms':>7s} {'dot ms':>6s} {'its':>4s} "
          f"{'s/it':>6s}", flush=True)
    rows = []
    for refinements in range(args.max_refinements + 1):
        r = scaling.run_isolated(one_level, refinements)
        rows.append(r)
        print(f"{r['ndof']:9d} {100 * r['face_vertex_share']:7.1f} {r['matrix_entries_per_dof']:6.1f} "
              f"{r['block_entries_per_dof']:6.1f} {1e3 * r['matvec_s']:9.2f} {r['matvec_gb_s']:5.1f} "
              f"{1e3 * r['patches_s']:10.2f} {r['patches_gb_s']:5.1f} {1e3 * r['amg_s']:7.2f} "
              f"{1e3 * r['preconditioner_s']:7.2f} {1e3 * r['inner_product_s']:6.2f} {r['iterations']:4d} "
              f"{r['per_iteration_s']:6.3f}", flush=True)
    keys = ("matvec_s", "patches_s", "amg_s", "preconditioner_s", "inner_product_s", "per_iteration_s", "solve_s",
            "block_entries", "matrix_entries", "iterations")
    fits = {key: scaling.exponent(rows, key) for key in keys}
    print("\nexponents k in ~ ndof^k (three largest sizes): " + ", ".join(f"{k} {v:.2f}" for k, v in fits.items()))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "solve_bandwidth.json").write_text(json.dumps(
        {"machine": platform.platform(), "cpus": os.cpu_count(), "threads": 2, "bandwidth": machine,
         "rows": rows, "exponents": fits}, indent=2))


if __name__ == "__main__":
    main()
