"""The Drosophila embryo of Sect. 5.2 (docs/theory.md §2): four ellipsoid pieces (anterior /
posterior x dorsal / ventral) joined tangentially on the planes z = 0 and x = 0. Length 500 µm along
AP (z), 175 µm dorsal-ventral (x, "CE"), 165 µm left-right (y, "DF"); the posterior pole is rounder
(shorter semi-axis), the dorsal side (x > 0) flatter. Inner and outer surfaces are the pieces with
every middle semi-axis -+ h/2. Optional slit and polar openings as on the ellipsoid."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from . import _openings
from .base import Shell, check_positive, check_thickness
from .ellipsoid import ellipsoid_distance

__all__ = ["BeanShell"]


@dataclass(frozen=True)
class BeanShell(_openings.SlitAndPoles, Shell):
    """Middle semi-axes ``anterior`` (z > 0), ``posterior`` (z < 0), ``dorsal`` (x > 0), ``ventral``
    (x < 0), ``lateral`` (y); thickness h; ``slit`` and ``pole_cut`` as on the ellipsoid."""

    kind: ClassVar[str] = "bean"
    summary: ClassVar[str] = "embryo of Sect. 5.2: 500 x 175 x 165, rounder posterior, flatter dorsal side"
    anterior: float = 265.0
    posterior: float = 235.0
    dorsal: float = 80.0
    ventral: float = 95.0
    lateral: float = 82.5
    h: float = 15.0
    slit: bool = False
    pole_cut: float = 1.0

    @property
    def mirror_symmetric_y(self) -> bool:
        return True  # the four pieces are symmetric in y (lateral semi-axis on both sides)

    def validate(self) -> None:
        check_positive(self.kind, anterior=self.anterior, posterior=self.posterior, dorsal=self.dorsal,
                       ventral=self.ventral, lateral=self.lateral, h=self.h)
        smallest = min(self.anterior, self.posterior, self.dorsal, self.ventral, self.lateral)
        check_thickness(self.h, 2 * smallest, "2 * the smallest semi-axis", "surface")
        self.check_openings()

    @property
    def length(self) -> float:
        return self.anterior + self.posterior

    @property
    def z_tips(self) -> tuple[float, float]:
        return self.posterior, self.anterior

    @property
    def slit_semi_axis(self) -> float:
        return self.dorsal

    @property
    def has_vitelline_membrane(self) -> bool:
        return True

    def pieces(self):
        """((semi-axis along z, side of z = 0), (semi-axis along x, side of x = 0)) of the four pieces."""
        return [((za, zs), (xa, xs)) for za, zs in ((self.anterior, "z+"), (self.posterior, "z-"))
                for xa, xs in ((self.dorsal, "x+"), (self.ventral, "x-"))]

    def csg(self):
        """Each piece is meshed as its own domain, split again by y = 0 into quadrant materials: as
        one union Netgen finds no edges along the tangential joints once any other face (a pole,
        the slit) is added; as eight domains it meshes in a fraction of a second, and the joints
        become interior faces."""
        from netgen.csg import CSGeometry, Ellipsoid, Pnt, Vec

        o = Pnt(0, 0, 0)
        half = _openings.half_spaces()
        geo = CSGeometry()
        for (za, zside), (xa, xside) in self.pieces():
            def piece(d):
                return Ellipsoid(o, Vec(0, 0, za + d), Vec(xa + d, 0, 0), Vec(0, self.lateral + d, 0))
            shell = (piece(self.h / 2).bc("outer") - piece(-self.h / 2).bc("inner")) * half[zside] * half[xside]
            if self.has_poles:
                shell = _openings.cut_poles(shell, self.pole_z)
            for name, quadrant in _openings.quadrants():
                if name.endswith(xside[1]):  # the quadrant on this piece's side of x = 0
                    geo.Add((shell * quadrant).mat(name))
        return geo

    def exact_volume(self) -> float | None:
        """Four quarter-ellipsoid pieces: sum pi/3 (A +- h/2)(X +- h/2)(L +- h/2), outer minus inner."""
        if self.has_poles:
            return None

        def body(d):
            return sum(math.pi / 3 * (za + d) * (xa + d) * (self.lateral + d) for (za, _), (xa, _) in self.pieces())
        return body(self.h / 2) - body(-self.h / 2)

    def size_hint(self) -> tuple[float, float]:
        d = self.h / 2
        volume = sum(math.pi / 3 * ((za + d) * (xa + d) * (self.lateral + d) - (za - d) * (xa - d) * (self.lateral - d))
                     for (za, _), (xa, _) in self.pieces())
        return volume, min(min(xa - d, self.lateral - d) ** 2 / (za - d) for (za, _), (xa, _) in self.pieces())

    def rim_hint(self) -> tuple[float, float]:
        if not self.has_poles:
            return 0.0, math.inf
        d = self.h / 2
        rhos = [(min(xa, self.lateral) - d) * math.sqrt(max(1 - (self.pole_cut * za / (za - d)) ** 2, 0.0))
                for za in (self.anterior, self.posterior) for xa in (self.dorsal, self.ventral)]
        return 2 * math.pi * max(rhos) * 2, min(rhos)

    def middle_surface(self):
        """The nominal middle surface: each point against the piece of its own signs of x and z."""
        def distance(p):
            p = np.asarray(p, dtype=float)
            dist, normal = np.empty(len(p)), np.empty((len(p), 3))
            for (za, zs), (xa, xs) in self.pieces():
                mask = ((p[:, 2] >= 0) == (zs == "z+")) & ((p[:, 0] >= 0) == (xs == "x+"))
                if mask.any():
                    dist[mask], normal[mask] = ellipsoid_distance(p[mask], (xa, self.lateral, za))
            return dist, normal
        return distance, "nominal"

    def kappa_h(self) -> float:
        tips = [za / min(xa, self.lateral) ** 2 for (za, _), (xa, _) in self.pieces()]
        return self.h * max(tips)

    def membrane_semi_axes(self, x_sign: float, z_sign: float):
        d = self.h / 2
        return ((self.anterior if z_sign > 0 else self.posterior) + d,
                (self.dorsal if x_sign > 0 else self.ventral) + d, self.lateral + d)


SHELL = BeanShell
