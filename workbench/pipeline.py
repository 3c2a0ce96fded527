"""Run the stages a scene needs, and only those, caching each by the part of the spec it reads.

Stage keys (frozen dataclasses hash by value):
  mesh                 <- geometry, mesh, order
  thickness_potential  <- mesh key, solver
  frames               <- potential key, frames
  middle_surface       <- frames key, viz.subdivision
so changing an amplitude (or a drawing option) re-uses every mesh and solved potential.
"""
from __future__ import annotations

import time
from collections import Counter, OrderedDict
from dataclasses import dataclass, field

from .scene import closure


class StageCache:
    """A small LRU per stage; ``computed`` counts real computations (for tests and notebooks)."""

    def __init__(self, size: int = 4):
        self.size = size
        self.store: dict[str, OrderedDict] = {}
        self.computed = Counter()

    def get(self, stage, key, compute):
        table = self.store.setdefault(stage, OrderedDict())
        if key in table:
            table.move_to_end(key)
            return table[key], True
        value = compute()
        self.computed[stage] += 1
        table[key] = value
        while len(table) > self.size:
            table.popitem(last=False)
        return value, False

    def clear(self):
        self.store.clear()
        self.computed.clear()


CACHE = StageCache()


# potential stages: (summary name, function name in workbench.potentials)
POTENTIAL_STAGES = {
    "angular_potential": ("theta", "angular_potential"),
    "axial_potential": ("z", "axial_potential"),
    "meridional_potential": ("phi", "meridional_potential"),
}


