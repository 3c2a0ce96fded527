"""Scenes: plain, validated, frozen data loaded from TOML (no NGSolve import here).

A scene file looks like::

    kind = "ellipsoid"
    order = 5
    needs = ["thickness_potential", "frames", "middle_surface"]
    [geometry]            # the paper's names: a (along z), b, c, h
    a = 250.0
    ...
    [mesh]                # curvature_safety, maxh, min_layers, refinements, curving, optimize_steps,
                          # smooth_refined
    [solver]              # method = "auto" | "direct" | "cg+bddc" | "cg+schwarz", tol, maxsteps
    [frames]              # kind = "robust" | "paper", degeneracy_tol
    [viz]                 # subdivision, png, compress_vtu
    [amplitudes]          # named scalars for later stages (sliders); never trigger a re-solve

Everything is checked here, before any meshing: an unknown key, a wrong type or a bad value raises
:class:`~workbench.errors.SceneError` / :class:`~workbench.errors.GeometryError` naming the key
and the value.
"""
from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .errors import GeometryError, SceneError
from .shells import FEATURES, SHELLS, Shell
from .stages import POTENTIALS, PUBLIC_STAGES, STAGES, closure

# ---------------------------------------------------------------------------------------------
# numerical settings


# what meshing does when a curved element folds (det J <= 0): generate a finer base mesh, or keep it
CURVING_POLICIES = ("regenerate", "local", "keep")
# Netgen's own number of mesh-optimization passes (MeshingParameters optsteps2d, optsteps3d), and a
# bound (more passes than a few change nothing: the optimizer stops improving)
NETGEN_OPTIMIZE_STEPS = 3
MAX_OPTIMIZE_STEPS = 10


@dataclass(frozen=True)
class MeshSpec:
    """Mesh-size controls.

    Netgen's ``maxh`` does not control the size through the thickness (maxh = h still gives about
    one element across); ``min_layers`` does: the mesh is refined uniformly until the median
    inner-surface vertex is ``min_layers`` mesh edges away from the outer surface.
    ``curvature_safety`` is Netgen's curvaturesafety (smaller = coarser along curved surfaces).
    ``refinements`` extra uniform refinements (each tetrahedron into 8) are applied on top (for
    h-studies). ``curving``: where a curved element folds (det J <= 0), ``regenerate`` the base
    mesh with a larger curvature safety (finer everywhere along curved faces), ``local``: with a third
    of the size at the folded elements only (the Table 1 ellipsoid at h = 12.5 µm, order 3: 4 908
    elements instead of 11 202, measured), or ``keep`` it (and report it). ``optimize_steps``:
    Netgen's smoothing and swapping passes after meshing, on the surface and in the volume
    (optsteps2d, optsteps3d; Netgen's default 3). One pass meshes the Table 1 shell in two thirds of
    the time at the same V3 error (docs/performance.md). ``smooth_refined``: passes of Netgen's volume
    optimization (face swaps and node moves; the surfaces' points stay) after each uniform
    refinement. Red refinement puts a new boundary point on the curved surface and the interior
    edge midpoints on straight lines, so the refined mesh's worst tetrahedra get flatter at every
    level; they raise the iterative solvers' condition number and can fold when curved. One pass
    pays from two refinements on (the Table 1 shell refined twice: Schwarz's condition number 5.2
    instead of 11.5, no folded element instead of 2, 0.65 s on 1.5e5 tetrahedra); after one
    refinement it costs what it saves. The default, 0, keeps the nested meshes (docs/performance.md)."""

    maxh: float = 1e10
    curvature_safety: float = 2.0
    min_layers: int = 2
    refinements: int = 0
    curving: str = "regenerate"
    max_elements: float = 3e6
    optimize_steps: int = NETGEN_OPTIMIZE_STEPS
    smooth_refined: int = 0

    def validate(self) -> None:
        if not self.maxh > 0:
            raise SceneError(f"mesh.maxh = {self.maxh!r}: must be a positive number")
        if not (self.curvature_safety > 0 and math.isfinite(self.curvature_safety)):
            raise SceneError(f"mesh.curvature_safety = {self.curvature_safety!r}: must be a positive number")
        if not 1 <= self.min_layers <= 16:
            raise SceneError(f"mesh.min_layers = {self.min_layers!r}: must be between 1 and 16")
        if not 0 <= self.refinements <= 6:
            raise SceneError(f"mesh.refinements = {self.refinements!r}: must be between 0 and 6")
        if not (self.max_elements >= 1 and math.isfinite(self.max_elements)):
            raise SceneError(f"mesh.max_elements = {self.max_elements!r}: must be a finite number >= 1")
        if self.curving not in CURVING_POLICIES:
            raise SceneError(f"mesh.curving = {self.curving!r}: must be one of {', '.join(CURVING_POLICIES)}")
        if not 0 <= self.optimize_steps <= MAX_OPTIMIZE_STEPS:
            raise SceneError(f"mesh.optimize_steps = {self.optimize_steps!r}: must be between 0 and "
                             f"{MAX_OPTIMIZE_STEPS} (Netgen's default: {NETGEN_OPTIMIZE_STEPS})")
        if not 0 <= self.smooth_refined <= MAX_OPTIMIZE_STEPS:
            raise SceneError(f"mesh.smooth_refined = {self.smooth_refined!r}: must be between 0 (nested "
                             f"refinements) and {MAX_OPTIMIZE_STEPS}")


SOLVER_METHODS = ("auto", "direct", "cg+bddc", "cg+schwarz")
WIREBASKETS = ("auto", "vertices", "edges")
BDDC_COARSE = ("default", "h1amg")


