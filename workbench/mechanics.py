"""Nonlinear elasticity with an active strain, F = Fm Fa (docs/theory.md §7, Eqs. 39-40).

Minimize  Pi(u) = int det(Fa) W(F Fa^-1) dV  over the displacement u (vector H1 on the curved mesh)
under
- frictionless contact with the vitelline membrane, the initial outer surface: penalty
  (kappa/2) int_outer max(g, 0)^2 dA with g = (phi(X + u) - phi(X)) / |grad phi(X + u)|, phi the
  level set of the outer surface (ellipsoid or bean pieces); the tangent keeps the penalty on
  where g = 0, so the untouched start is not singular;
- a constant volume enclosed by the inner surface, V(u) = int_inner (X + u)_x (cof(I + grad_s u) N)_x dA
  (Nanson's formula; only the surface gradient enters), with a multiplier lambda: the yolk
  pressure is -lambda. On shells opened at the poles the polar faces slide in their planes
  (u_z = 0), so the caps that close the yolk stay flat and add nothing to the x-flux;
  With ``mechanics.yolk_bulk_modulus = K > 0`` the yolk is compressible instead: the term
  -V0 lambda^2 / (2 K) makes the stationarity in lambda read lambda = K (V - V0)/V0, so the yolk
  pressure is -K dV/V0 and K -> infinity gives the hard constraint back;
- optionally zero mean rotation about the AP axis, int (curl u)_z dV = 0 (a multiplier; by default
  on shells of revolution and mirror-symmetric ones, the bean, which spin almost freely); without
  contact nothing else holds the body, so its free rigid modes (the six, less those the polar
  planes fix) get multipliers: int u dV = 0 and int curl u dV = 0, and every output is a deformation.

The Lagrangian is a saddle point: plain Newton on its stationarity (no energy line search), damped
on the residual norm. The bulk residual int P : grad v and its tangent dP/dF are in closed form
(:func:`bulk_tangent`, docs/theory.md §7.6), each evaluated once per integration point (the stress
cached in a linear form; D written at the points, read by a linear bilinear form); the
contact and volume terms (and the mixed form) by NGSolve's symbolic differentiation; the rigid-mode
terms, bilinear, as one matrix assembled once. The linear solve is bordered: a symmetric sparse
Cholesky (LDL^T) factorization of the displacement (and pressure) block, refactorized in place with
its ordering kept, and a Schur complement for the few global multipliers (yolk volume, rotation),
UMFPACK on the whole matrix where that fails. Load stepping on the amplitudes with a predictor from
the last two converged states and automatic halving. The bulk quadrature is NGSolve's order 2p - 2
raised by ``mechanics.quadrature_bonus`` (docs/theory.md §7.7); :func:`quadrature_step` is one
Newton step at a finer rule, the estimate of the quadrature's error.
``build_problem(mesh, active, scene, targets) -> Problem``; ``solve_load_path(problem) -> LoadPath``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .errors import BudgetError, Interrupted, MechanicsError

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import BilinearForm, CoefficientFunction, FESpace, GridFunction, Mesh

    from .active import ActiveStrain
    from .scene import MechanicsSpec
    from .shells import Shell

__all__ = ["Problem", "State", "LoadPath", "NewtonResult", "build_problem", "solve_load_path", "newton",
           "load_state", "measure", "energy_density", "mixed_energy_density", "stress_pk1", "membrane_gap",
           "contact_energy", "contact_pressure", "contact_penalty", "contact_ramp", "contact_measures", "enclosed_volume", "min_det", "elastic_energy",
           "mean_displacement"]

# extra quadrature order of the volume functional on the curved inner surface (measured on the bean,
# P2: the default rule and a +6 rule differ by 2e-7 in V; +2 brings it to the level of the geometry)
VOLUME_BONUS_ORDER = 2
# default contact penalty in units of E/h (Pa/µm): penetration ~ p_contact h / (100 E), ~ 4e-4 h at
# the contact pressures of the VFI scenes (benchmarks/stability.py sweeps 1 ... 1e4 E/h)
DEFAULT_PENALTY = 100.0
# allowed penetration in units of h: the default penalty's measured maximum is 2.3e-3 h (GBE
# ellipsoid, at the edges of the contact zone, at the contact's quadrature points), so 5e-3 h leaves
# a factor 2
DEFAULT_CONTACT_TOLERANCE = 5e-3
# half-width of the contact stiffness ramp, in units of h (see contact_energy), where the scene does
# not set mechanics.contact_ramp (the scene allows at most scene.MAX_CONTACT_RAMP h)
CONTACT_RAMP = 1e-4
# where the contact term is integrated on the outer surface's triangles: "gauss", NGSolve's rule of
# order 2p (6 interior points at P2), or "vertices", the 7-point rule of degree 3 with the vertices,
# the edge midpoints and the centroid among its points (positive weights), so that the penalty also
# holds the vertices, where the P2 surface otherwise bulges out (docs/theory.md §7.8;
# benchmarks/contact_ramp.py --contact-rule measures it)
CONTACT_RULE = "gauss"
# halvings of a Newton update while the residual norm grows
MAX_DAMPING = 4
# the speed choices of the Newton iteration (module docstring), switchable so that
# benchmarks/newton.py can measure each against the plain form in one run
TANGENT = "closed_form"      # or "symbolic": NGSolve's second derivative of the energy
CACHE_ACTIVE_STRAIN = True   # (symbolic only) Fa^-1, det Fa cached per integration point
LINEAR_SOLVER = "bordered"   # or "umfpack" on the whole matrix
# (closed form, tetrahedra) the bulk residual as a linear form with the stress cached per point, and
# the tangent read from D written at the integration points (build_problem); False: both inside
# NGSolve's assembly of the nonlinear form (the same numbers, 1.5x slower over the VFI path)
BULK_AT_POINTS = True


# ---------------------------------------------------------------------------------------------
# materials


def green_lagrange(F):
    from ngsolve import Id
    return 0.5 * (F.trans * F - Id(3))


def energy_density(F, material: str, lam: float, mu: float):
    """W(F): Saint-Venant-Kirchhoff lambda/2 tr(E)^2 + mu tr(E^2), or compressible neo-Hookean
    mu/2 (tr C - 3) - mu ln J + lambda/2 (ln J)^2."""
    from ngsolve import Det, InnerProduct, Trace, log
    if material == "svk":
        E = green_lagrange(F)
        return lam / 2 * Trace(E) ** 2 + mu * InnerProduct(E, E)
    J = Det(F)
    return mu / 2 * (InnerProduct(F, F) - 3) - mu * log(J) + lam / 2 * log(J) ** 2


def mixed_energy_density(F, p, material: str, lam: float, mu: float):
    """W(F, p) = W_0(F) + p theta(F) - p^2/(2 lambda) with theta = tr E (SVK) or ln J (neo-Hookean):
    eliminating p (p = lambda theta) gives back W of :func:`energy_density` exactly, and the form
    stays stable as lambda -> infinity (nu -> 1/2)."""
    from ngsolve import Det, InnerProduct, Trace, log
    if material == "svk":
        E = green_lagrange(F)
        return mu * InnerProduct(E, E) + p * Trace(E) - p ** 2 / (2 * lam)
    J = Det(F)
    return mu / 2 * (InnerProduct(F, F) - 3) - mu * log(J) + p * log(J) - p ** 2 / (2 * lam)


def stress_pk1(F, material: str, lam: float, mu: float):
    """First Piola-Kirchhoff stress dW/dF (closed form, for the patch test and drawing)."""
    from ngsolve import Det, Id, Inv, Trace, log
    if material == "svk":
        E = green_lagrange(F)
        return F * (lam * Trace(E) * Id(3) + 2 * mu * E)
    J = Det(F)
    return mu * (F - Inv(F).trans) + lam * log(J) * Inv(F).trans


def bulk_tangent(F, Fa_inv, det_Fa, material: str, lam: float, mu: float):
    """The 9 x 9 tangent dP/dF of the bulk stress P(F) = det(Fa) P_W(F Fa^-1) Fa^-T (the gradient
    of Eq. 40's integrand), F's entries row by row (index 3 i + J of F_iJ), in closed form
    (docs/theory.md §7.6): the Hessian NGSolve would get by differentiating the energy twice, but
    evaluated once per integration point instead of once per pair of gradient components."""
    from ngsolve import CF, Det, Id, Inv, Trace, log
    A = Fa_inv
    Fm = F * A
    C = A * A.trans
    if material == "svk":
        E = green_lagrange(Fm)
        T = A * (lam * Trace(E) * Id(3) + 2 * mu * E) * A.trans
        R = Fm * A.trans
        b = Fm * Fm.trans

        def entry(i, J, k, L):
            e = lam * R[i, J] * R[k, L] + mu * (b[i, k] * C[J, L] + R[i, L] * R[k, J])
            return e + T[J, L] if i == k else e
    else:
        Z = Inv(F)  # = Fa^-1 Fm^-1
        c = mu - lam * log(Det(Fm))

        def entry(i, J, k, L):
            e = c * Z[L, i] * Z[J, k] + lam * Z[J, i] * Z[L, k]
            return e + mu * C[J, L] if i == k else e
    upper = {(a, b): det_Fa * entry(a // 3, a % 3, b // 3, b % 3) for a in range(9) for b in range(a, 9)}
    return CF(tuple(upper[min(a, b), max(a, b)] for a in range(9) for b in range(9)), dims=(9, 9))


# ---------------------------------------------------------------------------------------------
# the vitelline membrane


def membrane_gap(geometry: "Shell", X, u):
    """g = (phi(X + u) - phi(X)) / |grad phi(X + u)|: the distance beyond the membrane to first
    order, zero on the initial (discrete) outer surface; phi is the shell's membrane level set."""
    from ngsolve import Norm
    phi0, _ = geometry.membrane_level_set(X)
    phi, grad_phi = geometry.membrane_level_set(X + u)
    return (phi - phi0) / Norm(grad_phi)


def contact_energy(gap, penalty: float, ramp: float):
    """psi(g) with psi'' = penalty * clamp((g + ramp) / (2 ramp), 0, 1): the penalty
    penalty/2 max(g, 0)^2 with its stiffness switched on over |g| < ramp instead of at g = 0.
    The plain penalty's jump of psi'' at g = 0 makes the contact set chatter between Newton
    iterations (measured: no convergence at any increment on the VFI bean); with the ramp the
    tangent is continuous, is stiff at the untouched start (psi''(0) = penalty/2, so the rigid
    translations are held) and the force at zero gap is only penalty * ramp / 4. Above g = ramp
    the force is penalty * g, the plain penalty's."""
    from ngsolve import IfPos
    s = gap + ramp
    cubic = penalty * s ** 3 / (12 * ramp)
    quadratic = penalty * (s * s / 2 - ramp * s + 2 * ramp * ramp / 3)
    return IfPos(s, IfPos(s - 2 * ramp, quadratic, cubic), 0.0)


def contact_pressure(gap, penalty: float, ramp: float):
    """psi'(g) of :func:`contact_energy`: the membrane's pressure on the tissue (Pa)."""
    from ngsolve import IfPos
    s = gap + ramp
    return IfPos(s, IfPos(s - 2 * ramp, penalty * (s - ramp), penalty * s * s / (4 * ramp)), 0.0)


# ---------------------------------------------------------------------------------------------
# the problem


@dataclass(frozen=True)
class State:
    """A converged state: the coefficient vector (read-only), the load factor, the amplitudes."""

    vector: np.ndarray
    load: float
    amplitudes: Mapping[str, float]

    def __post_init__(self):
        vector = np.array(self.vector, dtype=float, copy=True)
        vector.flags.writeable = False  # a stored state never changes
        object.__setattr__(self, "vector", vector)
        object.__setattr__(self, "amplitudes", dict(self.amplitudes))

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, vector=self.vector, load=self.load, amplitudes=json.dumps(dict(self.amplitudes)))
        return path


