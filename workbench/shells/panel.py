"""Cylindrical panel (docs/theory.md §2, §6): the middle radius R about the z axis, thickness h, length
L along z, the angle phi from the +y axis (the crown) within +-half_angle. Six faces: outer, inner,
theta- and theta+ (the straight edges, planes through the axis at phi = -+half_angle), z- and z+ (the
curved ends). The Scordelis-Lo roof of the shell obstacle course is R = 25, L = 50, h = 0.25,
half_angle = 40 (geometries/scordelis_lo.toml).

Every potential is known in closed form: V3 = A ln r + B (the radial planes and the end planes are
natural for it), V1 = phi/half_angle (harmonic, and its gradient is tangent to the cylinders and the
end planes) and V2 = 2 z/L, so the electric coordinates of the panel are exact and its middle surface
is r0 = sqrt(Ri Re)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import GeometryError
from .base import Shell, check_positive, check_thickness
from .cylinder import cylinder_distance, radial_thickness_potential

__all__ = ["CylinderPanel"]


@dataclass(frozen=True)
class CylinderPanel(Shell):
    kind: ClassVar[str] = "cylinder_panel"
    summary: ClassVar[str] = "cylindrical panel R, L, h, +-half_angle (Scordelis-Lo roof): six faces, exact potentials"
    face_pairs: ClassVar = {"V1": ("theta-", "theta+"), "V2": ("z-", "z+")}
    R: float = 25.0
    L: float = 50.0
    h: float = 0.25
    half_angle: float = 40.0

    def validate(self) -> None:
        check_positive(self.kind, R=self.R, L=self.L, h=self.h, half_angle=self.half_angle)
        check_thickness(self.h, 2 * self.R, "2*R", "cylinder")
        if not self.half_angle < 90.0:
            raise GeometryError(f"geometry.half_angle = {self.half_angle!r}: must be < 90 degrees "
                                "(the two straight edges bound a panel above the axis)")

    @property
    def radii(self) -> tuple[float, float]:
        return self.R - self.h / 2, self.R + self.h / 2

    @property
    def phi0(self) -> float:
        return math.radians(self.half_angle)

    def csg(self):
        from netgen.csg import CSGeometry, Cylinder, Plane, Pnt, Vec
        ri, re = self.radii
        c, s = math.cos(self.phi0), math.sin(self.phi0)
        o = Pnt(0, 0, 0)
        axis = (Pnt(0, 0, -1), Pnt(0, 0, 1))
        # Plane(p, n) keeps (x - p).n <= 0: n is the outward normal of the face (e_phi at +phi0)
        solid = ((Cylinder(*axis, re).bc("outer") - Cylinder(*axis, ri).bc("inner"))
                 * Plane(o, Vec(c, -s, 0)).bc("theta+") * Plane(o, Vec(-c, -s, 0)).bc("theta-")
                 * Plane(Pnt(0, 0, self.L / 2), Vec(0, 0, 1)).bc("z+")
                 * Plane(Pnt(0, 0, -self.L / 2), Vec(0, 0, -1)).bc("z-"))
        geo = CSGeometry()
        geo.Add(solid)
        return geo

    def mesh_parameters(self, maxh: float, curvature_safety: float) -> dict:
        # Netgen sizes a thin plate by its thickness; a few elements across the panel's width at
        # least, whatever maxh says
        return {"maxh": min(maxh, self.R * self.phi0), "curvaturesafety": curvature_safety}

    def exact_volume(self) -> float:
        ri, re = self.radii
        return self.phi0 * self.L * (re ** 2 - ri ** 2)

    def size_hint(self) -> tuple[float, float]:
        return self.exact_volume(), self.radii[0]

    def exact_thickness_potential(self):
        return radial_thickness_potential(*self.radii, self.h)

    def exact_capacitance(self) -> float:
        ri, re = self.radii
        return 2 * self.phi0 * self.L / math.log(re / ri)

    def middle_surface(self):
        return cylinder_distance(self.R), "true"

    def parametric_surface(self):
        """(xi1, xi2) in [-1, 1]^2 -> (X, n): the middle surface r = R at phi = half_angle xi1,
        z = L xi2 / 2, and its outward normal e_r (the face-pair coordinates V1, V2)."""
        def surface(xi):
            phi, z = self.phi0 * xi[:, 0], self.L / 2 * xi[:, 1]
            n = np.stack([np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=1)
            return self.R * n + np.stack([0 * z, 0 * z, z], axis=1), n
        return surface

    def kappa_h(self) -> float:
        return self.h / self.R


SHELL = CylinderPanel
