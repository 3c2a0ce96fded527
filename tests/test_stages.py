"""Declared stages: the cache key of each result is exactly what the stage reads.

For every stage: changing any scene field it declares recomputes it; changing a field that neither
it nor anything it needs reads re-uses it. A stage cannot read what it does not declare. And the
interactive bug this design removes: a second run with new amplitudes reports its own amplitudes,
and leaves the first run's results as they were."""
import dataclasses

import pytest

from workbench import scene_from_dict
from workbench.pipeline import StageCache, run_scene
from workbench.stages import STAGES, Stage, SceneView, UndeclaredRead, closure

SPHERE = {"kind": "sphere", "order": 2, "geometry": {"R": 40.0, "h": 15.0}, "mesh": {"min_layers": 1}}
SLIT = {"kind": "ellipsoid", "order": 2, "geometry": {"a": 2.0, "b": 1.0, "c": 1.0, "h": 0.5, "slit": True,
                                                   "pole_cut": 0.7}, "mesh": {"maxh": 0.5, "min_layers": 1}}
SLAB = {"kind": "slab", "order": 2, "geometry": {"Lx": 60.0, "Ly": 40.0, "h": 15.0}, "mesh": {"maxh": 25.0}}
TINY_EMBRYO = {"kind": "ellipsoid", "order": 2, "geometry": {"a": 60.0, "b": 30.0, "c": 30.0, "h": 10.0},
               "mesh": {"min_layers": 1, "curvature_safety": 1.0}, "mechanics": {"steps": 1, "order": 1}}
VFI = dict(TINY_EMBRYO, amplitudes={"alpha_ac": -0.03},
           active={"kind": "vfi", "length": 60.0, "edge_length": 10.0})
GBE = dict(TINY_EMBRYO, amplitudes={"alpha_theta": -0.1, "alpha_z": 0.1},
           active={"kind": "gbe", "length": 60.0, "width_deg": 90.0, "edge_length": 10.0})
PANEL = {"kind": "cylinder_panel", "order": 2, "geometry": {"R": 25.0, "L": 20.0, "h": 5.0, "half_angle": 40.0},
         "mesh": {"min_layers": 1},
         "shell": {"elements": [2, 2], "order": 2, "supports": {"z-": "clamped", "z+": "clamped"}}}

# the scene each stage is tested on
BASE = {"mesh": SPHERE, "thickness_potential": SPHERE, "frames": SPHERE, "middle_surface": SPHERE,
        "angular_potential": SLIT, "axial_potential": SLIT, "meridional_potential": SLIT, "basis": SLIT,
        "deformation_fields": SLIT, "elementary_deformations": SLIT, "face_potentials": SLAB,
        "active_strain": VFI, "morphogenesis": VFI, "shell_mechanics": PANEL, "solid_reference": PANEL}


def _replace(scene, section, **changes):
    return scene.replace(**{section: dataclasses.replace(getattr(scene, section), **changes)})


def _amplitude(name, value):
    def change(scene):
        amps = dict(scene.amplitudes)
        amps[name] = value
        return scene.replace(amplitudes=tuple(sorted(amps.items())))
    return change


# one valid change of each readable field
MUTATIONS = {
    "geometry": lambda s: _replace(s, "geometry", h=s.geometry.h * 0.9),
    "mesh": lambda s: _replace(s, "mesh", maxh=s.mesh.maxh * 0.999),
    "order": lambda s: s.replace(order=s.order + 1),
    "solver": lambda s: _replace(s, "solver", tol=s.solver.tol * 10),
    "frames": lambda s: _replace(s, "frames", degeneracy_tol=s.frames.degeneracy_tol + 0.01),
    "viz.subdivision": lambda s: _replace(s, "viz", subdivision=s.viz.subdivision - 1),
    "active": lambda s: _replace(s, "active", edge_deg=s.active.edge_deg + 1),
    "mechanics": lambda s: _replace(s, "mechanics", newton_maxit=s.mechanics.newton_maxit + 1),
    "study": lambda s: _replace(s, "study", bulk=0.4),
    "shell": lambda s: _replace(s, "shell", E=s.shell.E * 2),
    "amplitudes.alpha_el": _amplitude("alpha_el", 0.07),
    "amplitudes.alpha_ben": _amplitude("alpha_ben", 0.01),
    "amplitudes.alpha_ac": _amplitude("alpha_ac", -0.02),
    "amplitudes.alpha_ab": _amplitude("alpha_ab", 0.1),
    "amplitudes.alpha_theta": _amplitude("alpha_theta", -0.05),
    "amplitudes.alpha_z": _amplitude("alpha_z", 0.2),
}


def _base_for(stage, read):
    data = BASE[stage]
    if read in ("amplitudes.alpha_theta", "amplitudes.alpha_z"):
        data = GBE  # a VFI scene refuses GBE amplitudes
    return scene_from_dict(dict(data, needs=[stage]))


def _transitive_reads(scene, stage):
    return {r for s in closure([stage], scene) for r in STAGES[s].reads}


def _settable(scene, field):
    """Whether the scene accepts a change of ``field`` (amplitudes of another active kind do not)."""
    try:
        MUTATIONS[field](scene)
        return True
    except ValueError:
        return False