def load_state(path) -> State:
    """Read a :class:`State` written by :meth:`State.save` (e.g. the last converged state of a
    failed load path); ``problem.restore(state)`` puts it back."""
    data = np.load(path, allow_pickle=False)
    return State(vector=data["vector"], load=float(data["load"]),
                 amplitudes=json.loads(str(data["amplitudes"])))


@dataclass
class Problem:
    """The discrete Lagrangian of the module docstring: a workspace whose GridFunction ``w`` is the
    current state (a load path writes it; :meth:`restore` puts a stored :class:`State` back).
    ``targets`` are the amplitudes' end values of this run; ``components`` maps the multipliers
    (volume, rotations) and the pressure to their index in the compound space."""

    mesh: "Mesh"
    fes: "FESpace"
    w: "GridFunction"
    form: "BilinearForm"
    volume_form: "BilinearForm"
    spec: "MechanicsSpec"
    geometry: "Shell"
    active: "ActiveStrain"
    targets: dict
    components: dict
    X: "CoefficientFunction"
    V0: float
    reference_volume: float
    has_volume: bool
    has_contact: bool
    penalty: float
    contact_tolerance: float
    rotations: tuple = ()
    # build_problem's ``rigid`` ('all': all six rigid modes held by multipliers), for a problem built
    # again with another quadrature (:func:`quadrature_step`)
    rigid: "str | None" = None
    poles: tuple = ()
    normal: "CoefficientFunction | None" = None  # n0 of the frames, for the tangential flow field
    yolk_compliance: "Any" = None  # the Parameter 1/K of a compressible yolk (0: hard)
    timings: dict = field(default_factory=dict)
    # the amplitudes at load 0: none (the reference configuration) or a warm start's (:meth:`warm_start`)
    origin: dict = field(default_factory=dict)
    # the rigid-mode multipliers' terms, bilinear and independent of the state: assembled once and
    # added to the residual and the Newton matrix (same sparsity pattern as ``form``'s), or None
    rigid_form: "BilinearForm | None" = None
    rigid_pattern_checked: bool = False
    # the closed-form residual in two parts (None: ``form.Apply``): the bulk's int P : grad v as a
    # linear form of the state, P cached once per integration point, and the contact and volume
    # terms' ``Variation``s alone in a form of their own, applied
    bulk_residual: "Any" = None
    surface_form: "BilinearForm | None" = None
    # (D's field, the mesh's integration points, D's values there as 81 x npoints): D is written
    # there before each matrix assembly (None: D is evaluated inside the assembly)
    tangent_at_points: "tuple | None" = None
    # the bulk tangent on the displacement space alone (None: on ``fes``, which is that space), whose
    # entries are written into the Newton matrix's; where its and the surface form's entries sit in
    # the Newton matrix's (found at the first matrix)
    displacement_form: "BilinearForm | None" = None
    displacement_positions: "np.ndarray | None" = None
    surface_positions: "np.ndarray | None" = None
    # K's sparse Cholesky, kept from one Newton solve to the next: the matrix is re-assembled in place,
    # so its fill-reducing ordering holds and only the numbers are factorized again
    factorization: dict = field(default_factory=dict)
    # 0: a new tangent at every Newton iteration; r in (0, 1): the tangent and its factorization kept
    # while each full step reduces |r| by at least the factor r (a chord iteration), a new one
    # otherwise (``newton``; mechanics.tangent_reuse, and the live amplitude slider's LIVE_TANGENT_REUSE)
    tangent_reuse: float = 0.0

    def residual(self, out) -> None:
        """The gradient of the Lagrangian at ``w`` into ``out`` (every dof, free or not)."""
        if self.bulk_residual is None:
            self.form.Apply(self.w.vec, out)
        else:
            if self.surface_form is None:
                out[:] = 0.0
            else:
                self.surface_form.Apply(self.w.vec, out)
            self.bulk_residual.Assemble()
            bulk = self.bulk_residual.vec.FV().NumPy()  # the displacement dofs, numbered first
            out.FV().NumPy()[:len(bulk)] += bulk
        if self.rigid_form is not None:
            out.data += self.rigid_form.mat * self.w.vec

    def linearize(self):
        """The Newton matrix (the Lagrangian's Hessian) at ``w``, assembled into ``form.mat``."""
        if self.tangent_at_points is not None:
            tangent, points, values = self.tangent_at_points
            values[:] = tangent(points).T
            # the bulk's tangent is linear in the trial function: Assemble reads D at the points
            # (AssembleLinearization would differentiate it again: 0.49 against 0.23 s, measured)
            if self.displacement_form is None:
                self.form.Assemble()
                values = self.form.mat.AsVector().FV().NumPy()
            else:
                self.displacement_form.Assemble()
                if self.displacement_positions is None:
                    self.form.Assemble()  # the Newton matrix, once: its pattern
                    self.displacement_positions = _positions_in(self.displacement_form.mat, self.form.mat)
                values = self.form.mat.AsVector().FV().NumPy()
                values[:] = 0.0  # (the bulk has no multiplier entries)
                values[self.displacement_positions] = self.displacement_form.mat.AsVector().FV().NumPy()
            if self.surface_form is not None:
                self.surface_form.AssembleLinearization(self.w.vec)
                if self.surface_positions is None:
                    self.surface_positions = _positions_in(self.surface_form.mat, self.form.mat)
                values[self.surface_positions] += self.surface_form.mat.AsVector().FV().NumPy()
        else:
            self.form.AssembleLinearization(self.w.vec)
        if self.rigid_form is not None:
            if not self.rigid_pattern_checked:  # at the first matrix: the first time both exist
                if not _same_pattern(self.form.mat, self.rigid_form.mat):  # pragma: no cover - one graph per space
                    raise MechanicsError("the rigid-mode terms' matrix has another sparsity pattern than the "
                                         "Newton matrix")
                self.rigid_pattern_checked = True
            self.form.mat.AsVector().data += self.rigid_form.mat.AsVector()
        return self.form.mat

    @property
    def displacement(self):
        return self.w.components[0] if len(self.components) else self.w

    def state(self, load: float) -> State:
        return State(vector=self.w.vec.FV().NumPy(), load=load, amplitudes=self.active.amplitudes())

    def restore(self, state: State) -> None:
        """Put a state back: its vector and the amplitudes it was computed at."""
        self.w.vec.FV().NumPy()[:] = state.vector
        self.active.set_amplitudes(state.amplitudes)

    def amplitudes_at(self, load: float) -> dict:
        """The amplitudes at ``load``: straight from ``origin`` (load 0) to ``targets`` (load 1)."""
        return {name: (1.0 - load) * self.origin.get(name, 0.0) + load * self.targets.get(name, 0.0)
                for name in self.active.parameters}

    def set_load(self, load: float) -> None:
        self.active.set_amplitudes(self.amplitudes_at(load))

    def warm_start(self, targets: Mapping[str, float], start: State) -> tuple["Problem", State]:
        """The same workspace (discretization, constraints, ``w``) with its own path: from the
        converged ``start``'s amplitudes (load 0) straight to ``targets`` (load 1), so that an
        amplitude change continues from a solved state instead of from the reference
        configuration. Returns the problem and ``start`` as its load-0 state."""
        unknown = set(targets) - set(self.active.parameters)
        if unknown:
            raise KeyError(f"amplitudes {sorted(unknown)} are not those of this active strain "
                           f"({', '.join(self.active.parameters)})")
        _check_size(self, start, "the state to start from")
        problem = dataclasses.replace(self, targets=dict(targets), origin=dict(start.amplitudes), timings={})
        return problem, State(vector=start.vector, load=0.0, amplitudes=start.amplitudes)

    def set_yolk_bulk_modulus(self, modulus: float) -> None:
        """K of the compressible yolk in Pa (math.inf: the hard constraint); the next solve uses it."""
        if not modulus > 0:
            raise ValueError(f"yolk bulk modulus = {modulus!r}: must be > 0 (math.inf for a hard yolk)")
        self.yolk_compliance.Set(0.0 if math.isinf(modulus) else 1.0 / modulus)

    def multiplier(self, name: str) -> float:
        index = self.components.get(name)
        if index is None:
            return float("nan")
        return float(self.w.components[index].vec[0])


