"""Studies over meshes and orders (SPEC §8). Results are tidy rows (one per run) written as CSV.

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

    from .geometry import mesh_scene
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
            tp = thickness_potential(mr, s)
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
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path
