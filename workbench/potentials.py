"""The potential stages: Laplace problems inside the shell, the "electric potentials"
(docs/theory.md §3).

``solve_laplace`` is the one generic solver (Dirichlet values on named faces, natural conditions
elsewhere, H1 of any order with static condensation); :func:`laplace_problem` holds the boundary data
of each potential; the stage functions ``thickness_potential(scene, mesh=...)`` (V3, Eq. 19),
``angular_potential`` (V_theta, Eq. 27), ``axial_potential`` / ``meridional_potential`` (Eq. 28) and
``face_potentials`` (Eqs. 25-26) solve them for a scene.
"""
from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import SolverError

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import GridFunction, Mesh

    from .meshing import MeshResult
    from .scene import SolverSpec

__all__ = ["LaplaceSolution", "ThicknessPotential", "AngularPotential", "solve_laplace", "laplace_problem", "exact_errors",
           "thickness_potential", "angular_potential", "axial_potential", "meridional_potential",
           "face_potentials", "slit_jump", "choose_method", "variable_order_space", "set_element_orders", "node_orders",
           "most_common_order", "rx"]


def rx(name: str) -> str:
    """NGSolve reads region names as regular expressions: 'pole+' must be escaped."""
    return re.escape(name)


def _by_region(values: dict) -> dict:
    return {rx(k): v for k, v in values.items()}


@dataclass(frozen=True)
class LaplaceSolution:
    """A solved potential: V = lifting + gf, with ``gf`` in continuous H1 and ``lifting`` an optional
    per-material GridFunction (discontinuous across material interfaces, e.g. the 2 pi jump of the
    angle across the slit). ``value`` and ``gradient`` are the whole potential."""

    gf: "GridFunction"
    ndof: int
    method: str
    timings: dict = field(default_factory=dict)
    residual: float = 0.0
    iterations: int = 0
    lifting: dict | None = None
    mesh: "Mesh | None" = None
    exact_errors: dict = field(default_factory=dict)
    dirichlet: tuple[str, ...] = ()   # the faces with prescribed values

    @property
    def value(self):
        if not self.lifting:
            return self.gf
        return self.mesh.MaterialCF(_by_region(self.lifting), default=0) + self.gf

    @property
    def gradient(self):
        from ngsolve import grad
        if not self.lifting:
            return grad(self.gf)
        lifted = _by_region({k: grad(g) for k, g in self.lifting.items()})
        return self.mesh.MaterialCF(lifted, default=(0,) * self.mesh.dim) + grad(self.gf)

    def summary(self) -> dict:
        out = {"ndof": self.ndof, "method": self.method, "residual": self.residual,
               "iterations": self.iterations, "time_s": sum(self.timings.values())}
        if self.exact_errors:
            out["exact_errors"] = dict(self.exact_errors)
        return out

    def warnings(self) -> list[str]:
        if self.residual > RESIDUAL_WARNING:
            return [f"the {self.method} solve stopped at a relative residual of {self.residual:.1e} "
                    f"(above {RESIDUAL_WARNING:g}): the potential is not the discrete solution"]
        return []


# a relative residual above this is reported (the direct solve gives ~1e-15, CG stops at solver.tol)
RESIDUAL_WARNING = 1e-8


def exact_errors(solution: "LaplaceSolution", exact, mesh: "Mesh", order: int) -> dict:
    """Absolute and relative L2 and H1-seminorm errors against a closed form ``(value, gradient)``;
    relative to the exact solution's own norms on the mesh."""
    from .exact import potential_errors
    err = potential_errors(solution, exact, mesh, order, norms=True)
    l2, h1 = err["l2_exact"], err["h1_exact"]
    return {"l2": err["l2"], "h1": err["h1"], "l2_rel": err["l2"] / l2 if l2 else float("nan"),
            "h1_rel": err["h1"] / h1 if h1 else float("nan")}


