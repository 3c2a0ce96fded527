"""The active-strain stage: the stress-free strain Fa of Drosophila gastrulation (docs/theory.md §7,
Sect. 5).

``active_strain(scene, thickness_potential=..., frames=..., ...) -> ActiveStrain``: Fa as a
CoefficientFunction of the cached potentials and of one NGSolve ``Parameter`` per amplitude, so load
steps and sliders only call ``Parameter.Set`` (nothing is rebuilt or re-solved). The amplitudes'
values are not part of the result: a load path sets them from its own end values
(:meth:`ActiveStrain.set_amplitudes`), so cached results shared between runs never carry one run's
amplitudes into another.

Forms
- reduced (Sect. 5.2), times the indicator chi:  Fa_VFI = I + chi alpha_ac V3 V1(x)V1,
  Fa_GBE = I + chi (alpha_theta V1(x)V1 + alpha_z V2(x)V2), with (V1, V2, n0) the frame of V3.
- full (Eqs. 41-44): a map xi -> xi_bar of the electric coordinates (xi1, xi2, xi3) = (V_theta, V_z, V3),
  VFI  xi1_bar = xi1 + alpha_ac chi (2 xi3/h) m(xi1),
  GBE  xi1_bar = xi1 + alpha_theta chi (xi1 - pi), xi2_bar = xi2 + alpha_z chi (xi2 - z_c),
  and Fa = sum_m dx/dxi_m (x) grad xi_m (Eq. 38). Approximation used: to first order in the
  displacement of the coordinates, dx/dxi_bar at xi_bar is the covariant basis at xi, so
  Fa = G (dxi_bar/dxi) G^-1 = I + sum_ij (D - I)_ij g_i (x) g^j with D = dxi_bar/dxi, G = (g_1 g_2 g_3)
  of Eq. 31. D is exact (the derivatives of chi and m are written out). The GBE maps are centred on
  the region (the paper's (1 + alpha) V scales about V = 0; only D enters Fa, and D differs from
  the paper's by the chi-derivative terms alone, which vanish inside the region).

Apico-basal elongation (VFI, both forms, optional): + chi alpha_ab n0(x)n0, the cells of the region
lengthened by 1 + alpha_ab along the thickness direction n0 (the paper's other driver of the
furrow, Sect. 5.1; alpha_ab = 0 by default).

Indicator chi = B(phi; w/2, e_phi) B(z - z_c; L/2, e_z) with B(s; c, e) = sigmoid((c - |s|)/e): a
regularized level set of the region (value 1/2 on its edge, 1 inside, 0 outside). phi is the angle
from the ventral midline: V_theta - pi in the full form (the slit is the dorsal half-plane theta = 0),
atan2(y, -x) of the reference position in the reduced form (which solves V3 only), z is V_z or z.
Cell function m(theta) = (theta - pi) + beta (w_c / 2 pi) sin(2 pi (theta - pi)/w_c): unit slope
(one wedge over the region, bending the sheet) modulated per cell of angular width w_c, so that
m' = 1 + beta cos(...) constricts most at the cell centres and least (1 - beta) at the junctions.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping

from .frames import outer
from .scene import ACTIVE_AMPLITUDES

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import CoefficientFunction, Parameter

    from .basis import Basis
    from .frames import Frames
    from .potentials import LaplaceSolution, ThicknessPotential

__all__ = ["ActiveStrain", "active_strain", "homogeneous", "box", "cell_function"]


def sigmoid(t):
    from ngsolve import exp
    return 1.0 / (1.0 + exp(-t))


def box(s, half_width: float, edge: float):
    """B(s) = sigmoid((c - |s|)/e) and dB/ds (closed form; |s| is smooth where B' is ~ 0)."""
    from ngsolve import IfPos
    abs_s = IfPos(s, s, -s)
    value = sigmoid((half_width - abs_s) / edge)
    sign = IfPos(s, 1.0, -1.0)
    return value, -sign * value * (1.0 - value) / edge


def cell_function(theta, width: float, contrast: float):
    """m and m' of the module docstring (theta, width in radians)."""
    from ngsolve import cos, sin
    k = 2 * math.pi / width
    s = theta - math.pi
    return s + contrast * sin(k * s) / k, 1.0 + contrast * cos(k * s)


@dataclass(frozen=True)
class ActiveStrain:
    """Fa (3x3 CF), the indicator chi and one Parameter per amplitude (their values are set by the
    load path or a slider, never stored here)."""

    Fa: "CoefficientFunction"
    indicator: "CoefficientFunction"
    parameters: Mapping[str, "Parameter"]
    kind: str
    form: str
    region: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def set_amplitudes(self, values: Mapping[str, float]) -> None:
        """Set every amplitude Parameter (a name missing from ``values`` is set to 0)."""
        unknown = set(values) - set(self.parameters)
        if unknown:
            raise KeyError(f"amplitudes {sorted(unknown)} are not those of this active strain "
                           f"({', '.join(self.parameters)})")
        for name, p in self.parameters.items():
            p.Set(float(values.get(name, 0.0)))

    def amplitudes(self) -> dict:
        return {name: p.Get() for name, p in self.parameters.items()}

    def summary(self) -> dict:
        return {"kind": self.kind, "form": self.form, **self.region}


def homogeneous(matrix) -> ActiveStrain:
    """A constant Fa = I + load (A - I) (the patch test), driven by one Parameter ``load`` (its end
    value 1)."""
    from ngsolve import CF, Id, Parameter
    load = Parameter(0.0)
    a = CF(tuple(float(v) for row in matrix for v in row), dims=(3, 3))
    return ActiveStrain(Fa=Id(3) + load * (a - Id(3)), indicator=CF(1.0), parameters={"load": load},
                        kind="homogeneous", form="constant")


def active_strain(scene: Any, *, thickness_potential: "ThicknessPotential", frames: "Frames",
                  basis: "Basis | None" = None, angular_potential: "LaplaceSolution | None" = None,
                  axial_potential: "LaplaceSolution | None" = None) -> ActiveStrain:
    """Fa of the scene's ``[active]`` section (module docstring); ``basis`` and the angular and axial
    potentials are needed by the full form only."""
    from ngsolve import CF, Id, Parameter, atan2, x, y, z

    t0 = time.perf_counter()
    a = scene.active
    h = scene.geometry.h
    width_deg, length = a.region
    params = {name: Parameter(0.0) for name in ACTIVE_AMPLITUDES[a.kind]}
    if a.form == "full":
        theta, axial = angular_potential.value, axial_potential.value
        phi = theta - math.pi
    else:
        theta, axial = atan2(y, -x) + math.pi, z
        phi = atan2(y, -x)
    b_phi, db_phi = box(phi, math.radians(width_deg) / 2, math.radians(a.edge_deg))
    b_z, db_z = box(axial - a.center_z, length / 2, a.edge_length)
    chi = b_phi * b_z
    V3 = thickness_potential.gf
    if a.form == "reduced":
        V1, V2 = frames.tangent1, frames.tangent2
        if a.kind == "vfi":
            Fa = Id(3) + chi * params["alpha_ac"] * V3 * outer(V1, V1)
        else:
            Fa = Id(3) + chi * (params["alpha_theta"] * outer(V1, V1) + params["alpha_z"] * outer(V2, V2))
    else:
        g_lo = basis.covariant     # g_1, g_2, g_3
        g_up = basis.contravariant  # g^1 = grad V_theta, g^2 = grad V_z, g^3 = grad V3
        chi_1, chi_2 = db_phi * b_z, b_phi * db_z  # d chi / d xi1, d chi / d xi2
        if a.kind == "vfi":
            m, dm = cell_function(theta, math.radians(a.cell_width_deg), a.cell_contrast)
            al = params["alpha_ac"]
            row1 = (al * (2 * V3 / h) * (chi * dm + chi_1 * m) * g_up[0]
                    + al * (2 * V3 / h) * chi_2 * m * g_up[1] + al * (2 / h) * chi * m * g_up[2])
            Fa = Id(3) + outer(g_lo[0], row1)
        else:
            at, az = params["alpha_theta"], params["alpha_z"]
            s1, s2 = theta - math.pi, axial - a.center_z
            row1 = at * (chi + chi_1 * s1) * g_up[0] + at * chi_2 * s1 * g_up[1]
            row2 = az * chi_1 * s2 * g_up[0] + az * (chi + chi_2 * s2) * g_up[1]
            Fa = Id(3) + outer(g_lo[0], row1) + outer(g_lo[1], row2)
    if a.kind == "vfi":
        Fa = Fa + chi * params["alpha_ab"] * outer(frames.normal, frames.normal)
    region = {"width_deg": width_deg, "length_um": length, "center_z_um": a.center_z,
              "angle_source": "V_theta" if a.form == "full" else "atan2(y, -x)"}
    return ActiveStrain(Fa=Fa.Compile(), indicator=CF(chi).Compile(), parameters=params, kind=a.kind, form=a.form, region=region,
                        timings={"active_strain": time.perf_counter() - t0})
