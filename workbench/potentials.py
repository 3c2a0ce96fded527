"""Stage 2: Laplace problems inside the shell (SPEC §3), the "electric potentials".

``solve_laplace`` is the one generic solver (Dirichlet values on named faces, natural conditions
elsewhere, H1 of any order with static condensation); ``thickness_potential(mesh_result, scene)``
is V3 of Eq. 19.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from .errors import SolverError
from .geometry import THICKNESS_FACES


@dataclass
class LaplaceSolution:
    """A solved potential: the GridFunction and what the solve cost."""

    gf: object
    ndof: int
    method: str
    timings: dict = field(default_factory=dict)
    residual: float = 0.0
    iterations: int = 0

    def summary(self) -> dict:
        return {"ndof": self.ndof, "method": self.method, "residual": self.residual,
                "iterations": self.iterations, "time_s": sum(self.timings.values())}


def choose_method(spec, ndof: int) -> str:
    """``auto``: sparse Cholesky on the condensed system below ``spec.auto_threshold`` dofs
    (its factor fits easily and it wins there), CG + BDDC above (less memory, faster at scale)."""
    if spec.method != "auto":
        return spec.method
    return "direct" if ndof <= spec.auto_threshold else "cg+bddc"


def solve_laplace(mesh, order: int, dirichlet: dict, solver_spec) -> LaplaceSolution:
    """-div grad V = 0 with V = value on each named face of ``dirichlet``, natural elsewhere.

    Static condensation eliminates the element-interior dofs; the condensed system is solved
    directly or by CG + BDDC. The reported residual is ||r|| / ||r0|| of the condensed system on
    the free dofs (r0: the residual of the Dirichlet lifting)."""
    from ngsolve import (BND, BilinearForm, GridFunction, H1, LinearForm, Preconditioner,
                         Projector, TaskManager, dx, grad)
    from ngsolve.krylovspace import CGSolver

    timings = {}
    t0 = time.perf_counter()
    fes = H1(mesh, order=order, dirichlet="|".join(dirichlet))
    u, v = fes.TnT()
    a = BilinearForm(grad(u) * grad(v) * dx, condense=True)
    method = choose_method(solver_spec, fes.ndof)
    pre = Preconditioner(a, "bddc") if method == "cg+bddc" else None
    gf = GridFunction(fes)
    with TaskManager():
        gf.Set(mesh.BoundaryCF(dict(dirichlet), default=0), BND)
        a.Assemble()
        f = LinearForm(fes).Assemble()  # zero source: c = 1, no charge (Eq. 19)
        timings["assemble"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        free = fes.FreeDofs(coupling=True)
        proj = Projector(free, True)
        r = f.vec.CreateVector()
        r.data = f.vec - a.mat * gf.vec
        r.data += a.harmonic_extension_trans * r
        r0 = proj * r
        r0_norm = r0.Norm()
        du = gf.vec.CreateVector()
        iterations = 0
        if method == "direct":
            inverse = a.mat.Inverse(free, inverse="sparsecholesky")
            du.data = inverse * r
        else:
            inverse = CGSolver(a.mat, pre.mat, tol=solver_spec.tol, maxiter=solver_spec.maxsteps)
            du.data = inverse * r0
            iterations = inverse.iterations
            if iterations >= solver_spec.maxsteps:
                raise SolverError(
                    f"CG + BDDC stopped after {iterations} iterations above tol = {solver_spec.tol}",
                    history=getattr(inverse, "errors", []))
        # residual of the condensed system after the solve
        check = r.CreateVector()
        check.data = r0 - a.mat * du
        check.data = proj * check
        residual = check.Norm() / r0_norm if r0_norm > 0 else 0.0
        gf.vec.data += du
        gf.vec.data += a.harmonic_extension * gf.vec
        gf.vec.data += a.inner_solve * r
        timings["solve"] = time.perf_counter() - t0
    if not math.isfinite(residual):
        raise SolverError(f"{method} solve produced a non-finite residual ({residual})")
    return LaplaceSolution(gf=gf, ndof=fes.ndof, method=method, timings=timings,
                           residual=residual, iterations=iterations)


@dataclass
class ThicknessPotential(LaplaceSolution):
    """V3 (Eq. 19) plus its capacitance C = integral |grad V3|^2 dx / h^2."""

    capacitance: float = 0.0

    def summary(self) -> dict:
        out = super().summary()
        out["capacitance"] = self.capacitance
        return out


def thickness_potential(mesh_result, scene) -> ThicknessPotential:
    """V3 = +h/2 on the outer face, -h/2 on the inner one, natural on lateral faces (Eq. 19)."""
    from ngsolve import Integrate, TaskManager, grad

    h = scene.geometry.h
    plus, minus = THICKNESS_FACES[scene.kind]
    sol = solve_laplace(mesh_result.mesh, scene.order, {plus: h / 2, minus: -h / 2}, scene.solver)
    t0 = time.perf_counter()
    with TaskManager():
        energy = Integrate(grad(sol.gf) * grad(sol.gf), mesh_result.mesh, order=2 * scene.order)
    sol.timings["capacitance"] = time.perf_counter() - t0
    return ThicknessPotential(**vars(sol), capacitance=energy / h ** 2)