def _rotation_fixed(spec: "MechanicsSpec", geometry: "Shell") -> bool:
    if spec.fix_rotation == "auto":
        # a shell of revolution spins freely in its membrane; a mirror-symmetric one (the bean)
        # nearly so: on the VFI bean the spin's constrained eigenvalue falls from 2.5e-5 to 3e-6 E/h^2
        # as the furrow deepens, an isolated mode (the next is 5e-3) antisymmetric in y, and Newton
        # fails there (benchmarks/furrow.py); the symmetric equilibria have no mean spin anyway
        return geometry.is_revolution or geometry.mirror_symmetric_y
    return spec.fix_rotation == "z"


RIGID_MODES = ("tx", "ty", "tz", "rx", "ry", "rz")


def _free_rigid_modes(poles) -> list[str]:
    """The rigid modes of a body that nothing touches: all six, less the translation along z and
    the rotations about x and y where polar faces are held in their planes (u_z = 0 there)."""
    if poles:
        return ["tx", "ty", "rz"]
    return list(RIGID_MODES)


def passive_stiffness(spec, active):
    """E(x) / E: 1 in the active region, ``spec.passive_stiffness`` outside, through the indicator chi."""
    from ngsolve import CF
    r = spec.passive_stiffness
    return CF(1.0) if r == 1.0 else r + (1.0 - r) * active.indicator


