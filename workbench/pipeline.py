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


@dataclass
class Results:
    """What a scene computed; stages it did not need stay None."""

    scene: object
    mesh: object = None
    thickness_potential: object = None
    frames: object = None
    middle_surface: object = None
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
            out["potentials"] = {"thickness": tp.summary()}
        if self.frames is not None:
            out["frames"] = self.frames.summary()
            out["degenerate_fraction"] = self.frames.degeneracy["fraction"]
        if self.middle_surface is not None:
            out.update(self.middle_surface.summary())
        return out


def run_scene(scene, cache: StageCache | None = None) -> Results:
    """Compute ``scene.needs`` (closed under dependencies) through the stage cache."""
    from . import frames as frames_stage
    from .geometry import mesh_scene
    from .midsurface import middle_surface
    from .potentials import thickness_potential

    cache = CACHE if cache is None else cache
    needs = closure(scene.needs)
    res = Results(scene=scene)
    t_start = time.perf_counter()
    if not needs:
        res.timings["total"] = 0.0
        return res

    mesh_key = (scene.geometry, scene.mesh, scene.order)
    res.mesh, res.cached["mesh"] = cache.get("mesh", mesh_key, lambda: mesh_scene(scene))
    if not res.cached["mesh"]:
        res.timings["mesh"] = sum(res.mesh.timings.values())

    pot_key = mesh_key + (scene.solver,)
    if "thickness_potential" in needs:
        res.thickness_potential, hit = cache.get(
            "thickness_potential", pot_key, lambda: thickness_potential(res.mesh, scene))
        res.cached["thickness_potential"] = hit
        if not hit:
            t = res.thickness_potential.timings
            res.timings["assemble"] = t["assemble"]
            res.timings["solve"] = t["solve"]
            res.timings["capacitance"] = t["capacitance"]
    frame_key = pot_key + (scene.frames,)
    if "frames" in needs:
        res.frames, hit = cache.get(
            "frames", frame_key,
            lambda: frames_stage.frames(res.thickness_potential, res.mesh, scene))
        res.cached["frames"] = hit
        if not hit:
            res.timings["frames"] = res.frames.timings["frames"]
    if "middle_surface" in needs:
        res.middle_surface, hit = cache.get(
            "middle_surface", frame_key + (scene.viz.subdivision,),
            lambda: middle_surface(res.thickness_potential, res.frames, res.mesh, scene))
        res.cached["middle_surface"] = hit
        if not hit:
            res.timings["middle_surface"] = res.middle_surface.timings["middle_surface"]
    res.timings["total"] = time.perf_counter() - t_start
    return res
