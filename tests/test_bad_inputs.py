"""Every input of the catalogue (tests/bad_inputs.py, docs/bad_input.md) is answered before any
meshing: the expected exit status, a message naming the key and the value (or the path), no
traceback. And a property test: random scene dictionaries are accepted or refused with SceneError
(GeometryError is one), never anything else."""
import math
from pathlib import Path

import pytest

from bad_inputs import CASES, materialize
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("args, status, text", CASES, ids=[c[2] for c in CASES])
def test_bad_input_is_answered_before_meshing(args, status, text, tmp_path, meshing_guard, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(materialize(args, tmp_path)) == status
    err = capsys.readouterr().err
    assert text in err, err
    assert "Traceback" not in err and err.startswith("workbench: error:")


def test_the_catalogue_is_large_and_distinct():
    assert len(CASES) >= 90
    assert len({tuple(c[0]) for c in CASES}) == len(CASES)
    # README and docs/bad_input.md count the same catalogue
    assert f"the {len(CASES)} cases checked" in (ROOT / "README.md").read_text()
    assert f"**{len(CASES)} of {len(CASES)} answered**" in (ROOT / "docs/bad_input.md").read_text()


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from workbench.errors import SceneError  # noqa: E402
from workbench.scene import scene_from_dict  # noqa: E402
from workbench.shells import SHELLS  # noqa: E402

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 6, 10 ** 6),
                    st.sampled_from([0, -1, 1e-300, 1e300, 0.5, 15.0, 250.0]))
values = st.one_of(numbers, st.booleans(), st.text(max_size=5), st.none(),
                   st.lists(st.integers(-3, 9), max_size=3), st.dictionaries(st.text(max_size=3), numbers, max_size=2))
SECTIONS = ("mesh", "solver", "frames", "viz", "study", "active", "mechanics", "amplitudes")
FIELDS = {"mesh": ["maxh", "curvature_safety", "min_layers", "refinements", "curving", "max_elements"],
          "solver": ["method", "tol", "maxsteps", "auto_threshold"], "frames": ["kind", "degeneracy_tol"],
          "viz": ["subdivision"], "study": ["kind", "potential", "orders", "levels", "bulk", "max_ndof", "tol"],
          "active": ["kind", "form", "width_deg", "length", "cell_contrast"],
          "mechanics": ["material", "E", "nu", "order", "penalty", "steps", "newton_tol"],
          "amplitudes": ["alpha_ac", "alpha_el", "alpha_theta"]}


@st.composite
def scene_dicts(draw):
    kind = draw(st.sampled_from(sorted(SHELLS) + ["cube", 3]))
    data = {"kind": kind}
    if draw(st.booleans()):
        data["order"] = draw(st.one_of(st.integers(-2, 12), values))
    if draw(st.booleans()):
        data["needs"] = draw(st.one_of(st.lists(st.sampled_from(
            ["thickness_potential", "frames", "middle_surface", "basis", "angular_potential", "active_strain",
             "morphogenesis", "stress"]), max_size=3), values))
    cls = SHELLS.get(kind)
    if cls is not None and draw(st.booleans()):
        import dataclasses
        names = [f.name for f in dataclasses.fields(cls)] + ["unknown"]
        data["geometry"] = draw(st.dictionaries(st.sampled_from(names), values, max_size=3))
    for section in draw(st.lists(st.sampled_from(SECTIONS), max_size=3, unique=True)):
        data[section] = draw(st.one_of(values, st.dictionaries(st.sampled_from(FIELDS[section] + ["bogus"]),
                                                               values, max_size=3)))
    if draw(st.integers(0, 9)) == 0:
        data["colour"] = "red"
    return data


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene_dicts())
def test_validation_accepts_or_refuses_with_scene_error(data):
    try:
        scene = scene_from_dict(data)
    except SceneError:
        return
    except ValueError as exc:  # GeometryError is a ValueError too: it must be one of ours
        from workbench.errors import GeometryError
        assert isinstance(exc, GeometryError), repr(exc)
        return
    # an accepted scene is a real one: finite, positive geometry and a known stage list
    scene.validate()
    for value in vars(scene.geometry).values():
        if isinstance(value, float):
            assert math.isfinite(value)