@dataclass
class Results:
    """What a scene computed; stages it did not need stay None."""

    scene: object
    mesh: object = None
    thickness_potential: object = None
    potentials: dict = field(default_factory=dict)  # summary name -> LaplaceSolution (incl. "thickness")
    frames: object = None
    middle_surface: object = None
    basis: object = None
    deformations: object = None
    active: object = None
    morphogenesis: object = None
    slit_jump: dict | None = None
    timings: dict = field(default_factory=dict)
    cached: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The plain-data summary written to summary.json."""
        s = self.scene
        out = {"scene": s.name, "kind": s.kind, "order": s.order, "stages": list(s.needs),
               "geometry": s.to_dict()["geometry"], "timings": dict(self.timings),
               "cached": dict(self.cached)}
        if self.mesh is not None:
            out["mesh"] = self.mesh.summary()
        if self.thickness_potential is not None:
            tp = self.thickness_potential
            out["ndof"] = tp.ndof
            out["capacitance"] = tp.capacitance
            out["residual"] = tp.residual
        if self.potentials:
            out["potentials"] = {name: sol.summary() for name, sol in self.potentials.items()}
            if self.slit_jump is not None and "theta" in out["potentials"]:
                out["potentials"]["theta"]["jump"] = self.slit_jump
        if self.frames is not None:
            out["frames"] = self.frames.summary()
            out["degenerate_fraction"] = self.frames.degeneracy["fraction"]
        if self.middle_surface is not None:
            out.update(self.middle_surface.summary())
        if self.basis is not None:
            out["basis"] = self.basis.summary()
        if self.deformations is not None:
            out["deformations"] = self.deformations.summary()
        if self.active is not None:
            out["active"] = self.active.summary()
        if self.morphogenesis is not None:
            out.update(self.morphogenesis.summary())
        return out


def _slit_points(scene, count: int = 24):
    """Points on the slit face (y = 0, x > 0) on the nominal middle surface, away from the poles."""
    import numpy as np
    g = scene.geometry
    if g.kind == "annulus":
        r = 0.5 * (g.ri + g.re)
        return np.array([[r, 0.0]]), g.h / 50
    z_minus, z_plus = g.pole_z
    zs = np.linspace(0.9 * z_minus, 0.9 * z_plus, count)
    if g.kind == "bean":
        semi_z = np.where(zs > 0, g.anterior, g.posterior)
        x = g.dorsal * np.sqrt(1 - (zs / semi_z) ** 2)
    else:
        x = g.b * np.sqrt(1 - (zs / g.a) ** 2)
    return np.stack([x, np.zeros_like(zs), zs], axis=1), g.h / 50


def run_scene(scene, cache: StageCache | None = None, progress: bool = True) -> Results:
    """Compute ``scene.needs`` (closed under dependencies) through the stage cache."""
    from . import frames as frames_stage
    from . import potentials as potentials_stage
    from .geometry import mesh_scene

    cache = CACHE if cache is None else cache
    needs = closure(scene.needs, scene.geometry, scene.active)
    res = Results(scene=scene)
    t_start = time.perf_counter()
    if not needs:
        res.timings["total"] = 0.0
        return res

    def stage(name, key, compute, timing_keys):
        value, hit = cache.get(name, key, compute)
        res.cached[name] = hit
        if not hit:
            for k in timing_keys:
                res.timings[k] = res.timings.get(k, 0.0) + value.timings[k]
        return value

    mesh_key = (scene.geometry, scene.mesh, scene.order)
    res.mesh, res.cached["mesh"] = cache.get("mesh", mesh_key, lambda: mesh_scene(scene))
    if not res.cached["mesh"]:
        res.timings["mesh"] = sum(res.mesh.timings.values())

    pot_key = mesh_key + (scene.solver,)
    if "thickness_potential" in needs:
        res.thickness_potential = stage(
            "thickness_potential", pot_key, lambda: potentials_stage.thickness_potential(res.mesh, scene),
            ("assemble", "solve", "capacitance"))
        res.potentials["thickness"] = res.thickness_potential
    for name, (short, function) in POTENTIAL_STAGES.items():
        if name in needs:
            solve = getattr(potentials_stage, function)
            res.potentials[short] = stage(name, pot_key, lambda solve=solve: solve(res.mesh, scene),
                                          ("assemble", "solve"))
    if "angular_potential" in needs:
        points, offset = _slit_points(scene)
        res.slit_jump = potentials_stage.slit_jump(res.potentials["theta"], res.mesh.mesh, points, offset)
    if "face_potentials" in needs:
        pair, hit = cache.get("face_potentials", pot_key,
                              lambda: potentials_stage.face_potentials(res.mesh, scene))
        res.cached["face_potentials"] = hit
        res.potentials.update(pair)
    frame_key = pot_key + (scene.frames,)
    if "frames" in needs:
        res.frames = stage("frames", frame_key,
                           lambda: frames_stage.frames(res.thickness_potential, res.mesh, scene), ("frames",))
    if "middle_surface" in needs:
        from .midsurface import middle_surface
        res.middle_surface = stage(
            "middle_surface", frame_key + (scene.viz.subdivision,),
            lambda: middle_surface(res.thickness_potential, res.frames, res.mesh, scene), ("middle_surface",))
    if "basis" in needs:
        from .basis import full_basis
        names = ("theta", "z") if "angular_potential" in needs else ("V1", "V2")
        coordinates = {n: res.potentials[n] for n in names}
        coordinates["thickness"] = res.thickness_potential
        res.basis = stage("basis", pot_key + ("basis",),
                          lambda: full_basis(coordinates, res.mesh, scene), ("basis",))
    if "elementary_deformations" in needs:
        from .deformations import compare_with_analytic, elementary_deformations
        res.deformations = stage(
            "elementary_deformations", frame_key + ("deformations",),
            lambda: elementary_deformations(res.thickness_potential, res.frames, res.mesh, scene),
            ("deformations",))
        g = scene.geometry
        if g.kind == "ellipsoid" and g.b == g.c:  # the analytic maps need a shell of revolution
            t0 = time.perf_counter()
            res.deformations.comparison = compare_with_analytic(
                res.deformations, res.mesh.mesh, g, {k: [v] for k, v in res.deformations.amplitudes.items()})
            res.timings["comparison"] = time.perf_counter() - t0
    if "active_strain" in needs:
        from .active import active_strain
        active_key = frame_key + (scene.active,)
        res.active = stage("active_strain", active_key,
                           lambda: active_strain(res.thickness_potential, res.frames, res.basis,
                                                 res.potentials, scene), ("active_strain",))
        res.active.targets = {name: scene.amplitude(name) for name in res.active.parameters}
    if "morphogenesis" in needs:
        from .morphogenesis import morphogenesis
        key = active_key + (scene.mechanics, scene.amplitudes)
        res.morphogenesis = stage("morphogenesis", key,
                                  lambda: morphogenesis(res.mesh, res.active, scene, progress=progress,
                                                        normal=res.frames.normal),
                                  ("mechanics_build", "load_path"))
    res.timings["total"] = time.perf_counter() - t_start
    return res