@dataclass(frozen=True)
class SolverSpec:
    """Linear solver. ``auto`` picks ``direct`` (sparse Cholesky on the condensed system) up to
    ``auto_threshold`` dofs; above it CG with the two-level Schwarz preconditioner at orders 2-3 and
    CG + BDDC from order 4 (``cg+schwarz`` below). Measured crossover (benchmarks/solver_choice.py,
    2 cores, assembly + solve, direct against CG): the factorization's fill grows with the layers
    through the thickness, so one layer ties at 7e4 dofs (Table 1 shell, order 4: 0.88 s against
    0.84 s) and at 1.3e5 (2.09 s against 1.96 s); two layers lose from 7e4 (1.24 s against 0.80 s),
    2.2e5 dofs take 7.1 s against 3.4 s, the thick sphere's 1.5e5 dofs on four layers 12.9 s against
    2.7 s. Below 5e4 dofs direct wins, or loses by at most 0.13 s.

    ``wirebasket``: BDDC's coarse space, the ``vertices`` only or the ``edges`` too; ``auto`` takes
    vertices at order <= 3 or where the edge wirebasket would pass 1e6 dofs, edges otherwise
    (measured, benchmarks/scaling.py: at order 3 and 1.6e6 dofs 20 s against 52 s and half the memory;
    at order 5, 9.5e5 dofs, edges 15 s against 19 s). ``coarse``: how that coarse problem is
    solved, NGSolve's ``default`` (a sparse factorization) or ``h1amg``. (NGSolve's
    coarsetype="direct" is another, slow, path: 23 s against 0.85 s at 1e5 dofs, measured.)

    ``cg+schwarz``: CG with a two-level additive Schwarz preconditioner (vertex-patch blocks and an
    H1-AMG coarse correction on the P1 dofs, :func:`workbench.potentials.schwarz_preconditioner`):
    the same answer, fewer iterations, and at orders 2-3 faster than BDDC on large meshes (94 s
    against 157 s at 5.6e6 dofs; benchmarks/scaling.py). At orders 4 and 5 its vertex-patch blocks
    make it slower (docs/performance.md), so ``auto`` does not take it there. It needs Dirichlet faces; a potential without any is
    solved by BDDC. It does not run distributed."""

    method: str = "auto"
    tol: float = 1e-12
    maxsteps: int = 2000
    auto_threshold: int = 50_000
    wirebasket: str = "auto"
    coarse: str = "default"

    def validate(self) -> None:
        if self.method not in SOLVER_METHODS:
            raise SceneError(f"solver.method = {self.method!r}: must be one of {', '.join(SOLVER_METHODS)}")
        if not 0 < self.tol < 1:
            raise SceneError(f"solver.tol = {self.tol!r}: must be in (0, 1)")
        if self.maxsteps < 1:
            raise SceneError(f"solver.maxsteps = {self.maxsteps!r}: must be >= 1")
        if self.auto_threshold < 0:
            raise SceneError(f"solver.auto_threshold = {self.auto_threshold!r}: must be >= 0")
        if self.wirebasket not in WIREBASKETS:
            raise SceneError(f"solver.wirebasket = {self.wirebasket!r}: must be one of {', '.join(WIREBASKETS)}")
        if self.coarse not in BDDC_COARSE:
            raise SceneError(f"solver.coarse = {self.coarse!r}: must be one of {', '.join(BDDC_COARSE)}")


FRAME_KINDS = ("robust", "paper")


@dataclass(frozen=True)
class FrameSpec:
    """Tangent frame (docs/theory.md §4). ``paper``: V1 = i_z^grad V3/|.|, V2 = i_y^grad V3/|.| (Eqs. 21-22);
    ``robust``: V1 = i_z^n0 normalized (reference vector i_x where |i_z^n0| < degeneracy_tol),
    V2 = n0^V1. ``degeneracy_tol`` bounds |i_z^n0| and |i_y^n0| in the degeneracy report."""

    kind: str = "robust"
    degeneracy_tol: float = 0.05

    def validate(self) -> None:
        if self.kind not in FRAME_KINDS:
            raise SceneError(f"frames.kind = {self.kind!r}: must be one of {', '.join(FRAME_KINDS)}")
        if not 0 < self.degeneracy_tol < 1:
            raise SceneError(f"frames.degeneracy_tol = {self.degeneracy_tol!r}: must be in (0, 1)")


@dataclass(frozen=True)
class VizSpec:
    """Output: ``subdivision`` refines each curved element for drawing and for the middle surface
    (0 = vertices only); ``png``: ``workbench run`` draws a picture as well as the VTU files (it
    imports VTK's renderer and takes about 1.5 s, more than the default scene's solve);
    ``compress_vtu``: zlib-compressed VTU (about half the size, ~0.3 s more on the default scene)."""

    subdivision: int = 2
    png: bool = False
    compress_vtu: bool = False

    def validate(self) -> None:
        if not 0 <= self.subdivision <= 6:
            raise SceneError(f"viz.subdivision = {self.subdivision!r}: must be between 0 and 6")


# the refinement strategies of a convergence study, and the kinds of study (a strategy, all of them,
# or the paper's Appendix)
STUDY_STRATEGIES = ("h", "p", "adaptive", "hp")
STUDY_KINDS = ("appendix",) + STUDY_STRATEGIES + ("all",)
# a posteriori estimators (workbench.estimators)
STUDY_ESTIMATORS = ("equilibrated", "equilibrated_fast", "zz")
# potentials a convergence study can drive (study.potential)
STUDY_POTENTIALS = tuple(name for name, p in POTENTIALS.items() if p.study)
# quantities a scene can ask the study to record at every step (study.quantities)
STUDY_QUANTITIES = ("midsurface_drift",)


