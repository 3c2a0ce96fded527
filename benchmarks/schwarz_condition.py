"""Why the two-level Schwarz iterations grow under refinement (issue #17: its solve grows like
ndof^1.23 in benchmarks/scaling.py, where 1.1 is the goal): the condition number of the
preconditioned V3 system, measured.

Order 3, CG's Lanczos estimate of the extreme eigenvalues (NGSolve's
``EigenValues_Preconditioner``), and CG's iterations to a relative residual of 1e-12 from a random
right-hand side:

- the Table 1 ellipsoid of benchmarks/scaling.py (curvature safety 1, one layer) refined 0-2
  times, with the workbench's preconditioner (``schwarz_preconditioner``: vertex patches plus one
  H1-AMG cycle on the P1 dofs) and with the same patches and the P1 problem solved exactly
  (sparse Cholesky): if the AMG were what grows, the exact coarse solve would not;
- the same ellipsoid generated afresh by Netgen at maxh 20, 10, 5 µm;
- the unit cube with u = 0 on its faces, exact coarse solve, on Netgen meshes refined uniformly
  (``ngmesh.Refine()``, as the workbench refines), refined by NGSolve's bisection
  (``Mesh.Refine()``), refined and then optimized by Netgen (``OptimizeVolumeMesh``: smoothing
  and swaps, a new connectivity; also on the ellipsoid, with the workbench's H1-AMG), smoothed by
  one pass of Netgen's face swaps and node moves after each refinement (``mesh.smooth_refined =
  1``) or by its node moves alone (the nested connectivity kept; both geometries), and on meshes
  generated afresh at the same sizes, with the shape quality of the tetrahedra (6 sqrt(2) volume / rms edge^3, 1 for the
  regular tetrahedron) to tell the elements' shapes from the refinement's structure.

Prints the table and writes benchmarks/results/schwarz_condition.json (about 5 min on 2 cores).

    python benchmarks/schwarz_condition.py [--max-refinements 2] [--cube-refinements 3]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from workbench.meshing import shape_quality  # (min and median shape of the tetrahedra)

RESULTS = Path(__file__).resolve().parent / "results"
ORDER = 3
TOL = 1e-12


def measure(mesh, dirichlet: str, coarse_solves: tuple[str, ...]) -> list[dict]:
    """kappa and CG iterations of the two-level Schwarz on ``mesh`` for each coarse solve."""
    from ngsolve import H1, BilinearForm, Projector, TaskManager, dx, grad
    from ngsolve.krylovspace import CGSolver
    from ngsolve.la import EigenValues_Preconditioner

    from workbench.potentials import schwarz_preconditioner

    rows = []
    with TaskManager():
        fes = H1(mesh, order=ORDER, dirichlet=dirichlet)
        u, v = fes.TnT()
        a = BilinearForm(grad(u) * grad(v) * dx, condense=True).Assemble()
        free = fes.FreeDofs(coupling=True)
        proj = Projector(free, True)
        rng = np.random.default_rng(0)
        x = a.mat.CreateColVector()
        x.FV().NumPy()[:] = rng.standard_normal(len(x))
        rhs = a.mat.CreateColVector()
        rhs.data = proj * (a.mat * (proj * x))
        for coarse in coarse_solves:
            t0 = time.perf_counter()
            pre = proj @ schwarz_preconditioner(a, fes, mesh, dirichlet, coarse=coarse) @ proj
            setup = time.perf_counter() - t0
            lam = EigenValues_Preconditioner(mat=a.mat, pre=pre, tol=1e-8)
            t0 = time.perf_counter()
            solver = CGSolver(a.mat, pre, tol=TOL, maxiter=2000)
            solution = a.mat.CreateColVector()
            solution.data = solver * rhs
            rows.append({"ndof": fes.ndof, "ne": mesh.ne, "coarse": coarse, "lambda_min": float(min(lam)),
                         "lambda_max": float(max(lam)), "kappa": float(max(lam) / min(lam)),
                         "iterations": solver.iterations, "setup_s": setup, "solve_s": time.perf_counter() - t0})
    return rows


def shell_accuracy(mesh) -> dict:
    """What a mesh of the shell gives: the capacitance error of V3 at ORDER (the workbench's solver,
    CG + the two-level Schwarz to TOL) against benchmarks/results/thickness.json's reference, and
    its folded curved elements (the workbench's check)."""
    from ngsolve import Integrate, TaskManager, grad

    from workbench.meshing import curved_quality
    from workbench.potentials import solve_laplace
    from workbench.scene import SolverSpec

    h = 15.0  # the Table 1 shell's thickness
    reference = json.loads((RESULTS / "thickness.json").read_text())["reference"]["capacitance"]
    v3 = solve_laplace(mesh, ORDER, {"outer": h / 2, "inner": -h / 2}, SolverSpec(method="cg+schwarz", tol=TOL))
    with TaskManager():
        capacitance = Integrate(grad(v3.gf) * grad(v3.gf), mesh, order=2 * ORDER) / h ** 2
    return {"capacitance_rel_error": abs(capacitance / reference - 1),
            "inverted_elements": curved_quality(mesh, ORDER)["inverted_elements"]}


def case_mesh(geometry: str, how: str, refinements: int):
    """(NGSolve mesh, Dirichlet faces) of one case: the scaling ellipsoid or the unit cube,
    ``"refined"`` ``refinements`` times, ``"optimized"`` (refined, then Netgen's volume
    optimization: OPTIMIZE_STEPS passes of smoothing and edge/face swaps, which change the
    connectivity; the ellipsoid curved again), ``"smoothed"`` (one pass of face swaps and node
    moves after each refinement: ``mesh.smooth_refined = 1``), ``"moved"`` (node moves only after
    each refinement: the nested connectivity kept), ``"bisected"`` (the cube by NGSolve's bisection)
    or ``"generated"`` afresh at maxh / 2^refinements."""
    from netgen.csg import unit_cube
    from ngsolve import Mesh

    if how == "optimized":
        from netgen.meshing import MeshingParameters
        from ngsolve import TaskManager

        mesh, dirichlet = case_mesh(geometry, "refined", refinements)
        ngmesh = mesh.ngmesh
        with TaskManager():
            ngmesh.OptimizeVolumeMesh(MeshingParameters(optsteps3d=OPTIMIZE_STEPS))
        mesh = Mesh(ngmesh)
        if geometry == "ellipsoid":
            mesh.Curve(ORDER)
        return mesh, dirichlet
    if how in ("smoothed", "moved") and refinements:
        from workbench.meshing import uniform_refine

        mesh, dirichlet = case_mesh(geometry, how, refinements - 1)
        # the workbench's own path; "moved": Netgen's node moves ("m") without the face swaps
        mesh = uniform_refine(mesh, 1, optimization="m" if how == "moved" else None)
        if geometry == "ellipsoid":
            mesh.Curve(ORDER)
        return mesh, dirichlet
    if geometry == "ellipsoid":
        import importlib.util
        spec = importlib.util.spec_from_file_location("scaling", Path(__file__).resolve().parent / "scaling.py")
        scaling = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(scaling)
        from workbench.meshing import mesh_scene
        if how == "generated":  # one layer (min_layers 1), Netgen's own sizes through the thickness
            scene = scaling.scene_for(0, {"method": "cg+schwarz"}, maxh=ELLIPSOID_MAXH / 2 ** refinements)
        else:
            scene = scaling.scene_for(refinements, {"method": "cg+schwarz"})
        return mesh_scene(scene).mesh, "outer|inner"
    if how == "generated":
        return Mesh(unit_cube.GenerateMesh(maxh=0.25 / 2 ** refinements)), ".*"
    if how == "bisected":  # NGSolve's own refinement (repeated bisection), not Netgen's red one
        mesh = Mesh(unit_cube.GenerateMesh(maxh=0.25))
        for _ in range(refinements):
            mesh.Refine()
        return mesh, ".*"
    cube = unit_cube.GenerateMesh(maxh=0.25)
    for _ in range(refinements):
        cube.Refine()  # Netgen's red refinement, as workbench.meshing.uniform_refine
    return Mesh(cube), ".*"


CASES = [("ellipsoid", "refined", ("h1amg", "sparsecholesky")), ("ellipsoid", "generated", ("sparsecholesky",)),
         ("cube", "refined", ("sparsecholesky",)), ("cube", "generated", ("sparsecholesky",)),
         ("cube", "bisected", ("sparsecholesky",)), ("ellipsoid", "optimized", ("h1amg",)),
         ("cube", "optimized", ("sparsecholesky",)), ("ellipsoid", "smoothed", ("h1amg",)),
         ("cube", "smoothed", ("sparsecholesky",)), ("ellipsoid", "moved", ("h1amg",)),
         ("cube", "moved", ("sparsecholesky",))]
# the passes of Netgen's volume optimization in the "optimized" cases (its default)
OPTIMIZE_STEPS = 3
# the ellipsoid generated afresh at maxh 20, 10, 5 µm (the h = 15 µm shell; 5 µm: about three
# tetrahedra across the thickness)
ELLIPSOID_MAXH = 20.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--max-refinements", type=int, default=2,
                        help="of the ellipsoid (3: 5.6e6 dofs, more than 17 GB with the Lanczos vectors)")
    parser.add_argument("--cube-refinements", type=int, default=3)
    args = parser.parse_args()
    import ngsolve

    ngsolve.SetNumThreads(2)
    rows = []
    print(f"{'case':28s} {'k':>2s} {'ndof':>8s} {'q min':>6s} {'q med':>6s} {'coarse':>14s} {'lam min':>8s} "
          f"{'lam max':>8s} {'kappa':>6s} {'its':>4s}", flush=True)
    for geometry, how, coarse_solves in CASES:
        for refinements in range((args.max_refinements if geometry == "ellipsoid" else args.cube_refinements) + 1):
            t0 = time.perf_counter()
            mesh, dirichlet = case_mesh(geometry, how, refinements)
            mesh_s = time.perf_counter() - t0  # (generating, refining, optimizing, curving)
            q_min, q_median = shape_quality(mesh)
            accuracy = shell_accuracy(mesh) if geometry == "ellipsoid" else {}
            for row in measure(mesh, dirichlet, coarse_solves):
                row.update(geometry=geometry, mesh=how, refinements=refinements, quality_min=q_min,
                           quality_median=q_median, mesh_s=mesh_s, **accuracy)
                rows.append(row)
                print(f"{geometry + ', ' + how:28s} {refinements:2d} {row['ndof']:8d} {q_min:6.3f} {q_median:6.3f} "
                      f"{row['coarse']:>14s} {row['lambda_min']:8.3f} {row['lambda_max']:8.3f} {row['kappa']:6.2f} "
                      f"{row['iterations']:4d}", flush=True)
            del mesh
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "schwarz_condition.json").write_text(json.dumps(
        {"machine": platform.platform(), "cpus": os.cpu_count(), "threads": 2, "order": ORDER, "tol": TOL,
         "rows": rows}, indent=2))
    print(f"wrote {RESULTS / 'schwarz_condition.json'}")


if __name__ == "__main__":
    main()
