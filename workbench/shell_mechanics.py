"""Reissner-Mindlin thick-shell mechanics from the electric coordinates (docs/theory.md §6, Eqs. 32-36).

Kinematics (Eqs. 32-33): x = X(xi) + zeta n0(xi), u = u0(xi) + zeta theta(xi) ^ n0(xi), with
xi = (V1, V2) the face-pair potentials, zeta in [-t/2, t/2] along n0 = grad V3 / |grad V3|.

Discretization, and why: u0 and the rotation vector theta are continuous, Cartesian, order-p fields
on a structured quadrilateral mesh of the parameter square [-1, 1]^2, whose edges carry the names of
the shell's four lateral faces (V1 = -1, +1 and V2 = -1, +1), so supports are given by face name.
The strain is the 3D small strain of the kinematics (a degenerated solid): at each through-thickness
Gauss point zeta_k, eps = sym(sum_m d u/d xi_m (x) g^m) with the covariant basis g_a = a_a + zeta
d n0/d xi_a, g_3 = n0 and its contravariant dual (Eqs. 31, 34-35); the energy is integrated over
zeta by 3-point Gauss (exact for the polynomial kinematics on a flat shell, 1e-6 on curved ones with
t/R = 0.2). The material is isotropic and linear (Eq. 36) in plane stress across n0 (sigma_33 = 0),
with the shear correction 5/6 on the transverse shear. High order (p >= 4) keeps shear and membrane
locking off down to t/R = 0.005 (benchmarks/shell_locking.py), with no mixed form to stabilize. theta
. n0 (the drilling rotation) does not move the shell; a spring of the bending stiffness fixes
it (1e-9 of it; see DRILLING_SPRING). A translation no support restrains is pinned at one node and its mean removed (the load must
have no resultant along it: the residual is checked).

The geometry of the middle surface comes from the potentials (``shell.geometry = "electric"``): X
solves (V1, V2, V3)(X) = (xi1, xi2, 0) by Newton, a_a = g_a is the covariant basis of Eq. 31, and d
n0/d xi_a = P Hess(V3) g_a / |grad V3| - or from the shell's exact parametrization (``"exact"``, the
reference, and the only choice where a 3D mesh would be too fine, as for the Scordelis-Lo roof's
t = 0.25 at R = 25). Either way it is sampled once at the quadrature points.
``shell_mechanics(scene, ...) -> ShellSolution``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import MechanicsError, SceneError

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import GridFunction, Mesh

__all__ = ["ShellSolution", "SUPPORTS", "parameter_mesh", "surface_geometry_exact", "surface_geometry_electric",
           "solve_shell", "shell_mechanics", "solid_reference"]

# support kind -> what it fixes (docs/theory.md §6)
SUPPORTS = {
    "clamped": "u0 = 0 and theta = 0",
    "simply_supported": "u0 = 0, rotations free",
    "diaphragm": "the displacement in the face's plane is zero for every fibre point (u0 and theta ^ n0); "
                 "the face is a coordinate plane",
    "symmetry": "u0 . m = 0 and theta parallel to m, m the face's normal (a coordinate axis)",
    "free": "nothing",
}
# the parameter square's edges: (face-pair potential, value) -> index in FACE_ORDER
EDGE_SIDES = (("V2", 0), ("V1", 1), ("V2", 1), ("V1", 0))  # bottom, right, top, left
GAUSS_3 = ((-math.sqrt(3 / 5), 5 / 9), (0.0, 8 / 9), (math.sqrt(3 / 5), 5 / 9))
SHEAR_CORRECTION = 5.0 / 6.0
# fraction of the bending stiffness on the drilling rotation theta . n0. It does not enter the
# energy, but theta_h . n0 = 0 is not exact in the polynomial space, so the spring biases the
# deflection by about its size on a thick shell (Table 1 patch, h = 15, measured: 1.5e-3 at 1e-5,
# 5e-7 at 1e-9, 4e-9 at 1e-11 against the limit). On the thin Scordelis-Lo roof (t/R = 0.01) the
# deflection scatters by ~6e-5 below 1e-7 (round-off of a stiffness with condition ~1e10)
DRILLING_SPRING = 1e-9
# relative residual (with the reactions at the pinned nodes) above which the supports leave the shell
# free to move: a balanced load gives 2e-6 on the thin Scordelis-Lo roof at p = 6 (round-off of a
# stiffness with condition ~1e10), a load along a free translation ~1
SINGULAR_RESIDUAL = 1e-4
# the Newton inversion of the potentials stops at this change in the point (units of the thickness)
INVERSION_TOL = 1e-11
FD_STEP = 1e-5  # central differences of the exact parametrization in xi (error ~ 1e-10)


def parameter_mesh(elements: tuple[int, int], edge_names: tuple[str, str, str, str]) -> "Mesh":
    """A structured n1 x n2 quadrilateral mesh of [-1, 1]^2, edges named (bottom V2 = -1, right V1 =
    +1, top V2 = +1, left V1 = -1)."""
    import netgen.meshing as ngm
    from ngsolve import Mesh

    n1, n2 = elements
    m = ngm.Mesh(dim=2)
    xs, ys = np.linspace(-1, 1, n1 + 1), np.linspace(-1, 1, n2 + 1)
    pid = [[m.Add(ngm.MeshPoint(ngm.Pnt(float(xv), float(yv), 0.0))) for xv in xs] for yv in ys]
    fd = m.Add(ngm.FaceDescriptor(surfnr=1, domin=1, bc=1))
    m.SetMaterial(1, "shell")
    for j in range(n2):
        for i in range(n1):
            m.Add(ngm.Element2D(fd, [pid[j][i], pid[j][i + 1], pid[j + 1][i + 1], pid[j + 1][i]]))
    for k, name in enumerate(edge_names):
        m.SetBCName(k, name)
    for i in range(n1):
        m.Add(ngm.Element1D([pid[0][i], pid[0][i + 1]], index=1))
        m.Add(ngm.Element1D([pid[n2][i + 1], pid[n2][i]], index=3))
    for j in range(n2):
        m.Add(ngm.Element1D([pid[j][n1], pid[j + 1][n1]], index=2))
        m.Add(ngm.Element1D([pid[j + 1][0], pid[j][0]], index=4))
    return Mesh(m)


def surface_geometry_exact(surface, xi: np.ndarray) -> dict:
    """X, a1, a2, n, n_1, n_2 at the parameter points xi (n, 2) from an exact parametrization
    (central differences in xi for the derivatives)."""
    X, n = surface(xi)
    out = {"X": X, "n": n}
    for a in (0, 1):
        step = np.zeros(2)
        step[a] = FD_STEP
        Xp, n_p = surface(xi + step)
        Xm, n_m = surface(xi - step)
        out[f"a{a + 1}"] = (Xp - Xm) / (2 * FD_STEP)
        out[f"n{a + 1}"] = (n_p - n_m) / (2 * FD_STEP)
    return out


def surface_geometry_electric(mesh3d: "Mesh", potentials: tuple, xi: np.ndarray, guess: np.ndarray,
                              maxit: int = 30) -> dict:
    """X with (V1, V2, V3)(X) = (xi1, xi2, 0) by Newton from ``guess``, and from the potentials there:
    a_a = g_a (Eq. 31), n = grad V3 / |grad V3| (Eq. 20), n_a = P Hess(V3) g_a / |grad V3|."""
    from ngsolve import CF

    from .sampling import evaluate_at

    V1, V2, V3 = potentials
    values = CF((V1.value, V2.value, V3.value))
    grads = CF((V1.gradient, V2.gradient, V3.gradient))   # rows grad V1, grad V2, grad V3
    hesse = V3.gf.Operator("hesse")
    target = np.column_stack([xi, np.zeros(len(xi))])
    X = np.array(guess, dtype=float)
    scale = np.ptp(X, axis=0).max()
    for _ in range(maxit):
        V = evaluate_at(mesh3d, values, X)
        J = evaluate_at(mesh3d, grads, X).reshape(-1, 3, 3)
        if np.isnan(V).any():
            lost = int(np.isnan(V[:, 0]).sum())
            raise MechanicsError(f"the inversion of the potentials left the shell at {lost} of {len(X)} points "
                                 "(V1, V2 not monotone across the patch, or the mesh too coarse)")
        dX = np.linalg.solve(J, (V - target)[:, :, None])[:, :, 0]
        X -= dX
        if np.abs(dX).max() < INVERSION_TOL * scale:
            break
    else:
        raise MechanicsError(f"the inversion of the potentials did not converge in {maxit} Newton steps "
                             f"(last change {np.abs(dX).max():.2e})")
    J = evaluate_at(mesh3d, grads, X).reshape(-1, 3, 3)
    G = np.linalg.inv(J)          # columns: the covariant basis g_1, g_2, g_3 (Eq. 31)
    g3 = J[:, 2, :]
    norm = np.linalg.norm(g3, axis=1, keepdims=True)
    n = g3 / norm
    H = evaluate_at(mesh3d, hesse, X).reshape(-1, 3, 3)
    P = np.eye(3)[None] - n[:, :, None] * n[:, None, :]
    out = {"X": X, "n": n, "a1": G[:, :, 0], "a2": G[:, :, 1]}
    for a in (0, 1):
        out[f"n{a + 1}"] = np.einsum("nij,njk,nk->ni", P, H, G[:, :, a]) / norm
    return out


def surface_geometry(shell, geometry_source: str, xi: np.ndarray, potentials: tuple | None = None,
                     mesh3d: "Mesh | None" = None) -> dict:
    """X, a1, a2, n, n_1, n_2 at parameter points from the exact parametrization or the potentials."""
    exact = shell.parametric_surface()   # Scene.validate made sure there is one
    if geometry_source == "exact":
        return surface_geometry_exact(exact, xi)
    return surface_geometry_electric(mesh3d, potentials, xi, exact(xi)[0])


@dataclass(frozen=True)
class ShellSolution:
    """The shell's displacement u0 and rotation theta (Cartesian GridFunctions on the parameter
    mesh), the middle surface X there, and what the summary reports: ``max_deflection`` the largest
    displacement along the load direction at the quadrature points (at ``max_deflection_at``, in
    (V1, V2)), ``max_displacement`` the largest |u0|."""

    mesh: "Mesh"
    u: "GridFunction"          # components ux, uy, uz, thx, thy, thz
    X: "GridFunction"          # the middle surface (H1^3 on the parameter mesh)
    ndof: int
    geometry: str
    thickness: float
    max_deflection: float
    max_deflection_at: tuple
    max_displacement: float = 0.0
    elements: tuple = (1, 1)
    # the quadrature points: (V1, V2), the middle surface there, and their area weights
    quadrature: dict = field(default_factory=dict, repr=False)
    points: dict = field(default_factory=dict)     # named points: (xi, X, u0)
    timings: dict = field(default_factory=dict)

    def displacement(self, xi: np.ndarray) -> np.ndarray:
        """u0 at parameter points (n, 2)."""
        from ngsolve import CF
        located = self.mesh(xi[:, 0], xi[:, 1])
        u = CF(tuple(self.u.components[k] for k in range(3)))
        return np.asarray(u(located)).reshape(-1, 3)

    def sampled(self, per_element: int = 4) -> tuple[np.ndarray, np.ndarray, dict]:
        """The middle surface on a lattice of per_element^2 cells per quadrilateral, triangulated:
        (points X, triangles, point data u0, |u0| and the rotation theta) for a VTU or a picture."""
        from ngsolve import CF
        n1, n2 = (per_element * n for n in self.elements)
        g1, g2 = np.meshgrid(np.linspace(-1, 1, n1 + 1), np.linspace(-1, 1, n2 + 1))
        located = self.mesh(g1.ravel(), g2.ravel())
        X = np.asarray(self.X(located)).reshape(-1, 3)
        u = np.asarray(CF(tuple(self.u.components[:3]))(located)).reshape(-1, 3)
        theta = np.asarray(CF(tuple(self.u.components[3:]))(located)).reshape(-1, 3)
        corner = (np.arange(n2)[:, None] * (n1 + 1) + np.arange(n1)[None, :]).ravel()
        triangles = np.concatenate([np.stack([corner, corner + 1, corner + n1 + 2], axis=1),
                                    np.stack([corner, corner + n1 + 2, corner + n1 + 1], axis=1)])
        return X, triangles, {"u0": u, "|u0|": np.linalg.norm(u, axis=1), "theta": theta}

    def summary(self) -> dict:
        out = {"geometry": self.geometry, "thickness": self.thickness, "ndof": self.ndof,
               "elements": self.mesh.ne, "max_deflection": self.max_deflection,
               "max_deflection_at": list(self.max_deflection_at),
               "max_displacement": self.max_displacement, "time_s": sum(self.timings.values())}
        for name, point in self.points.items():
            out[name] = point["value"]
        return out


def _face_normal(geom: dict, edge: int) -> np.ndarray:
    """Unit normal of a lateral face (the plane of the fibres along an edge): t_edge ^ n."""
    tangent = geom["a1"] if edge in (0, 2) else geom["a2"]
    m = np.cross(tangent, geom["n"])
    return m / np.linalg.norm(m, axis=1, keepdims=True)


def _axis_of_face(shell, face: str, kind: str, edge: int) -> int:
    xi = np.linspace(-1, 1, 9)
    side = -1.0 if edge in (0, 3) else 1.0
    pts = np.column_stack([xi, np.full(9, side)]) if edge in (0, 2) else np.column_stack([np.full(9, side), xi])
    m = _face_normal(surface_geometry_exact(shell.parametric_surface(), pts), edge)
    axis = int(np.argmax(np.abs(m[0])))
    if np.abs(np.abs(m[:, axis]) - 1).max() > 1e-9:
        raise SceneError(f"shell.supports: {kind!r} on face {face!r} needs a face in a coordinate plane; its normal "
                         f"varies from {np.round(m[0], 4).tolist()} to {np.round(m[-1], 4).tolist()} "
                         "(use clamped, simply_supported or free there)")
    return axis


def dirichlet_per_component(shell, spec) -> list[str]:
    """For each of ux, uy, uz, thx, thy, thz the faces (a region regex) where it is zero."""
    from .potentials import rx

    names = edge_names(shell)
    fixed: list[list[str]] = [[] for _ in range(6)]
    for face, kind in spec.supports:
        edge = names.index(face)
        if kind == "clamped":
            comps = range(6)
        elif kind == "simply_supported":
            comps = range(3)
        elif kind == "diaphragm":
            m = _axis_of_face(shell, face, kind, edge)
            comps = [k for k in range(3) if k != m] + [3 + m]
        elif kind == "symmetry":
            m = _axis_of_face(shell, face, kind, edge)
            comps = [m] + [3 + k for k in range(3) if k != m]
        else:
            comps = ()
        for c in comps:
            fixed[c].append(rx(face))
    return ["|".join(faces) for faces in fixed]


def edge_names(shell) -> tuple[str, str, str, str]:
    pairs = shell.face_pairs
    return tuple(pairs[v][k] for v, k in EDGE_SIDES)


def _store(irs, arrays: dict):
    """The geometry arrays as CoefficientFunctions of GridFunctions on the integration-rule space."""
    from ngsolve import CF, GridFunction

    out = {}
    for key, arr in arrays.items():
        gf = GridFunction(irs ** 3)
        for c in range(3):
            gf.components[c].vec.FV().NumPy()[:] = arr[:, c]
        out[key] = CF(tuple(gf.components[c] for c in range(3)))
    return out


@dataclass(frozen=True)
class ShellForms:
    """The shell's forms before assembly: the parameter mesh, the product space of (ux, uy, uz, thx,
    thy, thz), the stiffness and load forms, the geometry at the quadrature points and the area."""

    mesh: "Mesh"
    fes: Any
    a: Any
    f: Any
    xi: np.ndarray
    geom: dict
    irs: Any                   # the integration-rule space of the quadrature points
    dxq: Any
    dA: Any
    area_weights: np.ndarray
    dirichlet: list
    thickness: float
    elements: tuple
    order: int
    timings: dict


def shell_forms(shell, spec, geometry_source: str, elements: tuple[int, int], order: int,
                potentials: tuple | None = None, mesh3d: "Mesh | None" = None) -> ShellForms:
    """The stiffness (Eqs. 34-36 through the thickness) and load forms of the shell (module
    docstring); ``potentials`` = (V1, V2, V3) on ``mesh3d`` for the electric geometry."""
    from ngsolve import (CF, BilinearForm, Cross, Det, GridFunction, Id, InnerProduct, Inv, LinearForm, Norm,
                         OuterProduct, Trace, dx, grad, x, y)
    from ngsolve.comp import IntegrationRuleSpace

    timings = {}
    t0 = time.perf_counter()
    names = edge_names(shell)
    mesh = parameter_mesh(elements, names)
    irs = IntegrationRuleSpace(mesh, order=2 * order + 2)
    coords = GridFunction(irs ** 2)
    coords.Set(CF((x, y)))
    xi = np.column_stack([np.array(coords.components[k].vec) for k in (0, 1)])
    geom = surface_geometry(shell, geometry_source, xi, potentials, mesh3d)
    # orient xi so that a1 ^ a2 points along n (a positive volume element)
    if np.mean(np.einsum("ni,ni->n", np.cross(geom["a1"], geom["a2"]), geom["n"])) < 0:
        geom["n"], geom["n1"], geom["n2"] = -geom["n"], -geom["n1"], -geom["n2"]
    timings["geometry"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    g = _store(irs, {k: geom[k] for k in ("a1", "a2", "n", "n1", "n2")})
    A1, A2, Nn, N1, N2 = g["a1"], g["a2"], g["n"], g["n1"], g["n2"]
    dxq = dx(intrules=irs.GetIntegrationRules())

    t = spec.thickness or shell.h
    lam, mu = spec.lame
    lam_ps = 2 * lam * mu / (lam + 2 * mu)   # plane stress across n0 (sigma_33 = 0)
    dirichlet = dirichlet_per_component(shell, spec)
    fes = _component_space(mesh, order, dirichlet)
    trial, test = fes.TnT()
    P = Id(3) - OuterProduct(Nn, Nn)

    def kinematics(fields):
        U = CF(tuple(fields[:3]))
        T = CF(tuple(fields[3:]))
        dU = [CF(tuple(grad(c)[a] for c in fields[:3])) for a in (0, 1)]
        dT = [CF(tuple(grad(c)[a] for c in fields[3:])) for a in (0, 1)]
        beta = Cross(T, Nn)
        dbeta = [Cross(dT[a], Nn) + Cross(T, (N1, N2)[a]) for a in (0, 1)]
        return U, T, dU, beta, dbeta

    def strain(kin, zeta):
        _, _, dU, beta, dbeta = kin
        rows = CF((A1 + zeta * N1, A2 + zeta * N2, Nn), dims=(3, 3))   # rows g_1, g_2, g_3
        D = CF((dU[0] + zeta * dbeta[0], dU[1] + zeta * dbeta[1], beta), dims=(3, 3)).trans
        H = D * Inv(rows.trans)        # sum_m du/dxi_m (x) g^m (Eqs. 34-35)
        eps = 0.5 * (H + H.trans)
        return P * eps * P, P * eps * Nn, Det(rows)

    ku, kv = kinematics(trial), kinematics(test)
    energy = 0
    for zh, w in GAUSS_3:
        zeta = zh * t / 2
        eu, gu, J = strain(ku, zeta)
        ev, gv, _ = strain(kv, zeta)
        energy += (w * t / 2) * J * (2 * mu * InnerProduct(eu, ev) + lam_ps * Trace(eu) * Trace(ev)
                                     + 4 * SHEAR_CORRECTION * mu * InnerProduct(gu, gv))
    area_weights = _weights(irs) * np.linalg.norm(np.cross(geom["a1"], geom["a2"]), axis=1)
    area = float(area_weights.sum())
    drilling = DRILLING_SPRING * mu * t ** 3 / area
    energy += drilling * InnerProduct(ku[1], Nn) * InnerProduct(kv[1], Nn)
    a = BilinearForm(fes)
    a += energy * dxq
    direction = CF(tuple(spec.unit_direction))
    dA = Norm(Cross(A1, A2))
    f = LinearForm(fes)
    if spec.load_per == "area":
        f += spec.weight * InnerProduct(direction, kv[0]) * dA * dxq
    else:   # per unit volume: the weight of every fibre point, through the thickness
        for zh, w in GAUSS_3:
            zeta = zh * t / 2
            J = Det(CF((A1 + zeta * N1, A2 + zeta * N2, Nn), dims=(3, 3)))
            f += (w * t / 2) * spec.weight * J * InnerProduct(direction, kv[0] + zeta * kv[3]) * dxq
    return ShellForms(mesh=mesh, fes=fes, a=a, f=f, xi=xi, geom=geom, irs=irs, dxq=dxq, dA=dA, area_weights=area_weights,
                      dirichlet=dirichlet, thickness=t, elements=tuple(elements), order=order, timings=timings)


def solve_shell(shell, spec, geometry_source: str, elements: tuple[int, int], order: int,
                potentials: tuple | None = None, mesh3d: "Mesh | None" = None) -> ShellSolution:
    """Assemble and solve the shell (:func:`shell_forms`)."""
    from ngsolve import CF, H1, GridFunction, Integrate, TaskManager
    from pyngcore import BitArray

    forms = shell_forms(shell, spec, geometry_source, elements, order, potentials, mesh3d)
    mesh, fes, a, f, xi, geom = forms.mesh, forms.fes, forms.a, forms.f, forms.xi, forms.geom
    dxq, dA, area_weights, dirichlet, t = forms.dxq, forms.dA, forms.area_weights, forms.dirichlet, forms.thickness
    area = float(area_weights.sum())
    timings = dict(forms.timings)
    t0 = time.perf_counter()
    with TaskManager():
        a.Assemble()
        f.Assemble()
        for _, (v1, v2, *force) in spec.point_loads:
            add_point_force(forms, (v1, v2), force)
        for face, load in spec.line_loads:
            add_line_load(forms, shell, face, load, geometry_source, potentials, mesh3d)
        timings["assemble"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        gfu = GridFunction(fes)
        free = BitArray(fes.FreeDofs())   # a copy: the space's own stays as the supports define it
        unrestrained = [k for k in range(3) if not dirichlet[k]]
        for k in unrestrained:   # a translation no support restrains: pin it at one node
            free.Clear(fes.Range(k).start)
        gfu.vec.data = a.mat.Inverse(free, inverse="sparsecholesky") * f.vec
        timings["solve"] = time.perf_counter() - t0
        residual = f.vec.CreateVector()
        residual.data = f.vec - a.mat * gfu.vec
        res = float(np.linalg.norm(np.array(residual)[np.array(fes.FreeDofs(), dtype=bool)]))
        scale = float(np.linalg.norm(np.array(f.vec)[np.array(fes.FreeDofs(), dtype=bool)]))
        for k in unrestrained:   # report the displacement with zero mean along it
            mean = Integrate(gfu.components[k] * dA * dxq, mesh) / area
            gfu.components[k].vec.data -= mean * _ones(gfu.components[k])
    if not res <= SINGULAR_RESIDUAL * scale:
        raise MechanicsError(f"shell.supports = {dict(spec.supports)!r} leave the shell free to move: the solve's "
                             f"relative residual is {res / scale:.1e}; a load with a resultant along an unrestrained "
                             "translation or rotation has no equilibrium - support the shell against it")
    X = GridFunction(H1(mesh, order=order) ** 3)
    Xgf = _store(forms.irs, {"X": geom["X"]})["X"]
    _project(X, Xgf, dxq)
    # the largest displacement at the quadrature points (the solution's own points)
    uq = np.asarray(CF(tuple(gfu.components[:3]))(mesh(xi[:, 0], xi[:, 1]))).reshape(-1, 3)
    along = uq @ spec.unit_direction
    k = int(np.argmax(along))
    return ShellSolution(mesh=mesh, u=gfu, X=X, ndof=fes.ndof, geometry=geometry_source, thickness=t,
                         max_deflection=float(along[k]), max_deflection_at=tuple(float(v) for v in xi[k]),
                         max_displacement=float(np.linalg.norm(uq, axis=1).max()),
                         elements=tuple(elements),
                         quadrature={"xi": xi, "X": geom["X"], "weights": area_weights}, timings=timings)


def add_point_force(forms: ShellForms, xi, force) -> None:
    """Add the work F . u0(xi) of a force on the middle surface at the parameter point xi to the load
    vector (the shape functions of each displacement component at the point)."""
    from ngsolve import VOL, ElementId

    located = forms.mesh(float(xi[0]), float(xi[1]))
    element = ElementId(VOL, located.nr)
    for k in range(3):
        if force[k] == 0:
            continue
        space = forms.fes.components[k]
        shape = np.asarray(space.GetFE(element).CalcShape(*located.pnt[:2]))
        offset = forms.fes.Range(k).start
        for dof, value in zip(space.GetDofNrs(element), shape):
            forms.f.vec[offset + dof] += force[k] * value


def add_line_load(forms: ShellForms, shell, face: str, load, geometry_source: str, potentials=None,
                  mesh3d=None, points_per_element: int | None = None) -> None:
    """A force per unit length of the middle surface's edge along a lateral face: Gauss points
    along the parameter edge, each a point force of the load times the edge's length element
    |dX/ds| (from the same geometry as the shell) times its weight."""
    edge = edge_names(shell).index(face)
    n = forms.elements[0] if edge in (0, 2) else forms.elements[1]
    count = points_per_element or forms.order + 2
    nodes, weights = np.polynomial.legendre.leggauss(count)
    breaks = np.linspace(-1, 1, n + 1)
    s = (np.add.outer((breaks[:-1] + breaks[1:]) / 2, nodes * (breaks[1] - breaks[0]) / 2)).ravel()
    w = np.tile(weights * (breaks[1] - breaks[0]) / 2, n)
    side = -1.0 if edge in (0, 3) else 1.0
    xi = np.column_stack([s, np.full_like(s, side)]) if edge in (0, 2) else np.column_stack([np.full_like(s, side), s])
    geom = surface_geometry(shell, geometry_source, xi, potentials, mesh3d)
    length = np.linalg.norm(geom["a1"] if edge in (0, 2) else geom["a2"], axis=1)
    for point, factor in zip(xi, w * length):
        add_point_force(forms, point, [factor * float(v) for v in load])


def _component_space(mesh, order: int, dirichlet: list[str]):
    """The product of scalar H1 spaces, one per Cartesian component, each with its own zero faces."""
    from ngsolve import H1, FESpace
    return FESpace([H1(mesh, order=order, dirichlet=d) for d in dirichlet])


def _ones(gf):
    """The coefficient vector of the constant 1 in gf's space."""
    from ngsolve import GridFunction
    one = GridFunction(gf.space)
    one.Set(1.0)
    return one.vec