@dataclass(frozen=True)
class StudySpec:
    """What ``workbench study`` runs. ``appendix``: the annulus study of the paper's Appendix, the
    one-parameter Galerkin value a_h of u_h = a_h ln(r_h) + b_h with boundary fluxes sigma_inner,
    sigma_outer, for each mesh level and order. ``h`` (uniform refinement over ``levels`` at the
    scene's order), ``p`` (``orders`` on the scene's mesh), ``adaptive`` (``estimator`` + Dörfler
    marking from the scene's mesh), ``hp`` (the same loop raising the order where the solution is
    smooth) or ``all``: error against ndof and wall time of the potential ``potential`` (thickness
    V3, theta V_theta, z V_z), plus the ``quantities`` named here at every step."""

    kind: str = "appendix"
    potential: str = "thickness"
    quantities: tuple = ()
    orders: tuple = (2, 3, 4)
    levels: tuple = (0, 1)
    sigma_inner: float = 1.0
    sigma_outer: float = -0.9
    bulk: float = 0.5            # Dörfler parameter of the adaptive h loop
    # ... of the hp loop: one more order cuts a smooth element's error by its decay ratio r_T, so
    # marking nearly all of the error costs few more dofs and saves steps (V_theta at openings
    # 0.965 a, measured: bulk 0.5 reached the H1 error 3.3e-2 in 6 steps, 36 186 dofs, 17.3 s; 0.9
    # reached 2.4e-2 in 3 steps, 41 807 dofs, 11.5 s)
    hp_bulk: float = 0.9
    max_ndof: int = 200_000      # adaptive stopping: dof budget
    max_steps: int = 8           # ... step budget
    time_budget: float = 120.0   # ... seconds
    tol: float = 0.0             # ... estimated H1 error
    smooth_threshold: float = 0.5  # hp: raise the order where the decay ratio r_T is below this
    max_order: int = 6           # hp: order cap
    estimator: str = "equilibrated"  # or "equilibrated_fast" (flux one order lower), "zz"

    def validate(self) -> None:
        if self.potential not in STUDY_POTENTIALS:
            raise SceneError(f"study.potential = {self.potential!r}: must be one of {', '.join(STUDY_POTENTIALS)}")
        for q in self.quantities:
            if q not in STUDY_QUANTITIES:
                raise SceneError(f"study.quantities contains {q!r}: known {', '.join(STUDY_QUANTITIES)}")
        if "midsurface_drift" in self.quantities and self.potential != "thickness":
            raise SceneError(f"study.quantities: midsurface_drift is a quantity of V3, not of "
                             f"study.potential = {self.potential!r}")
        if self.estimator not in STUDY_ESTIMATORS:
            raise SceneError(f"study.estimator = {self.estimator!r}: must be one of {', '.join(STUDY_ESTIMATORS)}")
        if not 0 < self.smooth_threshold < 1:
            raise SceneError(f"study.smooth_threshold = {self.smooth_threshold!r}: must be in (0, 1)")
        if isinstance(self.max_order, bool) or not isinstance(self.max_order, int) or not 2 <= self.max_order <= 8:
            raise SceneError(f"study.max_order = {self.max_order!r}: must be an integer 2..8")
        for name in ("bulk", "hp_bulk"):
            if not 0 < getattr(self, name) <= 1:
                raise SceneError(f"study.{name} = {getattr(self, name)!r}: the Dörfler parameter must be in (0, 1]")
        if self.kind not in STUDY_KINDS:
            raise SceneError(f"study.kind = {self.kind!r}: must be one of {', '.join(STUDY_KINDS)}")
        for o in self.orders:
            if isinstance(o, bool) or not isinstance(o, int) or not 1 <= o <= 8:
                raise SceneError(f"study.orders contains {o!r}: orders are integers 1..8")
        for lev in self.levels:
            if isinstance(lev, bool) or not isinstance(lev, int) or not 0 <= lev <= 5:
                raise SceneError(f"study.levels contains {lev!r}: levels are integers 0..5")
        for name in ("orders", "levels", "quantities"):
            if name != "quantities" and not getattr(self, name):
                raise SceneError(f"study.{name} = []: needs at least one entry")
        if isinstance(self.max_ndof, bool) or not self.max_ndof >= 1:
            raise SceneError(f"study.max_ndof = {self.max_ndof!r}: the dof budget must be >= 1")
        if isinstance(self.max_steps, bool) or not 1 <= self.max_steps <= 100:
            raise SceneError(f"study.max_steps = {self.max_steps!r}: must be 1..100")
        if not (self.time_budget > 0 and math.isfinite(self.time_budget)):
            raise SceneError(f"study.time_budget = {self.time_budget!r}: must be a positive number of seconds")
        if not (self.tol >= 0 and math.isfinite(self.tol)):
            raise SceneError(f"study.tol = {self.tol!r}: must be a finite number >= 0 (0: no tolerance)")
        for name in ("sigma_inner", "sigma_outer"):
            if not math.isfinite(getattr(self, name)):
                raise SceneError(f"study.{name} = {getattr(self, name)!r}: must be finite")


ACTIVE_KINDS = ("vfi", "gbe")
ACTIVE_FORMS = ("reduced", "full")
# Table 1: angular width (deg, in V_theta about the ventral midline) and AP length (µm) of the
# active regions
ACTIVE_REGIONS = {"vfi": (50.0, 350.0), "gbe": (90.0, 200.0)}


@dataclass(frozen=True)
class ActiveSpec:
    """The active strain Fa (docs/theory.md §7). ``kind`` vfi | gbe; ``form`` reduced (Sect. 5.2:
    Fa_VFI = I + alpha_ac V3 V1(x)V1, Fa_GBE = I + alpha_theta V1(x)V1 + alpha_z V2(x)V2, times the
    indicator) or full (Eqs. 41-44 through the electric coordinates, needs a slit shell with open
    poles). The region is centred on the ventral midline (theta = 180 deg from the slit side x > 0)
    at z = ``center_z``; ``width_deg`` and ``length`` default (0) to Table 1; its edges are smoothed
    over ``edge_deg`` and ``edge_length``. The cell function m of the full VFI form has period
    ``cell_width_deg`` and ``cell_contrast`` in [0, 1) (0: a uniform wedge). Amplitudes (the load
    path's end values) are read from [amplitudes]: alpha_ac (VFI; 1/µm reduced, rad full) and the
    optional apico-basal elongation alpha_ab (VFI, dimensionless), alpha_theta and alpha_z (GBE)."""

    kind: str = "vfi"
    form: str = "reduced"
    width_deg: float = 0.0
    length: float = 0.0
    center_z: float = 0.0
    edge_deg: float = 6.0
    edge_length: float = 20.0
    cell_width_deg: float = 10.0
    cell_contrast: float = 0.5

    @property
    def region(self) -> tuple[float, float]:
        """(angular width in degrees, AP length in µm) with the Table 1 defaults filled in."""
        width, length = ACTIVE_REGIONS[self.kind]
        return (self.width_deg or width, self.length or length)

    def validate(self) -> None:
        if self.kind not in ACTIVE_KINDS:
            raise SceneError(f"active.kind = {self.kind!r}: must be one of {', '.join(ACTIVE_KINDS)}")
        if self.form not in ACTIVE_FORMS:
            raise SceneError(f"active.form = {self.form!r}: must be one of {', '.join(ACTIVE_FORMS)}")
        if not 0 <= self.width_deg < 360:
            raise SceneError(f"active.width_deg = {self.width_deg!r}: must be in [0, 360) (0: Table 1)")
        if not self.length >= 0:
            raise SceneError(f"active.length = {self.length!r}: must be >= 0 (0: Table 1)")
        for key in ("edge_deg", "edge_length", "cell_width_deg"):
            if not getattr(self, key) > 0:
                raise SceneError(f"active.{key} = {getattr(self, key)!r}: must be positive")
        if not 0 <= self.cell_contrast < 1:
            raise SceneError(f"active.cell_contrast = {self.cell_contrast!r}: must be in [0, 1)")


