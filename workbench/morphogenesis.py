"""The morphogenesis stage: a gastrulation load path and what it is measured by (docs/theory.md §7,
Sect. 5).

``morphogenesis(scene, mesh=..., frames=..., active_strain=...) -> Morphogenesis`` ramps the active
strain to the scene's amplitudes with
:func:`workbench.mechanics.solve_load_path` and records, per converged step, next to the mechanics'
own record:
- VFI: the invagination depth, the inward displacement (along -N) of the apical (outer) surface
  point on the ventral midline at z = center_z, in µm and divided by h;
- GBE: the posterior tip of the germ band, the apical ventral-midline point at the posterior edge
  of the region (z = center_z - length/2): its deformed z as % of egg length from the posterior
  pole (0 %) to the anterior pole (100 %); and the band's own elongation, the change of length of
  its apical ventral midline, beside the elongation its active strain alone asks for.
The furrow profile (VFI) is the deformed outer and inner curves of the cross-section z = center_z
over 90 degrees about the ventral midline. A completed path checks its bulk quadrature: how far one
Newton step at an order two higher moves the depth or the tip (:func:`check_quadrature`,
docs/theory.md §7.7).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import MechanicsError, SceneError
from .mechanics import (State, build_problem, check_start, contact_ramp, load_state, quadrature_step,
                        solve_load_path)
from .sampling import evaluate_at
from .scene import ACTIVE_AMPLITUDES

if TYPE_CHECKING:  # pragma: no cover
    from .active import ActiveStrain
    from .frames import Frames
    from .mechanics import LoadPath, Problem
    from .meshing import MeshResult
    from .pipeline import Results

__all__ = ["Morphogenesis", "morphogenesis", "invagination_depth", "posterior_tip", "band_midline", "band_elongation",
           "germ_band", "furrow_profile", "LivePath", "LiveAnswer"]

VENTRAL = math.pi  # the ventral midline: theta = pi (x < 0, y = 0); the slit is the dorsal half-plane


def _probe(geometry, theta, z0):
    """A point just inside the outer surface (evaluating off the face: see the README) and the
    outward normal there; the displacement is continuous, so any element containing it will do."""
    return geometry.outer_surface_point(theta, z0, inset=geometry.h / 200)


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
    z_post, z_ant = g.egg_extent()
    length = z_ant - z_post
    z_new = point[2] + u[2]
    return {"posterior_tip_percent_el": 100 * (z_new - z_post) / length,
            "posterior_tip_reference_percent_el": 100 * (point[2] - z_post) / length,
            "posterior_tip_shift_um": float(u[2])}


def band_midline(scene, count: int = 101) -> np.ndarray:
    """``count`` points (count, 3) along the germ band's apical ventral midline: theta = pi, z over
    the region's length, just inside the outer surface (as the posterior tip)."""
    half = scene.active.region[1] / 2
    return np.array([_probe(scene.geometry, VENTRAL, float(z))[0]
                     for z in scene.active.center_z + np.linspace(-half, half, count)])


def band_elongation(problem, scene, count: int = 101) -> dict:
    """The germ band's own elongation along AP: the deformed length L of its apical ventral
    midline (theta = pi, z over the region's length; evaluated just inside the outer surface, as
    the tip) against the reference length L0, ``band_elongation_percent`` = 100 (L/L0 - 1); and
    ``band_free_elongation_percent`` = 100 (int |Fa t| ds / L0 - 1), t the curve's unit tangent:
    the elongation the active strain alone asks for (Fm = I), which the membrane, the yolk and the
    tissue around the band take back in part. The curve's ends are the region's edges, where
    chi = 1/2 (docs/theory.md §7), so the free elongation is below 100 alpha_z. ``count`` points:
    a chord of arc ds on curvature kappa is short by (kappa ds)^2 / 24 of it, below 1e-4 on the
    bean's ventral midline (ds ~ 2 µm, radii of curvature >= 60 µm there), nearly the same for L
    and L0."""
    points = band_midline(scene, count)
    u = evaluate_at(problem.mesh, problem.displacement, points)
    if not np.isfinite(u).all():  # pragma: no cover - the probes lie inside the shell by construction
        raise MechanicsError(f"the germ band's midline leaves the mesh at {int((~np.isfinite(u).all(axis=1)).sum())} "
                             "of its points")
    chords = np.diff(points, axis=0)
    lengths = np.linalg.norm(chords, axis=1)
    reference = float(lengths.sum())
    deformed = float(np.linalg.norm(np.diff(points + u, axis=0), axis=1).sum())
    # |Fa t| at the chords' midpoints (Fa is smooth: chi is a sigmoid)
    Fa = evaluate_at(problem.mesh, problem.active.Fa, 0.5 * (points[1:] + points[:-1])).reshape(-1, 3, 3)
    tangents = chords / lengths[:, None]
    free = float((np.linalg.norm(np.einsum("kij,kj->ki", Fa, tangents), axis=1) * lengths).sum())
    return {"band_reference_length_um": reference, "band_length_um": deformed,
            "band_elongation_percent": 100 * (deformed / reference - 1),
            "band_free_elongation_percent": 100 * (free / reference - 1)}