def build_problem(mesh: "Mesh", active: "ActiveStrain", scene: Any, targets: Mapping[str, float] | None = None,
                  contact: bool | None = None, volume: bool | None = None, rigid: str | None = None,
                  normal=None) -> Problem:
    """The Lagrangian of the module docstring on ``mesh`` with the active strain ``active``, whose
    amplitudes ramp to ``targets`` (default: 1 for each, the homogeneous patch test's ``load``).
    ``contact``/``volume`` default to the scene's mechanics switches; ``rigid = 'all'`` removes all
    six rigid modes by multipliers (an unconstrained body: the patch test); without contact the free
    rigid modes are removed anyway (module docstring)."""
    from ngsolve import (CF, ET, VOL, BilinearForm, Cross, Det, GridFunction, Grad, H1, Id, InnerProduct,
                         Integrate, IntegrationRule, Inv, LinearForm, NumberSpace, Parameter, Variation, VectorH1,
                         ds, dx, specialcf, x, y, z)
    from ngsolve.fem import CacheCF

    from .potentials import rx

    t0 = time.perf_counter()
    spec = scene.mechanics
    g = scene.geometry
    lam, mu = spec.lame
    contact = spec.contact if contact is None else contact
    volume = spec.volume if volume is None else volume
    boundaries = set(mesh.GetBoundaries())
    poles = [b for b in ("pole-", "pole+") if b in boundaries]
    X = CF((x, y, z))
    u_space = VectorH1(mesh, order=spec.order, dirichletz="|".join(rx(b) for b in poles))
    spaces = [u_space]
    names = {}
    if spec.formulation == "mixed":
        names["pressure"] = len(spaces)
        spaces.append(H1(mesh, order=spec.order - 1))
    if volume:
        names["volume"] = len(spaces)
        spaces.append(NumberSpace(mesh))
    rotations = []
    if rigid == "all":
        rotations = list(RIGID_MODES)
    elif not contact:
        rotations = _free_rigid_modes(poles)
    elif _rotation_fixed(spec, g):
        rotations = ["rz"]
    for r in rotations:
        names[r] = len(spaces)
        spaces.append(NumberSpace(mesh))
    fes = spaces[0]
    for s in spaces[1:]:
        fes = fes * s
    trial, test = fes.TrialFunction(), fes.TestFunction()
    parts = trial if len(spaces) > 1 else (trial,)
    tests = test if len(spaces) > 1 else (test,)
    u, v = parts[0], tests[0]
    w = GridFunction(fes)
    Fa = active.Fa
    F = Id(3) + Grad(u)

    # rotations: the mean skew part of grad u (int curl u = 0), which a symmetric Fa's own
    # u = (Fa - I) X satisfies, unlike int X ^ u = 0
    def rigid_modes(f):
        G = Grad(f)
        return {"tx": f[0], "ty": f[1], "tz": f[2],
                "rx": G[2, 1] - G[1, 2], "ry": G[0, 2] - G[2, 0], "rz": G[1, 0] - G[0, 1]}

    # the symmetric Hessian of a Lagrangian: half the storage and the assembly, and the symmetric
    # factorization of the bordered solve
    form = BilinearForm(fes, symmetric=True)
    rigid_form = None
    # the closed form's split residual and its tangent at the integration points (Problem.residual,
    # Problem.linearize), where the mesh allows them
    bulk_residual = surface_form = tangent_at_points = displacement_form = None
    stiffness = passive_stiffness(spec, active)
    # NGSolve integrates the bulk with order 2p - 2 on tetrahedra (4 points at P2): exact for a
    # constant tangent on straight elements, not for a large-rotation one (docs/theory.md §7.7)
    bulk_dx = dx(bonus_intorder=spec.quadrature_bonus)
    if spec.formulation == "mixed" or TANGENT == "symbolic":
        # Fa^-1 and det Fa are independent of u: cached at each integration point, exactly, instead
        # of being re-evaluated in every automatic-differentiation pass of the Hessian (measured on
        # the VFI bean, P2: the bulk linearization 0.45 -> 0.33 s, the matrix identical)
        cache = CacheCF if CACHE_ACTIVE_STRAIN else (lambda cf: cf)
        Fm = F * cache(Inv(Fa))
        det_Fa = cache(Det(Fa) * stiffness)
        if spec.formulation == "mixed":
            W = mixed_energy_density(Fm, parts[names["pressure"]], spec.material, lam, mu)
        else:
            W = energy_density(Fm, spec.material, lam, mu)
        form += Variation((det_Fa * W).Compile() * bulk_dx)
        modes = rigid_modes(u)
        for r in rotations:
            form += Variation(parts[names[r]] * modes[r] * dx)
    else:
        # the bulk residual int P : grad v with P in closed form (stress_pk1) and its tangent dP/dF in
        # closed form (bulk_tangent), each evaluated once per integration point: docs/theory.md §7.6
        Fa_inv, det_Fa = CacheCF(Inv(Fa)), CacheCF(Det(Fa) * stiffness)
        state = w.components[0] if len(spaces) > 1 else w
        tangent_cf = bulk_tangent(Id(3) + Grad(state), Inv(Fa), Det(Fa) * stiffness, spec.material, lam, mu).Compile()
        rule_order = 2 * spec.order - 2 + spec.quadrature_bonus
        if BULK_AT_POINTS and {str(el.type) for el in mesh.Elements(VOL)} == {"ET.TET"}:
            # the residual as a linear form of the state with the stress P Fa^-T det Fa cached:
            # evaluated once per integration point, not once per test-function component (measured
            # on the VFI bean, P2, 14 points: 0.115 -> 0.06 s per residual). Its rule is the one
            # NGSolve picks for the bilinear form, order 2p - 2 + bonus, named (a linear form would
            # pick another)
            rule = {ET.TET: IntegrationRule(ET.TET, rule_order)}
            stress = det_Fa * stress_pk1((Id(3) + Grad(state)) * Fa_inv, spec.material, lam, mu) * Fa_inv.trans
            # on the displacement space alone where there are multipliers: a NumberSpace dof is in
            # every element, and the compound space's assembly costs 1.3x (this tangent) to 2x (a
            # Laplacian) that of the displacement space alone (measured on the VFI bean)
            u_test = u_space.TestFunction() if len(spaces) > 1 else v
            bulk_residual = LinearForm(u_space)
            bulk_residual += InnerProduct(CacheCF(stress.Compile()), Grad(u_test)) * dx(intrules=rule)
            surface_form = BilinearForm(fes, symmetric=True) if contact or volume else None
        if bulk_residual is not None and rule_order % 2 == 0:
            # the tangent from D stored at the integration points (Problem.linearize writes it):
            # an IntegrationRuleSpace of order k holds the points of NGSolve's rule of order 2k,
            # the bulk's own. Built with NGSolve's proxy differentiation on, the element matrices
            # read D once per point instead of evaluating the integrand once per pair of gradient
            # components (81): measured on the VFI bean, P2, 14 points, the bulk's share of the
            # matrix 0.32 -> 0.13 s, plus 0.07-0.09 s to evaluate D, the same matrix to round-off.
            # (With the flag off again, NGSolve reads that derivative transposed: D is symmetric.)
            from ngsolve import VectorValued, ngsglobals
            from ngsolve.comp import IntegrationRuleSpace
            rule_ir = rule[ET.TET]
            points_space = IntegrationRuleSpace(mesh, order=rule_order // 2)
            if points_space.ndof != mesh.ne * len(rule_ir.points):  # pragma: no cover - NGSolve's convention
                raise MechanicsError(f"IntegrationRuleSpace(order={rule_order // 2}) has {points_space.ndof} points "
                                     f"on {mesh.ne} tetrahedra, not the {len(rule_ir.points)} per element of "
                                     f"the order-{rule_order} rule")
            at_points = GridFunction(VectorValued(points_space, 81))

            def tangent(trial, test):
                return InnerProduct(at_points.Reshape((9, 9)) * Grad(trial).Reshape((9,)), Grad(test).Reshape((9,)))
            uses_diff = ngsglobals.symbolic_integrator_uses_diff
            ngsglobals.symbolic_integrator_uses_diff = True
            try:
                # the Newton form on the whole space, for the matrix and its pattern (assembled once)
                form += tangent(u, v) * dx(intrules=rule)
                if len(spaces) > 1:  # and the same on the displacement space alone, for its numbers
                    displacement_form = BilinearForm(u_space, symmetric=True)
                    displacement_form += tangent(*u_space.TnT()) * dx(intrules=rule)
            finally:
                ngsglobals.symbolic_integrator_uses_diff = uses_diff
            tangent_at_points = (tangent_cf, mesh.MapToAllElements(rule_ir, VOL),
                                 at_points.vec.FV().NumPy().reshape(81, -1))
        else:
            # the residual int P : grad v with P in closed form (stress_pk1), and as its
            # linearization the closed-form tangent dP/dF, evaluated once per integration point at
            # the current state and cached (a CacheCF is precomputed per element in the bilinear
            # assembly, not in the automatic differentiation): docs/theory.md §7.6
            residual = det_Fa * InnerProduct(stress_pk1(F * Fa_inv, spec.material, lam, mu), Grad(v) * Fa_inv)
            bulk = residual * bulk_dx
            bulk.linearization = InnerProduct(CacheCF(tangent_cf) * Grad(u).Reshape((9,)),
                                              Grad(v).Reshape((9,))) * bulk_dx
            form += bulk
        # the rigid multipliers' terms lambda_r m_r(u) are bilinear and do not depend on the state:
        # one matrix, assembled once (not in the bulk's integrand: with the multipliers' proxies in
        # it NGSolve integrates the straight elements two orders higher, another discretization)
        if rotations:
            modes_u, modes_v = rigid_modes(u), rigid_modes(v)
            rigid_form = BilinearForm(fes, symmetric=True)
            rigid_form += sum(parts[names[r]] * modes_v[r] + tests[names[r]] * modes_u[r] for r in rotations) * dx

    # the contact and volume terms go into the Newton form, or, where the bulk tangent is read at the
    # integration points, only into the surface form, whose linearization is added to the bulk's
    # matrix (Problem.linearize; the two forms' sparsity patterns differ)
    surface_terms_into = [f for f in (form if tangent_at_points is None else None, surface_form) if f is not None]
    penalty = contact_penalty(spec, g)
    tolerance = spec.contact_tolerance or DEFAULT_CONTACT_TOLERANCE * g.h
    ramp = contact_ramp(spec, g)
    if contact:
        gap = membrane_gap(g, X, u)
        # (NGSolve's own rule where it is the same one: the default paths bit for bit)
        where = (ds(rx("outer")) if CONTACT_RULE == "gauss" and not spec.contact_quadrature_bonus else
                 ds(rx("outer"), intrules={ET.TRIG: contact_rule(spec.order, spec.contact_quadrature_bonus)}))
        contact_term = Variation(contact_energy(gap, penalty, ramp).Compile() * where)
        for target in surface_terms_into:
            target += contact_term
    face_normal = specialcf.normal(3)
    if volume and "inner" not in boundaries:
        raise ValueError(f"a volume constraint needs an 'inner' face; the mesh has {sorted(boundaries)}")
    inner = mesh.Boundaries(rx("inner"))
    area = Integrate(CF(1.0) * ds(definedon=inner), mesh)
    sign = 1.0 if Integrate(x * face_normal[0] * ds(definedon=inner), mesh) >= 0 else -1.0
    # (the face normal's side is the mesher's choice: the sign makes V > 0)
    Fs = Id(3) + Grad(u).Trace()
    # (cof(Fs) N)_x: the cofactor's first row is the cross product of Fs's rows 1 and 2, a polynomial
    # in grad u whose second derivative costs a third of det(Fs) Fs^-T's (measured, the same values)
    rows = [CF(tuple(Fs[i, j] for j in range(3))) for i in (1, 2)]
    flux = sign * (X + u)[0] * InnerProduct(Cross(rows[0], rows[1]), face_normal)
    # V(u) is evaluated by a form of its own with the quadrature of the constraint, so the
    # reported volume error is the one the multiplier controls (V0 = V(0) by the same rule)
    volume_form = BilinearForm(fes)
    volume_form += Variation(flux * ds(rx("inner"), bonus_intorder=VOLUME_BONUS_ORDER))
    V0 = volume_form.Energy(w.vec)
    compliance = Parameter(0.0)
    if volume:
        lam_v = parts[names["volume"]]
        # -V0 lambda^2/(2K) spread over the face (it integrates to that constant), the compliance
        # 1/K a Parameter (0: the hard constraint) so that K can change without rebuilding
        compliance.Set(1.0 / spec.yolk_bulk_modulus if spec.yolk_bulk_modulus > 0 else 0.0)
        lagrangian = lam_v * (flux - V0 / area) - (0.5 * V0 / area) * compliance * lam_v * lam_v
        # compiled: its second derivative 0.024 -> 0.017 s per linearization, the residual's share
        # 0.005 -> 0.003 s (VFI bean, P2, measured), the same values
        volume_term = Variation(lagrangian.Compile() * ds(rx("inner"), bonus_intorder=VOLUME_BONUS_ORDER))
        for target in surface_terms_into:
            target += volume_term
    if rigid_form is not None:
        rigid_form.Assemble()
    reference_volume = Integrate(CF(1.0) * dx, mesh)
    if targets is None:
        targets = {name: 1.0 for name in active.parameters}
    return Problem(mesh=mesh, fes=fes, w=w, form=form, volume_form=volume_form, spec=spec, geometry=g,
                   active=active, targets=dict(targets), components=names, X=X, V0=V0,
                   reference_volume=reference_volume, has_volume=volume, has_contact=contact,
                   penalty=penalty, contact_tolerance=tolerance, rotations=tuple(rotations), rigid=rigid,
                   poles=tuple(poles), normal=normal, yolk_compliance=compliance, rigid_form=rigid_form,
                   bulk_residual=bulk_residual, tangent_at_points=tangent_at_points,
                   displacement_form=displacement_form,
                   surface_form=surface_form, tangent_reuse=spec.tangent_reuse,
                   timings={"build": time.perf_counter() - t0})


def contact_penalty(spec: "MechanicsSpec", geometry: "Shell") -> float:
    """The contact penalty in Pa/µm: mechanics.penalty, or DEFAULT_PENALTY E/h."""
    return spec.penalty or DEFAULT_PENALTY * spec.E / geometry.h


def contact_ramp(spec: "MechanicsSpec", geometry: "Shell") -> float:
    """The contact stiffness ramp's half-width in µm: mechanics.contact_ramp, or CONTACT_RAMP h."""
    return spec.contact_ramp or CONTACT_RAMP * geometry.h


def _positions_in(part, whole) -> np.ndarray:
    """The index in ``whole``'s stored values of each of ``part``'s (two sparse matrices on dofs
    numbered alike, ``part``'s pattern inside ``whole``'s: the surface form's or the displacement
    space's bulk inside the Newton matrix)."""
    n = max(whole.width, whole.height)

    def keys(matrix):  # row * n + column of every stored entry, in storage order
        _, cols, rows = matrix.CSR()
        rows = np.asarray(rows, dtype=np.int64)
        return np.repeat(np.arange(len(rows) - 1, dtype=np.int64), np.diff(rows)) * n + np.asarray(cols, dtype=np.int64)
    keys_w, keys_p = keys(whole), keys(part)
    if np.any(np.diff(keys_w) <= 0):  # pragma: no cover - NGSolve's rows are sorted
        raise MechanicsError("the Newton matrix's column indices are not sorted")
    positions = np.searchsorted(keys_w, keys_p)
    outside = keys_w[np.minimum(positions, len(keys_w) - 1)] != keys_p  # (a key past the end misses too)
    if outside.any():
        raise MechanicsError(f"a matrix of {len(keys_p)} entries has {int(outside.sum())} outside "
                             f"the Newton matrix's pattern")
    return positions


def _same_pattern(a, b) -> bool:
    """Whether two sparse matrices have the same rows and column indices (their values add)."""
    (_, cols_a, rows_a), (_, cols_b, rows_b) = a.CSR(), b.CSR()
    return np.array_equal(np.asarray(rows_a), np.asarray(rows_b)) and np.array_equal(np.asarray(cols_a),
                                                                                     np.asarray(cols_b))


# ---------------------------------------------------------------------------------------------
# measurements of a state


def enclosed_volume(problem) -> float:
    """Volume enclosed by the deformed inner surface (and the flat polar caps), by the quadrature
    of the constraint."""
    return problem.volume_form.Energy(problem.w.vec)


# the outer surface's penetration is sampled on this lattice of each triangle (i/n, j/n: its vertices,
# points on its edges and inside it): the penalty acts at the surface's quadrature points, and the
# surface goes furthest beyond the membrane between them, at the vertices for the order-2p rule
# (measured: 8.5 nm at the vertices against 5.2 nm at the 6 points of the order-4 rule on the
# hard-yolk VFI bean; 0.79 µm against 0.046 µm on the GBE's path at that rule; n = 4 and 8 give the same
# maxima on the default scenes to 1e-13, n = 32 no more on the hard-yolk bean). n = 8: as fine as
# the points of a finer contact rule (mechanics.contact_quadrature_bonus = 8), docs/theory.md §7.8
PENETRATION_LATTICE = 8


def contact_rule(order: int, bonus: int = 0):
    """The integration rule of the contact term on a triangle of the outer surface: NGSolve's of
    order 2p + bonus (mechanics.contact_quadrature_bonus), or CONTACT_RULE's vertex rule."""
    from ngsolve import TRIG, IntegrationRule
    if CONTACT_RULE == "gauss":
        return IntegrationRule(TRIG, 2 * order + bonus)
    if CONTACT_RULE != "vertices":  # pragma: no cover - a module switch
        raise ValueError(f"CONTACT_RULE = {CONTACT_RULE!r}: 'gauss' or 'vertices'")
    # exact to degree 3 on the reference triangle (area 1/2): vertices 1/40, edge midpoints 1/15,
    # centroid 9/40
    points = [(0, 0), (1, 0), (0, 1), (0.5, 0), (0.5, 0.5), (0, 0.5), (1 / 3, 1 / 3)]
    return IntegrationRule(points, [1 / 40] * 3 + [1 / 15] * 3 + [9 / 40])


def _lattice_rule(n: int):
    """The points (i/n, j/n), i + j <= n, of the reference triangle, as a rule (weights unused)."""
    from ngsolve import IntegrationRule
    points = [(i / n, j / n) for i in range(n + 1) for j in range(n + 1 - i)]
    return IntegrationRule(points, [0.0] * len(points))


def contact_measures(problem) -> dict:
    """Max penetration beyond the membrane (µm): on a lattice of each triangle of the outer surface,
    its vertices included (PENETRATION_LATTICE), and at the contact term's quadrature points
    (``max_penetration_quadrature_um``), with the number of triangles some lattice point of which
    is beyond the tolerance and where the furthest lattice point is now (``furthest_point_um``,
    x + u); contact area (reference µm^2 where g > -tolerance) and its fraction;
    the gap where the membrane pushes, weighted by its pressure (``contact_mean_gap_um``; < 0:
    inside the membrane, about a ramp's width with a wide ``mechanics.contact_ramp``)."""
    from ngsolve import BND, CF, IfPos, Integrate, ds
    from .potentials import rx
    gap = membrane_gap(problem.geometry, problem.X, problem.displacement).Compile()
    outer = problem.mesh.Boundaries(rx("outer"))
    mask = np.array(outer.Mask(), dtype=bool)
    on_outer = mask[[el.index for el in problem.mesh.Elements(BND)]]
    tol = problem.contact_tolerance

    def gaps(rule):  # the gap at the rule's points of each outer triangle, and where they are
        points = problem.mesh.MapToAllElements(rule, BND)
        return np.asarray(gap(points)).reshape(-1, len(rule))[on_outer], points

    def furthest(values):  # the largest gap per outer triangle
        return values.max(axis=1) if values.size else np.zeros(1)

    # on the lattice (the surface's furthest points) and at the contact term's own quadrature points
    # (contact_rule: what the penalty holds)
    rule = _lattice_rule(PENETRATION_LATTICE)
    on_lattice, points = gaps(rule)
    lattice = furthest(on_lattice)
    quadrature = furthest(gaps(contact_rule(problem.spec.order, problem.spec.contact_quadrature_bonus))[0])
    where = [0.0, 0.0, 0.0]
    if on_lattice.size:
        triangle, point = np.unravel_index(int(on_lattice.argmax()), on_lattice.shape)
        now = np.asarray((problem.X + problem.displacement)(points)).reshape(-1, len(rule), 3)[on_outer]
        where = [float(c) for c in now[triangle, point]]
    touching = Integrate(IfPos(gap + tol, 1.0, 0.0) * ds(definedon=outer), problem.mesh)
    total = Integrate(CF(1.0) * ds(definedon=outer), problem.mesh)
    pressure = contact_pressure(gap, problem.penalty, contact_ramp(problem.spec, problem.geometry))
    force = Integrate(pressure * ds(definedon=outer), problem.mesh)
    mean_gap = Integrate(pressure * gap * ds(definedon=outer), problem.mesh) / force if force > 0 else 0.0
    return {"max_penetration_um": max(float(lattice.max()), 0.0),
            "max_penetration_quadrature_um": max(float(quadrature.max()), 0.0),
            "triangles_beyond_tolerance": int((lattice > tol).sum()), "furthest_point_um": where,
            "contact_area_um2": touching,
            "contact_fraction": touching / total, "contact_mean_gap_um": mean_gap}


def min_det(problem, cf=None) -> float:
    """min det F at the quadrature points (order 2 spec.order) of every element."""
    from ngsolve import Det, Grad, Id
    from .sampling import evaluate_mapped, map_points
    from .basis import quadrature_points
    if cf is None:
        cf = Det(Id(3) + Grad(problem.displacement))
    mapped = map_points(problem.mesh, quadrature_points(2 * problem.spec.order - 1))
    return float(np.min(evaluate_mapped(cf, mapped)))


def mean_displacement(problem) -> float:
    """|int u dV| / |Omega| in µm: the rigid translation of the state (zero where multipliers pin
    it; with contact, the membrane holds it to the penetration)."""
    from ngsolve import Integrate, dx
    u = problem.displacement
    mean = np.array([Integrate(u[i] * dx, problem.mesh) for i in range(3)]) / problem.reference_volume
    return float(np.linalg.norm(mean))


def elastic_energy(problem) -> float:
    from ngsolve import Det, Grad, Id, Integrate, Inv, dx
    spec = problem.spec
    lam, mu = spec.lame
    Fa = problem.active.Fa
    Fm = (Id(3) + Grad(problem.displacement)) * Inv(Fa)
    # compiled: 0.08 s instead of 0.30 s on the VFI bean at P2, the same value to the last bit (measured)
    density = passive_stiffness(spec, problem.active) * Det(Fa) * energy_density(Fm, spec.material, lam, mu)
    return Integrate(density.Compile() * dx, problem.mesh)


# ---------------------------------------------------------------------------------------------
# Newton and the load path


@dataclass
class NewtonResult:
    """How one Newton solve ended: iterations, residual norms, |du . r| per iteration, why it stopped."""

    converged: bool
    iterations: int
    residuals: list
    energy_norms: list
    reason: str = ""


class BorderedSolver:
    """The Newton matrix [[K, B], [B^T, D]] solved with K (displacement and pressure dofs) factorized
    by a symmetric sparse Cholesky (LDL^T: K may be indefinite, as in the mixed form) and the k x k
    Schur complement S = B^T K^-1 B - D of the global multipliers (k = 1 or 2): the multipliers' dense
    rows stay out of the factorization (UMFPACK's factorization of the whole matrix cost 2.4x the
    Cholesky of K, measured on the VFI bean: benchmarks/newton.py). ``ok`` is False where K's
    factorization broke down (non-finite, or a singular S); :class:`SaddleSolver` then solves the
    whole matrix by UMFPACK, as it does where the answer fails its residual check (a singular K)."""

    def __init__(self, mat, free, multiplier_dofs, factor=None):
        from ngsolve import BitArray
        self.multipliers = [d for d in multiplier_dofs if free[d]]
        if factor is None:
            inner = BitArray(free)
            for d in self.multipliers:
                inner[d] = False
            self.K_inv = mat.Inverse(inner, inverse="sparsecholesky")
        else:
            # the same matrix, re-assembled: keep the fill-reducing ordering and its symbolic
            # factorization, factorize the numbers again (0.09 s instead of 0.14 on the VFI bean)
            factor.Update()
            self.K_inv = factor
        self.columns, self.Z = [], []
        unit = mat.CreateColVector()
        for d in self.multipliers:
            unit[:] = 0.0
            unit[d] = 1.0
            col = mat.CreateColVector()
            col.data = mat * unit  # column d: B's column on the K dofs, D's entries on the multipliers
            z = mat.CreateColVector()
            z.data = self.K_inv * col
            self.columns.append(col)
            self.Z.append(z)
        from ngsolve import InnerProduct
        k = len(self.multipliers)
        # S_ij = B_i^T K^-1 B_j - D_ij (z_j vanishes off the K dofs, so the inner product is B_i . z_j)
        self.S = np.array([[InnerProduct(self.columns[i], self.Z[j]) - self.columns[i][self.multipliers[j]]
                            for j in range(k)] for i in range(k)])
        self.ok = (all(math.isfinite(z.Norm()) for z in self.Z) and bool(np.isfinite(self.S).all())
                   and (k == 0 or abs(np.linalg.det(self.S)) > 0))

    def solve(self, r, out) -> None:
        """out = A^-1 r on the free dofs."""
        out.data = self.K_inv * r
        k = len(self.multipliers)
        if not k:
            return
        from ngsolve import InnerProduct
        # rhs_i = B_i^T x0 - s_i, x0 = K^-1 r_K (the column's multiplier entries meet zeros of x0)
        rhs = np.array([InnerProduct(self.columns[i], out) - r[self.multipliers[i]] for i in range(k)])
        y = np.linalg.solve(self.S, rhs)
        for i in range(k):
            out.data -= float(y[i]) * self.Z[i]
        for i in range(k):
            out[self.multipliers[i]] = float(y[i])


# a bordered solve is accepted when its residual |A x - r| / |r| is below this; a singular K (the
# rigid modes held by multipliers only, i.e. no contact) gives ~1e-2 or worse, a regular one ~1e-12
BORDERED_RESIDUAL = 1e-8


class SaddleSolver:
    """A^-1 on the free dofs of the Newton matrix A: the bordered solve where K factorizes and its
    answer checks out (one residual per solve), UMFPACK on the whole matrix otherwise (factorized
    once, on the first failure). ``fallbacks`` counts the solves UMFPACK took over."""

    def __init__(self, mat, free, multiplier_dofs, method: str = "bordered", factor=None):
        self.mat, self.free = mat, free
        self.bordered = BorderedSolver(mat, free, multiplier_dofs, factor) if method == "bordered" else None
        self.whole = None
        self.fallbacks = 0
        self._check = mat.CreateColVector()

    @property
    def factor(self):
        """K's factorization, for the next matrix of the same pattern (``factor=``); None if unused."""
        return self.bordered.K_inv if self.bordered is not None and self.whole is None else None

    def _umfpack(self):
        if self.whole is None:
            self.whole = self.mat.Inverse(self.free, inverse="umfpack")
        return self.whole

    def solve(self, r, out) -> None:
        from ngsolve import Projector
        if self.bordered is not None and self.bordered.ok and self.whole is None:
            self.bordered.solve(r, out)
            self._check.data = self.mat * out - r
            self._check.data = Projector(self.free, True) * self._check
            if math.isfinite(out.Norm()) and self._check.Norm() <= BORDERED_RESIDUAL * r.Norm():
                return
            self.fallbacks += 1
        out.data = self._umfpack() * r


def _multiplier_dofs(problem) -> list[int]:
    """The dofs of the NumberSpace components (volume, rotations) in the compound space."""
    out = []
    for name, index in problem.components.items():
        if name == "pressure":
            continue
        out.extend(range(problem.fes.Range(index).start, problem.fes.Range(index).stop))
    return out


def newton(problem, maxit: int, tol: float) -> NewtonResult:
    """Newton on the stationarity of the Lagrangian. Stops when |du . r| < tol (an energy),
    fails on a non-finite residual or after ``maxit`` iterations. The residual computed to accept
    a damped step is the next iteration's (one residual per iteration, not two). With
    ``problem.tangent_reuse`` = c > 0 the last tangent and its factorization are kept while the
    previous step was taken whole and cut |r| by at least c (a chord step costs a residual and a
    back-substitution instead of an assembly and a factorization); a damped step, or a slower
    contraction, brings a new tangent."""
    from ngsolve import InnerProduct, Projector, TaskManager
    w = problem.w
    free = problem.fes.FreeDofs()
    proj = Projector(free, True)
    multipliers = _multiplier_dofs(problem)
    r = w.vec.CreateVector()
    du = w.vec.CreateVector()
    trial = w.vec.CreateVector()
    residuals, energies = [], []
    r_current = False  # r holds the residual at w already
    timings = problem.timings.setdefault("newton", {"residual": 0.0, "linearize": 0.0, "factorize": 0.0,
                                                     "solve": 0.0, "iterations": 0, "fallbacks": 0})
    # once the bordered solve has failed its check (a K singular by construction: rigid modes held
    # by multipliers only), the rest of this solve goes to UMFPACK without factorizing K first
    method = LINEAR_SOLVER
    factor = problem.factorization.get("K")
    timings.setdefault("tangents", 0)
    solver, contracted = None, False  # (contracted: the last step was whole and cut |r| by tangent_reuse)
    for it in range(1, maxit + 1):
        with TaskManager():
            t0 = time.perf_counter()
            if not r_current:
                problem.residual(r)
                r.data = proj * r
            rnorm = r.Norm()
            t1 = time.perf_counter()
            if not math.isfinite(rnorm):
                return NewtonResult(False, it, residuals, energies, "non-finite residual (an element inverted?)")
            t2 = t3 = t1
            if not contracted:  # (always at the first iteration, and without tangent_reuse)
                mat = problem.linearize()
                t2 = time.perf_counter()
                solver = SaddleSolver(mat, free, multipliers, method, factor)
                t3 = time.perf_counter()
                timings["tangents"] += 1
            fallbacks = solver.fallbacks  # (a kept solver counts on)
            solver.solve(r, du)
            factor = problem.factorization["K"] = solver.factor
            timings["fallbacks"] += solver.fallbacks - fallbacks
            if solver.fallbacks:
                method = "umfpack"
            t4 = time.perf_counter()
        timings["residual"] += t1 - t0
        timings["linearize"] += t2 - t1
        timings["factorize"] += t3 - t2
        timings["solve"] += t4 - t3
        timings["iterations"] += 1
        r_current = False
        en = abs(InnerProduct(du, r))
        residuals.append(rnorm)
        energies.append(en)
        if not math.isfinite(en):
            return NewtonResult(False, it, residuals, energies, "non-finite Newton update")
        w.vec.data -= du
        if en < tol:
            return NewtonResult(True, it, residuals, energies)
        # damping on the residual norm (a merit function valid at a saddle point, unlike the
        # energy): halve the update while |r| grows; near the solution the full step is taken
        contracted = False
        for halving in range(MAX_DAMPING):
            with TaskManager():
                problem.residual(trial)
                trial.data = proj * trial
            trial_norm = trial.Norm()
            if math.isfinite(trial_norm) and trial_norm < rnorm:
                r.data = trial  # the residual at the accepted w: the next iteration's
                r_current = True
                contracted = problem.tangent_reuse > 0 and halving == 0 and trial_norm <= problem.tangent_reuse * rnorm
                break
            du.data *= 0.5
            w.vec.data += du
    return NewtonResult(False, maxit, residuals, energies, f"no convergence in {maxit} iterations")


class _WithMechanics:
    """``scene`` (a Scene, or a stage's view of one) with another mechanics section."""

    def __init__(self, scene: Any, mechanics: "MechanicsSpec"):
        self._scene, self.mechanics = scene, mechanics

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._scene, name)