MATERIALS = ("svk", "neo_hookean")
FORMULATIONS = ("displacement", "mixed")
ROTATION_FIXES = ("auto", "none", "z")


def lame_parameters(E: float, nu: float) -> tuple[float, float]:
    """(lambda, mu) of an isotropic material from (E, nu)."""
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


SHELL_GEOMETRIES = ("electric", "exact")
SHELL_SUPPORTS = ("clamped", "simply_supported", "diaphragm", "symmetry", "free")
LOADS_PER = ("volume", "area")


@dataclass(frozen=True)
class ShellSpec:
    """Reissner-Mindlin shell mechanics (docs/theory.md §6, Eqs. 32-36) and its 3D solid reference.
    ``geometry``: the middle surface from the potentials (electric, Eqs. 20, 31) or the shell's exact
    parametrization. ``thickness`` 0: geometry.h. ``supports``: lateral face -> clamped,
    simply_supported, diaphragm, symmetry or free (the default). The load is a weight ``weight``
    along ``direction``, per unit ``load_per`` volume or area, plus ``point_loads`` (name -> (V1, V2,
    Fx, Fy, Fz): a force on the middle surface) and ``line_loads`` (lateral face -> (fx, fy, fz): a
    force per unit length along its edge of the middle surface). ``elements``: quadrilaterals along
    (V1, V2), of ``order``; ``solid_order`` for the 3D solid. ``points``: name -> (V1, V2) of the
    middle surface, reported as the displacement along the load direction."""

    geometry: str = "electric"
    E: float = 100.0
    nu: float = 0.45
    thickness: float = 0.0
    supports: tuple = ()
    load_per: str = "volume"
    weight: float = 1.0
    direction: tuple = (0.0, -1.0, 0.0)
    elements: tuple = (8, 8)
    order: int = 4
    solid_order: int = 3
    points: tuple = ()
    point_loads: tuple = ()
    line_loads: tuple = ()

    def validate(self) -> None:
        if self.geometry not in SHELL_GEOMETRIES:
            raise SceneError(f"shell.geometry = {self.geometry!r}: must be one of {', '.join(SHELL_GEOMETRIES)}")
        if not (self.E > 0 and math.isfinite(self.E)):
            raise SceneError(f"shell.E = {self.E!r}: Young's modulus must be a positive number")
        if not -1 < self.nu < 0.5:
            raise SceneError(f"shell.nu = {self.nu!r}: Poisson's ratio must be in (-1, 0.5)")
        if not (self.thickness >= 0 and math.isfinite(self.thickness)):
            raise SceneError(f"shell.thickness = {self.thickness!r}: must be >= 0 (0: geometry.h)")
        for item in self.supports:
            if not (isinstance(item, tuple) and len(item) == 2 and item[1] in SHELL_SUPPORTS):
                raise SceneError(f"shell.supports: {item!r}: each face takes one of {', '.join(SHELL_SUPPORTS)}")
        if self.load_per not in LOADS_PER:
            raise SceneError(f"shell.load_per = {self.load_per!r}: must be one of {', '.join(LOADS_PER)}")
        if not math.isfinite(self.weight):
            raise SceneError(f"shell.weight = {self.weight!r}: must be a finite number")
        d = self.direction
        if (len(d) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in d)
                or not any(d)):
            raise SceneError(f"shell.direction = {list(d)!r}: must be three finite numbers, not all zero")
        if (len(self.elements) != 2 or not all(isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 256
                                               for n in self.elements)):
            raise SceneError(f"shell.elements = {list(self.elements)!r}: must be two integers in 1..256")
        # NGSolve 6.2.2608's integration-rule space on quadrilaterals crashes (SIGSEGV, measured) at the
        # quadrature order 2 p + 2 = 16 that p = 7 needs
        if not 1 <= self.order <= 6:
            raise SceneError(f"shell.order = {self.order!r}: must be 1..6")
        if not 1 <= self.solid_order <= 6:
            raise SceneError(f"shell.solid_order = {self.solid_order!r}: must be 1..6")
        for name, xi in self.points:
            if len(xi) != 2 or not all(isinstance(v, (int, float)) and -1 <= v <= 1 for v in xi):
                raise SceneError(f"shell.points.{name} = {list(xi)!r}: must be (V1, V2) in [-1, 1]^2")
        for name, value in self.point_loads:
            if (len(value) != 5 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
                    or not all(-1 <= v <= 1 for v in value[:2])):
                raise SceneError(f"shell.point_loads.{name} = {list(value)!r}: must be (V1, V2, Fx, Fy, Fz), "
                                 "finite, with (V1, V2) in [-1, 1]^2")
        for face, value in self.line_loads:
            if len(value) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
                raise SceneError(f"shell.line_loads.{face} = {list(value)!r}: must be (fx, fy, fz), finite "
                                 "(a force per unit length)")

    @property
    def lame(self) -> tuple[float, float]:
        return lame_parameters(self.E, self.nu)

    @property
    def unit_direction(self):
        """``direction`` normalized, as a numpy array."""
        import numpy as np
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    def to_data(self) -> dict:
        out = dataclasses.asdict(self)
        out["supports"] = dict(self.supports)
        for key in ("points", "point_loads", "line_loads"):
            out[key] = {k: list(v) for k, v in getattr(self, key)}
        out["direction"], out["elements"] = list(self.direction), list(self.elements)
        return out