CASES = [(stage, read) for stage in STAGES for read in STAGES[stage].reads]
# the morphogenesis path reads every amplitude through the same targets dict: alpha_ac's case runs
# in the default suite, the other amplitudes' cases (~8 s each) under -m slow
_SLOW_CASES = {("morphogenesis", "amplitudes.alpha_ab"), ("morphogenesis", "amplitudes.alpha_theta"),
               ("morphogenesis", "amplitudes.alpha_z")}


def test_every_stage_and_read_is_covered():
    assert set(BASE) == set(STAGES)
    assert {r for s in STAGES.values() for r in s.reads} <= set(MUTATIONS)


@pytest.mark.parametrize("stage, read", [pytest.param(s, r, marks=pytest.mark.slow) if (s, r) in _SLOW_CASES
                                         else (s, r) for s, r in CASES], ids=[f"{s}<-{r}" for s, r in CASES])
def test_changing_a_read_field_recomputes_the_stage(stage, read):
    cache = StageCache(size=64)
    scene = _base_for(stage, read)
    run_scene(scene, cache, progress=False)
    assert cache.computed[stage] == 1
    again = run_scene(scene, cache, progress=False)
    assert cache.computed[stage] == 1 and again.cached[stage]
    run_scene(MUTATIONS[read](scene), cache, progress=False)
    assert cache.computed[stage] == 2, f"{stage} did not recompute when {read} changed"


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_changing_an_unread_field_reuses_the_stage(stage):
    cache = StageCache(size=64)
    scene = scene_from_dict(dict(BASE[stage], needs=[stage]))
    run_scene(scene, cache, progress=False)
    unread = [f for f in MUTATIONS if f not in _transitive_reads(scene, stage) and _settable(scene, f)]
    assert unread, stage
    for field in unread:
        res = run_scene(MUTATIONS[field](scene), cache, progress=False)
        assert res.cached[stage], f"{stage} recomputed when {field} (which it does not read) changed"
    assert cache.computed[stage] == 1


def test_a_stage_cannot_read_what_it_does_not_declare():
    scene = scene_from_dict(SPHERE)
    stage = Stage("probe", lambda s: None, reads=("geometry", "viz.subdivision"))
    view = SceneView(scene, stage)
    assert view.geometry == scene.geometry and view.kind == "sphere"
    assert view.viz.subdivision == scene.viz.subdivision
    with pytest.raises(UndeclaredRead, match="scene.order"):
        view.order
    with pytest.raises(UndeclaredRead, match="amplitudes.alpha_el"):
        view.amplitude("alpha_el")
    with pytest.raises(UndeclaredRead, match="viz.nothing"):
        view.viz.nothing


def test_new_amplitudes_report_themselves_and_leave_the_earlier_result_alone():
    """Regression (issue 10, point 1): the elementary-deformations result used to be cached without
    its amplitudes, so a second run with a new alpha_el reported the old one and the old comparison."""
    cache = StageCache(size=64)
    scene = scene_from_dict(dict(SLIT, needs=["elementary_deformations"], amplitudes={"alpha_el": 0.1}))
    first = run_scene(scene, cache)
    second = run_scene(scene.replace(amplitudes=(("alpha_el", 0.3),)), cache)
    assert cache.computed["deformation_fields"] == 1  # the unit solutions are solved once
    s1, s2 = first.summary()["deformations"], second.summary()["deformations"]
    assert s1["amplitudes"]["elongation"] == 0.1 and s2["amplitudes"]["elongation"] == 0.3
    rows1 = {r["deformation"]: r for r in s1["comparison"]}
    rows2 = {r["deformation"]: r for r in s2["comparison"]}
    assert rows1["elongation"]["alpha"] == 0.1 and rows2["elongation"]["alpha"] == 0.3
    assert rows1["elongation"]["F_rel_L2"] != rows2["elongation"]["F_rel_L2"]
    assert first.summary()["deformations"] == s1  # asking again changes nothing


def test_a_restored_state_carries_its_own_amplitudes():
    """Regression (issue 10, point 1): run_scene rewrote the targets on the cached active strain that
    every earlier result shared, so restoring an older result applied the newer amplitudes."""
    cache = StageCache(size=64)
    scene = scene_from_dict(dict(VFI, needs=["morphogenesis"]))
    first = run_scene(scene, cache, progress=False)
    second = run_scene(MUTATIONS["amplitudes.alpha_ac"](scene), cache, progress=False)
    assert second.active is first.active  # the active strain is cached and shared
    assert first.summary()["active"]["targets"] == {"alpha_ac": -0.03, "alpha_ab": 0.0}
    assert second.summary()["active"]["targets"] == {"alpha_ac": -0.02, "alpha_ab": 0.0}
    m1 = first.morphogenesis
    m1.problem.restore(m1.states[-1])
    assert first.active.amplitudes() == {"alpha_ac": pytest.approx(-0.03), "alpha_ab": 0.0}
    d1, d2 = (r.summary()["invagination_depth_um"] for r in (first, second))
    assert d1 > d2 > 0  # a stronger constriction folds deeper
    with pytest.raises(ValueError):
        m1.states[-1].vector[0] = 1.0  # stored states are read-only