def _weights(irs) -> np.ndarray:
    """Quadrature weights (times the parameter Jacobian) of the integration-rule space's points."""
    from ngsolve import CF, LinearForm, dx
    w = LinearForm(irs)
    w += CF(1.0) * irs.TestFunction() * dx(intrules=irs.GetIntegrationRules())
    w.Assemble()
    return np.array(w.vec)


def _project(gf, cf, dxq) -> None:
    """L2 projection of a CoefficientFunction known at the quadrature points onto ``gf``."""
    from ngsolve import BilinearForm, InnerProduct, LinearForm
    space = gf.space
    u, v = space.TnT()
    m = BilinearForm(InnerProduct(u, v) * dxq).Assemble()
    b = LinearForm(InnerProduct(cf, v) * dxq).Assemble()
    gf.vec.data = m.mat.Inverse(inverse="sparsecholesky") * b.vec


def _named_points(solution: ShellSolution, spec) -> dict:
    """Each of ``shell.points`` (name -> (xi1, xi2)): the displacement of the middle surface there
    along the load direction (positive with the load: a deflection)."""
    out = {}
    for name, xi in spec.points:
        u = solution.displacement(np.asarray([xi], dtype=float))[0]
        out[name] = {"xi": list(xi), "u0": u.tolist(), "value": float(u @ spec.unit_direction)}
    return out