def _shell_data(data: Any) -> Any:
    """[shell]'s tables (supports, points) as sorted pairs: hashable, in a stable order."""
    if not isinstance(data, Mapping):
        return data
    data = dict(data)
    for key in ("supports", "points", "point_loads", "line_loads"):
        value = data.get(key)
        if isinstance(value, Mapping):
            data[key] = tuple(sorted((str(k), tuple(v) if isinstance(v, list) else v) for k, v in value.items()))
        elif isinstance(value, (list, tuple)):
            data[key] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
    return data


# the widest contact ramp a scene may ask for, in units of h: the tissue rests about a ramp's width
# inside the membrane (docs/theory.md §7.8), and a twentieth of the thickness is no longer contact
MAX_CONTACT_RAMP = 0.05
# the highest contact_quadrature_bonus: order 2p + 12 is 16 at P2 (81 points per triangle), well past
# the 8 at which the quadrature points see the surface's furthest points (docs/theory.md §7.8)
MAX_CONTACT_QUADRATURE_BONUS = 12


@dataclass(frozen=True)
class MechanicsSpec:
    """Nonlinear elasticity with F = Fm Fa (docs/theory.md §7, Eqs. 39-40). ``material`` svk (default,
    Table 1: E = 100 Pa, nu = 0.45) or neo_hookean; ``formulation`` displacement or mixed (u-p,
    Taylor-Hood: pressure one order lower, for nu -> 0.5). ``contact``: frictionless penalty
    contact of the outer surface with the vitelline membrane (the initial outer surface), ``penalty``
    in Pa/µm (0: 100 E/h), ``contact_tolerance`` the allowed penetration in µm (0: 5e-3 h),
    ``contact_ramp`` the half-width in µm over which the contact stiffness switches on (0: 1e-4 h;
    docs/theory.md §7.8: a wider ramp takes fewer Newton iterations and holds the tissue about that
    far inside the membrane), ``contact_quadrature_bonus`` the contact integral's order above 2p on
    the outer triangles (0: 2p, 6 points at P2; the surface bulges beyond the membrane between
    too few points, docs/theory.md §7.8).
    ``volume``: the volume enclosed by the inner surface is kept by a multiplier (the yolk
    pressure); ``yolk_bulk_modulus`` K > 0 (Pa) makes the yolk compressible instead, with the
    pressure -K dV/V0 (0: the hard constraint). ``fix_rotation``: z removes the rotation about the
    AP axis (auto: on shells of revolution and on mirror-symmetric ones, the bean).
    ``passive_stiffness``: the tissue outside the active region as a fraction of E (E(x) = E (chi +
    r (1 - chi)), chi the region's indicator; 1: uniform, the paper's). ``quadrature_bonus``: the
    bulk integrals' quadrature order above NGSolve's 2p - 2 on tetrahedra (NGSolve's
    ``bonus_intorder``; 0: its rule, 4 points per tetrahedron at P2, exact for linear elasticity on
    straight elements only; docs/theory.md §7.7). Load path:
    ``steps`` equal increments of the amplitudes, halved on failure down to ``min_step``; Newton
    stops when |du . r| < ``newton_tol`` E |Omega|; ``tangent_reuse`` c in (0, 1) keeps the tangent
    and its factorization while each whole step cuts the residual by c (a chord iteration: the
    default path at 0.5 in 0.69x the time, the same answer; docs/performance.md), 0 a new tangent
    at every iteration. ``resume_from``: a state file (a stopped run's
    ``last_converged.npz``; relative paths from the scene file) the path continues from instead of
    from 0, to the answer of an uninterrupted run (``workbench run SCENE --resume FILE``)."""

    material: str = "svk"
    E: float = 100.0
    nu: float = 0.45
    formulation: str = "displacement"
    order: int = 2
    contact: bool = True
    penalty: float = 0.0
    contact_tolerance: float = 0.0
    contact_ramp: float = 0.0
    contact_quadrature_bonus: int = 0
    volume: bool = True
    yolk_bulk_modulus: float = 0.0
    fix_rotation: str = "auto"
    passive_stiffness: float = 1.0
    quadrature_bonus: int = 0
    steps: int = 8
    min_step: float = 1.0 / 256
    newton_tol: float = 1e-16
    newton_maxit: int = 25
    tangent_reuse: float = 0.0
    frames: int = 4
    resume_from: str = ""

    @property
    def lame(self) -> tuple[float, float]:
        return lame_parameters(self.E, self.nu)

    def validate(self) -> None:
        if self.material not in MATERIALS:
            raise SceneError(f"mechanics.material = {self.material!r}: must be one of {', '.join(MATERIALS)}")
        if self.formulation not in FORMULATIONS:
            raise SceneError(f"mechanics.formulation = {self.formulation!r}: must be one of "
                             f"{', '.join(FORMULATIONS)}")
        if not self.E > 0 or not math.isfinite(self.E):
            raise SceneError(f"mechanics.E = {self.E!r}: Young's modulus must be a positive number (Pa)")
        if not -1 < self.nu < 0.5:
            raise SceneError(f"mechanics.nu = {self.nu!r}: Poisson's ratio must be in (-1, 0.5); "
                             "for nu -> 0.5 use formulation = 'mixed' with nu = 0.499...")
        if not 1 <= self.order <= 4:
            raise SceneError(f"mechanics.order = {self.order!r}: must be 1..4")
        if self.formulation == "mixed" and self.order < 2:
            raise SceneError("mechanics.order = 1 with formulation = 'mixed': Taylor-Hood needs order >= 2")
        if not (0 < self.passive_stiffness <= 1):
            raise SceneError(f"mechanics.passive_stiffness = {self.passive_stiffness!r}: the tissue outside the "
                             "active region as a fraction of E, must be in (0, 1] (1: uniform, the paper's)")
        if isinstance(self.quadrature_bonus, bool) or not isinstance(self.quadrature_bonus, int) or not 0 <= self.quadrature_bonus <= 8:
            raise SceneError(f"mechanics.quadrature_bonus = {self.quadrature_bonus!r}: the extra quadrature order of "
                             "the bulk integrals must be an integer 0..8 (0: NGSolve's 2p - 2)")
        bonus = self.contact_quadrature_bonus
        if isinstance(bonus, bool) or not isinstance(bonus, int) or not 0 <= bonus <= MAX_CONTACT_QUADRATURE_BONUS:
            raise SceneError(f"mechanics.contact_quadrature_bonus = {bonus!r}: the contact integral's order above "
                             f"2p must be an integer 0..{MAX_CONTACT_QUADRATURE_BONUS} (0: order 2p)")
        for name in ("penalty", "contact_tolerance", "contact_ramp", "yolk_bulk_modulus"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise SceneError(f"mechanics.{name} = {value!r}: must be a finite number >= 0 (0: the default)")
        if self.fix_rotation not in ROTATION_FIXES:
            raise SceneError(f"mechanics.fix_rotation = {self.fix_rotation!r}: must be one of "
                             f"{', '.join(ROTATION_FIXES)}")
        if not 1 <= self.steps <= 1000:
            raise SceneError(f"mechanics.steps = {self.steps!r}: must be 1..1000")
        if not 0 < self.min_step <= 1:
            raise SceneError(f"mechanics.min_step = {self.min_step!r}: must be in (0, 1]")
        if not 0 < self.newton_tol < 1e-3:
            raise SceneError(f"mechanics.newton_tol = {self.newton_tol!r}: must be in (0, 1e-3)")
        if not 2 <= self.newton_maxit <= 200:
            raise SceneError(f"mechanics.newton_maxit = {self.newton_maxit!r}: must be 2..200")
        if not 0 <= self.tangent_reuse < 1:  # (1 or more would keep a tangent that does not converge)
            raise SceneError(f"mechanics.tangent_reuse = {self.tangent_reuse!r}: the residual's reduction that keeps "
                             "the tangent must be in [0, 1) (0: a new tangent at every Newton iteration)")
        if not 0 <= self.frames <= 100:
            raise SceneError(f"mechanics.frames = {self.frames!r}: must be 0..100")
        if self.resume_from:
            _check_state_file(self.resume_from)

    def cache_token(self):
        """What a stage that reads the mechanics depends on: these values and, with ``resume_from``,
        that file's version (a state saved again under the same name is another start)."""
        if not self.resume_from:
            return self
        try:
            stat = os.stat(self.resume_from)
        except OSError:  # gone since the scene was checked: the stage says so when it reads it
            return (self, None, None)
        return (self, stat.st_mtime_ns, stat.st_size)


def _check_state_file(path: str) -> None:
    """mechanics.resume_from names a readable state (before any meshing; whether it belongs to this
    scene's path is checked when the load path starts: its size needs the mesh)."""
    import numpy as np

    where = f"mechanics.resume_from = {path!r}"
    if not os.path.isfile(path):
        raise SceneError(f"{where}: no such file (a stopped run leaves last_converged.npz in its output folder)")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("vector", "load", "amplitudes") if k not in data.files]
            load = float(data["load"]) if "load" in data.files else None
    except Exception as exc:  # numpy raises ValueError, OSError, zipfile errors on a damaged file
        raise SceneError(f"{where}: not a saved state ({type(exc).__name__}: {exc})") from None
    if missing:
        raise SceneError(f"{where}: not a saved state (no {', '.join(missing)} in it)")
    if not 0 <= load < 1:
        raise SceneError(f"{where}: its load is {load!r}; a state to continue from has a load in [0, 1)")


