"""Stage 4a: elementary shell deformations from the electric frame (SPEC §5, Eqs. 24-25).

F_el = I + a_el V2 (x) V2 (elongation along the meridians), F_ben = I + a_ben V3 V1 (x) V1 (bending:
the parallels stretch in proportion to the thickness coordinate V3). Neither field is a gradient;
the displacement u minimizing integral |I + grad u - F|^2 (translations fixed: zero mean) turns it
into a shape. Both F - I and u are linear in the amplitude, so they are solved once for a = 1 and
scaled: a slider on a never re-solves anything.

``elementary_deformations(potential, frames, mesh_result, scene) -> Deformations``;
``compare_with_analytic`` measures them against the exact maps of ``workbench.analytic``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .frames import outer
from .sampling import evaluate_mapped, map_points


def electric_strains(potential, frames) -> dict:
    """F - I at unit amplitude: {"elongation": V2 (x) V2, "bending": V3 V1 (x) V1} (Eqs. 24-25)."""
    return {"elongation": outer(frames.tangent2, frames.tangent2).Compile(),
            "bending": (potential.gf * outer(frames.tangent1, frames.tangent1)).Compile()}


def best_fit_displacement(mesh, order: int, strain):
    """u in [H1]^3 minimizing integral |grad u - strain|^2, mean of u zero: solves
    integral grad u : grad v = integral strain : grad v with one vertex pinned, then shifts."""
    from ngsolve import (BilinearForm, BitArray, CF, GridFunction, InnerProduct, Integrate, LinearForm,
                         TaskManager, VectorH1, dx, grad)

    fes = VectorH1(mesh, order=order)
    u, v = fes.TnT()
    with TaskManager():
        a = BilinearForm(InnerProduct(grad(u), grad(v)) * dx).Assemble()
        f = LinearForm(InnerProduct(strain, grad(v)) * dx).Assemble()
        free = BitArray(fes.FreeDofs())
        for comp in range(3):  # the kernel is the constants: pin one vertex in each component
            free[comp * fes.components[0].ndof] = False
        gf = GridFunction(fes)
        gf.vec.data = a.mat.Inverse(free, inverse="sparsecholesky") * f.vec
        volume = Integrate(CF(1), mesh)
        mean = np.asarray(Integrate(gf, mesh)) / volume
        shifted = GridFunction(fes)
        shifted.Set(gf - CF(tuple(float(m) for m in mean)))
    return shifted


@dataclass
class Deformations:
    strains: dict            # name -> F - I at unit amplitude (CoefficientFunction)
    displacements: dict      # name -> best-fit u at unit amplitude (GridFunction)
    amplitudes: dict         # name -> the scene's amplitude
    timings: dict = field(default_factory=dict)
    comparison: list = field(default_factory=list)

    def summary(self) -> dict:
        return {"amplitudes": self.amplitudes, "comparison": self.comparison}


AMPLITUDE_NAMES = {"elongation": "alpha_el", "bending": "alpha_ben"}


def elementary_deformations(potential, frames, mesh_result, scene) -> Deformations:
    t0 = time.perf_counter()
    strains = electric_strains(potential, frames)
    displacements = {name: best_fit_displacement(mesh_result.mesh, scene.order, strain)
                     for name, strain in strains.items()}
    amplitudes = {name: scene.amplitude(key, 0.05) for name, key in AMPLITUDE_NAMES.items()}
    return Deformations(strains=strains, displacements=displacements, amplitudes=amplitudes,
                        timings={"deformations": time.perf_counter() - t0})


def _rigid_fit(points, u):
    """The least-squares rigid (infinitesimal) motion c + w ^ x of a displacement field."""
    n = len(points)
    rows = np.zeros((3 * n, 6))
    x = points - points.mean(axis=0)
    for k in range(3):
        rows[k::3, k] = 1.0
    # (w ^ x)_k columns: w = (w0, w1, w2)
    rows[0::3, 4], rows[0::3, 5] = x[:, 2], -x[:, 1]
    rows[1::3, 3], rows[1::3, 5] = -x[:, 2], x[:, 0]
    rows[2::3, 3], rows[2::3, 4] = x[:, 1], -x[:, 0]
    coef, *_ = np.linalg.lstsq(rows, u.reshape(-1), rcond=None)
    return (rows @ coef).reshape(n, 3)


def compare_with_analytic(deformations, mesh, geometry, amplitudes, z_max_fraction: float = 0.8) -> list:
    """Rows {deformation, alpha, F_rel_L2, u_rel_L2}: ||F_electric - F_analytic|| / ||F_analytic - I||
    and ||u_h - u_analytic|| / ||u_analytic|| (rigid motion of the difference removed), over the
    quadrature points with |z| < z_max_fraction * a (the elongated analytic map leaves the
    ellipsoid near the poles). Needs a shell of revolution (b = c)."""
    from ngsolve import CF, IntegrationRule, TET, x, y, z

    from .analytic import EllipsoidCoordinates

    coords = EllipsoidCoordinates(geometry.a, geometry.b)
    rule = IntegrationRule(TET, 4)
    mapped = map_points(mesh, np.array([p.point for p in rule]))
    weights = np.tile([w for w in rule.weights], mesh.ne)
    names = list(deformations.strains)
    fields = CF(tuple([x, y, z] + [deformations.strains[n] for n in names]
                      + [deformations.displacements[n] for n in names]))
    values = evaluate_mapped(fields, mapped)
    jac = evaluate_mapped(_jacobian_det(), mapped)[:, 0]
    w = weights * np.abs(jac)
    pts = values[:, :3]
    keep = np.abs(pts[:, 2]) < z_max_fraction * geometry.a
    pts, w, values = pts[keep], w[keep], values[keep]
    theta, zc, zeta = coords.coordinates(pts)
    rows = []
    for k, name in enumerate(names):
        strain = values[:, 3 + 9 * k: 12 + 9 * k].reshape(-1, 3, 3)
        off = 3 + 9 * len(names) + 3 * k
        u_unit = values[:, off: off + 3]
        for alpha in amplitudes[name]:
            x_an, f_an = getattr(coords, name)(theta, zc, zeta, alpha)
            u_an = x_an - pts
            f_el = np.eye(3) + alpha * strain
            df = np.sqrt(np.sum(w * np.sum((f_el - f_an) ** 2, axis=(1, 2))))
            ref = np.sqrt(np.sum(w * np.sum((f_an - np.eye(3)) ** 2, axis=(1, 2))))
            du = alpha * u_unit - u_an
            du = du - _rigid_fit(pts, du)
            u_ref = u_an - _rigid_fit(pts, u_an)
            rows.append({"deformation": name, "alpha": alpha, "F_rel_L2": float(df / ref),
                         "u_rel_L2": float(np.sqrt(np.sum(w * np.sum(du ** 2, axis=1)))
                                           / np.sqrt(np.sum(w * np.sum(u_ref ** 2, axis=1))))})
    return rows


def _jacobian_det():
    from ngsolve import specialcf
    from ngsolve.fem import Det
    return Det(specialcf.JacobianMatrix(3))
