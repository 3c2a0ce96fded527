"""Nonlinear active-strain elasticity (docs/theory.md §7): patch test, constraints, Newton, bad input."""
import math
from pathlib import Path

import numpy as np
import pytest

from workbench.errors import MechanicsError, SceneError
from workbench.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
GEOMETRIES = ROOT / "geometries"


def _slab_scene(**mechanics):
    return scene_from_dict({"kind": "slab", "order": 2, "geometry": {"Lx": 40.0, "Ly": 30.0, "h": 15.0},
                            "mesh": {"maxh": 12.0, "min_layers": 1}, "mechanics": mechanics})


# a symmetric stretch with shear: F = Fa is reachable without rotation (rigid modes removed)
FA = [[1.10, 0.03, 0.00], [0.03, 0.95, 0.02], [0.00, 0.02, 1.04]]


@pytest.mark.parametrize("material,formulation", [("svk", "displacement"), ("neo_hookean", "displacement"),
                                                  ("svk", "mixed")])
def test_patch_homogeneous_active_strain_is_stress_free(material, formulation):
    """Unconstrained body (no contact, no volume, the six rigid modes removed), constant Fa:
    the minimizer is u = (Fa - I) X, so F = Fa and Fm = I: zero stress. P2 contains it exactly,
    so both hold to the Newton tolerance (rounding of ~1e-10 relative on this 40 µm body)."""
    from ngsolve import CF, Grad, Id, Integrate, InnerProduct, Inv, dx

    from workbench.active import homogeneous
    from workbench.meshing import mesh_scene
    from workbench.mechanics import build_problem, solve_load_path, stress_pk1

    scene = _slab_scene(material=material, formulation=formulation, steps=2)
    mesh = mesh_scene(scene).mesh
    active = homogeneous(FA)
    problem = build_problem(mesh, active, scene, contact=False, volume=False, rigid="all")
    path = solve_load_path(problem, progress=False)
    assert path.steps[-1]["load"] == 1.0
    F = Id(3) + Grad(problem.displacement)
    Fa = active.Fa
    volume = Integrate(CF(1.0) * dx, mesh)
    misfit = math.sqrt(Integrate(InnerProduct(F - Fa, F - Fa) * dx, mesh) / volume)
    lam, mu = scene.mechanics.lame
    P = stress_pk1(F * Inv(Fa), material, lam, mu)
    stress = math.sqrt(Integrate(InnerProduct(P, P) * dx, mesh) / volume)
    assert misfit < 1e-9
    assert stress < 1e-9 * scene.mechanics.E
    assert path.steps[-1]["min_det_F"] == pytest.approx(np.linalg.det(FA), rel=1e-8)


def test_inverting_active_strain_stops_with_the_step_and_a_loadable_state(tmp_path):
    """Fa = I + load (A - I) with A_zz = -0.5 is singular at load 2/3: the path halves its
    increment until mechanics.min_step and raises, naming the step; the last converged state
    saves and loads back."""
    from workbench.active import homogeneous
    from workbench.meshing import mesh_scene
    from workbench.mechanics import build_problem, load_state, solve_load_path

    scene = _slab_scene(steps=4, min_step=1 / 64)
    mesh = mesh_scene(scene).mesh
    active = homogeneous([[1, 0, 0], [0, 1, 0], [0, 0, -0.5]])
    problem = build_problem(mesh, active, scene, contact=False, volume=False, rigid="all")
    with pytest.raises(MechanicsError, match=r"step \d+ \(load") as info:
        solve_load_path(problem, progress=False)
    error = info.value
    last = error.last_converged
    assert 0.5 <= last.load < 2 / 3  # 0.25, 0.5 converge; beyond 2/3 det Fa < 0
    assert error.history[-1]["load"] == last.load
    path = last.save(tmp_path / "last.npz")
    again = load_state(path)
    assert again.load == last.load
    problem.w.vec[:] = 0
    problem.restore(again)
    assert np.array_equal(problem.w.vec.FV().NumPy(), last.vector)


@pytest.fixture(scope="module")
def vfi_bean():
    from workbench.pipeline import StageCache, run_scene
    # two load steps: the same equilibrium as six (frictionless, elastic), a third less time
    scene = load_scene(GEOMETRIES / "vfi_bean.toml", ["mechanics.steps=2"])
    return run_scene(scene, cache=StageCache(), progress=False)


def test_vfi_bean_solves_only_the_thickness_potential(vfi_bean):
    assert set(vfi_bean.potentials) == {"thickness"}
    assert vfi_bean.basis is None


def test_volume_is_kept_at_every_converged_step(vfi_bean):
    """The multiplier holds the discrete enclosed volume to Newton accuracy (|du.r| < 1e-16 E|Omega|
    gives ~1e-13); the issue asks for 1e-8."""
    steps = vfi_bean.morphogenesis.steps
    assert len(steps) == 3  # the initial state and two load steps
    for s in steps:
        assert s["volume_rel_error"] < 1e-8
    assert steps[-1]["yolk_pressure_Pa"] > 0  # the furrow pushes on the yolk


def test_no_point_beyond_the_membrane_by_more_than_the_tolerance(vfi_bean):
    m = vfi_bean.morphogenesis
    tol = m.problem.contact_tolerance
    assert tol == pytest.approx(5e-3 * vfi_bean.scene.geometry.h)
    for s in m.steps:
        assert s["max_penetration_um"] <= tol
    assert m.steps[-1]["contact_fraction"] > 0.5  # most of the shell is pressed on the membrane


