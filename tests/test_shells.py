"""The geometry registry: every shell validates, meshes to its exact volume, and its closed forms
are what they claim to be (checked numerically, not by restating the formulas)."""
import math

import numpy as np
import pytest

from workbench import scene_from_dict
from workbench.errors import GeometryError
from workbench.meshing import mesh_scene
from workbench.sampling import evaluate_at
from workbench.shells import FEATURES, SHELLS, Shell

# one small-but-curved configuration per shell: coarse meshes, quick to curve
SMALL = {
    "sphere": {"R": 40.0, "h": 15.0},
    "torus": {"R": 150.0, "r": 50.0, "h": 15.0},
    "prolate": {"a": 120.0, "b": 60.0, "h": 15.0},
    "slab": {"Lx": 60.0, "Ly": 40.0, "h": 15.0},
    "ellipsoid": {"a": 120.0, "b": 60.0, "c": 60.0, "h": 15.0},
    "bean": {},
    "patch": {},
    "annulus": {},
    # the Scordelis-Lo default (h = 0.25) would be ~1e5 thin tetrahedra
    "cylinder_panel": {"R": 25.0, "L": 20.0, "h": 5.0, "half_angle": 40.0},
}


def small_mesh(kind, order=3, **extra):
    geometry = dict(SMALL.get(kind, {}), **extra)
    scene = scene_from_dict({"kind": kind, "order": order, "geometry": geometry, "mesh": {"min_layers": 1}})
    return scene.geometry, mesh_scene(scene).mesh


def test_registry_holds_one_class_per_module():
    import pkgutil

    import workbench.shells as package
    modules = {m.name for m in pkgutil.iter_modules(package.__path__) if not m.name.startswith("_") and m.name != "base"}
    assert {cls.__module__.rsplit(".", 1)[1] for cls in SHELLS.values()} == modules
    for kind, cls in SHELLS.items():
        assert issubclass(cls, Shell) and cls.kind == kind and cls.summary
        if cls.path_fields:  # read from the user's files: no default shell (tests/test_surfaces.py)
            with pytest.raises(GeometryError, match="needs files"):
                cls().validate()
            continue
        cls().validate()  # the defaults are a valid shell
        assert cls().features <= set(FEATURES)


@pytest.mark.parametrize("kind", sorted(SHELLS))
def test_non_finite_parameters_are_refused(kind):
    import dataclasses
    cls = SHELLS[kind]
    for f in dataclasses.fields(cls):
        if isinstance(f.default, float):
            for bad in (math.inf, -math.inf, math.nan, -1.0):
                with pytest.raises(GeometryError, match=f"geometry.{f.name}"):
                    cls(**{f.name: bad}).validate()
            break  # the first length parameter of every shell is enough here


@pytest.mark.parametrize("kind", sorted(k for k in SHELLS if SHELLS[k]().exact_volume() is not None))
def test_curved_mesh_has_the_exact_volume(kind):
    from ngsolve import CF, Integrate
    shell, mesh = small_mesh(kind, order=3)
    volume = Integrate(CF(1), mesh, order=6)
    # cubic curving of a coarse mesh: ~1e-5 on these shapes; a flat slab is exact
    assert volume == pytest.approx(shell.exact_volume(), rel=2e-4)


