"""What every shell knows about itself (docs/theory.md §2).

A shell is a frozen dataclass of its parameters (µm). Its module owns everything about its shape:
validation, the Netgen CSG and the names of its faces, what it supports (a slit, polar faces, face
pairs, a vitelline membrane), its exact solutions and true middle surface where they exist, its
curvature x thickness and its sample points. The rest of the package asks the shell and never tests
its kind. Shell modules import NGSolve/Netgen lazily, inside the methods that build something, and
never import the mesher, the scene loader or a stage.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Mapping

import numpy as np

from ..errors import GeometryError

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import CoefficientFunction

__all__ = ["Shell", "FEATURES", "ExactPotential", "SurfaceDistance", "check_positive", "check_thickness"]

# (value, gradient) CoefficientFunctions of an exact potential
ExactPotential = tuple["CoefficientFunction", "CoefficientFunction"]
# points (n, 3) -> (signed distance (n,), unit normal (n, 3)) of a surface
SurfaceDistance = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

# what a shell can offer a stage, and how an error message names a missing one
FEATURES = {
    "3d": "a 3D geometry",
    "slit": "a slit (geometry.slit = true)",
    "poles": "polar faces (geometry.pole_cut < 1)",
    "face_pairs": "face pairs (a patch or a slab)",
    "basis": "two tangential potentials (a slit shell with open poles, or a face-pair geometry)",
    "vitelline": "an ellipsoid or bean shell, closed around the yolk (the vitelline membrane is its outer surface)",
}


# lengths are in µm: a shell larger than a metre is a unit mistake, not an embryo
MAX_LENGTH_UM = 1e6


def check_positive(kind: str, **values: float) -> None:
    """Each value is a positive, finite number (NaN and inf fail too), at most a metre."""
    for name, v in values.items():
        if not (v > 0 and math.isfinite(v)):
            raise GeometryError(f"geometry.{name} = {v!r}: must be a positive finite number ({kind})")
        if v > MAX_LENGTH_UM:
            raise GeometryError(f"geometry.{name} = {v!r}: larger than {MAX_LENGTH_UM:g} µm (a metre); lengths "
                                f"are in micrometres ({kind})")


def check_thickness(h: float, limit: float, limit_text: str, surface: str) -> None:
    """The inner surface exists: h < limit (twice the smallest middle radius or semi-axis)."""
    if h >= limit:
        raise GeometryError(f"geometry.h = {h!r}: the inner {surface} degenerates "
                            f"(h must be < {limit_text} = {limit!r})")


@dataclass(frozen=True)
class Shell:
    """Base of every geometry. Subclasses set ``kind`` and override what they have."""

    kind: ClassVar[str] = ""
    dim: ClassVar[int] = 3
    # the faces with V3 = +h/2 and V3 = -h/2 (Eq. 19)
    thickness_faces: ClassVar[tuple[str, str]] = ("outer", "inner")
    # face-pair potentials (Eqs. 25-26): name -> (face with -1, face with +1)
    face_pairs: ClassVar[Mapping[str, tuple[str, str]]] = {}
    # one line for `workbench shells` and the README table
    summary: ClassVar[str] = ""
    # geometry keys holding file paths, resolved against the scene file's folder when it is loaded
    path_fields: ClassVar[tuple[str, ...]] = ()

    # ---- validation and capabilities ---------------------------------------------------------
    def validate(self) -> None:
        """Raise GeometryError naming the offending parameter; never meshes."""

    @property
    def has_slit(self) -> bool:
        return False

    @property
    def has_poles(self) -> bool:
        return False

    @property
    def pole_z(self) -> tuple[float, float]:
        """z of the polar faces (pole-, pole+), where the shell has them."""
        raise GeometryError(f"{self.kind} geometry {self} has no polar faces")

    @property
    def is_revolution(self) -> bool:
        """A shell of revolution about z: the angle theta is its exact V_theta, it spins freely in
        its membrane, and the paper's analytic coordinates apply."""
        return False

    @property
    def mirror_symmetric_y(self) -> bool:
        """The shell is its own mirror image in the plane y = 0. The active regions are centred on
        the ventral midline (y = 0), so the equilibria are mirror-symmetric too and have no mean
        rotation about z: pinning it removes only the near-free spin of the body in its membrane."""
        return self.is_revolution

    @property
    def has_vitelline_membrane(self) -> bool:
        """The outer surface is a closed ellipsoidal membrane around a yolk (active strain)."""
        return False

    @property
    def basis_potentials(self) -> tuple[str, ...]:
        """Stages of the tangential potentials (xi1, xi2) of the full basis (Eqs. 30-31)."""
        if self.face_pairs:
            return ("face_potentials",)
        if self.has_slit and self.has_poles:
            return ("angular_potential", "axial_potential")
        return ()

    @property
    def features(self) -> frozenset[str]:
        """The keys of :data:`FEATURES` this shell offers."""
        out = set()
        if self.dim == 3:
            out.add("3d")
        if self.has_slit:
            out.add("slit")
        if self.has_poles:
            out.add("poles")
        if self.face_pairs:
            out.add("face_pairs")
        if self.basis_potentials:
            out.add("basis")
        if self.has_vitelline_membrane:
            out.add("vitelline")
        return frozenset(out)

    # ---- meshing ------------------------------------------------------------------------------
    def csg(self) -> Any:
        """The Netgen geometry (CSGeometry, or a 2D SplineGeometry) with named faces."""
        raise NotImplementedError

    # a mesh saved by the meshing worker and loaded again can be curved on a fresh csg(): true of
    # Netgen's CSG; not of its STL geometry (the loaded surface points lack their STL charts: "GetChartNr
    # not possible", then a crash), whose meshes are therefore generated in process
    geometry_survives_reload: ClassVar[bool] = True

    @property
    def refinable(self) -> bool:
        """Netgen can refine this shell's meshes uniformly and by bisection (its geometry places the
        new boundary points); where not, the mesher generates finer meshes instead and the h-studies
        are refused."""
        return True

    def prebuilt_mesh(self):
        """A finished Netgen volume mesh with named faces where the shell is given as one (a labelled
        mesh from another mesher), else None: the mesher generates one from :meth:`csg`."""
        return None

    def mesh_parameters(self, maxh: float, curvature_safety: float) -> dict:
        """Keyword arguments of Netgen's GenerateMesh for the requested sizes (a shell may cap
        them where Netgen is known to fail)."""
        return {"maxh": maxh, "curvaturesafety": curvature_safety}

    def name_faces(self, ngmesh) -> None:
        """Name faces Netgen leaves unnamed (interfaces between materials), after meshing."""

    def exact_volume(self) -> float | None:
        return None

    def surface_deviation(self, mesh, order: int) -> dict:
        """How far the curved mesh lies from a geometry given only approximately (a triangulation),
        or {} where the geometry is exact (the CSG shells)."""
        return {}

    def size_hint(self) -> tuple[float, float]:
        """(volume, smallest radius of curvature of its faces) in µm^3 and µm, for the element count the
        mesher expects before it runs Netgen (:func:`workbench.meshing.estimate_elements`)."""
        raise NotImplementedError

    def rim_hint(self) -> tuple[float, float]:
        """(total length, radius) of the curved edges tighter than the faces (the rims of polar
        openings), or (0, inf)."""
        return 0.0, math.inf

    # ---- exact solutions and the true middle surface ----------------------------------------
    def exact_thickness_potential(self) -> ExactPotential | None:
        """(V3, grad V3) in closed form, or None."""
        return None

    def exact_capacitance(self) -> float | None:
        """C = int |grad V3|^2 dx / h^2 in closed form, or None."""
        return None

    def exact_angular_potential(self) -> ExactPotential | None:
        """(V_theta, grad V_theta) in closed form, or None."""
        return None

    def middle_surface(self) -> tuple[SurfaceDistance | None, str | None]:
        """(distance function, "true" | "nominal") of the middle surface, or (None, None)."""
        return None, None

    def parametric_surface(self):
        """A map (xi (n, 2) in [-1, 1]^2) -> (X (n, 3), unit normal (n, 3)) of the middle surface,
        with xi = (V1, V2) the face-pair coordinates where the shell has them (the shell stage's
        exact geometry), or None."""
        return None

    def exact_mean_drift_over_h(self) -> float | None:
        """Closed-form mean |distance| of V3 = 0 from the true middle surface over h, or None."""
        return None

    def kappa_h(self) -> float:
        """h times the largest principal curvature of the middle surface (Fig. 5)."""
        return float("nan")

    def analytic_coordinates(self):
        """The paper's analytic (theta, z, zeta) coordinates of Sect. 2 where they apply, or None."""
        return None

    def angle_lifting(self, materials) -> dict:
        """A function of each material with the 2 pi jump of the angle across the slit."""
        raise GeometryError(f"{self.kind} geometry {self} has no slit")

    # ---- sample points -----------------------------------------------------------------------
    def slit_points(self, count: int = 24) -> tuple[np.ndarray, float]:
        """Points on the slit face on the middle surface, away from its ends, and the offset at
        which to sample either side of it."""
        raise GeometryError(f"{self.kind} geometry {self} has no slit")

    # ---- the vitelline membrane (active strain and contact) ----------------------------------
    def membrane_semi_axes(self, x_sign: float, z_sign: float) -> tuple[float, float, float]:
        """(A along z, B along x, C along y) of the outer-surface piece with those signs."""
        raise GeometryError(f"{self.kind} geometry {self} has no vitelline membrane")

    def membrane_level_set(self, X):
        """phi(X) = sqrt((x/B)^2 + (y/C)^2 + (z/A)^2) of the outer surface (1 on it) and grad phi,
        the semi-axes of the piece the point lies in."""
        from ngsolve import CF, IfPos, sqrt

        (A_pos, B_pos, C), (A_neg, B_neg, _) = (self.membrane_semi_axes(1, 1), self.membrane_semi_axes(-1, -1))
        A = A_pos if A_pos == A_neg else IfPos(X[2], A_pos, A_neg)
        B = B_pos if B_pos == B_neg else IfPos(X[0], B_pos, B_neg)
        phi = sqrt((X[0] / B) ** 2 + (X[1] / C) ** 2 + (X[2] / A) ** 2)
        return phi, CF((X[0] / B ** 2, X[1] / C ** 2, X[2] / A ** 2)) / phi

    def outer_surface_point(self, theta: float, z0: float, inset: float = 0.0):
        """The outer-surface point at angle theta about z (pi: the ventral midline) and height
        z0, moved ``inset`` inward along the normal; with the outward unit normal."""
        c, s = math.cos(theta), math.sin(theta)
        A, B, C = self.membrane_semi_axes(c, z0)
        rho = math.sqrt(max(1 - (z0 / A) ** 2, 0.0)) / math.sqrt((c / B) ** 2 + (s / C) ** 2)
        p = np.array([rho * c, rho * s, z0])
        n = np.array([p[0] / B ** 2, p[1] / C ** 2, p[2] / A ** 2])
        n /= np.linalg.norm(n)
        return p - inset * n, n

    def egg_extent(self) -> tuple[float, float]:
        """z of the posterior and anterior poles of the outer surface."""
        A_post, _, _ = self.membrane_semi_axes(1, -1)
        A_ant, _, _ = self.membrane_semi_axes(1, 1)
        return -A_post, A_ant
