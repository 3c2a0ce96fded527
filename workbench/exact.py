"""Closed forms (SPEC §8): exact thickness potentials and true middle surfaces.

Potentials are returned as NGSolve CoefficientFunctions (value and gradient) for error norms;
middle surfaces as numpy functions ``points (n, 3) -> (signed distance (n,), unit normal (n, 3))``.
No stage imports this module except to report errors against known solutions.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import prolate_spheroids

# --------------------------------------------------------------------------------------------
# thickness potentials V3 with V3 = +h/2 on outer, -h/2 on inner


def sphere_constants(g):
    """V3 = B - Ri Re / r on the sphere shell; returns (Ri, Re, B)."""
    ri, re = g.R - g.h / 2, g.R + g.h / 2
    return ri, re, g.h / 2 + ri


def sphere_mid_radius(g) -> float:
    """Radius of the V3 = 0 sphere: 2 Ri Re / (Ri + Re) (SPEC §8)."""
    ri, re, _ = sphere_constants(g)
    return 2 * ri * re / (ri + re)


def _q0(xi):
    """Legendre function of the second kind Q0(xi) = 1/2 ln((xi + 1)/(xi - 1)), xi > 1."""
    return 0.5 * math.log((xi + 1) / (xi - 1))


def prolate_constants(g):
    """V3 = A Q0(xi) + B, xi = (d1 + d2)/(2 f) the prolate spheroidal coordinate; (A, B, f)."""
    (ai, _), (ae, _), f = prolate_spheroids(g)
    qi, qe = _q0(ai / f), _q0(ae / f)
    a_coef = g.h / (qe - qi)
    return a_coef, g.h / 2 - a_coef * qe, f


def exact_capacitance(g):
    """C = integral |grad V3|^2 / h^2 where known: sphere 4 pi Ri Re / h, confocal prolate shell
    4 pi f |A| / h (the flux of A Q0 through a spheroid is 4 pi f A), slab Lx Ly / h."""
    if g.kind == "sphere":
        ri, re, _ = sphere_constants(g)
        return 4 * math.pi * ri * re / g.h
    if g.kind == "prolate":
        a_coef, _, f = prolate_constants(g)
        return 4 * math.pi * f * abs(a_coef) / g.h
    if g.kind == "slab":
        return g.Lx * g.Ly / g.h
    return None


def exact_thickness_potential(g):
    """(V3, grad V3) as CoefficientFunctions, or None where no closed form is known."""
    from ngsolve import CF, log, sqrt, x, y, z

    if g.kind == "slab":
        return z, CF((0, 0, 1))
    if g.kind == "sphere":
        ri, re, b = sphere_constants(g)
        r = sqrt(x * x + y * y + z * z)
        return b - ri * re / r, ri * re / r ** 3 * CF((x, y, z))
    if g.kind == "prolate":
        a_coef, b, f = prolate_constants(g)
        d1 = sqrt(x * x + y * y + (z - f) ** 2)
        d2 = sqrt(x * x + y * y + (z + f) ** 2)
        xi = (d1 + d2) / (2 * f)
        value = a_coef * 0.5 * log((xi + 1) / (xi - 1)) + b
        grad_xi = (CF((x, y, z - f)) / d1 + CF((x, y, z + f)) / d2) / (2 * f)
        return value, a_coef * (-1 / (xi * xi - 1)) * grad_xi
    return None


def exact_angular_potential(g):
    """(V_theta, grad V_theta) = (theta in [0, 2 pi), (-y, x) / rho^2) on a slit shell of revolution
    about z with open poles (ellipsoid with b = c): theta is harmonic, its gradient is tangent to
    every surface of revolution (natural conditions hold) and it jumps by 2 pi across the slit.
    None elsewhere."""
    from ngsolve import CF, IfPos, atan2, x, y

    if g.kind != "ellipsoid" or not g.slit or g.b != g.c:  # a slit implies open poles (validation)
        return None
    angle = atan2(y, x)
    rho2 = x * x + y * y
    return IfPos(angle, angle, angle + 2 * math.pi), CF((-y, x, 0)) / rho2


# --------------------------------------------------------------------------------------------
# true (or nominal) middle surfaces


def ellipsoid_distance(points, axes, iterations: int = 80):
    """Signed distance (positive outside) and outward unit normal of the nearest point on the
    ellipsoid sum (x_i / axes_i)^2 = 1. The nearest point is x_i = p_i a_i^2 / (a_i^2 + t) with t
    the root of F(t) = sum (p_i a_i / (a_i^2 + t))^2 - 1 on t > -min a_i^2 (F decreasing there);
    safeguarded Newton with a bracket, vectorized."""
    p = np.asarray(points, dtype=float)
    a2 = np.asarray(axes, dtype=float) ** 2
    lo = np.full(len(p), -a2.min() * (1 - 1e-12))
    hi = np.full(len(p), np.linalg.norm(p, axis=1) * np.sqrt(a2.max()) + a2.max())
    t = np.zeros(len(p))
    for _ in range(iterations):
        q = p * np.sqrt(a2) / (a2 + t[:, None])
        fval = (q ** 2).sum(axis=1) - 1
        dval = -2 * (q ** 2 / (a2 + t[:, None])).sum(axis=1)
        lo = np.where(fval > 0, t, lo)
        hi = np.where(fval <= 0, t, hi)
        step = t - fval / dval
        t = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
    nearest = p * a2 / (a2 + t[:, None])
    normal = nearest / a2
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    dist = np.einsum("ij,ij->i", p - nearest, normal)
    return dist, normal


def middle_surface(g):
    """``points -> (signed distance, unit normal)`` of the true middle surface (sphere radius R,
    torus tube radius r, slab z = 0) or the nominal one (ellipsoid (a, b, c), prolate (a, b, b));
    the second value names which."""
    if g.kind == "sphere":
        def sphere(p):
            r = np.linalg.norm(p, axis=1)
            return r - g.R, p / r[:, None]
        return sphere, "true"
    if g.kind == "torus":
        def torus(p):
            rho = np.hypot(p[:, 0], p[:, 1])
            q = np.stack([rho - g.R, p[:, 2]], axis=1)
            qn = np.linalg.norm(q, axis=1)
            n = np.stack([q[:, 0] / qn * p[:, 0] / rho, q[:, 0] / qn * p[:, 1] / rho, q[:, 1] / qn], axis=1)
            return qn - g.r, n
        return torus, "true"
    if g.kind == "slab":
        def plane(p):
            return p[:, 2].copy(), np.tile([0.0, 0.0, 1.0], (len(p), 1))
        return plane, "true"
    if g.kind == "ellipsoid":
        # our axis order: x <-> b, y <-> c, z <-> a
        return (lambda p: ellipsoid_distance(p, (g.b, g.c, g.a))), "nominal"
    if g.kind == "prolate":
        return (lambda p: ellipsoid_distance(p, (g.b, g.b, g.a))), "nominal"
    return None, None


def potential_errors(gf, exact, mesh, order: int) -> dict:
    """L2 and H1-seminorm errors of ``gf`` against ``exact = (value, gradient)`` CFs, with a
    quadrature of order 2 * order + 4 (the exact solutions are not polynomials)."""
    from ngsolve import Integrate, InnerProduct, TaskManager, grad, sqrt

    value, gradient = exact
    e_grad = grad(gf) - gradient
    with TaskManager():
        l2 = Integrate((gf - value) ** 2, mesh, order=2 * order + 4)
        h1 = Integrate(InnerProduct(e_grad, e_grad), mesh, order=2 * order + 4)
    return {"l2": float(sqrt(l2)) if l2 > 0 else 0.0, "h1": float(sqrt(h1)) if h1 > 0 else 0.0}
