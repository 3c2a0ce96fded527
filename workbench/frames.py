"""The frames stage: local bases from the thickness potential (docs/theory.md §4, Eqs. 20-23).

All fields are NGSolve CoefficientFunctions: cheap to build, evaluated where drawn or integrated.
``frames(scene, mesh=..., thickness_potential=...) -> Frames``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import CoefficientFunction

    from .meshing import MeshResult
    from .potentials import ThicknessPotential

__all__ = ["Frames", "frames", "cross", "outer", "normalized", "normal_field", "paper_tangents",
           "robust_tangents", "dual_basis", "degeneracy_report"]

I_X, I_Y, I_Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _cf(vec):
    from ngsolve import CF
    return CF(vec)


def cross(u, v):
    """u ^ v of two 3-vector CoefficientFunctions."""
    from ngsolve import CF
    return CF((u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]))


def outer(u, v):
    """u (x) v of two 3-vector CoefficientFunctions, as a 3x3 CF."""
    from ngsolve import CF
    return CF(tuple(u[i] * v[j] for i in range(3) for j in range(3)), dims=(3, 3))


def normalized(u):
    from ngsolve import Norm
    return u / Norm(u)


def normal_field(potential_gf):
    """n0 = grad V3 / |grad V3| (Eq. 20)."""
    from ngsolve import grad
    return normalized(grad(potential_gf))


def paper_tangents(potential_gf):
    """V1 = i_z ^ grad V3 / |.|, V2 = i_y ^ grad V3 / |.| (Eqs. 21-22), as printed in the paper.
    They degenerate where grad V3 is parallel to i_z (poles) or to i_y (the sides y = +-c):
    see :func:`degeneracy_report`. V2 is not orthogonal to V1 in general."""
    from ngsolve import grad
    g = grad(potential_gf)
    return normalized(cross(_cf(I_Z), g)), normalized(cross(_cf(I_Y), g))


def robust_tangents(n0, tol: float):
    """Right-handed orthonormal (V1, V2, n0): V1 = i_z ^ n0 / |.|, V2 = n0 ^ V1. Where
    |i_z ^ n0| < tol (near the poles) the reference vector i_x replaces i_z, so V1 stays defined;
    the frame then jumps across that small cap (its size is in the degeneracy report)."""
    from ngsolve import IfPos, Norm
    w_z = cross(_cf(I_Z), n0)
    w_x = cross(_cf(I_X), n0)
    v1 = normalized(IfPos(Norm(w_z) - tol, w_z, w_x))
    return v1, cross(n0, v1)


def dual_basis(g1, g2, g3):
    """Contravariant vectors of a covariant basis (Eq. 23, Eq. 4):
    g^1 = (g_2 ^ g_3)/J, g^2 = (g_3 ^ g_1)/J, g^3 = (g_1 ^ g_2)/J, J = (g_1 ^ g_2) . g_3.
    The same formula maps a contravariant basis back to its covariant one (Eq. 31)."""
    from ngsolve import InnerProduct
    jac = InnerProduct(cross(g1, g2), g3)
    return cross(g2, g3) / jac, cross(g3, g1) / jac, cross(g1, g2) / jac, jac


def degeneracy_report(potential_gf, mesh, order: int, tol: float) -> dict:
    """Where the paper's tangents degenerate: the volume fractions where |i_z ^ n0| < tol and
    |i_y ^ n0| < tol, and the z-range of the first (the polar caps)."""
    from ngsolve import CF, Integrate, IfPos, Norm, TaskManager, z

    n0 = normal_field(potential_gf)
    ind_z = IfPos(tol - Norm(cross(_cf(I_Z), n0)), 1.0, 0.0)
    ind_y = IfPos(tol - Norm(cross(_cf(I_Y), n0)), 1.0, 0.0)
    # one integral of a stacked, compiled integrand; the indicators are discontinuous, so a
    # quadrature of the element order is as good as any (the fractions are quadrature estimates)
    moments = CF((1.0, ind_z, ind_y, ind_z * IfPos(z, z, -z))).Compile()
    with TaskManager():
        volume, vol_z, vol_y, z_moment = Integrate(moments, mesh, order=order)
    out = {"tol": tol, "fraction_i_z": vol_z / volume, "fraction_i_y": vol_y / volume,
           # mean |z| over the degenerate set locates the polar caps without sampling
           "mean_abs_z_i_z": z_moment / vol_z if vol_z > 0 else None}
    out["fraction"] = max(out["fraction_i_z"], out["fraction_i_y"])
    return out


@dataclass(frozen=True)
class Frames:
    """n0, the tangents of the chosen kind, their contravariant duals, and the degeneracy report.
    ``stacked`` is (n0, tangent1, tangent2) as one 9-component field compiled together, so grad V3
    is evaluated once for the three (drawing: 0.12 s against 0.22 s on the default mesh's lattice,
    docs/performance.md)."""

    normal: "CoefficientFunction"
    tangent1: "CoefficientFunction"
    tangent2: "CoefficientFunction"
    kind: str
    stacked: "CoefficientFunction"
    dual: tuple["CoefficientFunction", ...] = ()
    jacobian: "CoefficientFunction | None" = None
    degeneracy: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"kind": self.kind, "degeneracy": self.degeneracy}


def frames(scene: Any, *, mesh: "MeshResult", thickness_potential: "ThicknessPotential") -> Frames:
    """The basis (V1, V2, n0) of the scene's ``frames.kind`` (robust by default) and its duals."""
    t0 = time.perf_counter()
    gf = thickness_potential.gf
    n0 = normal_field(gf)
    if scene.frames.kind == "paper":
        v1, v2 = paper_tangents(gf)
    else:
        v1, v2 = robust_tangents(n0, scene.frames.degeneracy_tol)
    g1, g2, g3, jac = dual_basis(v1, v2, n0)
    report = degeneracy_report(gf, mesh.mesh, scene.order, scene.frames.degeneracy_tol)
    # Compile() merges the repeated subexpressions of the nested cross products and
    # normalizations: ~100x faster evaluation (measured: V2 1.8 s -> 0.02 s on 81k points)
    from ngsolve import CF
    return Frames(normal=n0.Compile(), tangent1=v1.Compile(), tangent2=v2.Compile(),
                  kind=scene.frames.kind, stacked=CF((n0, v1, v2)).Compile(), dual=tuple(g.Compile() for g in (g1, g2, g3)),
                  jacobian=jac.Compile(), degeneracy=report,
                  timings={"frames": time.perf_counter() - t0})