def quadrature_step(problem, scene: Any, extra_order: int = 2) -> "Problem":
    """The same Lagrangian with the bulk quadrature ``extra_order`` higher (docs/theory.md §7.7), at
    one Newton step from ``problem``'s converged state: the first-order change of that state when
    the quadrature is refined, an estimate of the quadrature's error (its outputs, minus those of
    ``problem``). The step is the full Newton step of the finer Lagrangian (no damping: a change
    estimate, not a solve)."""
    from ngsolve import Projector, TaskManager
    spec = dataclasses.replace(problem.spec, quadrature_bonus=problem.spec.quadrature_bonus + extra_order)
    finer = build_problem(problem.mesh, problem.active, _WithMechanics(scene, spec),
                          targets=problem.targets, contact=problem.has_contact, volume=problem.has_volume,
                          rigid=problem.rigid,
                          normal=problem.normal)
    finer.yolk_compliance.Set(problem.yolk_compliance.Get())
    finer.w.vec.data = problem.w.vec
    free = finer.fes.FreeDofs()
    r, du = finer.w.vec.CreateVector(), finer.w.vec.CreateVector()
    with TaskManager():
        finer.residual(r)
        r.data = Projector(free, True) * r
        SaddleSolver(finer.linearize(), free, _multiplier_dofs(finer)).solve(r, du)
    finer.w.vec.data -= du
    return finer