def shell_mechanics(scene: Any, *, mesh=None, thickness_potential=None, face_potentials=None) -> ShellSolution:
    """The shell stage: the Reissner-Mindlin shell of the scene's face-pair geometry under its load
    (module docstring)."""
    import dataclasses

    spec = scene.shell
    shell = scene.geometry
    potentials = mesh3d = None
    if spec.geometry == "electric":
        potentials = (face_potentials["V1"], face_potentials["V2"], thickness_potential)
        mesh3d = mesh.mesh
    solution = solve_shell(shell, spec, spec.geometry, spec.elements, spec.order, potentials, mesh3d)
    return dataclasses.replace(solution, points=_named_points(solution, spec))


@dataclass(frozen=True)
class SolidReference:
    """The same body, loads and supports as a 3D linear-elastic solid on the shell's curved mesh,
    and the difference of the shell's middle-surface displacement against it."""

    u: "GridFunction"
    ndof: int
    order: int
    comparison: dict
    timings: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"solid": {"ndof": self.ndof, "order": self.order, "time_s": sum(self.timings.values())},
                "shell_vs_solid": dict(self.comparison)}


def solid_dirichlet(shell, spec) -> list[str]:
    """For each of ux, uy, uz the faces where the solid's component is zero: the shell's
    translations (a solid has no rotations to fix)."""
    for face, kind in spec.supports:
        if kind == "simply_supported":
            raise SceneError(f"shell.supports: {face!r} = 'simply_supported' has no 3D-solid counterpart (a solid "
                             "fixed on a whole face is clamped); drop 'solid_reference' or use clamped/diaphragm")
    return dirichlet_per_component(shell, spec)[:3]


