"""Cylinder shell (docs/theory.md §2, §8): radii Ri = R - h/2 and Re = R + h/2 about the z axis,
length L, open ends (faces end-, end+ at z = -+L/2, natural conditions). With the ends natural the
thickness potential depends on r only: V3 = -h/2 + h ln(r/Ri) / ln(Re/Ri) (= A ln r + B), so
C = 2 pi L / ln(Re/Ri), V3 = 0 on r0 = sqrt(Ri Re), and n0 = e_r exactly."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .base import Shell, check_positive, check_thickness

__all__ = ["CylinderShell", "radial_thickness_potential", "cylinder_distance"]


def radial_thickness_potential(ri: float, re: float, h: float):
    """V3 = -h/2 + h ln(r/Ri) / ln(Re/Ri) about the z axis and its gradient: exact wherever the
    other faces are natural for it (the open cylinder's ends, the panel's radial and end planes)."""
    from ngsolve import CF, log, sqrt, x, y
    k = h / math.log(re / ri)
    r = sqrt(x * x + y * y)
    return -h / 2 + k * log(r / ri), k * CF((x, y, 0)) / (r * r)


def cylinder_distance(R: float):
    """points (n, 3) -> (signed distance from the cylinder r = R about z, unit normal e_r)."""
    def distance(p):
        rho = np.hypot(p[:, 0], p[:, 1])
        return rho - R, np.stack([p[:, 0] / rho, p[:, 1] / rho, np.zeros(len(p))], axis=1)
    return distance


@dataclass(frozen=True)
class CylinderShell(Shell):
    kind: ClassVar[str] = "cylinder"
    summary: ClassVar[str] = "cylinder shell R, L, h with open ends: V3 = A ln r + B"
    R: float = 50.0
    L: float = 100.0
    h: float = 10.0

    def validate(self) -> None:
        check_positive(self.kind, R=self.R, L=self.L, h=self.h)
        check_thickness(self.h, 2 * self.R, "2*R", "cylinder")

    @property
    def radii(self) -> tuple[float, float]:
        return self.R - self.h / 2, self.R + self.h / 2

    @property
    def is_revolution(self) -> bool:
        return True

    def csg(self):
        from netgen.csg import CSGeometry, Cylinder, Plane, Pnt, Vec
        ri, re = self.radii
        axis = (Pnt(0, 0, -1), Pnt(0, 0, 1))
        ends = (Plane(Pnt(0, 0, self.L / 2), Vec(0, 0, 1)).bc("end+")
                * Plane(Pnt(0, 0, -self.L / 2), Vec(0, 0, -1)).bc("end-"))
        geo = CSGeometry()
        geo.Add((Cylinder(*axis, re).bc("outer") - Cylinder(*axis, ri).bc("inner")) * ends)
        return geo

    def exact_volume(self) -> float:
        ri, re = self.radii
        return math.pi * self.L * (re ** 2 - ri ** 2)

    def size_hint(self) -> tuple[float, float]:
        return self.exact_volume(), self.radii[0]

    def exact_thickness_potential(self):
        return radial_thickness_potential(*self.radii, self.h)

    def exact_capacitance(self) -> float:
        ri, re = self.radii
        return 2 * math.pi * self.L / math.log(re / ri)

    def middle_surface(self):
        return cylinder_distance(self.R), "true"

    def exact_mean_drift_over_h(self) -> float:
        ri, re = self.radii
        return (self.R - math.sqrt(ri * re)) / self.h

    def kappa_h(self) -> float:
        return self.h / self.R


SHELL = CylinderShell