# amplitude names of each active-strain kind (the load path's end values, in [amplitudes])
ACTIVE_AMPLITUDES = {"vfi": ("alpha_ac", "alpha_ab"), "gbe": ("alpha_theta", "alpha_z")}
# amplitudes of the elementary deformations (Eqs. 24-25)
DEFORMATION_AMPLITUDES = {"elongation": "alpha_el", "bending": "alpha_ben"}


@dataclass(frozen=True)
class Scene:
    """A whole scene: what to build (geometry), how (order, mesh, solver) and what to compute
    (``needs``, closed under the stage dependencies of :mod:`workbench.stages`)."""

    geometry: Shell
    order: int = 3
    needs: tuple[str, ...] = ("thickness_potential",)
    name: str = "scene"
    mesh: MeshSpec = field(default_factory=MeshSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)
    frames: FrameSpec = field(default_factory=FrameSpec)
    viz: VizSpec = field(default_factory=VizSpec)
    amplitudes: tuple[tuple[str, float], ...] = ()
    study: StudySpec = field(default_factory=StudySpec)
    active: ActiveSpec = field(default_factory=ActiveSpec)
    mechanics: MechanicsSpec = field(default_factory=MechanicsSpec)
    shell: ShellSpec = field(default_factory=ShellSpec)

    @property
    def kind(self) -> str:
        return self.geometry.kind

    def amplitude(self, name: str, default: float = 0.0) -> float:
        return dict(self.amplitudes).get(name, default)

    def active_targets(self) -> dict:
        """The end values of the active strain's amplitudes (0 where [amplitudes] omits one)."""
        return {name: self.amplitude(name) for name in ACTIVE_AMPLITUDES.get(self.active.kind, ())}

    def replace(self, **changes) -> "Scene":
        """A new validated scene with top-level fields replaced (``geometry=...``, ``order=...``)."""
        new = dataclasses.replace(self, **changes)
        new.validate()
        return new

    def stages(self) -> tuple[str, ...]:
        """Every stage a run of this scene computes (``needs`` and what they need), in order."""
        return closure(self.needs, self)

    def validate(self) -> None:
        if isinstance(self.order, bool) or not isinstance(self.order, int) or not 1 <= self.order <= 8:
            raise SceneError(f"order = {self.order!r}: must be an integer between 1 and 8")
        for stage in self.needs:
            if stage not in STAGES:
                raise SceneError(f"needs: unknown stage {stage!r}; known: {', '.join(PUBLIC_STAGES)}")
        for name, value in self.amplitudes:
            if not math.isfinite(value):
                raise SceneError(f"amplitudes.{name} = {value!r}: must be finite")
        self.geometry.validate()
        for part in (self.mesh, self.solver, self.frames, self.viz, self.study, self.active, self.mechanics,
                     self.shell):
            part.validate()
        g = self.geometry
        if "active_strain" in self.needs and self.active.form == "full" and "basis" not in g.features:
            raise SceneError(f"active.form = 'full' needs the electric coordinates (V_theta, V_z): "
                             f"a slit shell with open poles (geometry.slit = true, pole_cut < 1); {g} has none")
        for stage in self.stages():
            required = STAGES[stage].requires
            if required is not None and required not in g.features:
                raise SceneError(f"needs: {stage!r} requires {FEATURES[required]}; "
                                 f"{self.kind} geometry {g} has none")
        study_stage = STAGES[POTENTIALS[self.study.potential].stage]
        if study_stage.requires is not None and study_stage.requires not in g.features:
            raise SceneError(f"study.potential = {self.study.potential!r} requires {FEATURES[study_stage.requires]}; "
                             f"{self.kind} geometry {g} has none")
        if "active_strain" in self.needs:
            _check_active_amplitudes(self)
        if self.mechanics.contact_ramp > MAX_CONTACT_RAMP * g.h:
            raise SceneError(f"mechanics.contact_ramp = {self.mechanics.contact_ramp!r} µm: at most "
                             f"{MAX_CONTACT_RAMP:g} h = {MAX_CONTACT_RAMP * g.h:g} µm (the tissue rests about "
                             "that far inside the membrane: a cushion, not contact)")
        if not g.refinable and self.study.kind in ("h", "adaptive", "hp", "all"):
            raise SceneError(f"study.kind = {self.study.kind!r} refines the mesh, and Netgen cannot refine the "
                             f"meshes of {self.kind} geometry {g} (its STL geometry misplaces the new points); "
                             "use study.kind = 'p', or mesh.maxh for finer meshes")
        if "shell_mechanics" in self.stages():
            faces = [f for pair in g.face_pairs.values() for f in pair]
            for key, entries in (("supports", self.shell.supports), ("line_loads", self.shell.line_loads)):
                for face, _ in entries:
                    if face not in faces:
                        raise SceneError(f"shell.{key}: face {face!r} is not a lateral face of {g}; its faces: "
                                         f"{', '.join(faces)}")
            if g.parametric_surface() is None:
                raise SceneError(f"needs: 'shell_mechanics' requires a parametrized middle surface; {g} has none")
            from .shell_mechanics import dirichlet_per_component, solid_dirichlet
            dirichlet_per_component(g, self.shell)   # diaphragm and symmetry faces are coordinate planes
            if "solid_reference" in self.stages():
                solid_dirichlet(g, self.shell)
                if self.shell.point_loads or self.shell.line_loads:
                    raise SceneError("needs: 'solid_reference' with shell.point_loads or line_loads: a concentrated "
                                     "load has no finite 3D-solid solution (the displacement under it is infinite)")

    def to_dict(self) -> dict:
        """Plain data that :func:`scene_from_dict` turns back into this scene."""
        out = {"name": self.name, "kind": self.kind, "order": self.order, "needs": list(self.needs)}
        for key in ("geometry", "mesh", "solver", "frames", "viz", "study", "active", "mechanics"):
            out[key] = dataclasses.asdict(getattr(self, key))
        out["shell"] = self.shell.to_data()
        out["amplitudes"] = dict(self.amplitudes)
        return out