def solid_reference(scene: Any, *, mesh, shell_mechanics: ShellSolution) -> SolidReference:
    """3D isotropic linear elasticity (the shell's E, nu; order ``shell.solid_order``) with the body
    force of the shell's load (a load per area spread over the thickness), CG + BDDC; then the shell's
    u0 against the solid's u at the same middle-surface points."""
    from ngsolve import (CF, BilinearForm, GridFunction, InnerProduct, LinearForm, Preconditioner, TaskManager,
                         Trace, dx, grad)
    from ngsolve.krylovspace import CGSolver

    from .sampling import evaluate_at

    spec, shell = scene.shell, scene.geometry
    t0 = time.perf_counter()
    m3 = mesh.mesh
    fes = _component_space(m3, spec.solid_order, solid_dirichlet(shell, spec))
    trial, test = fes.TnT()
    lam, mu = spec.lame

    def eps(fields):
        G = CF(tuple(grad(c) for c in fields), dims=(3, 3))
        return 0.5 * (G + G.trans)

    eu, ev = eps(trial), eps(test)
    a = BilinearForm(fes)
    a += (2 * mu * InnerProduct(eu, ev) + lam * Trace(eu) * Trace(ev)) * dx
    t = shell_mechanics.thickness
    density = spec.weight if spec.load_per == "volume" else spec.weight / t
    f = LinearForm(fes)
    f += density * InnerProduct(CF(tuple(spec.unit_direction)), CF(tuple(test))) * dx
    with TaskManager():
        pre = Preconditioner(a, "bddc")
        a.Assemble()
        f.Assemble()
        gfu = GridFunction(fes)
        solver = CGSolver(a.mat, pre.mat, tol=1e-10, maxiter=5000)
        gfu.vec.data = solver * f.vec
    if solver.iterations >= 5000:
        raise MechanicsError("the solid reference's CG did not converge in 5000 iterations")
    timings = {"solid": time.perf_counter() - t0}
    sol = shell_mechanics
    xi, w_all = sol.quadrature["xi"], sol.quadrature["weights"]
    u_shell = sol.displacement(xi)
    u_solid = evaluate_at(m3, CF(tuple(gfu.components)), sol.quadrature["X"])
    inside = ~np.isnan(u_solid[:, 0])
    diff = u_shell[inside] - u_solid[inside]
    w = w_all[inside]
    rel_l2 = math.sqrt(np.sum(w * np.sum(diff ** 2, axis=1)) / np.sum(w * np.sum(u_solid[inside] ** 2, axis=1)))
    k = int(np.argmax(np.linalg.norm(u_solid[inside], axis=1)))
    solid_max = u_solid[inside][k]
    comparison = {"rel_l2": rel_l2, "points_compared": int(inside.sum()), "points_outside_mesh": int((~inside).sum()),
                  "solid_max_deflection": float(np.linalg.norm(solid_max)),
                  "shell_at_solid_max": float(np.linalg.norm(u_shell[inside][k])),
                  "rel_difference_at_max": float(np.linalg.norm(diff[k]) / np.linalg.norm(solid_max)),
                  "at_xi": xi[inside][k].tolist()}
    return SolidReference(u=gfu, ndof=fes.ndof, order=spec.solid_order, comparison=comparison, timings=timings)