def _interior_points(mesh, count=60):
    """Element centroids (inside the mesh, off every face), every few elements."""
    from ngsolve import VOL
    pts = [np.mean([mesh[v].point for v in el.vertices], axis=0) for el in mesh.Elements(VOL)]
    pts = np.array(pts)
    return pts[:: max(1, len(pts) // count)]


def _laplacian(mesh, cf, points, step):
    """Central second differences of cf at points, summed over the axes."""
    dim = points.shape[1]
    centre = evaluate_at(mesh, cf, points)[:, 0]
    lap = np.zeros(len(points))
    for k in range(dim):
        d = np.zeros(dim)
        d[k] = step
        lap += (evaluate_at(mesh, cf, points + d)[:, 0] - 2 * centre + evaluate_at(mesh, cf, points - d)[:, 0]) / step ** 2
    return lap, centre


@pytest.mark.parametrize("kind", sorted(k for k in SHELLS if SHELLS[k]().exact_thickness_potential is not Shell.exact_thickness_potential
                                        and SHELLS[k](**SMALL.get(k, {})).exact_thickness_potential() is not None))
def test_exact_thickness_potential_is_harmonic_with_the_right_boundary_values(kind):
    """V3 = +-h/2 on the thickness faces (to the curving's geometry error), harmonic (second
    differences ~ step^2 |V''''|), and its energy / h^2 is the closed-form capacitance."""
    from ngsolve import CF, Integrate, InnerProduct, ds
    shell, mesh = small_mesh(kind, order=4)
    value, gradient = shell.exact_thickness_potential()
    plus, minus = shell.thickness_faces
    for face, target in ((plus, shell.h / 2), (minus, -shell.h / 2)):
        region = mesh.Boundaries(face)
        area = Integrate(CF(1.0) * ds(definedon=region), mesh)
        misfit = math.sqrt(Integrate((value - target) ** 2 * ds(definedon=region, bonus_intorder=6), mesh) / area)
        assert misfit < 1e-4 * shell.h  # quartic curving: the faces are off by ~1e-6 h
    points = _interior_points(mesh)
    step = 1e-2 * shell.h
    lap, _ = _laplacian(mesh, value, points, step)
    scale = shell.h / shell.h ** 2  # |V''| ~ h / (length)^2 at most
    assert np.nanmax(np.abs(lap)) < 1e-4 * scale
    energy = Integrate(InnerProduct(gradient, gradient), mesh, order=10)
    assert energy / shell.h ** 2 == pytest.approx(shell.exact_capacitance(), rel=1e-4)


@pytest.mark.parametrize("kind", ["ellipsoid", "annulus"])
def test_exact_angle_is_harmonic_tangent_to_the_faces_and_jumps_by_two_pi(kind):
    from ngsolve import Integrate, InnerProduct, ds, specialcf
    extra = {"slit": True, "pole_cut": 0.8} if kind == "ellipsoid" else {}
    shell, mesh = small_mesh(kind, order=4, **extra)
    value, gradient = shell.exact_angular_potential()
    n = specialcf.normal(mesh.dim)
    faces = mesh.Boundaries("outer|inner")
    flux = Integrate(InnerProduct(gradient, n) ** 2 * ds(definedon=faces, bonus_intorder=6), mesh)
    total = Integrate(InnerProduct(gradient, gradient) * ds(definedon=faces, bonus_intorder=6), mesh)
    assert flux < 1e-8 * total  # natural conditions hold: only the curving's normal error remains
    points = _interior_points(mesh)
    points = points[np.abs(points[:, 1]) > 0.1 * shell.h]  # off the slit plane, where theta jumps
    lap, _ = _laplacian(mesh, value, points, 1e-3 * shell.h)
    assert np.nanmax(np.abs(lap)) < 1e-3
    p, offset = shell.slit_points()
    above, below = p.copy(), p.copy()
    above[:, 1] += offset
    below[:, 1] -= offset
    # one Taylor step brings each side back to the face: O(offset^2 / rho^2) left
    jump = (evaluate_at(mesh, value, below)[:, 0] - evaluate_at(mesh, value, above)[:, 0]
            + offset * (evaluate_at(mesh, gradient[1], below)[:, 0] + evaluate_at(mesh, gradient[1], above)[:, 0]))
    ok = np.isfinite(jump)
    assert ok.sum() >= 1 and np.allclose(jump[ok], 2 * math.pi, atol=1e-3)


def test_sphere_mid_radius_is_the_zero_of_the_exact_potential():
    shell, mesh = small_mesh("sphere")
    value, _ = shell.exact_thickness_potential()
    directions = np.random.default_rng(1).normal(size=(20, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    v = evaluate_at(mesh, value, shell.mid_radius * directions)[:, 0]
    assert np.nanmax(np.abs(v)) < 1e-12 * shell.h
    assert shell.exact_mean_drift_over_h() == pytest.approx(shell.h / (4 * shell.R), rel=1e-12)


@pytest.mark.parametrize("kind", ["ellipsoid", "bean"])
def test_membrane_level_set_is_one_on_the_outer_surface(kind):
    """phi = 1 on the meshed outer surface (to the curving error) and its gradient is the outward
    normal direction; outer_surface_point lies on it."""
    from ngsolve import CF, Integrate, InnerProduct, Norm, ds, specialcf, x, y, z
    shell, mesh = small_mesh(kind, order=4)
    phi, grad_phi = shell.membrane_level_set(CF((x, y, z)))
    outer = mesh.Boundaries("outer")
    area = Integrate(CF(1.0) * ds(definedon=outer), mesh)
    assert math.sqrt(Integrate((phi - 1) ** 2 * ds(definedon=outer, bonus_intorder=6), mesh) / area) < 1e-5
    n = specialcf.normal(3)
    cos = InnerProduct(grad_phi, n) / Norm(grad_phi)
    assert abs(Integrate(cos * ds(definedon=outer, bonus_intorder=6), mesh) / area) > 1 - 1e-5
    for theta in (0.3, math.pi, 4.0):
        point, normal = shell.outer_surface_point(theta, 20.0)
        p = np.asarray(point)
        d = shell.membrane_semi_axes(p[0], p[2])
        assert (p[0] / d[1]) ** 2 + (p[1] / d[2]) ** 2 + (p[2] / d[0]) ** 2 == pytest.approx(1, abs=1e-12)
