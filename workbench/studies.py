"""Studies over meshes and orders (docs/theory.md §8). Results are tidy rows (one per run) written as CSV.

``appendix_study(scene) -> list[dict]``: the paper's Appendix on the annulus ri <= r <= re. The
electric radial coordinate r_h solves the Laplace problem r_h = ri on inner, re on outer: its exact
value is the harmonic r_ex = ri + (re - ri) ln(r/ri) / ln(re/ri), close to (not equal to) r. The
one-parameter Galerkin problem for u_h = a_h ln(r_h) + b_h with boundary fluxes sigma_i (inner),
sigma_e (outer) and test functions a^ ln(r_h) gives
    a_h = (sigma_i int_inner ln r_h ds + sigma_e int_outer ln r_h ds) / int |grad r_h|^2 / r_h^2 dx
(b_h drops out). Three reference values:
  a_exact_rh   the same formula with r_ex, by 1D quadrature in r (no mesh): the limit of a_h;
  a_rh_mesh    the same with r_ex, integrated on the curved mesh (geometry + quadrature error only);
  a_exact      with r_h = r: (sigma_i ri ln ri + sigma_e re ln re)/ln(re/ri) = sigma_e re = -0.9 for
               the paper's data (sigma_i = 1, sigma_e = -0.9, ri = 0.9, re = 1); a_exact_rh - a_exact
               is the model error of the electric coordinate.
"""
from __future__ import annotations

import csv
import math
import time
from pathlib import Path

from .scene import STUDY_STRATEGIES

__all__ = ["appendix_study", "appendix_exact", "appendix_exact_rh", "convergence_study", "study_problem",
           "study_measures", "verdict", "plot_error_vs_cost", "write_csv", "format_rows", "STRATEGIES"]


def appendix_exact(g, sigma_i: float, sigma_e: float) -> float:
    """a for r_h = r: (sigma_i ri ln ri + sigma_e re ln re) / ln(re / ri)."""
    return (sigma_i * g.ri * math.log(g.ri) + sigma_e * g.re * math.log(g.re)) / math.log(g.re / g.ri)


def appendix_exact_rh(g, sigma_i: float, sigma_e: float) -> float:
    """a for the exact harmonic r_h, by adaptive 1D quadrature of int |r_h'|^2 / r_h^2 2 pi r dr."""
    from scipy.integrate import quad
    k = (g.re - g.ri) / math.log(g.re / g.ri)

    def rh(r):
        return g.ri + k * math.log(r / g.ri)

    den, _ = quad(lambda r: (k / r) ** 2 / rh(r) ** 2 * 2 * math.pi * r, g.ri, g.re, epsabs=0, epsrel=1e-13)
    num = 2 * math.pi * (sigma_i * g.ri * math.log(g.ri) + sigma_e * g.re * math.log(g.re))
    return num / den


def galerkin_a(mesh, r_h, r_h_grad, sigma_i: float, sigma_e: float, order: int) -> float:
    from ngsolve import BND, InnerProduct, Integrate, log
    q = 2 * order + 4  # the integrands are not polynomials: generous quadrature
    num = (sigma_i * Integrate(log(r_h), mesh, BND, order=q, definedon=mesh.Boundaries("inner"))
           + sigma_e * Integrate(log(r_h), mesh, BND, order=q, definedon=mesh.Boundaries("outer")))
    den = Integrate(InnerProduct(r_h_grad, r_h_grad) / (r_h * r_h), mesh, order=q)
    return num / den