def choose_method(spec: "SolverSpec", ndof: int, order: int = 2) -> str:
    """``auto``: sparse Cholesky on the condensed system up to ``spec.auto_threshold`` dofs
    (5e4 by default: it wins there or loses by at most 0.13 s; benchmarks/solver_choice.py);
    above, CG with the two-level Schwarz preconditioner
    at orders 2 and 3 and CG + BDDC from order 4 (docs/performance.md). (Where a potential has no
    Dirichlet faces, :func:`solve_laplace` turns Schwarz into BDDC; distributed, it is BDDC.)
    Order 1 always goes direct: every dof is then a wirebasket dof and BDDC's coarse problem is
    the whole system (measured: 50 s to set up at 3.5e5 P1 dofs, against ~3 s direct)."""
    if spec.method != "auto":
        return spec.method
    if order == 1:
        return "direct"
    if ndof <= spec.auto_threshold:
        return "direct"
    return "cg+schwarz" if order <= SCHWARZ_MAX_ORDER else "cg+bddc"


# auto takes the two-level Schwarz up to this order and BDDC above: its vertex-patch blocks grow
# with the order (ellipsoid, measured: 7.3 s against 8.9 s at order 2 and 5.0e5 dofs, 2.1 against
# 2.7 at order 3 and 2.2e5; 9.1 against 6.2 at order 4, 31.7 against 14.6 at order 5)
SCHWARZ_MAX_ORDER = 3


def schwarz_preconditioner(a, fes, mesh, dirichlet: str, coarse: str = "h1amg"):
    """Two-level additive Schwarz for the condensed H1 system of ``a`` (assembled), ``solver.method =
    "cg+schwarz"`` (docs/performance.md): block Jacobi on the vertex patches (every coupling dof of
    the elements around a vertex, each block inverted exactly) plus a coarse correction on the P1
    dofs, which are the first dofs of NGSolve's hierarchical H1 basis, by NGSolve's H1-AMG on the
    P1 Laplacian with the same Dirichlet faces (``dirichlet``: their regex). Symmetric positive
    definite, for CG. It does not use the mesh hierarchy, so a refined or adapted mesh is handled
    like any other (NGSolve's own multigrid preconditioner with an AMG coarse level fails on a
    refined mesh: the AMG is built for the finest level's P1 space). Not distributed (MPI).
    ``coarse = "sparsecholesky"`` factorizes the P1 problem instead (benchmarks/schwarz_condition.py
    compares the two)."""
    from ngsolve import BaseMatrix, BilinearForm, H1, Preconditioner, dx, grad

    if coarse not in ("h1amg", "sparsecholesky"):
        raise ValueError(f"coarse = {coarse!r}: must be 'h1amg' or 'sparsecholesky'")
    low = H1(mesh, order=1, dirichlet=dirichlet)
    u, v = low.TnT()
    a_low = BilinearForm(grad(u) * grad(v) * dx)
    amg = Preconditioner(a_low, "h1amg") if coarse == "h1amg" else None
    a_low.Assemble()
    coarse_inverse = amg.mat if amg is not None else a_low.mat.Inverse(low.FreeDofs(), inverse="sparsecholesky")
    blocks = fes.CreateSmoothingBlocks(blocktype="vertexpatch", condense=True)

    class TwoLevel(BaseMatrix):
        def __init__(self):
            super().__init__()
            # its pieces (benchmarks/solve_bandwidth.py times them): the vertex-patch blocks and
            # their block Jacobi, the coarse inverse and the number of P1 dofs it acts on
            self.blocks, self.patches = blocks, a.mat.CreateBlockSmoother(blocks)
            self.coarse_inverse, self.low_dofs = coarse_inverse, low.ndof
            # the P1 space, its form and the AMG live as long as this: the AMG's matrix refers to
            # them (its CreateColVector crashed once they were collected, measured)
            self._coarse_owners = (low, a_low, amg)
            self.r_low, self.x_low = coarse_inverse.CreateColVector(), coarse_inverse.CreateColVector()

        def Height(self):
            return a.mat.height

        def Width(self):
            return a.mat.width

        def IsComplex(self):
            return False

        def CreateColVector(self):
            return a.mat.CreateColVector()

        def CreateRowVector(self):
            return a.mat.CreateRowVector()

        def Mult(self, b, x):
            x.data = self.patches * b
            self.r_low.data = b[0:self.low_dofs]
            self.x_low.data = self.coarse_inverse * self.r_low
            x[0:self.low_dofs] += self.x_low

    return TwoLevel()


# above this many edge dofs in BDDC's wirebasket, its coarse problem costs more than it saves
WIREBASKET_EDGE_DOFS_MAX = 1_000_000


