"""The stages of a run, declared once (docs/theory.md §9).

Each :class:`Stage` names what it computes, the stages it needs, the parts of the scene it reads and
the shell feature it requires. Everything else derives from these declarations: the closure of a
scene's ``needs``, the capability checks made before any meshing, the cache key of every result
(the values it reads plus the keys of what it needs) and the order in which
:func:`workbench.pipeline.run_scene` runs them. A stage sees the scene only through a
:class:`SceneView` of what it declares: reading anything else raises, so a cache key cannot leave
out a value the stage depends on.

Importing this module is cheap: the stage functions are imported when a stage first runs.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

from .shells import FEATURES

if TYPE_CHECKING:  # pragma: no cover
    from .scene import Scene

__all__ = ["Stage", "STAGES", "POTENTIALS", "Potential", "SceneView", "UndeclaredRead", "closure",
           "stage_needs", "cache_key", "PUBLIC_STAGES"]


class UndeclaredRead(AttributeError):
    """A stage read a part of the scene it does not declare (a bug in the declaration)."""


@dataclass(frozen=True)
class Potential:
    """A potential: its stage, its name in drawings and files, its label, and whether the
    convergence study (``study.potential``) can drive it."""

    stage: str
    field: str
    label: str
    study: bool = False


# short name (the key in Results.potentials and summary.json) -> what it is
POTENTIALS = {
    "thickness": Potential("thickness_potential", "V3", "V3", study=True),
    "theta": Potential("angular_potential", "Vtheta", "V_theta", study=True),
    "z": Potential("axial_potential", "Vz", "V_z", study=True),
    "phi": Potential("meridional_potential", "Vphi", "V_phi"),
    "V1": Potential("face_potentials", "V1", "V1"),
    "V2": Potential("face_potentials", "V2", "V2"),
}


def _lazy(module: str, function: str) -> Callable:
    def call(*args, **kwargs):
        return getattr(importlib.import_module(f"workbench.{module}"), function)(*args, **kwargs)
    call.__qualname__ = f"workbench.{module}.{function}"
    return call


@dataclass(frozen=True)
class Stage:
    """One stage. ``compute(scene_view, **needed results)`` returns an immutable result.

    ``reads``: scene fields ("geometry", "order", "mesh", "solver", "frames", "active",
    "mechanics") or single values ("viz.subdivision", "amplitudes.alpha_ac"). ``extra_needs`` adds
    stages that depend on the scene (the basis needs the shell's tangential potentials) and may read
    only what the stage declares. ``timing``: report the result's timings summed under this one name
    (else each of its keys)."""

    name: str
    compute: Callable[..., Any]
    needs: tuple[str, ...] = ()
    reads: tuple[str, ...] = ()
    requires: str | None = None
    extra_needs: Callable[[Any], tuple[str, ...]] | None = None
    takes_progress: bool = False
    timing: str | None = None
    public: bool = True
    doc: str = ""

    def __post_init__(self):
        if self.requires is not None and self.requires not in FEATURES:
            raise ValueError(f"stage {self.name!r} requires unknown feature {self.requires!r}")

    def all_needs(self, scene: "Scene") -> tuple[str, ...]:
        extra = self.extra_needs(SceneView(scene, self)) if self.extra_needs else ()
        return self.needs + tuple(s for s in extra if s not in self.needs)

    def run(self, scene: "Scene", inputs: dict, progress: bool = True):
        kwargs = dict(inputs)
        if self.takes_progress:
            kwargs["progress"] = progress
        return self.compute(SceneView(scene, self), **kwargs)


class SceneView:
    """The parts of a scene a stage declares; anything else raises :class:`UndeclaredRead`."""

    def __init__(self, scene: "Scene", stage: Stage):
        self._scene = scene
        self._stage = stage

    def _allowed(self, name: str) -> bool:
        return name in self._stage.reads

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        reads = self._stage.reads
        if name in reads:
            return getattr(self._scene, name)
        if name == "kind" and "geometry" in reads:
            return self._scene.kind
        fields = tuple(r.split(".", 1)[1] for r in reads if r.startswith(name + "."))
        if fields and name != "amplitudes":
            return _SectionView(getattr(self._scene, name), name, fields, self._stage.name)
        raise UndeclaredRead(f"stage {self._stage.name!r} reads scene.{name} but declares only "
                             f"{', '.join(reads) or 'nothing'}")

    def amplitude(self, name: str, default: float = 0.0) -> float:
        if f"amplitudes.{name}" not in self._stage.reads:
            raise UndeclaredRead(f"stage {self._stage.name!r} reads amplitudes.{name} without declaring it")
        return self._scene.amplitude(name, default)


class _SectionView:
    def __init__(self, section, section_name: str, fields: tuple[str, ...], stage: str):
        self._section, self._name, self._fields, self._stage = section, section_name, fields, stage

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        if name in self._fields:
            return getattr(self._section, name)
        raise UndeclaredRead(f"stage {self._stage!r} reads {self._name}.{name} but declares only "
                             + ", ".join(f"{self._name}.{f}" for f in self._fields))


def _basis_needs(scene) -> tuple[str, ...]:
    return scene.geometry.basis_potentials


def _active_needs(scene) -> tuple[str, ...]:
    # the full forms map the electric coordinates (V_theta, V_z, V3): they need the full basis
    if scene.active.form == "full":
        return ("basis",) + scene.geometry.basis_potentials
    return ()


def _shell_needs(scene) -> tuple[str, ...]:
    # the electric geometry inverts (V1, V2, V3) on the 3D mesh; the exact one needs nothing
    if scene.shell.geometry == "electric":
        return ("mesh", "thickness_potential", "face_potentials")
    return ()


_ACTIVE_AMPLITUDES = ("amplitudes.alpha_ac", "amplitudes.alpha_ab", "amplitudes.alpha_theta", "amplitudes.alpha_z")

STAGES: dict[str, Stage] = {s.name: s for s in (
    Stage("mesh", _lazy("meshing", "mesh_scene"), reads=("geometry", "mesh", "order"), timing="mesh",
          public=False, doc="Netgen mesh of the shell, layers through the thickness, curved at the order"),
    Stage("thickness_potential", _lazy("potentials", "thickness_potential"), needs=("mesh",),
          reads=("geometry", "order", "solver"), doc="V3 = +-h/2 on outer/inner (Eq. 19), capacitance"),
    Stage("angular_potential", _lazy("potentials", "angular_potential"), needs=("mesh",),
          reads=("geometry", "order", "solver"), requires="slit",
          doc="V_theta with its 2 pi jump across the slit (Eq. 27), and the measured jump"),
    Stage("axial_potential", _lazy("potentials", "axial_potential"), needs=("mesh",),
          reads=("geometry", "order", "solver"), requires="poles", doc="V_z = z on the polar faces (Eq. 28)"),
    Stage("meridional_potential", _lazy("potentials", "meridional_potential"), needs=("mesh",),
          reads=("geometry", "order", "solver"), requires="poles",
          doc="V_phi = 0 on pole+, pi on pole- (Eq. 28)"),
    Stage("face_potentials", _lazy("potentials", "face_potentials"), needs=("mesh",),
          reads=("geometry", "order", "solver"), requires="face_pairs", doc="V1, V2 of the face pairs (Eqs. 25-26)"),
    Stage("frames", _lazy("frames", "frames"), needs=("mesh", "thickness_potential"),
          reads=("order", "frames"), requires="3d", doc="n0, tangents V1, V2, duals (Eqs. 20-23)"),
    Stage("middle_surface", _lazy("midsurface", "middle_surface"),
          needs=("mesh", "thickness_potential", "frames"), reads=("geometry", "viz.subdivision"),
          doc="the V3 = 0 surface, its drift and the n0 angle against the true middle surface (Fig. 5)"),
    Stage("basis", _lazy("basis", "full_basis"), needs=("mesh", "thickness_potential"),
          reads=("geometry", "order"), requires="basis", extra_needs=_basis_needs,
          doc="contravariant and covariant bases of three potentials (Eqs. 30-31)"),
    Stage("deformation_fields", _lazy("deformations", "deformation_fields"),
          needs=("mesh", "thickness_potential", "frames"), reads=("order",), public=False,
          doc="electric elongation and bending at unit amplitude and their best-fit displacements"),
    Stage("elementary_deformations", _lazy("deformations", "elementary_deformations"),
          needs=("mesh", "deformation_fields"), reads=("geometry", "amplitudes.alpha_el", "amplitudes.alpha_ben"),
          requires="3d", doc="electric elongation and bending (Eqs. 24-25) against the analytic maps (Eqs. 15-18)"),
    Stage("active_strain", _lazy("active", "active_strain"), needs=("thickness_potential", "frames"),
          reads=("geometry", "active"), requires="vitelline", extra_needs=_active_needs,
          doc="the active strain Fa of VFI or GBE, reduced or full form (Eqs. 38, 41-44)"),
    Stage("morphogenesis", _lazy("morphogenesis", "morphogenesis"),
          needs=("mesh", "frames", "active_strain"), reads=("geometry", "active", "mechanics") + _ACTIVE_AMPLITUDES,
          requires="vitelline", takes_progress=True,
          doc="the load path of F = Fm Fa with contact and yolk (Eqs. 39-40), depth / tip"),
    Stage("shell_mechanics", _lazy("shell_mechanics", "shell_mechanics"), reads=("geometry", "shell"),
          requires="face_pairs", extra_needs=_shell_needs, timing="shell_mechanics",
          doc="Reissner-Mindlin shell on the electric coordinates (Eqs. 32-36): deflection under the load"),
    Stage("solid_reference", _lazy("shell_mechanics", "solid_reference"), needs=("mesh", "shell_mechanics"),
          reads=("geometry", "shell"), requires="face_pairs", timing="solid_reference",
          doc="the same body as a 3D linear-elastic solid, and the shell's difference from it"),
)}

PUBLIC_STAGES = tuple(name for name, s in STAGES.items() if s.public)


def stage_needs(name: str, scene: "Scene") -> tuple[str, ...]:
    return STAGES[name].all_needs(scene)


def closure(needs, scene: "Scene") -> tuple[str, ...]:
    """``needs`` plus every stage they depend on, in declaration order (dependencies first)."""
    wanted: set[str] = set()

    def add(name):
        if name not in wanted:
            wanted.add(name)
            for dep in stage_needs(name, scene):
                add(dep)

    for name in needs:
        add(name)
    return tuple(s for s in STAGES if s in wanted)


def _value(scene: "Scene", path: str):
    if path.startswith("amplitudes."):
        return scene.amplitude(path.split(".", 1)[1])
    node = scene
    for part in path.split("."):
        node = getattr(node, part)
    # a part of the scene that names a file adds the file's version (mechanics.resume_from)
    token = getattr(node, "cache_token", None)
    return token() if callable(token) else node


def cache_key(name: str, scene: "Scene", dep_keys: dict) -> tuple:
    """The values the stage reads and the keys of the stages it needs: equal keys, equal results."""
    stage = STAGES[name]
    return (tuple((r, _value(scene, r)) for r in stage.reads),
            tuple(dep_keys[d] for d in stage.all_needs(scene)))