@dataclass
class LoadPath:
    """The per-step record (one dict per converged step, step 0 the undeformed state) and the
    converged states of a load path on ``problem``."""

    steps: list[dict]
    states: list[State]
    problem: Problem
    timings: dict = field(default_factory=dict)


def _progress(fraction: float, text: str, stream=sys.stderr) -> None:
    """The terminal's progress line (``progress=True``); a callable ``progress(fraction, text)``
    takes its place (a notebook's progress bar)."""
    bar = int(round(30 * fraction))
    stream.write(f"[{'#' * bar}{'.' * (30 - bar)}] {100 * fraction:5.1f}% {text}\n")
    stream.flush()


def measure(problem) -> dict:
    """The per-step quantities: energy, yolk pressure, volume error, contact, min det F."""
    out = {"elastic_energy": elastic_energy(problem), "min_det_F": min_det(problem),
           "mean_displacement_um": mean_displacement(problem)}
    if problem.has_volume:
        V = enclosed_volume(problem)
        out["volume_rel_error"] = abs(V - problem.V0) / problem.V0
        out["yolk_pressure_Pa"] = -problem.multiplier("volume")
    if problem.has_contact:
        out.update(contact_measures(problem))
    return out


def solve_load_path(problem, steps: int | None = None, progress: bool = True, extra=None,
                    start: State | None = None, behind: State | None = None,
                    start_record: dict | None = None) -> LoadPath:
    """Ramp the amplitudes from 0 (or a warm start's origin) to the targets in ``steps`` equal
    increments (the scene's mechanics.steps by default); a failed increment (no Newton
    convergence, a non-finite residual, det F <= 0) is halved from the last converged state, down
    to mechanics.min_step.
    ``extra(problem) -> dict`` adds quantities to each step's record. ``start`` (a converged
    :class:`State` of this problem's path, e.g. ``load_state`` of a failed run's last_converged.npz)
    continues the path from its load instead of from 0; its amplitudes must be the path's at its
    load (``problem.amplitudes_at``). ``behind``: a converged state of the same path at a lower load
    than ``start`` (e.g. a warm start's neighbour), used only for the first step's predictor.
    ``start_record``: the record of ``start``'s state from its own path (its measures and
    ``extra``'s), reused for step 0 instead of measuring the same state again. Raises
    :class:`MechanicsError` (with the record and the last converged state) when the increment
    falls below min_step."""
    spec = problem.spec
    steps = steps or spec.steps
    tol = spec.newton_tol * spec.E * problem.reference_volume
    t_start = time.perf_counter()
    if start is None:
        problem.set_load(0.0)
        load = 0.0
    else:
        check_start(problem, start)
        problem.restore(start)
        load = start.load
    if behind is not None:
        _check_size(problem, behind, "the predictor's state behind the start")
        if not behind.load < load:
            raise MechanicsError(f"the predictor's state behind the start has load {behind.load!r}: "
                                 f"must be below the start's load {load!r}")
    history = []
    states = [problem.state(load)]
    if start_record is not None and start is None:
        raise ValueError("start_record without start: it is the record of the start's state")
    record0 = {"step": 0, "load": load, "amplitudes": problem.active.amplitudes(), "newton_iterations": 0,
               "residuals": [], "energy_norms": [], "cutbacks": 0, "wall_s": 0.0}
    # the state's quantities: measured, or the start's record on its own path without that path's step
    measured = measure(problem) if start_record is None else start_record
    record0.update({key: value for key, value in measured.items() if key not in record0})
    if start is not None:
        record0["resumed"] = True
    if extra and start_record is None:
        record0.update(extra(problem))
    history.append(record0)
    increment, cutbacks = 1.0 / steps, 0
    try:
        _ramp(problem, spec, steps, tol, history, states, load, increment, cutbacks, progress, extra, behind)
    except (KeyboardInterrupt, BudgetError) as exc:
        # keep what converged: the record so far and the last converged state, put back in place
        problem.restore(states[-1])
        if isinstance(exc, BudgetError):
            exc.history, exc.last_converged = history, states[-1]
            raise
        raise Interrupted(str(exc) or "interrupted", history=history, last_converged=states[-1]) from None
    return LoadPath(steps=history, states=states, problem=problem,
                    timings={"load_path": time.perf_counter() - t_start})