def wirebasket_with_edges(spec: "SolverSpec", mesh: "Mesh", order: int) -> bool:
    """Whether BDDC's coarse space holds the edge dofs (``solver.wirebasket``, see SolverSpec)."""
    if spec.wirebasket != "auto":
        return spec.wirebasket == "edges"
    return order > 3 and (order - 1) * mesh.nedge <= WIREBASKET_EDGE_DOFS_MAX


def variable_order_space(space, mesh, order: int, element_orders=None, **flags):
    """``space(mesh, order=order, **flags)``; with ``element_orders`` (one int per tetrahedron) the
    same space with each element at its own order (:func:`set_element_orders`)."""
    if element_orders is None:
        return space(mesh, order=order, **flags)
    nodes = node_orders(mesh, element_orders)
    fes = space(mesh, order=most_common_order(nodes), **flags)
    set_element_orders(fes, mesh, element_orders, nodes)
    return fes


def node_orders(mesh, element_orders) -> dict:
    """{"cell", "edge", "face"} -> order arrays: each element its own order, each edge and face the
    largest order of the elements around it (the maximum rule keeps every element's full polynomial
    space and the space conforming)."""
    orders = np.asarray(element_orders, dtype=np.int64)
    el_edges, el_faces = element_topology(mesh)
    edge_order = np.zeros(mesh.nedge, dtype=np.int64)
    np.maximum.at(edge_order, el_edges.ravel(), np.repeat(orders, el_edges.shape[1]))
    out = {"cell": orders, "edge": edge_order}
    if mesh.dim == 3:
        face_order = np.zeros(mesh.nface, dtype=np.int64)
        np.maximum.at(face_order, el_faces.ravel(), np.repeat(orders, el_faces.shape[1]))
        out["face"] = face_order
    return out


def most_common_order(nodes: dict) -> int:
    """The order most nodes have: a space created at it needs the fewest SetOrder calls (one Python
    call per node is the slow part: 170 000 calls took 0.64 s, measured)."""
    return int(np.argmax(np.bincount(np.concatenate(list(nodes.values())))))


_TOPOLOGY: dict = {}


