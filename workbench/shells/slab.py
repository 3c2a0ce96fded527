"""Plate [-Lx/2, Lx/2] x [-Ly/2, Ly/2] x [-h/2, h/2] (docs/theory.md §2): faces top, bottom and the
lateral x-, x+, y-, y+. V3 = z exactly (linear: every order reproduces it); face-pair potentials
2x/Lx and 2y/Ly."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .base import Shell, check_positive

__all__ = ["Slab"]


@dataclass(frozen=True)
class Slab(Shell):
    kind: ClassVar[str] = "slab"
    summary: ClassVar[str] = "plate Lx, Ly, h: V3 = z"
    thickness_faces: ClassVar = ("top", "bottom")
    face_pairs: ClassVar = {"V1": ("x-", "x+"), "V2": ("y-", "y+")}
    Lx: float = 100.0
    Ly: float = 100.0
    h: float = 15.0

    def validate(self) -> None:
        check_positive(self.kind, Lx=self.Lx, Ly=self.Ly, h=self.h)

    def csg(self):
        from netgen.csg import CSGeometry, Plane, Pnt, Vec
        x, y, z = self.Lx / 2, self.Ly / 2, self.h / 2
        geo = CSGeometry()
        geo.Add(Plane(Pnt(0, 0, z), Vec(0, 0, 1)).bc("top") * Plane(Pnt(0, 0, -z), Vec(0, 0, -1)).bc("bottom")
                * Plane(Pnt(x, 0, 0), Vec(1, 0, 0)).bc("x+") * Plane(Pnt(-x, 0, 0), Vec(-1, 0, 0)).bc("x-")
                * Plane(Pnt(0, y, 0), Vec(0, 1, 0)).bc("y+") * Plane(Pnt(0, -y, 0), Vec(0, -1, 0)).bc("y-"))
        return geo

    def exact_volume(self) -> float:
        return self.Lx * self.Ly * self.h

    def size_hint(self) -> tuple[float, float]:
        return self.exact_volume(), math.inf

    def exact_thickness_potential(self):
        from ngsolve import CF, z
        return z, CF((0, 0, 1))

    def exact_capacitance(self) -> float:
        return self.Lx * self.Ly / self.h

    def middle_surface(self):
        def plane(p):
            return p[:, 2].copy(), np.tile([0.0, 0.0, 1.0], (len(p), 1))
        return plane, "true"

    def parametric_surface(self):
        """(xi1, xi2) in [-1, 1]^2 -> the middle plane z = 0 at (Lx xi1 / 2, Ly xi2 / 2), normal e_z."""
        def plane(xi):
            X = np.column_stack([self.Lx / 2 * xi[:, 0], self.Ly / 2 * xi[:, 1], np.zeros(len(xi))])
            return X, np.tile([0.0, 0.0, 1.0], (len(xi), 1))
        return plane

    def exact_plate_deflection(self, E: float, nu: float, q: float, points: np.ndarray, t: float | None = None,
                               shear_correction: float = 5.0 / 6.0, terms: int = 199) -> np.ndarray:
        """Deflection (along the load) of the Reissner-Mindlin plate with hard simple supports on all
        four edges (w = 0, no rotation along the edge) under a uniform load q per area, at points
        (n, 2): Navier's series for Kirchhoff, w_K = 16 q / (pi^6 D) sum_{m,n odd} s_m s_n / (m n
        (m^2/Lx^2 + n^2/Ly^2)^2), plus the shear part M_K / (k G t) with the moment sum M_K = -D
        Laplace(w_K) (the Kirchhoff-Mindlin relation of simply supported polygonal plates; Wang,
        Reddy & Lee, Shear Deformable Beams and Plates, 2000, Sect. 6.2). The series' tail is
        below 1e-8 relative with the default 199 terms per direction."""
        t = self.h if t is None else t
        D = E * t ** 3 / (12 * (1 - nu ** 2))
        G = E / (2 * (1 + nu))
        x = np.asarray(points)[:, 0] + self.Lx / 2
        y = np.asarray(points)[:, 1] + self.Ly / 2
        odd = np.arange(1, terms + 1, 2, dtype=float)
        sx = np.sin(np.pi * np.outer(x, odd) / self.Lx)   # (points, m)
        sy = np.sin(np.pi * np.outer(y, odd) / self.Ly)
        k2 = (odd[:, None] / self.Lx) ** 2 + (odd[None, :] / self.Ly) ** 2
        mn = odd[:, None] * odd[None, :]
        kirchhoff = 16 * q / (np.pi ** 6 * D) * np.einsum("pm,pn,mn->p", sx, sy, 1 / (mn * k2 ** 2))
        moment_sum = 16 * q / np.pi ** 4 * np.einsum("pm,pn,mn->p", sx, sy, 1 / (mn * k2))
        return kirchhoff + moment_sum / (shear_correction * G * t)

    def exact_mean_drift_over_h(self) -> float:
        return 0.0

    def kappa_h(self) -> float:
        return 0.0


SHELL = Slab