def appendix_study(scene, progress=print) -> list[dict]:
    """One row per (mesh level, order): ndof, a_h (electric r_h), a_exact_rh (r_h = r by quadrature),
    their errors against the closed form, and the wall time of the solve."""
    import dataclasses

    from ngsolve import CF, log, sqrt, x, y

    from .meshing import mesh_scene
    from .potentials import thickness_potential

    g = scene.geometry
    spec = scene.study
    exact = appendix_exact(g, spec.sigma_inner, spec.sigma_outer)
    exact_rh = appendix_exact_rh(g, spec.sigma_inner, spec.sigma_outer)
    rows = []
    for level in spec.levels:
        for order in spec.orders:
            s = scene.replace(order=order, mesh=dataclasses.replace(scene.mesh, refinements=level, min_layers=1))
            t0 = time.perf_counter()
            mr = mesh_scene(s)
            tp = thickness_potential(s, mesh=mr)
            wall = time.perf_counter() - t0
            shift = (g.ri + g.re) / 2  # V3 = r_h - (ri + re)/2
            a_h = galerkin_a(mr.mesh, tp.gf + shift, tp.gradient, spec.sigma_inner, spec.sigma_outer, order)
            r = sqrt(x * x + y * y)
            k = (g.re - g.ri) / math.log(g.re / g.ri)
            a_mesh = galerkin_a(mr.mesh, g.ri + k * log(r / g.ri), k * CF((x, y)) / (r * r),
                                spec.sigma_inner, spec.sigma_outer, order)
            row = {"mesh": "coarse" if level == 0 else f"refined{level}", "level": level, "order": order,
                   "ndof": tp.ndof, "ne": mr.ne, "a_h": a_h, "a_exact_rh": exact_rh, "a_rh_mesh": a_mesh,
                   "a_exact": exact, "error_vs_exact_rh": abs(a_h - exact_rh),
                   "model_error": abs(exact_rh - exact), "wall_s": wall}
            rows.append(row)
            progress(f"  level {level} order {order}: ndof {tp.ndof}, a_h = {a_h:.12f} "
                     f"(exact r_h: {exact_rh:.12f}, on the mesh {a_mesh:.12f}; r_h = r: {exact:.12f})")
    return rows