def test_newton_converges_quadratically_near_the_solution(vfi_bean):
    """Order estimate log(e_k+1/e_k)/log(e_k/e_k-1) of the energy norms |du.r| over the last three
    iterations of every step (one-sided: > 1.5; the contact set may change early on)."""
    for s in vfi_bean.morphogenesis.steps[1:]:
        e = s["energy_norms"]
        assert len(e) >= 3
        order = math.log(e[-1] / e[-2]) / math.log(e[-2] / e[-3])
        assert order > 1.5, (s["step"], e)


def test_vfi_invaginates_and_reports(vfi_bean):
    summary = vfi_bean.summary()
    for key in ("invagination_depth_um", "max_volume_rel_error", "min_det_F", "steps", "timings"):
        assert key in summary
    assert summary["invagination_depth_um"] > 0.1  # inward; 0.65 µm on the default 6-step path
    assert 0 < summary["min_det_F"] < 1
    depths = [s["invagination_depth_um"] for s in summary["steps"]]
    assert all(b > a for a, b in zip(depths, depths[1:]))  # grows with the load


def test_full_forms_need_the_electric_coordinates():
    scene = load_scene(GEOMETRIES / "vfi_ellipsoid.toml")
    assert {"angular_potential", "axial_potential", "basis"} <= set(scene.needs)
    with pytest.raises(SceneError, match="electric coordinates"):
        load_scene(GEOMETRIES / "vfi_ellipsoid.toml", ["geometry.slit=false"])


@pytest.mark.parametrize("override,match", [
    ("amplitudes.alpha_ac=-0.2", r"alpha_ac = -0.2.*2/h"),
    ("mechanics.nu=0.5", r"mechanics.nu = 0.5"),
    ("mechanics.E=-100", r"mechanics.E = -100"),
    ("mechanics.material='rubber'", r"mechanics.material = 'rubber'"),
    ("amplitudes.alpha_theta=0.1", r"amplitudes.alpha_theta.*vfi"),
    ("mechanics.steps=0", r"mechanics.steps = 0"),
])
def test_bad_amplitudes_or_materials_fail_before_any_solve(override, match, monkeypatch):
    import workbench.meshing as meshing

    def no_meshing(*args, **kwargs):
        raise AssertionError("meshed before validating")

    monkeypatch.setattr(meshing, "generate_mesh", no_meshing)
    with pytest.raises(SceneError, match=match):
        load_scene(GEOMETRIES / "vfi_bean.toml", [override])


def test_gbe_amplitude_below_minus_one_is_refused():
    with pytest.raises(SceneError, match="alpha_z = -1.5"):
        load_scene(GEOMETRIES / "gbe_bean.toml", ["amplitudes.alpha_z=-1.5"])


@pytest.mark.slow
def test_invagination_depth_converges_under_refinement():
    """The default VFI bean's depth at P3 on the scene mesh (2 524 tets, 45 451 dofs) and at P2 after
    one uniform refinement (20 192 tets, 100 981 dofs) agree to two digits (measured 0.7167 and
    0.7138 µm, 0.4 %); the default P2 scene mesh is 9 % low (0.6485), a fast preview.
    benchmarks/morphogenesis_convergence.py prints the table (~13 min)."""
    from workbench.pipeline import StageCache, run_scene
    depths = []
    for overrides in (["order=3", "mechanics.order=3"], ["mesh.refinements=1"]):
        scene = load_scene(GEOMETRIES / "vfi_bean.toml", overrides)
        depths.append(run_scene(scene, cache=StageCache(), progress=False).summary()["invagination_depth_um"])
    assert abs(depths[1] - depths[0]) < 0.01 * abs(depths[1])  # two digits: 0.71 µm


def test_the_bordered_solve_is_the_whole_matrix_solve(vfi_bean):
    """Newton's bordered solve (Cholesky of the displacement block, Schur complement of the yolk
    multiplier) against UMFPACK on the whole matrix, at the converged end state of the VFI path: the
    same update to the conditioning of the saddle point (~1e-10 relative; 1e-8 allowed), and the
    multiplier's component too."""
    import numpy as np

    from workbench.mechanics import BorderedSolver, _multiplier_dofs
    problem = vfi_bean.morphogenesis.problem
    free = problem.fes.FreeDofs()
    problem.form.AssembleLinearization(problem.w.vec)
    r = problem.w.vec.CreateVector()
    r.FV().NumPy()[:] = np.random.default_rng(1).normal(size=len(r))
    for i in range(len(r)):
        if not free[i]:
            r[i] = 0.0
    bordered, whole = r.CreateVector(), r.CreateVector()
    solver = BorderedSolver(problem.form.mat, free, _multiplier_dofs(problem))
    assert solver.ok and len(solver.multipliers) == 1  # the yolk volume
    solver.solve(r, bordered)
    whole.data = problem.form.mat.Inverse(free, inverse="umfpack") * r
    assert (bordered - whole).Norm() < 1e-8 * whole.Norm()
    m = solver.multipliers[0]
    assert bordered[m] == pytest.approx(whole[m], rel=1e-8)