def element_topology(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(element -> edge numbers (ne, k), element -> face numbers (ne, m)) of a mesh, computed once
    per mesh (the Python loop over elements is the slow part of a variable-order space)."""
    from ngsolve import VOL
    key = (id(mesh), mesh.ne, mesh.nedge, mesh.nface)
    if key not in _TOPOLOGY:
        edges, faces = [], []
        for el in mesh.Elements(VOL):
            edges.append([e.nr for e in el.edges])
            faces.append([f.nr for f in el.faces])
        _TOPOLOGY.clear()  # one mesh at a time: the adaptive loops move on
        _TOPOLOGY[key] = (np.array(edges, dtype=np.int64), np.array(faces, dtype=np.int64))
    return _TOPOLOGY[key]


def set_element_orders(fes, mesh, element_orders, nodes: dict | None = None,
                       kinds: tuple[str, ...] = ("cell", "edge", "face")) -> None:
    """Variable polynomial order (:func:`node_orders`) on ``fes``, on the node ``kinds`` that carry
    its dofs; only the nodes whose order differs from the space's own are set (an order above it is
    fine too: NGSolve's Update takes the largest)."""
    from ngsolve import CELL, EDGE, FACE, NodeId

    nodes = node_orders(mesh, element_orders) if nodes is None else nodes
    base = fes.globalorder
    node_types = {"cell": CELL if mesh.dim == 3 else FACE, "edge": EDGE, "face": FACE}
    for kind in kinds:
        if kind not in nodes:
            continue
        node, orders = node_types[kind], nodes[kind]
        for nr in np.flatnonzero(orders != base).tolist():
            fes.SetOrder(NodeId(node, nr), int(orders[nr]))
    fes.Update()


def solve_laplace(mesh: "Mesh", order: int, dirichlet: dict, solver_spec: "SolverSpec",
                  lifting: dict | None = None, zero_mean_on: str | None = None,
                  element_orders=None) -> LaplaceSolution:
    """-div grad V = 0 with V = value on each named face of ``dirichlet``, natural elsewhere.

    ``lifting`` maps material names to CoefficientFunctions g: V = G_h + w, G_h the interpolant of
    g on each material separately (so G_h may jump across material interfaces), w continuous and
    solving a(w, v) = -a(G_h, v). Without Dirichlet faces V is fixed up to a constant: one vertex
    dof of w is pinned, then w is shifted to zero mean on the face ``zero_mean_on``.

    Static condensation eliminates the element-interior dofs; the condensed system is solved
    directly or by CG + BDDC. The reported residual is ||r|| / ||r0|| of the condensed system on
    the free dofs (r0: the residual of the Dirichlet lifting). ``element_orders`` (one int per
    tetrahedron, hp refinement) replaces the uniform ``order``."""
    from ngsolve import (BND, BilinearForm, BitArray, CF, GridFunction, H1, Integrate, LinearForm,
                         Preconditioner, Projector, TaskManager, ds, dx, grad)
    from ngsolve.krylovspace import CGSolver

    timings = {}
    t0 = time.perf_counter()
    if element_orders is not None:
        order = int(max(element_orders))
    dirichlet_faces = "|".join(rx(k) for k in dirichlet)
    fes = variable_order_space(H1, mesh, order, element_orders, dirichlet=dirichlet_faces,
                               wb_withedges=wirebasket_with_edges(solver_spec, mesh, order))
    u, v = fes.TnT()
    # With a lifting, the forcing -a(G_h, v) lives on other spaces than the bilinear form and the
    # two must be integrated alike and accurately: with the default rules, bisected curved elements
    # near tight polar openings gave a V_theta whose energy exceeded the lifting's own (measured:
    # 824.2 against 822.6; H1 error 1.46 after a refinement, 0.92 before); two extra orders fix it.
    bonus = 2 if lifting else 0
    a = BilinearForm(grad(u) * grad(v) * dx(bonus_intorder=bonus), condense=True)
    from .parallel import world
    # distributed (MPI), the sparse factorization does not run: CG + BDDC
    method = "cg+bddc" if world() is not None else choose_method(solver_spec, fes.ndof, order)
    if method == "cg+schwarz" and not dirichlet:
        # the coarse P1 Laplacian would be singular (constants): BDDC, and the solution says so
        method = "cg+bddc"
    coarse = {} if solver_spec.coarse == "default" else {"coarsetype": solver_spec.coarse}
    pre = Preconditioner(a, "bddc", **coarse) if method == "cg+bddc" else None
    gf = GridFunction(fes)
    lifted = {}
    with TaskManager():
        f = LinearForm(fes)
        if lifting:
            for name, g in lifting.items():
                region = mesh.Materials(rx(name))
                space = variable_order_space(H1, mesh, order, element_orders, definedon=region)
                lifted[name] = GridFunction(space, name=f"lifting_{name}")
                lifted[name].Set(g)
                f += -grad(lifted[name]) * grad(v) * dx(definedon=region, bonus_intorder=bonus)
        if dirichlet:
            boundary_values = mesh.BoundaryCF(_by_region(dirichlet), default=0)
            if lifting:  # w = value - G_h on the Dirichlet faces
                boundary_values = boundary_values - mesh.MaterialCF(_by_region(lifted), default=0)
            gf.Set(boundary_values, BND)
        a.Assemble()
        f.Assemble()
        # (set up with the assembly, as BDDC's is inside a.Assemble())
        schwarz = schwarz_preconditioner(a, fes, mesh, dirichlet_faces) if method == "cg+schwarz" else None
        timings["assemble"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        free = BitArray(fes.FreeDofs(coupling=True))
        if not dirichlet:
            free[0] = False  # pin one vertex dof: the pure Neumann problem has constants in its kernel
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
            preconditioner = schwarz if method == "cg+schwarz" else pre.mat
            # the projection keeps a pinned dof (pure Neumann) out of the iteration
            inverse = CGSolver(a.mat, proj @ preconditioner @ proj, tol=solver_spec.tol, maxiter=solver_spec.maxsteps)
            du.data = inverse * r0
            iterations = inverse.iterations
            if iterations >= solver_spec.maxsteps:
                raise SolverError(
                    f"CG ({method}) stopped after {iterations} iterations above tol = {solver_spec.tol}",
                    history=getattr(inverse, "errors", []))
        # residual of the condensed system after the solve
        check = r.CreateVector()
        check.data = r0 - a.mat * du
        check.data = proj * check
        residual = check.Norm() / r0_norm if r0_norm > 0 else 0.0
        gf.vec.data += du
        gf.vec.data += a.harmonic_extension * gf.vec
        gf.vec.data += a.inner_solve * r
        if not dirichlet and zero_mean_on is not None:
            face = mesh.Boundaries(rx(zero_mean_on))
            mean = Integrate(gf * ds(definedon=face), mesh) / Integrate(CF(1) * ds(definedon=face), mesh)
            gf.vec.data -= mean * _ones(fes)
        timings["solve"] = time.perf_counter() - t0
    if not math.isfinite(residual):
        raise SolverError(f"{method} solve produced a non-finite residual ({residual})")
    return LaplaceSolution(gf=gf, ndof=fes.ndofglobal, method=method, timings=timings, residual=residual,
                           iterations=iterations, lifting=lifted or None, mesh=mesh, dirichlet=tuple(dirichlet))


def _ones(fes):
    """The coefficient vector of the constant 1 in an H1 space (1 on vertex dofs, 0 above)."""
    from ngsolve import CF, GridFunction
    one = GridFunction(fes)
    one.Set(CF(1.0))
    return one.vec


@dataclass(frozen=True)
class ThicknessPotential(LaplaceSolution):
    """V3 (Eq. 19) plus its capacitance C = integral |grad V3|^2 dx / h^2."""

    capacitance: float = 0.0
    exact_capacitance: float | None = None

    def summary(self) -> dict:
        out = super().summary()
        out["capacitance"] = self.capacitance
        if self.exact_capacitance is not None:
            out["exact_errors"] = dict(out.get("exact_errors", {}), capacitance_rel=self.capacitance_rel_error)
        return out

    @property
    def capacitance_rel_error(self) -> float | None:
        """|C / C_exact - 1| where the shell knows C in closed form."""
        if self.exact_capacitance is None:
            return None
        return abs(self.capacitance / self.exact_capacitance - 1)


@dataclass(frozen=True)
class AngularPotential(LaplaceSolution):
    """V_theta (Eq. 27) plus its measured jump across the slit (:func:`slit_jump`)."""

    jump: dict = field(default_factory=dict)

    def summary(self) -> dict:
        out = super().summary()
        out["jump"] = self.jump
        return out


def laplace_problem(potential: str, mesh: "Mesh", shell) -> dict:
    """The data of a potential as :func:`solve_laplace` keywords (docs/theory.md §3): ``thickness``
    V3 = +-h/2 on the shell's thickness faces (Eq. 19); ``theta`` V_theta with its 2 pi lifting and
    zero mean on the slit (Eq. 27); ``z`` V_z = z on the polar faces and ``phi`` V_phi = 0 on pole+,
    pi on pole- (Eq. 28); ``V1``/``V2`` -1 and +1 on a face pair (Eqs. 25-26). Natural conditions
    elsewhere."""
    if potential == "thickness":
        plus, minus = shell.thickness_faces
        return {"dirichlet": {plus: shell.h / 2, minus: -shell.h / 2}}
    if potential == "theta":
        return {"dirichlet": {}, "lifting": shell.angle_lifting(sorted(set(mesh.GetMaterials()))),
                "zero_mean_on": "slit"}
    if potential == "z":
        z_minus, z_plus = shell.pole_z
        return {"dirichlet": {"pole-": z_minus, "pole+": z_plus}}
    if potential == "phi":
        return {"dirichlet": {"pole+": 0.0, "pole-": math.pi}}
    if potential in shell.face_pairs:
        minus, plus = shell.face_pairs[potential]
        return {"dirichlet": {minus: -1.0, plus: 1.0}}
    raise ValueError(f"unknown potential {potential!r} for {shell.kind} geometry: thickness, theta, z, phi "
                     f"or a face pair ({', '.join(shell.face_pairs) or 'none'})")


def _solve(potential: str, scene: Any, mesh_result: "MeshResult") -> LaplaceSolution:
    return solve_laplace(mesh_result.mesh, scene.order, solver_spec=scene.solver,
                         **laplace_problem(potential, mesh_result.mesh, scene.geometry))


def thickness_potential(scene: Any, *, mesh: "MeshResult") -> ThicknessPotential:
    """V3 = +h/2 on the outer face, -h/2 on the inner one, natural on lateral faces (Eq. 19)."""
    from ngsolve import Integrate, TaskManager, grad

    sol = _with_exact_errors(_solve("thickness", scene, mesh), "thickness", scene, mesh)
    t0 = time.perf_counter()
    with TaskManager():  # (on a distributed mesh Integrate(cf, mesh) sums over the ranks itself)
        energy = Integrate(grad(sol.gf) * grad(sol.gf), mesh.mesh, order=2 * scene.order)
    timings = dict(sol.timings, capacitance=time.perf_counter() - t0)
    return ThicknessPotential(**dict(vars(sol), timings=timings), capacitance=energy / scene.geometry.h ** 2,
                              exact_capacitance=scene.geometry.exact_capacitance())


def _with_exact_errors(sol: LaplaceSolution, potential: str, scene: Any, mesh: "MeshResult") -> LaplaceSolution:
    """The solution with its errors against the shell's closed form, where there is one."""
    import dataclasses

    from .exact import exact_potential
    exact = exact_potential(potential, scene.geometry)
    if exact is None:
        return sol
    t0 = time.perf_counter()
    errors = exact_errors(sol, exact, mesh.mesh, scene.order)
    return dataclasses.replace(sol, exact_errors=errors, timings=dict(sol.timings, exact_errors=time.perf_counter() - t0))


def angular_potential(scene: Any, *, mesh: "MeshResult") -> AngularPotential:
    """V_theta (Eq. 27): harmonic, [V_theta] = 2 pi across the slit with continuous flux, natural on
    every face, zero mean on the slit from above. Lifting + continuous correction: for a surface of
    revolution about z the correction vanishes and V_theta = theta exactly. The jump is measured at
    the shell's slit sample points."""
    sol = _with_exact_errors(_solve("theta", scene, mesh), "theta", scene, mesh)
    points, offset = scene.geometry.slit_points()
    return AngularPotential(**vars(sol), jump=slit_jump(sol, mesh.mesh, points, offset))


def axial_potential(scene: Any, *, mesh: "MeshResult") -> LaplaceSolution:
    """V_z (Eq. 28): V_z = z of the face on the polar faces pole- and pole+, natural elsewhere."""
    return _solve("z", scene, mesh)


def meridional_potential(scene: Any, *, mesh: "MeshResult") -> LaplaceSolution:
    """V_phi (Eq. 28): 0 on the anterior polar face pole+, pi on the posterior one, natural elsewhere."""
    return _solve("phi", scene, mesh)


def face_potentials(scene: Any, *, mesh: "MeshResult") -> dict[str, LaplaceSolution]:
    """V1, V2 (Eqs. 25-26): -1 on the first face of each pair, +1 on the second, natural elsewhere."""
    return {name: _solve(name, scene, mesh) for name in scene.geometry.face_pairs}


def slit_jump(solution, mesh, points_on_slit, offset: float) -> dict:
    """[V] across the slit at points (x > 0, y = 0, z), from samples a distance ``offset`` off each
    side (point location right next to an interface may return the element on the other side, so
    ``offset`` must be a visible fraction of the element size). One Taylor step brings each side
    back to the face: V(0-) - V(0+) = V(-d) - V(+d) + d (dV/dy(-d) + dV/dy(+d)) + O(d^2).
    ``flux_jump_max`` is max |dV/dy(0-) - dV/dy(0+)| from the same samples (O(d) accurate)."""
    import numpy as np
    from .sampling import evaluate_at
    from ngsolve import CF

    p = np.asarray(points_on_slit, dtype=float)
    up, down = p.copy(), p.copy()
    up[:, 1] += offset
    down[:, 1] -= offset
    field = CF((solution.value, solution.gradient[1]))
    above, below = evaluate_at(mesh, field, up), evaluate_at(mesh, field, down)
    ok = np.isfinite(above).all(axis=1) & np.isfinite(below).all(axis=1)
    jump = below[ok, 0] - above[ok, 0] + offset * (below[ok, 1] + above[ok, 1])
    flux = below[ok, 1] - above[ok, 1]
    return {"min": float(jump.min()), "max": float(jump.max()), "offset": offset,
            "flux_jump_max": float(np.abs(flux).max()), "points": int(ok.sum())}
