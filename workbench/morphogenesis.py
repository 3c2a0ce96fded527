"""Stage 5: a gastrulation load path and what it is measured by (SPEC §7, Sect. 5).

``morphogenesis(mesh_result, active, scene) -> Morphogenesis`` ramps the active strain with
:func:`workbench.mechanics.solve_load_path` and records, per converged step, next to the mechanics'
own record:
- VFI: the invagination depth, the inward displacement (along -N) of the apical (outer) surface
  point on the ventral midline at z = center_z, in µm and divided by h;
- GBE: the posterior tip of the germ band, the apical ventral-midline point at the posterior edge
  of the region (z = center_z - length/2): its deformed z as % of egg length from the posterior
  pole (0 %) to the anterior pole (100 %).
The furrow profile (VFI) is the deformed outer and inner curves of the cross-section z = center_z
over 90 degrees about the ventral midline.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .mechanics import build_problem, outer_surface_point, solve_load_path
from .sampling import evaluate_at

VENTRAL = math.pi  # the ventral midline: theta = pi (x < 0, y = 0); the slit is the dorsal half-plane


def egg_extent(geometry) -> tuple[float, float]:
    """z of the posterior and anterior poles of the outer surface."""
    g = geometry
    if g.kind == "bean":
        return -(g.posterior + g.h / 2), g.anterior + g.h / 2
    return -(g.a + g.h / 2), g.a + g.h / 2


def _probe(geometry, theta, z0):
    """A point just inside the outer surface (evaluating off the face: see the README) and the
    outward normal there; the displacement is continuous, so any element containing it will do."""
    return outer_surface_point(geometry, theta, z0, inset=geometry.h / 200)


def invagination_depth(problem, scene) -> dict:
    g = scene.geometry
    point, normal = _probe(g, VENTRAL, scene.active.center_z)
    u = evaluate_at(problem.mesh, problem.displacement, point[None, :])[0]
    depth = float(-u @ normal)
    return {"invagination_depth_um": depth, "invagination_depth_over_h": depth / g.h}


def posterior_tip(problem, scene) -> dict:
    g = scene.geometry
    z_tip = scene.active.center_z - scene.active.region[1] / 2
    point, _ = _probe(g, VENTRAL, z_tip)
    u = evaluate_at(problem.mesh, problem.displacement, point[None, :])[0]
    z_post, z_ant = egg_extent(g)
    length = z_ant - z_post
    z_new = point[2] + u[2]
    return {"posterior_tip_percent_el": 100 * (z_new - z_post) / length,
            "posterior_tip_reference_percent_el": 100 * (point[2] - z_post) / length,
            "posterior_tip_shift_um": float(u[2])}


def furrow_profile(problem, scene, count: int = 61, half_angle_deg: float = 45.0) -> list:
    """Rows (theta_deg, side, x, y, x_deformed, y_deformed, inward displacement) of the outer
    (apical) and inner (basal) curves of the cross-section z = center_z."""
    g = scene.geometry
    z0 = scene.active.center_z
    rows = []
    for side, inset in (("apical", g.h / 200), ("basal", g.h - g.h / 200)):
        thetas = VENTRAL + np.radians(np.linspace(-half_angle_deg, half_angle_deg, count))
        points, normals = zip(*(outer_surface_point(g, t, z0, inset=inset) for t in thetas))
        points, normals = np.array(points), np.array(normals)
        u = evaluate_at(problem.mesh, problem.displacement, points)
        for t, p, n, d in zip(thetas, points, normals, u):
            q = p + d
            rows.append({"theta_deg": math.degrees(t), "side": side, "x": p[0], "y": p[1],
                         "x_deformed": q[0], "y_deformed": q[1], "inward_um": float(-d @ n)})
    return rows


@dataclass
class Morphogenesis:
    path: object          # mechanics.LoadPath (steps = the per-step record, states = converged vectors)
    problem: object
    active: object
    profile: list = field(default_factory=list)
    error: object = None  # a MechanicsError if the path stopped early
    timings: dict = field(default_factory=dict)

    @property
    def states(self) -> list:
        """The converged states (only the last one if the path stopped early)."""
        return self.path.states if self.path is not None else [self.error.last_converged]

    @property
    def steps(self) -> list:
        return self.path.steps if self.path is not None else self.error.history

    def summary(self) -> dict:
        steps = self.steps
        last = steps[-1]
        out = {"active": self.active.summary(), "ndof_mechanics": self.problem.fes.ndof,
               "material": self.problem.spec.material, "formulation": self.problem.spec.formulation,
               "penalty_Pa_per_um": self.problem.penalty,
               "contact_tolerance_um": self.problem.contact_tolerance,
               "completed": self.error is None, "final_load": last["load"],
               "min_det_F": min(s["min_det_F"] for s in steps),
               "newton_iterations_total": sum(s["newton_iterations"] for s in steps),
               "steps": steps}
        if self.problem.has_volume:
            out["max_volume_rel_error"] = max(s["volume_rel_error"] for s in steps)
            out["yolk_pressure_Pa"] = last["yolk_pressure_Pa"]
        if self.problem.has_contact:
            out["max_penetration_um"] = max(s["max_penetration_um"] for s in steps)
        for key in ("invagination_depth_um", "invagination_depth_over_h", "posterior_tip_percent_el",
                    "posterior_tip_reference_percent_el", "posterior_tip_shift_um"):
            if key in last:
                out[key] = last[key]
        if self.error is not None:
            out["error"] = str(self.error)
        return out


def morphogenesis(mesh_result, active, scene, progress: bool = True, raise_on_failure: bool = False,
                  normal=None):
    """Build the Lagrangian, run the load path, measure. A path that stops early keeps its
    record and last converged state (``error``), unless ``raise_on_failure``."""
    from .errors import MechanicsError

    t0 = time.perf_counter()
    problem = build_problem(mesh_result.mesh, active, scene)
    problem.fields["n0"] = normal  # for the tangential flow field in the drawings
    measure = invagination_depth if scene.active.kind == "vfi" else posterior_tip
    timings = {"mechanics_build": time.perf_counter() - t0}
    path, error = None, None
    try:
        path = solve_load_path(problem, progress=progress, extra=lambda p: measure(p, scene))
    except MechanicsError as exc:
        if raise_on_failure:
            raise
        error = exc
        problem.restore(exc.last_converged)
    timings["load_path"] = time.perf_counter() - t0 - timings["mechanics_build"]
    result = Morphogenesis(path=path, problem=problem, active=active, error=error, timings=timings)
    if scene.active.kind == "vfi":
        result.profile = furrow_profile(problem, scene)
    return result
