"""A posteriori error estimation and adaptive refinement on curved meshes (SPEC §8).

Estimator (Zienkiewicz-Zhu type): the recovered flux sigma* is the averaged projection of grad V_h
into *vector H1* of the same order (``GridFunction.Set``: element-wise L2 projection, then averaging
of shared dofs). Vector H1 rather than H(div): the potentials are smooth up to curved boundaries and
have no material jumps inside a domain, so a continuous recovered gradient is the natural
superconvergent target, and the averaging needs no global solve (an equilibrated H(div) flux would
need local patch problems). eta_T^2 = int_T |sigma* - grad V_h|^2; eta = sqrt(sum eta_T^2) estimates
the H1-seminorm error.

``adaptive_solve(scene, solve, exact=None, ...)`` runs solve -> estimate -> Dörfler mark -> refine
(``ngsolve.Mesh.Refine`` bisects the marked elements, projecting new boundary points onto the CSG
surfaces) -> ``Curve(order)`` again (Refine drops the curved elements), until a tolerance, a dof
budget or a time budget is reached. Every step is recorded and reported through ``progress``.
"""
from __future__ import annotations

import math
import time

import numpy as np


def zz_estimator(solution, mesh, order: int):
    """(eta, eta_T^2 per element as numpy) of a solved potential (value + gradient CFs)."""
    from ngsolve import GridFunction, InnerProduct, Integrate, TaskManager, VectorH1

    with TaskManager():
        flux = GridFunction(VectorH1(mesh, order=order))
        flux.Set(solution.gradient)
        diff = flux - solution.gradient
        local = np.asarray(Integrate(InnerProduct(diff, diff), mesh, element_wise=True, order=2 * order + 2))
    return math.sqrt(max(local.sum(), 0.0)), local


def dorfler_mark(local: np.ndarray, bulk: float) -> np.ndarray:
    """The smallest set of elements whose eta_T^2 add up to ``bulk`` of the total (boolean mask)."""
    order = np.argsort(local)[::-1]
    cumulative = np.cumsum(local[order])
    count = int(np.searchsorted(cumulative, bulk * cumulative[-1]) + 1)
    mask = np.zeros(len(local), dtype=bool)
    mask[order[:count]] = True
    return mask


def refine_marked(mesh, mask: np.ndarray, order: int) -> None:
    """Bisect the marked elements (and what conformity needs), then curve again."""
    from ngsolve import VOL
    for el in mesh.Elements(VOL):
        mesh.SetRefinementFlag(el, bool(mask[el.nr]))
    mesh.Refine()
    mesh.Curve(order)


def adaptive_solve(mesh, order: int, solve, exact=None, bulk: float = 0.5, tol: float = 0.0,
                   max_ndof: int = 200_000, max_steps: int = 12, time_budget: float = 120.0,
                   progress=print) -> list[dict]:
    """Adaptive loop on ``mesh`` (refined in place). ``solve(mesh) -> LaplaceSolution``; ``exact``
    = (value, gradient) CFs for the true error. One record per step."""
    from ngsolve import CF, Integrate, InnerProduct, sqrt

    rows = []
    t_start = time.perf_counter()
    for step in range(max_steps):
        sol = solve(mesh)
        t0 = time.perf_counter()
        eta, local = zz_estimator(sol, mesh, order)
        t_est = time.perf_counter() - t0
        row = {"step": step, "ne": mesh.ne, "ndof": sol.ndof, "estimate": eta,
               "assemble_s": sol.timings.get("assemble", 0.0), "solve_s": sol.timings.get("solve", 0.0),
               "estimate_s": t_est, "wall_s": time.perf_counter() - t_start,
               "volume": Integrate(CF(1), mesh, order=2 * order),
               "energy": Integrate(InnerProduct(sol.gradient, sol.gradient), mesh, order=2 * order)}
        if exact is not None:
            e = sol.gradient - exact[1]
            row["error_h1"] = math.sqrt(Integrate(InnerProduct(e, e), mesh, order=2 * order + 4))
            row["efficiency"] = eta / row["error_h1"] if row["error_h1"] > 0 else float("nan")
        rows.append(row)
        progress(f"  adaptive step {step}: ne {mesh.ne}, ndof {sol.ndof}, estimate {eta:.3e}"
                 + (f", true {row['error_h1']:.3e}, efficiency {row['efficiency']:.2f}" if exact is not None else ""))
        if eta <= tol or sol.ndof >= max_ndof or time.perf_counter() - t_start >= time_budget:
            break
        refine_marked(mesh, dorfler_mark(local, bulk), order)
    return rows