def _check_size(problem, state: State, what: str) -> None:
    """A stored state has one value per dof of this problem."""
    if state.vector.shape != (problem.fes.ndof,):
        raise MechanicsError(f"{what} has {state.vector.shape[0]} values; this problem has "
                             f"{problem.fes.ndof} dofs (another mesh, order or set of constraints)")


def check_start(problem, start: State) -> None:
    """A state to continue from belongs to this problem's path: same size, amplitudes on the path at
    its load."""
    _check_size(problem, start, "the state to continue from")
    if not 0 <= start.load < 1:
        raise MechanicsError(f"the state to continue from has load {start.load!r}: must be in [0, 1)")
    along = problem.amplitudes_at(start.load)
    for name, value in start.amplitudes.items():
        expected = along.get(name, 0.0)
        if not math.isclose(value, expected, rel_tol=1e-9, abs_tol=1e-12):
            raise MechanicsError(f"the state to continue from has {name} = {value!r} at load {start.load:g}; "
                                 f"this path's targets give {expected!r} there (another set of amplitudes)")


def _ramp(problem, spec, steps, tol, history, states, load, increment, cutbacks, progress, extra,
          behind=None) -> None:
    """The increments of :func:`solve_load_path`, appending to ``history`` and ``states``."""
    report = progress if callable(progress) else (_progress if progress else None)
    while load < 1.0 - 1e-12:
        target = load + increment
        if target > 1.0 - 1e-9:  # the last step ends on the targets exactly (ten steps of 0.1 do not)
            target = 1.0
        t0 = time.perf_counter()
        # predictor: extrapolate the last two converged states (a secant along the path)
        prev = states[-2] if len(states) >= 2 else behind
        if prev is not None:
            last = states[-1]
            factor = (target - last.load) / (last.load - prev.load)
            problem.w.vec.FV().NumPy()[:] = last.vector + factor * (last.vector - prev.vector)
        problem.set_load(target)
        result = newton(problem, spec.newton_maxit, tol)
        reason = result.reason
        record = None
        if result.converged:
            record = measure(problem)
            if not record["min_det_F"] > 0:
                result.converged = False
                reason = f"an element inverted (min det F = {record['min_det_F']:.3g})"
        if not result.converged:
            problem.restore(states[-1])
            increment /= 2
            cutbacks += 1
            if report:
                report(load, f"step {len(history)} load {target:.4f}: {reason}; halving to {increment:.4g}")
            if increment < spec.min_step:
                error = MechanicsError(
                    f"load path stopped at step {len(history)} (load {target:.6g}, amplitudes "
                    f"{problem.amplitudes_at(target)}): {reason}; the increment "
                    f"fell below mechanics.min_step = {spec.min_step:g}; last converged load {load:.6g}",
                    history=history, step=len(history), load=target, last_converged=states[-1])
                error.newton = result
                raise error
            continue
        load = target
        states.append(problem.state(load))
        record = {"step": len(history), "load": load, "amplitudes": problem.active.amplitudes(),
                  "newton_iterations": result.iterations, "residuals": result.residuals,
                  "energy_norms": result.energy_norms, "cutbacks": cutbacks,
                  "wall_s": time.perf_counter() - t0, **record}
        if extra:
            record.update(extra(problem))
        history.append(record)
        cutbacks = 0
        if report:
            report(load, f"step {record['step']} load {load:.4f}: {result.iterations} Newton its, "
                            f"|r| {result.residuals[-1]:.2e}, min det F {record['min_det_F']:.4f}")
        increment = min(1.0 / steps, 2 * increment)  # recover after a cut-back