def write_csv(rows: list[dict], path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        # the union of the rows' keys, in order of appearance (adaptive rows carry more than uniform ones)
        writer = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        writer.writeheader()
        writer.writerows(rows)
    return path


STRATEGIES = STUDY_STRATEGIES


def study_problem(scene):
    """What a convergence study solves: ``(solve(mesh, order, element_orders=None) -> LaplaceSolution,
    exact (value, gradient) CFs or None)`` for ``scene.study.potential`` (the data of
    :func:`workbench.potentials.laplace_problem`)."""
    from .exact import exact_potential
    from .potentials import laplace_problem, solve_laplace

    potential = scene.study.potential
    exact = exact_potential(potential, scene.geometry)

    def solve(mesh, order, element_orders=None):
        return solve_laplace(mesh, order, solver_spec=scene.solver, element_orders=element_orders,
                             **laplace_problem(potential, mesh, scene.geometry))
    return solve, exact


def study_measures(scene):
    """``measure(mesh, solution) -> dict`` of the quantities the scene names (study.quantities)."""
    from .errors import SceneError

    names = scene.study.quantities
    if "midsurface_drift" in names and scene.geometry.middle_surface()[0] is None:
        raise SceneError(f"study.quantities: midsurface_drift needs a known middle surface; "
                         f"{scene.kind} geometry {scene.geometry} has none")

    def measure(mesh, sol):
        out = {}
        if "midsurface_drift" in names:
            from .midsurface import midsurface_drift
            t0 = time.perf_counter()
            out.update(midsurface_drift(mesh, sol.gf, scene.geometry, scene.viz.subdivision))
            out["measure_s"] = time.perf_counter() - t0
        return out
    return measure


def convergence_study(scene, kinds=STRATEGIES, progress=print) -> list[dict]:
    """The study potential by uniform h-refinement, p-refinement, adaptive h and adaptive hp
    refinement. One row per run/step: strategy, order (hp: the largest, plus the mean), ndof, wall
    time (uniform: that run, meshing included; adaptive: cumulative from the first mesh; neither
    counts the time spent measuring the scene's quantities, reported as measure_s), stage
    times, the estimate (``study.estimator``), energy int |grad V|^2 (and for V3 the capacitance),
    where the potential is known exactly the true H1-seminorm error and the efficiency index, the
    curved elements' quality, and the scene's quantities. ``wall_s`` is cumulative within a strategy
    from its first step, meshing counted once: uniform h refines one base mesh level by level,
    uniform p curves one mesh at each order, the adaptive loops refine in place; so a curve of error
    against time never runs backwards. A uniform strategy does not need its estimate, which is
    measured beside its cost."""
    import dataclasses

    from ngsolve import Integrate, InnerProduct

    from .errors import BudgetError
    from .estimators import adaptive_solve, estimate, true_h1_error
    from .meshing import curve_without_folds, curved_quality, mesh_scene, uniform_refine

    solve, exact = study_problem(scene)
    measure = study_measures(scene)
    thickness = scene.study.potential == "thickness"
    c_exact = scene.geometry.exact_capacitance() if thickness else None
    h = scene.geometry.h
    spec = scene.study
    rows = []

    def finish(row):
        if thickness:
            row["capacitance"] = row["energy"] / h ** 2
            if c_exact is not None:
                row["capacitance_rel_error"] = abs(row["capacitance"] / c_exact - 1)
        rows.append(row)
        progress(f"  {row['strategy']:8s} step {row['step']}: p={row['order']} ndof {row['ndof']:8d} "
                 f"estimate {row['estimate']:.3e}"
                 + (f" true {row['error_h1']:.3e} eff {row['efficiency']:.2f}" if "error_h1" in row else "")
                 + f" {row['wall_s']:.2f} s")

    def uniform_row(strategy, step, mesh, order, cost, mesh_s, geometry_order=None):
        """Solve on ``mesh`` at ``order``; ``cost`` is the strategy's time so far (meshing included).
        The estimate is not part of a uniform strategy's cost: it is measured beside it."""
        t0 = time.perf_counter()
        sol = solve(mesh, order)
        cost += time.perf_counter() - t0
        t1 = time.perf_counter()
        try:
            eta, _ = estimate(spec.estimator, sol, mesh, order)
            note = None
        except BudgetError as exc:  # the solve fitted, its estimate does not: the row keeps the true error
            eta, note = float("nan"), str(exc)
            progress(f"  {strategy} step {step}: no estimate, {exc}")
        geometry_order = order if geometry_order is None else geometry_order
        row = {"strategy": strategy, "step": step, "order": order, "geometry_order": geometry_order,
               "ne": mesh.ne, "ndof": sol.ndof,
               "mesh_s": mesh_s, "assemble_s": sol.timings["assemble"], "solve_s": sol.timings["solve"],
               "estimate_s": time.perf_counter() - t1, "estimate": eta, "estimator": spec.estimator,
               "energy": Integrate(InnerProduct(sol.gradient, sol.gradient), mesh, order=2 * order),
               **{f"curved_{k}": v for k, v in curved_quality(mesh, geometry_order).items()}, "wall_s": cost}
        if note is not None:
            row["estimate_note"] = note
        if exact is not None:
            row["error_h1"] = true_h1_error(sol, exact, mesh, order)
            row["efficiency"] = eta / row["error_h1"]
        row.update(measure(mesh, sol))
        finish(row)
        return cost

    if "h" in kinds:
        # one base mesh, refined level by level: the time of a level includes the levels before it
        levels = sorted(spec.levels)
        t0 = time.perf_counter()
        base = mesh_scene(scene.replace(mesh=dataclasses.replace(scene.mesh, refinements=levels[0])))
        mesh, level = base.mesh, levels[0]
        cost = mesh_s = time.perf_counter() - t0
        for step, target in enumerate(levels):
            t0 = time.perf_counter()
            while level < target:
                mesh = uniform_refine(mesh, scene.mesh.smooth_refined)
                level += 1
            mesh.Curve(scene.order)
            refine_s = time.perf_counter() - t0
            cost += refine_s
            cost = uniform_row("h", step, mesh, scene.order, cost, mesh_s if step == 0 else refine_s)
    if "p" in kinds:
        # the scene's mesh (the adaptive loops start from it too), curved again at each order: at the
        # order itself, or an order or two above where that folds (meshing.curve_without_folds); if
        # some order has no fold-free curving, a mesh fold-free at every order is generated instead
        orders = sorted(spec.orders)
        t0 = time.perf_counter()
        mr = mesh_scene(scene)
        geometry = {p: curve_without_folds(mr.mesh, p) for p in orders}
        if None in geometry.values():
            mr = mesh_scene(scene.replace(order=orders[-1]), check_orders=tuple(orders))
            geometry = {p: p for p in orders}
        cost = mesh_s = time.perf_counter() - t0
        for step, order in enumerate(orders):
            t0 = time.perf_counter()
            mr.mesh.Curve(geometry[order])
            cost += time.perf_counter() - t0
            cost = uniform_row("p", step, mr.mesh, order, cost, mesh_s if step == 0 else 0.0,
                               geometry_order=geometry[order])
    for strategy in ("adaptive", "hp"):
        if strategy not in kinds:
            continue
        steps = adaptive_solve(scene, lambda mesh, orders: solve(mesh, scene.order, orders),
                               exact=exact, estimator=spec.estimator,
                               bulk=spec.hp_bulk if strategy == "hp" else spec.bulk, tol=spec.tol,
                               max_ndof=spec.max_ndof, max_steps=spec.max_steps, time_budget=spec.time_budget,
                               hp=strategy == "hp", smooth_threshold=spec.smooth_threshold,
                               max_order=spec.max_order, measure=measure, progress=lambda *_: None)
        for r in steps:
            finish(dict(r, strategy=strategy))
    return rows


def verdict(rows: list[dict]) -> str:
    """Which strategy reaches the smallest error every strategy reached in the least wall time, and
    which reaches the smallest error two strategies reached (a strategy that stops early, e.g.
    uniform h after two levels, must not decide alone at what error the others are compared)."""
    key = "error_h1" if all("error_h1" in r for r in rows) else "estimate"
    by = {}
    for r in rows:
        by.setdefault(r["strategy"], []).append(r)
    if len(by) < 2:
        return f"one strategy only ({', '.join(by)}): nothing to compare"
    label = "true H1 error" if key == "error_h1" else "estimated H1 error"

    def fastest(target):
        reach = {name: min(r["wall_s"] for r in rs if r[key] <= target * (1 + 1e-12))
                 for name, rs in by.items() if min(r[key] for r in rs) <= target * (1 + 1e-12)}
        best = min(reach, key=reach.get)
        others = ", ".join(f"{n} {t:.2f} s" for n, t in sorted(reach.items(), key=lambda kv: kv[1]))
        return best, others

    smallest = sorted(min(r[key] for r in rs) for rs in by.values())
    common, finer = smallest[-1], smallest[1]
    best, others = fastest(common)
    text = f"to the {label} {common:.3e} (the smallest every strategy reached): {best} is fastest ({others})"
    if finer < common:
        best, others = fastest(finer)
        text += f"; to {finer:.3e} (the smallest two strategies reached): {best} is fastest ({others})"
    return text


def plot_error_vs_cost(rows: list[dict], path, potential_label: str = "V3") -> Path:
    """Log-log error against ndof and against wall time, all strategies on the same axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "error_h1" if all("error_h1" in r for r in rows) else "estimate"
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for name in dict.fromkeys(r["strategy"] for r in rows):
        rs = [r for r in rows if r["strategy"] == name]
        for ax, x in zip(axes, ("ndof", "wall_s")):
            ax.loglog([r[x] for r in rs], [r[key] for r in rs], "o-", label=f"{name} ({key})")
            if key == "error_h1":
                ax.loglog([r[x] for r in rs], [r["estimate"] for r in rs], "x:", color=ax.lines[-1].get_color(),
                          label=f"{name} (estimate)")
    axes[0].set_xlabel("ndof")
    axes[1].set_xlabel("wall time [s]")
    for ax in axes:
        ax.set_ylabel(f"H1-seminorm error of {potential_label}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def format_rows(rows: list[dict], columns) -> str:
    """A plain-text table of ``columns`` of tidy rows (floats in %.6g)."""
    def cell(v):
        return f"{v:.6g}" if isinstance(v, float) else str(v)
    body = [[cell(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(b[i]) for b in body)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(b, widths)) for b in body]
    return "\n".join(lines)
