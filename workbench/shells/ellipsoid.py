"""The hollow ellipsoid of Table 1 (docs/theory.md §2): middle semi-axes a (along z, AP), b (x),
c (y), thickness h; outer ellipsoid (a + h/2, b + h/2, c + h/2), inner (a - h/2, ...). Options:
open poles (faces pole-, pole+ at z = -+pole_cut a), a slit face across the thickness (the
half-plane y = 0, x > 0: V_theta), or the half y >= 0 (face "half": V_phi, Fig. 8)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import GeometryError
from . import _openings
from .base import Shell, check_positive, check_thickness

__all__ = ["EllipsoidShell", "ellipsoid_distance"]


def ellipsoid_distance(points, axes, iterations: int = 80):
    """Signed distance (positive outside) and outward unit normal of the nearest point on the
    ellipsoid sum (x_i / axes_i)^2 = 1. The nearest point is x_i = p_i a_i^2 / (a_i^2 + t) with t
    the root of F(t) = sum (p_i a_i / (a_i^2 + t))^2 - 1 on t > -min a_i^2 (F decreasing there);
    safeguarded Newton with a bracket, vectorized over the points not yet converged (about 5 steps
    for points near the surface; by columns and on the shrinking set: 4x faster than on (n, 3)
    arrays to the end, measured)."""
    p = np.asarray(points, dtype=float)
    a2 = np.asarray(axes, dtype=float) ** 2
    n = len(p)
    scaled = [p[:, k] * math.sqrt(a2[k]) for k in range(3)]  # p_i a_i
    t = np.zeros(n)
    lo = np.full(n, -a2.min() * (1 - 1e-12))
    hi = np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2 + p[:, 2] ** 2) * math.sqrt(a2.max()) + a2.max()
    active = np.arange(n)
    for _ in range(iterations):
        ta, la, ha = t[active], lo[active], hi[active]
        fval, dval = -np.ones(len(active)), np.zeros(len(active))
        for k in range(3):
            denom = a2[k] + ta
            q2 = (scaled[k][active] / denom) ** 2
            fval += q2
            dval -= 2 * q2 / denom
        la = np.where(fval > 0, ta, la)
        ha = np.where(fval <= 0, ta, ha)
        step = ta - fval / dval
        # inclusive: at the root the Newton step lands on the bracket end it just moved (round-off)
        t_new = np.where((step >= la) & (step <= ha), step, 0.5 * (la + ha))
        # converged to round-off (t ~ a^2 d / a: 1e-13 a^2 is 1e-13 a in the distance)
        moving = np.abs(t_new - ta) > 1e-13 * a2.max()
        t[active], lo[active], hi[active] = t_new, la, ha
        active = active[moving]
        if not len(active):
            break
    nearest = p * a2 / (a2 + t[:, None])
    normal = nearest / a2
    normal /= np.sqrt(normal[:, 0] ** 2 + normal[:, 1] ** 2 + normal[:, 2] ** 2)[:, None]
    dist = np.einsum("ij,ij->i", p - nearest, normal)
    return dist, normal


@dataclass(frozen=True)
class EllipsoidShell(_openings.SlitAndPoles, Shell):
    """Hollow ellipsoid (a along z, b along x, c along y, thickness h); ``pole_cut < 1`` opens the
    poles, ``slit`` adds the slit face, ``half`` keeps y >= 0."""

    kind: ClassVar[str] = "ellipsoid"
    summary: ClassVar[str] = "Table 1 hollow ellipsoid a, b, c, h; optional slit, polar openings, half"
    a: float = 250.0
    b: float = 75.0
    c: float = 75.0
    h: float = 15.0
    slit: bool = False
    pole_cut: float = 1.0
    half: bool = False

    def validate(self) -> None:
        check_positive(self.kind, a=self.a, b=self.b, c=self.c, h=self.h)
        if self.half and self.slit:
            raise GeometryError("geometry.half = true with geometry.slit = true: the half ellipsoid "
                                "(y >= 0) is already open along theta = 0; drop the slit")
        check_thickness(self.h, 2 * min(self.a, self.b, self.c), "2*min(a, b, c)", "ellipsoid")
        self.check_openings()

    # ---- capabilities
    @property
    def z_tips(self) -> tuple[float, float]:
        return self.a, self.a

    @property
    def slit_semi_axis(self) -> float:
        return self.b

    @property
    def is_revolution(self) -> bool:
        return self.b == self.c and not self.half

    @property
    def has_vitelline_membrane(self) -> bool:
        return not self.half

    # ---- meshing
    def solid(self, d_outer: float, d_inner: float):
        """The CSG solid between the ellipsoids offset by d_outer and d_inner from the middle one."""
        from netgen.csg import Ellipsoid, Pnt, Vec
        o = Pnt(0, 0, 0)

        def ell(d):  # semi-axis vectors: a along z, b along x, c along y
            return Ellipsoid(o, Vec(0, 0, self.a + d), Vec(self.b + d, 0, 0), Vec(0, self.c + d, 0))
        return ell(d_outer).bc("outer") - ell(d_inner).bc("inner")

    def csg(self):
        from netgen.csg import CSGeometry, Plane, Pnt, Vec
        solid = self.solid(self.h / 2, -self.h / 2)
        if self.has_poles:
            solid = _openings.cut_poles(solid, self.pole_z)
        if self.half:
            solid = solid * Plane(Pnt(0, 0, 0), Vec(0, -1, 0)).bc("half")
        geo = CSGeometry()
        if self.slit:
            # four quadrant domains: every face descriptor then has one (domin, domout) pair, so the
            # half x > 0 of the plane y = 0 (the slit) can be told from the half x < 0 (the seam)
            for name, quadrant in _openings.quadrants():
                geo.Add((solid * quadrant).mat(name))
        else:
            geo.Add(solid)
        return geo

    def exact_volume(self) -> float | None:
        if self.has_poles or self.half:
            return None
        d = self.h / 2
        return 4 * math.pi / 3 * ((self.a + d) * (self.b + d) * (self.c + d) - (self.a - d) * (self.b - d) * (self.c - d))

    def size_hint(self) -> tuple[float, float]:
        d = self.h / 2
        inner = sorted((self.a - d, self.b - d, self.c - d))
        volume = 4 * math.pi / 3 * ((self.a + d) * (self.b + d) * (self.c + d) - inner[0] * inner[1] * inner[2])
        return volume, inner[0] ** 2 / inner[2]  # the inner surface is the more curved one

    def rim_hint(self) -> tuple[float, float]:
        if not self.has_poles:
            return 0.0, math.inf
        d = self.h / 2
        rho = (min(self.b, self.c) - d) * math.sqrt(max(1 - (self.pole_cut * self.a / (self.a - d)) ** 2, 0.0))
        return 2 * 2 * math.pi * rho, rho

    # ---- exact solutions, middle surface
    def exact_angular_potential(self):
        """theta in [0, 2 pi) with grad (-y, x)/rho^2 on a slit shell of revolution: harmonic, tangent
        to every surface of revolution (natural conditions hold), jumps by 2 pi across the slit."""
        if not (self.slit and self.is_revolution):
            return None
        from ngsolve import CF, IfPos, atan2, x, y
        angle = atan2(y, x)
        return IfPos(angle, angle, angle + 2 * math.pi), CF((-y, x, 0)) / (x * x + y * y)

    def middle_surface(self):
        # our axis order: x <-> b, y <-> c, z <-> a; the nominal middle ellipsoid (not the V3 = 0 one)
        return (lambda p: ellipsoid_distance(p, (self.b, self.c, self.a))), "nominal"

    def kappa_h(self) -> float:
        """The largest meridional curvature is at the poles, a / min(b, c)^2."""
        return self.h * max(self.a / min(self.b, self.c) ** 2, max(self.b, self.c) / self.a ** 2)

    def analytic_coordinates(self):
        if not self.is_revolution:
            return None
        from ..analytic import EllipsoidCoordinates
        return EllipsoidCoordinates(self.a, self.b)

    def membrane_semi_axes(self, x_sign: float, z_sign: float):
        d = self.h / 2
        return self.a + d, self.b + d, self.c + d


SHELL = EllipsoidShell