def germ_band(problem, scene) -> dict:
    """The GBE's per-step measures: the posterior tip and the band's own elongation."""
    return {**posterior_tip(problem, scene), **band_elongation(problem, scene)}


def furrow_profile(problem, scene, count: int = 61, half_angle_deg: float = 45.0) -> list:
    """Rows (theta_deg, side, x, y, x_deformed, y_deformed, inward displacement) of the outer
    (apical) and inner (basal) curves of the cross-section z = center_z."""
    g = scene.geometry
    z0 = scene.active.center_z
    rows = []
    for side, inset in (("apical", g.h / 200), ("basal", g.h - g.h / 200)):
        thetas = VENTRAL + np.radians(np.linspace(-half_angle_deg, half_angle_deg, count))
        points, normals = zip(*(g.outer_surface_point(t, z0, inset=inset) for t in thetas))
        points, normals = np.array(points), np.array(normals)
        u = evaluate_at(problem.mesh, problem.displacement, points)
        for t, p, n, d in zip(thetas, points, normals, u):
            q = p + d
            rows.append({"theta_deg": math.degrees(t), "side": side, "x": p[0], "y": p[1],
                         "x_deformed": q[0], "y_deformed": q[1], "inward_um": float(-d @ n)})
    return rows


@dataclass(frozen=True)
class Morphogenesis:
    """A load path's record (``steps``), its converged states, the furrow profile (VFI) and, if it
    stopped early, the error; ``problem`` is the workspace that computed it (restore a state into it
    to draw or probe that state)."""

    path: "LoadPath | None"
    problem: "Problem"
    active: "ActiveStrain"
    profile: tuple = ()
    error: "MechanicsError | None" = None
    quadrature_check: dict = field(default_factory=dict)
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
        out = {"active": {**self.active.summary(), "targets": dict(self.problem.targets)},
               "ndof_mechanics": self.problem.fes.ndof,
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
            out["max_penetration_quadrature_um"] = max(s["max_penetration_quadrature_um"] for s in steps)
            out["contact_ramp_um"] = contact_ramp(self.problem.spec, self.problem.geometry)
            out["contact_mean_gap_um"] = last["contact_mean_gap_um"]
        for key in ("invagination_depth_um", "invagination_depth_over_h", "posterior_tip_percent_el",
                    "posterior_tip_reference_percent_el", "posterior_tip_shift_um", "band_reference_length_um",
                    "band_length_um", "band_elongation_percent", "band_free_elongation_percent"):
            if key in last:
                out[key] = last[key]
        if self.quadrature_check:
            out["quadrature_check"] = dict(self.quadrature_check)
        if self.error is not None:
            out["error"] = str(self.error)
        return out

    def warnings(self) -> list[str]:
        out = []
        worst = min(s["min_det_F"] for s in self.steps)
        if worst < DET_F_WARNING:
            out.append(f"det F falls to {worst:.3g} (below {DET_F_WARNING:g}): an element is close to inverting; "
                       "the result depends on the mesh there (refine it, or use the neo-Hookean material)")
        if self.problem.has_contact:
            deepest = max(s["max_penetration_um"] for s in self.steps)
            held = max(s["max_penetration_quadrature_um"] for s in self.steps)
            tolerance = self.problem.contact_tolerance
            if held > tolerance:
                out.append(f"the shell goes {held:.3g} µm beyond the vitelline membrane at the contact's quadrature "
                           f"points, more than the allowed {tolerance:.3g} µm (mechanics.contact_tolerance): raise "
                           f"mechanics.penalty (now {self.problem.penalty:.4g} Pa/µm)")
            elif deepest > tolerance:
                # the penalty holds the points it acts at, and the surface goes further out between
                # them: too few points at the order-2p rule; with more, the P2 surface against a
                # membrane as curved as its triangles are large (docs/theory.md §7.8)
                worst = max(self.steps, key=lambda s: s["max_penetration_um"])
                bonus = self.problem.spec.contact_quadrature_bonus
                where = ", ".join(f"{c:.1f}" for c in worst["furthest_point_um"])
                advice = ("raise mechanics.contact_quadrature_bonus (now 0; at 8 the quadrature points see where "
                          "the surface goes furthest)" if bonus == 0 else
                          f"refine the mesh where the shell presses there (mechanics.contact_quadrature_bonus is "
                          f"{bonus}: the P2 surface does not follow the membrane's curvature there)")
                out.append(f"the shell goes {deepest:.3g} µm beyond the vitelline membrane between the contact's "
                           f"quadrature points (on {worst['triangles_beyond_tolerance']} surface triangles, furthest "
                           f"at ({where}) µm at load {worst['load']:.3g}), more than the allowed {tolerance:.3g} µm "
                           f"(mechanics.contact_tolerance); at the quadrature points, where the penalty acts, "
                           f"{held:.3g} µm: {advice} (docs/theory.md §7.8)")
            # the other side of the same tolerance: a wide contact ramp holds the tissue off the membrane
            # (docs/theory.md §7.8)
            inside = -min(s["contact_mean_gap_um"] for s in self.steps)
            if inside > tolerance:
                out.append(f"the tissue rests {inside:.3g} µm inside the vitelline membrane where it presses on it "
                           f"(the pressure-weighted mean gap), more than the allowed {tolerance:.3g} µm "
                           f"(mechanics.contact_tolerance): narrow mechanics.contact_ramp (now "
                           f"{contact_ramp(self.problem.spec, self.problem.geometry):.3g} µm)")
        check = self.quadrature_check
        if check and abs(check["relative_change"]) > QUADRATURE_WARNING:
            extra = check["quadrature_bonus"] - self.problem.spec.quadrature_bonus  # (check_quadrature's extra_order)
            out.append(f"the bulk quadrature is not converged: at order +{extra} (mechanics.quadrature_bonus = "
                       f"{check['quadrature_bonus']}) one Newton step moves {check['output']} from "
                       f"{check['value']:.4g} to {check['value'] + check['change']:.4g} "
                       f"({100 * check['relative_change']:+.1f} %); raise mechanics.quadrature_bonus "
                       "(docs/theory.md §7.7)")
        return out


# min det F below this is reported: a tenfold local volume loss is far outside the tissue's range
DET_F_WARNING = 0.1
# a quadrature check that moves the output by more than this is reported: issue #11's bar for a
# converged discretization (5 %)
QUADRATURE_WARNING = 0.05
# outputs below this fraction of h are compared to it instead (µm: a nanometre-sized output's
# relative change means nothing)
QUADRATURE_FLOOR = 1e-3
# the output the quadrature check follows, per kind of active strain: its measure and its key (the
# tip alone, not the band's elongation along its whole midline that germ_band adds)
QUADRATURE_OUTPUT = {"vfi": (invagination_depth, "invagination_depth_um"),
                     "gbe": (posterior_tip, "posterior_tip_shift_um")}


def check_quadrature(problem, scene, extra_order: int = 2) -> dict:
    """How far the scene's output moves when the bulk quadrature is ``extra_order`` higher, to
    first order (one Newton step, :func:`~workbench.mechanics.quadrature_step`; docs/theory.md
    §7.7): the output's name, its value, the change, the change relative to the value (or to
    1e-3 h where the value is smaller), the finer quadrature_bonus and the seconds it took."""
    t0 = time.perf_counter()
    measure, name = QUADRATURE_OUTPUT[scene.active.kind]
    value = measure(problem, scene)[name]
    finer = quadrature_step(problem, scene, extra_order)
    change = measure(finer, scene)[name] - value
    # relative to the output, or to 1e-3 h where the output is smaller (a path that barely moves
    # the tissue: no warning for a change of a few nanometres)
    scale = max(abs(value), QUADRATURE_FLOOR * scene.geometry.h)
    return {"output": name, "value": value, "change": change, "relative_change": change / scale,
            "quadrature_bonus": finer.spec.quadrature_bonus, "seconds": time.perf_counter() - t0}


def morphogenesis(scene: Any, *, mesh: "MeshResult", frames: "Frames", active_strain: "ActiveStrain",
                  progress: bool = True, raise_on_failure: bool = False) -> Morphogenesis:
    """Build the Lagrangian, ramp the amplitudes to the scene's values, measure. A path that stops
    early keeps its record and last converged state (``error``), unless ``raise_on_failure``."""
    t0 = time.perf_counter()
    targets = {name: scene.amplitude(name) for name in ACTIVE_AMPLITUDES[scene.active.kind]}
    problem = build_problem(mesh.mesh, active_strain, scene, targets=targets, normal=frames.normal)
    measure = _measure(scene)
    timings = {"mechanics_build": time.perf_counter() - t0}
    path, error = None, None
    # mechanics.resume_from: a stopped run's last converged state, continued to the targets
    start = None
    if scene.mechanics.resume_from:
        start = load_state(scene.mechanics.resume_from)
        try:
            check_start(problem, start)
        except MechanicsError as exc:  # a state of another mesh, order or set of amplitudes
            raise SceneError(f"mechanics.resume_from = {scene.mechanics.resume_from!r}: {exc}") from None
    try:
        path = solve_load_path(problem, progress=progress, extra=lambda p: measure(p, scene), start=start)
    except MechanicsError as exc:
        if raise_on_failure:
            raise
        error = exc
        problem.restore(exc.last_converged)
    timings["load_path"] = time.perf_counter() - t0 - timings["mechanics_build"]
    profile = tuple(furrow_profile(problem, scene)) if scene.active.kind == "vfi" else ()
    # at the end state of a completed path only (a stopped one is not an equilibrium of the targets)
    check = check_quadrature(problem, scene) if error is None else {}
    if check:
        timings["quadrature_check"] = check["seconds"]
    return Morphogenesis(path=path, problem=problem, active=active_strain, profile=profile, error=error,
                         quadrature_check=check, timings=timings)


def _measure(scene):
    return invagination_depth if scene.active.kind == "vfi" else germ_band


def _stage_keys(scene) -> dict:
    from .stages import cache_key, closure

    keys: dict = {}
    for name in closure(scene.needs, scene):
        keys[name] = cache_key(name, scene, keys)
    return keys


def _changes_besides_amplitudes(base, scene) -> list[str]:
    """What, besides the amplitudes, ``scene`` changes from ``base`` that the mechanics depends on
    (the keys it reads, or a whole stage it needs): empty when a warm start from ``base``'s states is
    the same problem."""
    a, b = _stage_keys(base), _stage_keys(scene)
    if "morphogenesis" not in a or "morphogenesis" not in b:
        return ["needs (no morphogenesis stage)"]
    (reads_a, deps_a), (reads_b, deps_b) = a["morphogenesis"], b["morphogenesis"]
    changed = []
    for (key, va), (_, vb) in zip(reads_a, reads_b):
        if key.startswith("amplitudes.") or va == vb:
            continue
        if dataclasses.is_dataclass(va) and type(va) is type(vb):  # name the fields, quote the values
            changed += [f"{key}.{f.name} = {getattr(va, f.name)!r} -> {getattr(vb, f.name)!r}"
                        for f in dataclasses.fields(va) if getattr(va, f.name) != getattr(vb, f.name)]
        else:
            changed.append(f"{key} = {va!r} -> {vb!r}")
    if len(reads_a) != len(reads_b):
        changed.append("the keys the mechanics reads")
    if deps_a != deps_b and not changed:
        changed.append("the mesh, potentials or active strain (a stage the mechanics needs)")
    return changed


@dataclass(frozen=True)
class LiveAnswer:
    """One amplitude change answered by :meth:`LivePath.solve`: the record of its last converged
    state (as a load path's step, with the depth or tip), the state, where it started from, the
    increments it took and its wall time."""

    record: dict
    state: "State"
    start_amplitudes: dict
    increments: int
    seconds: float
    path: "LoadPath | None"  # None: the state was solved already (no increment)


# the live answer's Newton keeps its tangent while each step cuts the residual by this factor or more
# (Problem.tangent_reuse: a chord step instead of an assembly and a factorization)
LIVE_TANGENT_REUSE = 0.5


class LivePath:
    """A solved load path that answers amplitude changes from its nearest converged state (a warm
    start, :meth:`workbench.mechanics.Problem.warm_start`) instead of re-ramping from the reference
    configuration: what an amplitude slider needs (docs/theory.md §7.5).

    ``LivePath(results)`` takes a :func:`workbench.pipeline.run_scene` result with the
    morphogenesis stage; ``solve(scene)`` takes the same scene with other amplitudes and walks from
    the nearest solved state to them in increments no longer than the scene's own load step; every
    state it converges is kept for later answers, and the workspace (``morphogenesis.problem``)
    holds the answer's state afterwards, as a scrubbed state would be. The answer is an
    equilibrium of the same discrete problem (tested against the cold path); on a stable, unique
    branch it is the same state. A scene that changes more than the amplitudes (h, the mesh, the
    material) is refused: re-run it with ``run_scene``."""

    def __init__(self, results: "Results"):
        morph = results.morphogenesis
        if morph is None:
            raise ValueError("LivePath needs a result with the morphogenesis stage (scene.needs)")
        self.scene = results.scene
        self.morphogenesis = morph
        self.states: list = list(morph.states)
        self.records: list = list(morph.steps) if morph.error is None else [morph.steps[-1]]

    def _scales(self, scene) -> dict:
        """One load step of each amplitude: the base scene's |target| / steps (the new scene's where
        the base leaves the amplitude at 0)."""
        steps = self.scene.mechanics.steps
        out = {}
        for name in self.morphogenesis.problem.active.parameters:
            size = abs(self.morphogenesis.problem.targets.get(name, 0.0)) or abs(scene.amplitude(name))
            if size > 0:
                out[name] = size / steps
        return out

    def nearest(self, targets: dict, scales: dict) -> tuple[int, float]:
        """The index of the solved state nearest to ``targets`` and its distance in load steps."""
        def distance(state):
            return max((abs(state.amplitudes.get(n, 0.0) - targets.get(n, 0.0)) / s for n, s in scales.items()),
                       default=0.0)

        distances = [distance(st) for st in self.states]
        best = int(np.argmin(distances))
        return best, distances[best]

    def _behind(self, start, targets: dict, scales: dict):
        """The solved state nearest behind ``start`` on the straight line from it to ``targets``
        (the first step's secant predictor), relabelled with its load on that line (< 0); None if
        no solved state lies on the line (to 1e-9 of its length, in load steps)."""
        names = list(scales)
        a0 = np.array([start.amplitudes.get(n, 0.0) / scales[n] for n in names])
        d = np.array([targets.get(n, 0.0) / scales[n] for n in names]) - a0
        if not d @ d > 0:
            return None
        best = None
        for state in self.states:
            q = np.array([state.amplitudes.get(n, 0.0) / scales[n] for n in names]) - a0
            lam = float(q @ d / (d @ d))
            on_line = np.linalg.norm(q - lam * d) <= 1e-9 * np.linalg.norm(d)
            if lam < 0 and on_line and (best is None or lam > best[0]):
                best = (lam, state)
        if best is None:
            return None
        return State(vector=best[1].vector, load=best[0], amplitudes=best[1].amplitudes)

    def solve(self, scene, progress: bool | Any = False) -> LiveAnswer:
        """Equilibrium at ``scene``'s amplitudes, from the nearest solved state. Raises ValueError if
        ``scene`` changes more than the amplitudes, and :class:`MechanicsError` (keeping what
        converged) if the path stops."""
        changed = _changes_besides_amplitudes(self.scene, scene)
        if changed:
            raise ValueError(f"scene {scene.name!r} changes {', '.join(changed)} from {self.scene.name!r}, "
                             "not only the amplitudes: run it with run_scene (a new mechanics problem)")
        t0 = time.perf_counter()
        base = self.morphogenesis.problem
        targets = scene.active_targets()
        scales = self._scales(scene)
        index, distance = self.nearest(targets, scales)
        start = self.states[index]
        if distance < 1e-9:  # solved already (to round-off of the slider's grid): put it in place
            self.morphogenesis.problem.restore(start)
            return LiveAnswer(record=self.records[index], state=start, start_amplitudes=dict(start.amplitudes),
                              increments=0, seconds=time.perf_counter() - t0, path=None)
        increments = max(1, math.ceil(distance - 1e-9))
        problem, origin = base.warm_start(targets, start)
        problem = dataclasses.replace(problem, tangent_reuse=LIVE_TANGENT_REUSE)
        measure = _measure(scene)
        try:
            path = solve_load_path(problem, steps=increments, progress=progress, start=origin,
                                   behind=self._behind(start, targets, scales), extra=lambda p: measure(p, scene),
                                   start_record=self.records[index])
        except MechanicsError as exc:
            if exc.last_converged.load > 0:  # it got somewhere: keep that
                self.states.append(exc.last_converged)
                self.records.append(exc.history[-1])
            raise
        self.states.extend(path.states[1:])
        self.records.extend(path.steps[1:])
        return LiveAnswer(record=path.steps[-1], state=path.states[-1], start_amplitudes=dict(start.amplitudes),
                          increments=increments, seconds=time.perf_counter() - t0, path=path)