def _check_active_amplitudes(scene) -> None:
    """The amplitudes of the active strain exist and keep Fa invertible at the end of the load path
    (checked before any meshing or solve): reduced VFI det Fa = 1 + alpha_ac V3 with |V3| <= h/2;
    full VFI d(theta_bar)/d(theta) = 1 + alpha_ac (2 V3/h) m' with max |m'| = 1 + cell_contrast;
    GBE det Fa = (1 + alpha_theta)(1 + alpha_z) in the region."""
    a = scene.active
    allowed = ACTIVE_AMPLITUDES[a.kind] + tuple(DEFORMATION_AMPLITUDES.values())
    for name, _ in scene.amplitudes:
        if name not in allowed:
            raise SceneError(f"amplitudes.{name}: not an amplitude of active.kind = {a.kind!r} "
                             f"(known: {', '.join(ACTIVE_AMPLITUDES[a.kind])})")
    if a.kind == "vfi":
        alpha = scene.amplitude("alpha_ac")
        if a.form == "reduced":
            limit, text = 2.0 / scene.geometry.h, "2/h"
        else:
            limit, text = 1.0 / (1.0 + a.cell_contrast), "1/(1 + cell_contrast)"
        if not abs(alpha) < limit:
            raise SceneError(f"amplitudes.alpha_ac = {alpha!r}: inverts the active strain (det Fa <= 0 "
                             f"on the apical or basal surface); |alpha_ac| must be < {text} = {limit:.6g}")
        if not scene.amplitude("alpha_ab") > -1:
            raise SceneError(f"amplitudes.alpha_ab = {scene.amplitude('alpha_ab')!r}: 1 + alpha_ab must be > 0 "
                             "(the apico-basal stretch of the cells cannot be negative)")
    else:
        for name in ("alpha_theta", "alpha_z"):
            alpha = scene.amplitude(name)
            if not alpha > -1:
                raise SceneError(f"amplitudes.{name} = {alpha!r}: 1 + {name} must be > 0 "
                                 "(a stretch of the germ band cannot be negative)")


# ---------------------------------------------------------------------------------------------
# from plain data


def _coerce(section: str, key: str, value: Any, default: Any) -> Any:
    """Check one value against the type of its default; ints may stand for floats."""
    where = f"{section}.{key}" if section else key
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SceneError(f"{where} = {value!r}: must be true or false")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{where} = {value!r}: must be a number")
        value = float(value)
        if math.isnan(value):
            # a NaN length is a geometry error; elsewhere a scene error
            err = GeometryError if section == "geometry" else SceneError
            raise err(f"{where} = nan: must be a number, not NaN")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{where} = {value!r}: must be an integer")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise SceneError(f"{where} = {value!r}: must be a string")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise SceneError(f"{where} = {value!r}: must be a list")
        return tuple(value)
    return value


