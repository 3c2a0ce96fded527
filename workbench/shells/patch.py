"""A piece of the hollow ellipsoid cut by the half-planes theta = theta_min, theta_max (degrees about
z) and the planes z = z_min, z_max (Fig. 6; docs/theory.md §2): six faces, outer, inner, theta-,
theta+, z-, z+. The face-pair potentials V1 (theta- -> theta+) and V2 (z- -> z+) live on it."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import GeometryError
from .base import Shell, check_positive, check_thickness
from .ellipsoid import EllipsoidShell

__all__ = ["EllipsoidPatch"]


@dataclass(frozen=True)
class EllipsoidPatch(Shell):
    kind: ClassVar[str] = "patch"
    summary: ClassVar[str] = "six-face piece of the Table 1 ellipsoid (Fig. 6): face-pair potentials V1, V2"
    face_pairs: ClassVar = {"V1": ("theta-", "theta+"), "V2": ("z-", "z+")}
    a: float = 250.0
    b: float = 75.0
    c: float = 75.0
    h: float = 15.0
    theta_min: float = -30.0
    theta_max: float = 30.0
    z_min: float = -100.0
    z_max: float = 100.0

    def validate(self) -> None:
        check_positive(self.kind, a=self.a, b=self.b, c=self.c, h=self.h)
        check_thickness(self.h, 2 * min(self.a, self.b, self.c), "2*min(a, b, c)", "ellipsoid")
        if not -180.0 < self.theta_min < self.theta_max < 180.0 or self.theta_max - self.theta_min >= 180.0:
            raise GeometryError(
                f"geometry.theta_min, theta_max = {self.theta_min!r}, {self.theta_max!r}: need "
                "-180 < theta_min < theta_max < 180 and a wedge narrower than 180 degrees")
        inner_a = self.a - self.h / 2
        if not -inner_a < self.z_min < self.z_max < inner_a:
            raise GeometryError(f"geometry.z_min, z_max = {self.z_min!r}, {self.z_max!r}: need "
                                f"-{inner_a!r} < z_min < z_max < {inner_a!r} (inside the inner pole)")

    def csg(self):
        from netgen.csg import CSGeometry, Plane, Pnt, Vec
        o = Pnt(0, 0, 0)
        solid = EllipsoidShell(a=self.a, b=self.b, c=self.c, h=self.h).solid(self.h / 2, -self.h / 2)
        # Plane(p, n) keeps the side (x - p).n <= 0: n is the outward normal of the face
        t0, t1 = math.radians(self.theta_min), math.radians(self.theta_max)
        solid = (solid * Plane(o, Vec(math.sin(t0), -math.cos(t0), 0)).bc("theta-")
                 * Plane(o, Vec(-math.sin(t1), math.cos(t1), 0)).bc("theta+")
                 * Plane(Pnt(0, 0, self.z_min), Vec(0, 0, -1)).bc("z-")
                 * Plane(Pnt(0, 0, self.z_max), Vec(0, 0, 1)).bc("z+"))
        geo = CSGeometry()
        geo.Add(solid)
        return geo

    def size_hint(self) -> tuple[float, float]:
        """The whole ellipsoid's, scaled by the wedge's angle and the z-range's share of the length."""
        volume, radius = EllipsoidShell(a=self.a, b=self.b, c=self.c, h=self.h).size_hint()
        share = (self.theta_max - self.theta_min) / 360.0 * (self.z_max - self.z_min) / (2 * self.a)
        return volume * min(1.0, 1.5 * share), radius

    def middle_surface(self):
        return EllipsoidShell(a=self.a, b=self.b, c=self.c, h=self.h).middle_surface()

    def parametric_surface(self):
        """(xi1, xi2) in [-1, 1]^2 -> (X, n) on the nominal middle ellipsoid (a, b, c):
        theta and z linear in xi across the faces theta-..theta+ and z-..z+."""
        t0, t1 = math.radians(self.theta_min), math.radians(self.theta_max)

        def surface(xi):
            theta = t0 + (xi[:, 0] + 1) / 2 * (t1 - t0)
            z = self.z_min + (xi[:, 1] + 1) / 2 * (self.z_max - self.z_min)
            s = np.sqrt(1 - (z / self.a) ** 2)
            X = np.stack([self.b * s * np.cos(theta), self.c * s * np.sin(theta), z], axis=1)
            n = X / np.array([self.b ** 2, self.c ** 2, self.a ** 2])
            return X, n / np.linalg.norm(n, axis=1, keepdims=True)
        return surface

    def kappa_h(self) -> float:
        return EllipsoidShell(a=self.a, b=self.b, c=self.c, h=self.h).kappa_h()


SHELL = EllipsoidPatch
