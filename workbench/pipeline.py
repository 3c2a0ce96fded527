"""Run the stages a scene needs, and only those, through a cache (docs/theory.md §9).

The stages, what they need and what they read are declared in :mod:`workbench.stages`; the cache
key of each result is derived from that declaration (the values the stage reads plus the keys of
the stages it needs), so changing an amplitude re-uses every mesh and solved potential, and
changing the thickness recomputes everything downstream of the mesh. Cached results are immutable;
what belongs to one run (its scene, timings, which stages were cached) lives in :class:`Results`.
"""
from __future__ import annotations

import time
from collections import Counter, OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

from .errors import BudgetError, Interrupted
from .stages import POTENTIALS, STAGES, cache_key, closure

if TYPE_CHECKING:  # pragma: no cover
    from .basis import Basis
    from .deformations import ElementaryDeformations
    from .frames import Frames
    from .meshing import MeshResult
    from .midsurface import MiddleSurface
    from .morphogenesis import Morphogenesis
    from .active import ActiveStrain
    from .potentials import LaplaceSolution, ThicknessPotential
    from .scene import Scene

__all__ = ["StageCache", "CACHE", "Results", "run_scene"]


class StageCache:
    """A small LRU per stage; ``computed`` counts real computations (for tests and notebooks)."""

    def __init__(self, size: int = 4):
        self.size = size
        self.store: dict[str, OrderedDict] = {}
        self.computed = Counter()

    def get(self, stage: str, key, compute: Callable[[], Any]):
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


def _merge(into: dict, part: dict) -> None:
    for k, v in part.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = v


@dataclass
class Results:
    """One run of a scene: the stage results it used (cached ones included), its timings, and
    which stages came from the cache. Stages the scene did not need stay absent (None)."""

    scene: "Scene"
    outputs: dict[str, Any] = field(default_factory=dict)   # stage name -> its result (typed properties below)
    timings: dict[str, float] = field(default_factory=dict)
    cached: dict[str, bool] = field(default_factory=dict)   # stage name -> True if it came from the cache

    # ---- typed access to the stage results
    @property
    def mesh(self) -> "MeshResult | None":
        return self.outputs.get("mesh")

    @property
    def thickness_potential(self) -> "ThicknessPotential | None":
        return self.outputs.get("thickness_potential")

    @property
    def potentials(self) -> "dict[str, LaplaceSolution]":
        """Short name (thickness, theta, z, phi, V1, V2) -> solution, for every potential solved."""
        out = {}
        for name, p in POTENTIALS.items():
            value = self.outputs.get(p.stage)
            if isinstance(value, dict):  # the face-pair stage solves several
                value = value.get(name)
            if value is not None:
                out[name] = value
        return out

    @property
    def slit_jump(self) -> dict | None:
        theta = self.outputs.get("angular_potential")
        return theta.jump if theta is not None else None

    @property
    def frames(self) -> "Frames | None":
        return self.outputs.get("frames")

    @property
    def middle_surface(self) -> "MiddleSurface | None":
        return self.outputs.get("middle_surface")

    @property
    def basis(self) -> "Basis | None":
        return self.outputs.get("basis")

    @property
    def deformations(self) -> "ElementaryDeformations | None":
        return self.outputs.get("elementary_deformations")

    @property
    def active(self) -> "ActiveStrain | None":
        return self.outputs.get("active_strain")

    @property
    def morphogenesis(self) -> "Morphogenesis | None":
        return self.outputs.get("morphogenesis")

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
            out.update(ndof=tp.ndof, capacitance=tp.capacitance, residual=tp.residual)
        exact = {}
        if self.potentials:
            out["potentials"] = {name: sol.summary() for name, sol in self.potentials.items()}
            for name, sol in self.potentials.items():
                errors = out["potentials"][name].get("exact_errors", {})
                if "capacitance_rel" in errors:
                    exact["capacitance_rel"] = errors["capacitance_rel"]
                if "h1_rel" in errors:
                    exact[POTENTIALS[name].field] = {k: errors[k] for k in ("l2_rel", "h1_rel")}
        if self.frames is not None:
            out["frames"] = self.frames.summary()
            out["degenerate_fraction"] = self.frames.degeneracy["fraction"]
        if self.middle_surface is not None:
            part = self.middle_surface.summary()
            exact.update(part.pop("exact_errors", {}))
            out.update(part)
        if exact:
            out["exact_errors"] = exact
        if self.basis is not None:
            out["basis"] = self.basis.summary()
        if self.deformations is not None:
            out["deformations"] = self.deformations.summary()
        if self.active is not None:
            out["active"] = {**self.active.summary(), "targets": s.active_targets()}
        if self.morphogenesis is not None:
            _merge(out, self.morphogenesis.summary())
        if self.outputs.get("shell_mechanics") is not None:
            out["shell"] = self.outputs["shell_mechanics"].summary()
            if self.outputs.get("solid_reference") is not None:
                out["shell"].update(self.outputs["solid_reference"].summary())
        out["warnings"] = self.warnings()
        return out

    def warnings(self) -> list[str]:
        """What this run's own diagnostics say is poorly resolved (also in summary.json)."""
        out = []
        for value in self.outputs.values():
            for v in (value.values() if isinstance(value, dict) else (value,)):
                if hasattr(v, "warnings"):
                    out.extend(v.warnings())
        if self.scene.order == 1 and self.frames is not None:
            out.append("order 1: V3 is linear in each element, so n0 is constant per element and the V3 = 0 "
                       "surface is faceted; the drift and normal statistics then measure the discretization "
                       "(4x the closed-form drift on a one-layer sphere); use order >= 2")
        return out


def run_scene(scene: "Scene", cache: StageCache | None = None, progress: bool | Callable[[float, str], None] = True) -> Results:
    """Compute ``scene.needs`` and what they need, each stage through the cache. ``progress``:
    the load path's progress line on stderr (True), none (False), or ``progress(fraction, text)``."""
    cache = CACHE if cache is None else cache
    res = Results(scene=scene)
    t_start = time.perf_counter()
    keys: dict[str, tuple] = {}
    for name in closure(scene.needs, scene):
        stage = STAGES[name]
        deps = stage.all_needs(scene)
        keys[name] = cache_key(name, scene, keys)
        inputs = {d: res.outputs[d] for d in deps}
        try:
            value, hit = cache.get(name, keys[name], lambda: stage.run(scene, inputs, progress))
        except (KeyboardInterrupt, BudgetError) as exc:
            # nothing of this stage is cached; the caller gets what the run had finished
            res.timings["total"] = time.perf_counter() - t_start
            if isinstance(exc, BudgetError):
                exc.stage, exc.results = name, res
                raise
            interrupted = exc if isinstance(exc, Interrupted) else Interrupted(str(exc) or "interrupted")
            interrupted.stage, interrupted.seconds, interrupted.results = name, res.timings["total"], res
            raise interrupted from None
        res.outputs[name] = value
        res.cached[name] = hit
        if not hit:
            timings = _timings(value)
            if stage.timing is not None:
                res.timings[stage.timing] = res.timings.get(stage.timing, 0.0) + sum(timings.values())
            else:
                for k, v in timings.items():
                    res.timings[k] = res.timings.get(k, 0.0) + v
    res.timings["total"] = time.perf_counter() - t_start
    return res


def _timings(value) -> dict:
    if isinstance(value, dict):  # several results of one stage (the face pairs)
        out: dict = {}
        for v in value.values():
            for k, t in getattr(v, "timings", {}).items():
                out[k] = out.get(k, 0.0) + t
        return out
    return dict(getattr(value, "timings", {}))