def _build(cls, section: str, data: Any):
    if not isinstance(data, Mapping):
        raise SceneError(f"[{section}] must be a table, got {data!r}")
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise SceneError(f"[{section}] unknown key {unknown[0]!r}; allowed: {', '.join(names)}")
    values = {}
    for key, value in data.items():
        f = names[key]
        default = f.default if f.default is not dataclasses.MISSING else None
        if f.metadata.get("table") and isinstance(value, Mapping):  # a TOML table: (key, value) pairs
            value = tuple(sorted((str(k), v) for k, v in value.items()))
        values[key] = _coerce(section, key, value, default)
    return cls(**values)


TOP_KEYS = ("name", "kind", "order", "needs", "geometry", "mesh", "solver", "frames", "viz", "amplitudes",
            "study", "active", "mechanics", "shell")


def scene_from_dict(data: Mapping[str, Any], name: str = "scene") -> Scene:
    """Validate plain data (a parsed TOML document) into a :class:`Scene`."""
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise SceneError(f"unknown top-level key {unknown[0]!r}; allowed: {', '.join(TOP_KEYS)}")
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in SHELLS:
        raise SceneError(f"kind = {kind!r}: must be one of {', '.join(SHELLS)}")
    geometry = _build(SHELLS[kind], "geometry", data.get("geometry", {}))
    order = data.get("order", 3)
    needs = data.get("needs", ["thickness_potential"])
    if not isinstance(needs, (list, tuple)) or not all(isinstance(s, str) for s in needs):
        raise SceneError(f"needs = {needs!r}: must be a list of stage names")
    amplitudes = data.get("amplitudes", {})
    if not isinstance(amplitudes, Mapping):
        raise SceneError(f"[amplitudes] must be a table, got {amplitudes!r}")
    amps = []
    for key, value in sorted(amplitudes.items()):
        amps.append((key, _coerce("amplitudes", key, value, 0.0)))
    scene_name = data.get("name", name)
    if not isinstance(scene_name, str):
        raise SceneError(f"name = {scene_name!r}: must be a string")
    scene = Scene(
        geometry=geometry,
        order=order,
        needs=tuple(needs),
        name=scene_name,
        mesh=_build(MeshSpec, "mesh", data.get("mesh", {})),
        solver=_build(SolverSpec, "solver", data.get("solver", {})),
        frames=_build(FrameSpec, "frames", data.get("frames", {})),
        viz=_build(VizSpec, "viz", data.get("viz", {})),
        amplitudes=tuple(amps),
        study=_build(StudySpec, "study", data.get("study", {})),
        active=_build(ActiveSpec, "active", data.get("active", {})),
        mechanics=_build(MechanicsSpec, "mechanics", data.get("mechanics", {})),
        shell=_build(ShellSpec, "shell", _shell_data(data.get("shell", {}))),
    )
    scene.validate()  # every value, then the capabilities of the stages the needs close over
    # internal stages (the mesh, the unit deformation fields) run when needed but are not listed,
    # unless asked for by name
    public = tuple(s for s in closure(scene.needs, scene) if STAGES[s].public or s in scene.needs)
    return dataclasses.replace(scene, needs=public)


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"geometry.h=10"`` -> (["geometry", "h"], 10). The value is read as a TOML value
    (numbers, booleans, quoted strings, arrays); anything else is taken as a bare string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or not raw.strip():
        raise SceneError(f"--set {text!r}: expected KEY=VALUE, e.g. geometry.h=10")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw.lower() == "nan":
            value = float("nan")
        else:
            value = raw
    return key.split("."), value


def apply_overrides(data: dict, overrides) -> dict:
    """Apply ``--set`` style overrides to plain scene data (a deep copy is returned)."""
    import copy

    data = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        node = data
        for part in path[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise SceneError(f"--set {text!r}: {part!r} is not a table")
        node[path[-1]] = value
    return data


def read_toml(path: Path, what: str) -> dict:
    """A TOML file's data; a decoding error names the file, the line and, for a key given twice,
    the key (tomllib's own message says only "Cannot overwrite a value")."""
    import re
    text = path.read_text()
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        where = re.search(r"line (\d+)", message)
        detail = ""
        if where:
            line = text.splitlines()[int(where.group(1)) - 1] if int(where.group(1)) <= len(text.splitlines()) else ""
            key = line.split("=", 1)[0].strip() if "=" in line else line.strip()
            if "overwrite" in message or "declare" in message:
                detail = f": the key {key!r} is given twice"
            elif line:
                detail = f": {line.strip()!r}"
        raise SceneError(f"{what} {str(path)!r} is not valid TOML ({message}){detail}") from None


def load_scene(path: str | Path, overrides=()) -> Scene:
    """Read a scene TOML file, apply ``--set`` overrides, validate."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"scene file {str(path)!r} does not exist")
    data = read_toml(path, "scene file")
    data = apply_overrides(data, overrides)
    return scene_from_dict(resolve_paths(data, path.parent), name=path.stem)


def resolve_paths(data: dict, folder: Path) -> dict:
    """Geometry file paths (a shell's ``path_fields``) relative to ``folder`` made absolute."""
    kind = data.get("kind")
    geometry = data.get("geometry")
    if not isinstance(kind, str) or kind not in SHELLS or not isinstance(geometry, Mapping):
        return data
    fields = SHELLS[kind].path_fields
    resolved = {key: (str((folder / value).resolve()) if key in fields and isinstance(value, str) and value
                      and not Path(value).is_absolute() else value) for key, value in geometry.items()}
    out = {**data, "geometry": resolved}
    mechanics = data.get("mechanics")
    if isinstance(mechanics, Mapping) and isinstance(mechanics.get("resume_from"), str) and mechanics["resume_from"] \
            and not Path(mechanics["resume_from"]).is_absolute():
        out["mechanics"] = {**mechanics, "resume_from": str((folder / mechanics["resume_from"]).resolve())}
    return out
