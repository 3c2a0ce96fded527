"""Nonlinear active-strain elasticity (docs/theory.md §7): patch test, constraints, Newton, bad input."""
import json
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


def _residual_and_matrix(problem):
    """The residual and the Newton matrix (a sparse copy: CSR() views NGSolve's arrays) at the current state."""
    import scipy.sparse as sp
    r = problem.w.vec.CreateVector()
    problem.residual(r)
    return r.FV().NumPy().copy(), sp.csr_matrix(problem.linearize().CSR()).copy()


def _closed_form_against_symbolic(monkeypatch, scene, mesh, active, targets, state, **constraints):
    """Both tangents' residuals and matrices at the amplitudes ``targets`` and the coefficient vector
    ``state(problem)``: their largest differences relative to the symbolic one's largest entry."""
    from workbench import mechanics
    out = []
    for tangent in ("closed_form", "symbolic"):
        monkeypatch.setattr(mechanics, "TANGENT", tangent)
        problem = mechanics.build_problem(mesh, active, scene, targets=targets, **constraints)
        problem.set_load(1.0)
        problem.w.vec.FV().NumPy()[:] = state(problem)
        out.append(_residual_and_matrix(problem))
    (r1, K1), (r2, K2) = out
    return np.abs(r1 - r2).max() / np.abs(r2).max(), abs(K1 - K2).max() / abs(K2).max()


@pytest.mark.parametrize("material", ["svk", "neo_hookean"])
def test_the_closed_form_tangent_is_the_symbolic_hessian(material, monkeypatch):
    """The residual int P : grad v and its tangent dP/dF written by hand (docs/theory.md §7.6) against
    NGSolve's first and second derivatives of the energy, at a strained state away from equilibrium
    (a smooth displacement of ~5 % strain on top of Fa, the six rigid multipliers nonzero): the same
    numbers to round-off (1e-12 relative allowed; measured ~1e-16)."""
    from ngsolve import CF, sin, cos, x, y, z

    from workbench.active import homogeneous
    from workbench.meshing import mesh_scene

    scene = _slab_scene(material=material)
    mesh = mesh_scene(scene).mesh

    def state(problem):
        problem.displacement.Set(CF((0.8 * sin(x / 9), 0.6 * cos(y / 7), 0.5 * sin(z / 8) * cos(x / 11))))
        vector = problem.w.vec.FV().NumPy().copy()
        for i, index in enumerate(problem.components.values()):
            vector[problem.fes.Range(index).start] = 0.3 * (i + 1)
        return vector

    residual, matrix = _closed_form_against_symbolic(monkeypatch, scene, mesh, homogeneous(FA), {"load": 1.0},
                                                     state, contact=False, volume=False, rigid="all")
    assert residual < 1e-12 and matrix < 1e-12


def test_the_bulk_quadrature_bonus_integrates_svk_exactly_on_straight_p2():
    """mechanics.quadrature_bonus (docs/theory.md §7.7): on straight P2 elements with a constant Fa,
    SVK's P : grad v and its tangent are polynomials of degree 4 in each element (F linear, E and S
    quadratic, P cubic), so the order-4 rule of bonus 2 integrates them exactly and bonus 4 gives the
    same residual and matrix to round-off (1e-12 relative); NGSolve's order 2 (bonus 0) does not, at
    a state of ~5 % strain varying across the elements (measured 1.1e-4; bonus 2: 3.6e-14)."""
    from ngsolve import CF, sin, cos, x, y, z

    from workbench.active import homogeneous
    from workbench.mechanics import build_problem
    from workbench.meshing import mesh_scene

    out = {}
    for bonus in (0, 2, 4):
        scene = _slab_scene(quadrature_bonus=bonus)
        mesh = mesh_scene(scene).mesh
        problem = build_problem(mesh, homogeneous(FA), scene, contact=False, volume=False, rigid="all")
        problem.set_load(1.0)
        problem.displacement.Set(CF((0.8 * sin(x / 9), 0.6 * cos(y / 7), 0.5 * sin(z / 8) * cos(x / 11))))
        out[bonus] = _residual_and_matrix(problem)
    (r4, K4) = out[4]

    def differences(bonus):
        r, K = out[bonus]
        return np.abs(r - r4).max() / np.abs(r4).max(), abs(K - K4).max() / abs(K4).max()

    assert max(differences(2)) < 1e-12
    assert min(differences(0)) > 1e-5


def _graded_active(matrix):
    """The patch test's constant Fa with a graded indicator chi(x) in [0, 1] across the 40 µm slab
    (centred on x = 0),
    for a stiffness that varies (mechanics.passive_stiffness)."""
    import dataclasses

    from ngsolve import x

    from workbench.active import homogeneous, sigmoid
    return dataclasses.replace(homogeneous(matrix), indicator=sigmoid(x / 6.0))


def test_a_softer_passive_tissue_scales_the_energy_by_its_stiffness():
    """E(x) = E (chi + r (1 - chi)): under a uniform dilation u = eps X (exact in P2, Fa = I at
    load 0) W is constant, so the energy with r is the uniform one times the mean of chi + r (1 - chi)
    over the body (the same quadrature: 1e-12); and r = 1 is the uniform material itself."""
    from ngsolve import CF, Integrate, dx, x, y, z

    from workbench.mechanics import build_problem, elastic_energy
    from workbench.meshing import mesh_scene

    active = _graded_active(FA)
    energies = {}
    for r in (1.0, 0.2):
        scene = _slab_scene(passive_stiffness=r)
        mesh = mesh_scene(scene).mesh
        problem = build_problem(mesh, active, scene, contact=False, volume=False, rigid="all")
        problem.displacement.Set(0.01 * CF((x, y, z)))
        energies[r] = elastic_energy(problem)
    volume = Integrate(CF(1.0) * dx, mesh)
    mean = Integrate((active.indicator + 0.2 * (1 - active.indicator)) * dx, mesh) / volume
    assert 0.3 < mean < 0.9  # chi is graded across the slab, not 0 or 1 everywhere
    assert energies[0.2] == pytest.approx(mean * energies[1.0], rel=1e-12)


@pytest.mark.parametrize("material", ["svk", "neo_hookean"])
def test_the_closed_form_tangent_with_a_softer_passive_tissue(material, monkeypatch):
    """With E(x) graded (r = 0.2 outside a region chi across the slab), the closed-form residual
    and tangent are still NGSolve's derivatives of that energy, to round-off (1e-12; the strained
    state of the uniform test)."""
    from ngsolve import CF, sin, cos, x, y, z

    from workbench.meshing import mesh_scene

    scene = _slab_scene(material=material, passive_stiffness=0.2)
    mesh = mesh_scene(scene).mesh

    def state(problem):
        problem.displacement.Set(CF((0.8 * sin(x / 9), 0.6 * cos(y / 7), 0.5 * sin(z / 8) * cos(x / 11))))
        return problem.w.vec.FV().NumPy().copy()

    residual, matrix = _closed_form_against_symbolic(monkeypatch, scene, mesh, _graded_active(FA), {"load": 1.0},
                                                     state, contact=False, volume=False, rigid="all")
    assert residual < 1e-12 and matrix < 1e-12


def test_the_closed_form_tangent_on_the_bean_with_its_constraints(vfi_bean, monkeypatch):
    """The same on the VFI bean near its converged end state (0.1 µm away: at the state itself the
    residual is round-off): contact, the yolk multiplier and the spin pin included (their terms are
    shared: this checks the bulk, and the rigid term added into the Newton matrix), to round-off."""
    from ngsolve import CF, sin, cos, x, y, z

    problem = vfi_bean.morphogenesis.problem
    end = problem.w.vec.FV().NumPy().copy()
    amplitudes = problem.active.amplitudes()

    def state(p):
        p.displacement.Set(CF((0.1 * sin(x / 40), 0.1 * cos(y / 30), 0.1 * sin(z / 50))))
        return end + p.w.vec.FV().NumPy()

    scene = vfi_bean.scene
    try:
        residual, matrix = _closed_form_against_symbolic(monkeypatch, scene, problem.mesh, problem.active,
                                                         scene.active_targets(), state)
    finally:
        problem.active.set_amplitudes(amplitudes)  # the module's problem shares the amplitudes
    assert residual < 1e-12 and matrix < 1e-12


@pytest.mark.parametrize("bonus", [0, 1, 2, 4])
def test_the_bulk_at_the_points_is_the_bulk_inside_the_assembly(bonus, monkeypatch):
    """mechanics.BULK_AT_POINTS (docs/theory.md §7.6): the residual as a linear form with the stress
    cached and the tangent read from D written at the integration points, against both inside
    NGSolve's assembly, at the rules of order 2, 3, 4 and 6 (bonus 0-4 at P2; at the odd order no
    IntegrationRuleSpace holds the rule's points, so only the residual is split), with a graded
    stiffness and the six rigid multipliers at a strained state: the same numbers to round-off
    (1e-12 relative; measured ~1e-16)."""
    from ngsolve import CF, sin, cos, x, y, z

    from workbench import mechanics
    from workbench.meshing import mesh_scene

    scene = _slab_scene(material="svk", passive_stiffness=0.2, quadrature_bonus=bonus)
    mesh = mesh_scene(scene).mesh
    out = []
    for at_points in (True, False):
        monkeypatch.setattr(mechanics, "BULK_AT_POINTS", at_points)
        problem = mechanics.build_problem(mesh, _graded_active(FA), scene, contact=False, volume=False, rigid="all")
        assert (problem.tangent_at_points is not None) == (at_points and bonus % 2 == 0)
        assert (problem.bulk_residual is not None) == at_points
        problem.set_load(1.0)
        problem.displacement.Set(CF((0.8 * sin(x / 9), 0.6 * cos(y / 7), 0.5 * sin(z / 8) * cos(x / 11))))
        for i, index in enumerate(problem.components.values()):
            problem.w.vec[problem.fes.Range(index).start] = 0.3 * (i + 1)
        out.append(_residual_and_matrix(problem))
    (r1, K1), (r2, K2) = out
    assert np.abs(r1 - r2).max() < 1e-12 * np.abs(r2).max()
    assert abs(K1 - K2).max() < 1e-12 * abs(K2).max()


def test_the_surface_terms_are_added_inside_the_newton_matrix_pattern(vfi_bean):
    """Where the bulk tangent is read at the points, the contact and yolk terms are linearized in a
    form of their own and added at their entries' positions in the bulk's matrix: every entry of the
    surface pattern is found there, and a pattern that is not inside is refused."""
    from workbench.mechanics import _positions_in

    problem = vfi_bean.morphogenesis.problem
    assert problem.tangent_at_points is not None and problem.surface_form is not None
    surface, bulk = problem.surface_form.mat, problem.form.mat
    positions = _positions_in(surface, bulk)
    assert np.array_equal(positions, problem.surface_positions)
    assert surface.nze < bulk.nze and len(np.unique(positions)) == surface.nze
    with pytest.raises(MechanicsError, match="outside the Newton matrix's pattern"):
        _positions_in(bulk, surface)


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
    # the paper's model (a hard yolk) at its moderate amplitude; two load steps: the same
    # equilibrium as six (frictionless, elastic), a third less time
    scene = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2"])
    return run_scene(scene, cache=StageCache(), progress=False)


def test_vfi_bean_solves_only_the_thickness_potential(vfi_bean):
    assert set(vfi_bean.potentials) == {"thickness"}
    assert vfi_bean.basis is None


def test_the_quadrature_check_reports_the_hard_yolk_furrow_unconverged(vfi_bean):
    """The paper's model at NGSolve's bulk quadrature (4 points at P2): one Newton step at order +2
    moves the depth by +23 % (measured 0.648 -> 0.796 µm; the whole path at that order gives
    0.798, tests below), far above the 5 % the check allows, so the run says so and names the key."""
    check = vfi_bean.summary()["quadrature_check"]
    assert check["output"] == "invagination_depth_um" and check["quadrature_bonus"] == 2
    assert check["value"] == pytest.approx(vfi_bean.summary()["invagination_depth_um"], rel=1e-12)
    assert 0.15 < check["relative_change"] < 0.3
    (warning,) = [w for w in vfi_bean.morphogenesis.warnings() if "quadrature" in w]
    assert "mechanics.quadrature_bonus" in warning and "%" in warning
    assert "at order +2 (mechanics.quadrature_bonus = 2)" in warning  # the check's extra order, 0 -> 2


@pytest.mark.slow
def test_the_quadrature_check_predicts_the_finer_quadratures_path(vfi_bean):
    """Its one Newton step against the whole path at quadrature_bonus = 2: the depth it predicts is
    that path's to 1 % (measured 0.796 against 0.798 µm, 0.2 %), and at that order the check itself
    is quiet (measured -0.08 %). ~2 min."""
    from workbench.pipeline import StageCache, run_scene
    scene = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2", "mechanics.quadrature_bonus=2"])
    finer = run_scene(scene, cache=StageCache(), progress=False).summary()
    check = vfi_bean.summary()["quadrature_check"]
    assert check["value"] + check["change"] == pytest.approx(finer["invagination_depth_um"], rel=0.01)
    assert abs(finer["quadrature_check"]["relative_change"]) < 0.01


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
    summary = vfi_bean.summary()  # the path's maxima, on the lattice and at the quadrature points
    for key in ("max_penetration_um", "max_penetration_quadrature_um"):
        assert summary[key] == max(s[key] for s in m.steps)


def test_a_penetration_beyond_the_tolerance_is_warned(vfi_bean):
    """The run's warnings name the penetration and the penalty when the shell goes further beyond
    the membrane than mechanics.contact_tolerance at the contact's quadrature points (where the
    penalty acts), and the vertices when it goes further between them only; at the scene's own
    tolerance (held, test above) they say nothing of it. The surface goes furthest at its
    vertices: the lattice's maximum is at least the quadrature points' (on this state 8.5 against
    5.2 nm)."""
    import dataclasses

    m = vfi_bean.morphogenesis
    assert not any("vitelline membrane" in w for w in m.warnings())
    deepest = max(s["max_penetration_um"] for s in m.steps)
    held = max(s["max_penetration_quadrature_um"] for s in m.steps)
    assert deepest > 1.2 * held > 0, (deepest, held)

    def warning_at(tolerance):
        strict = dataclasses.replace(m, problem=dataclasses.replace(m.problem, contact_tolerance=tolerance))
        (warning,) = [w for w in strict.warnings() if "vitelline membrane" in w]
        return warning

    at_points = warning_at(held / 2)
    assert f"{held:.3g} µm beyond the vitelline membrane at the contact's quadrature points" in at_points
    assert "raise mechanics.penalty" in at_points
    between = warning_at((held + deepest) / 2)
    assert f"{deepest:.3g} µm beyond the vitelline membrane between the contact's quadrature points" in between
    assert "raise mechanics.contact_quadrature_bonus (now 0;" in between and "raise mechanics.penalty" not in between
    worst = max(m.steps, key=lambda s: s["max_penetration_um"])
    assert "furthest at ({}) µm".format(", ".join(f"{c:.1f}" for c in worst["furthest_point_um"])) in between
    # with the finer contact rule, what is left between the points is the mesh's
    finer = dataclasses.replace(m.problem, contact_tolerance=(held + deepest) / 2,
                                spec=dataclasses.replace(m.problem.spec, contact_quadrature_bonus=8))
    (warning,) = [w for w in dataclasses.replace(m, problem=finer).warnings() if "vitelline membrane" in w]
    assert "refine the mesh where the shell presses there (mechanics.contact_quadrature_bonus is 8" in warning


def test_a_finer_contact_rule_sees_the_surface_where_it_goes_furthest(vfi_bean):
    """docs/theory.md §7.8: the contact's quadrature points at order 2p (6 per triangle at P2) miss
    where the surface goes furthest beyond the membrane; at mechanics.contact_quadrature_bonus = 8
    (order 12, 49 points per triangle) they see it. The fixture's path again with the bonus, on the
    same mesh, both measured on the lattice of 8 per edge: the lattice's maximum over the rule's
    falls from 1.6 (8.5 against 5.2 nm, the scene's rule) to 1.2 (8.1 against 6.8 nm), the lattice's
    maximum itself changes by less than 10 % (it is the solution's, not the rule's), and the depth
    by less than 1 %."""
    from workbench import mechanics
    from workbench.mechanics import build_problem, solve_load_path
    from workbench.morphogenesis import invagination_depth

    m = vfi_bean.morphogenesis
    finer = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2", "mechanics.contact_quadrature_bonus=8"])
    problem = build_problem(m.problem.mesh, m.active, finer, targets=m.problem.targets, normal=m.problem.normal)
    assert len(mechanics.contact_rule(2, 8).points) > 5 * len(mechanics.contact_rule(2).points)
    assert mechanics.PENETRATION_LATTICE == 8  # (as fine as the finer rule's points)
    try:
        end = solve_load_path(problem, progress=False).steps[-1]
        base = mechanics.contact_measures(m.problem)  # the fixture's end state, the scene's rule
    finally:
        m.problem.restore(m.states[-1])  # (the active strain is the fixture's)
    assert end["load"] == 1.0

    def ratio(record):
        return record["max_penetration_um"] / record["max_penetration_quadrature_um"]
    assert ratio(base) > 1.5 and ratio(end) < 1.3, (base, end)
    assert end["max_penetration_um"] == pytest.approx(base["max_penetration_um"], rel=0.1)
    depth = invagination_depth(problem, finer)["invagination_depth_um"]
    assert depth == pytest.approx(vfi_bean.summary()["invagination_depth_um"], rel=0.01)


def test_a_wide_contact_ramp_holds_the_tissue_inside_the_membrane_and_is_warned(vfi_bean):
    """docs/theory.md §7.8: with the contact ramp r = mechanics.contact_ramp the membrane pushes
    with penalty r/4 at zero gap, so the unloaded shell (load 0: no active strain) moves in until
    that pressure has fallen to what the hard yolk holds: it rests about r inside the membrane. At
    r = 0.05 h = 0.75 µm (the widest allowed) and 200 E/h, the pressure-weighted mean gap is
    between -r and -r/2 (it is -r + s with penalty s^2 / (4 r) = p, s = 2 sqrt(r p / penalty):
    under r/2 for contact pressures p < penalty r / 16 = 6 Pa), and the run's warnings say so,
    naming the ramp; the scene's own 1e-4 h ramp presses the tissue a little into the membrane
    instead (mean gap > 0, no such warning: the test above)."""
    import dataclasses

    from workbench.mechanics import LoadPath, build_problem, measure, newton

    scene = vfi_bean.scene
    h = scene.geometry.h
    wide = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2", f"mechanics.contact_ramp={0.05 * h!r}",
                                                                 f"mechanics.penalty={200 * 100.0 / h!r}"])
    m = vfi_bean.morphogenesis
    problem = build_problem(m.problem.mesh, m.active, wide, targets=m.problem.targets, normal=m.problem.normal)
    tol = wide.mechanics.newton_tol * wide.mechanics.E * problem.reference_volume
    try:
        problem.set_load(0.0)  # (the active strain is the fixture's: its amplitudes are put back below)
        assert newton(problem, 25, tol).converged
        record = measure(problem)
    finally:
        m.problem.restore(m.states[-1])
    ramp = 0.05 * h
    assert -ramp < record["contact_mean_gap_um"] < -ramp / 2, record["contact_mean_gap_um"]
    assert record["max_penetration_um"] == 0.0
    rested = dataclasses.replace(m, problem=problem, path=LoadPath(steps=[{**m.steps[0], **record}], states=[],
                                                                     problem=problem))
    (warning,) = [w for w in rested.warnings() if "inside the vitelline membrane" in w]
    assert f"{-record['contact_mean_gap_um']:.3g} µm inside" in warning and "mechanics.contact_ramp (now 0.75 µm)" in warning
    assert not any("inside the vitelline membrane" in w for w in m.warnings())
    assert all(step["contact_mean_gap_um"] > 0 for step in m.steps[1:])


def test_newton_converges_superlinearly_near_the_solution(vfi_bean):
    """Order estimate log(e_k+1/e_k)/log(e_k/e_k-1) of the energy norms |du.r| over the last three
    iterations of every step, and the contraction e_k+1/e_k falling: superlinear. One-sided > 1.3:
    points of the outer surface still cross the contact ramp (+-1e-4 h) in the last iterations, so
    the order is not the full 2 (measured 1.43 on step 2 of the default path: 5.4e-3, 3.0e-5,
    1.7e-8)."""
    for s in vfi_bean.morphogenesis.steps[1:]:
        e = s["energy_norms"]
        assert len(e) >= 3
        order = math.log(e[-1] / e[-2]) / math.log(e[-2] / e[-3])
        assert order > 1.3, (s["step"], e[-5:])
        assert e[-1] / e[-2] < e[-2] / e[-3], (s["step"], e[-5:])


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
    ("mechanics.yolk_bulk_modulus=-5", r"mechanics.yolk_bulk_modulus = -5"),
    ("mechanics.passive_stiffness=0", r"mechanics.passive_stiffness = 0"),
    ("mechanics.passive_stiffness=2", r"mechanics.passive_stiffness = 2"),
    ("amplitudes.alpha_ab=-1", r"amplitudes.alpha_ab = -1.*1 \+ alpha_ab must be > 0"),
    ("mechanics.contact_ramp=-0.1", r"mechanics.contact_ramp = -0.1: must be a finite number >= 0"),
    # h = 15 µm: at most 0.05 h = 0.75 µm
    ("mechanics.contact_ramp=0.8", r"mechanics.contact_ramp = 0.8 µm: at most 0.05 h = 0.75 µm"),
    ("mechanics.contact_quadrature_bonus=13", r"mechanics.contact_quadrature_bonus = 13: .* integer 0..12"),
    ("mechanics.contact_quadrature_bonus=2.5", r"mechanics.contact_quadrature_bonus = 2.5: must be an integer"),
])
def test_bad_amplitudes_or_materials_fail_before_any_solve(override, match, monkeypatch):
    import workbench.meshing as meshing

    def no_meshing(*args, **kwargs):
        raise AssertionError("meshed before validating")

    monkeypatch.setattr(meshing, "generate_mesh", no_meshing)
    with pytest.raises(SceneError, match=match):
        load_scene(GEOMETRIES / "vfi_bean.toml", [override])


def test_the_contact_pressure_is_the_derivative_of_the_contact_energy():
    """mechanics.contact_pressure is psi'(g) of contact_energy, by central differences of step
    1e-4 ramp (psi is C^2, its third derivative bounded by penalty / (2 ramp): the difference's
    error is below penalty ramp 1e-8, under the 1e-6 penalty ramp allowed), on both sides of the
    ramp and inside it; zero inside the membrane beyond the ramp, penalty g far beyond it; no jump."""
    from ngsolve import Parameter
    from ngsolve.meshes import Make1DMesh

    from workbench.mechanics import contact_energy, contact_pressure

    mesh = Make1DMesh(1)
    penalty, ramp = 1333.0, 0.075
    gap = Parameter(0.0)
    energy, pressure = contact_energy(gap, penalty, ramp), contact_pressure(gap, penalty, ramp)
    step = 1e-4 * ramp

    def at(cf, g):
        gap.Set(g)
        return cf(mesh(0.5))

    for g in np.linspace(-3 * ramp, 3 * ramp, 61):
        numeric = (at(energy, g + step) - at(energy, g - step)) / (2 * step)
        assert at(pressure, g) == pytest.approx(numeric, abs=1e-6 * penalty * ramp), g
    assert at(pressure, -1.01 * ramp) == 0.0
    assert at(pressure, 5 * ramp) == pytest.approx(penalty * 5 * ramp)
    assert at(pressure, 0.0) == pytest.approx(penalty * ramp / 4)  # the force at zero gap
    for edge in (-ramp, ramp):  # the ramp's ends: no jump (psi'' <= penalty over the 2e-9 between)
        assert at(pressure, edge - 1e-9) == pytest.approx(at(pressure, edge + 1e-9), abs=3e-9 * penalty)


def test_the_vertex_contact_rule_is_exact_to_degree_three_and_holds_the_vertices(monkeypatch):
    """mechanics.contact_rule with CONTACT_RULE = "vertices": the triangle's three vertices among its
    points, positive weights, and every monomial x^a y^b of degree <= 3 integrated exactly over the
    reference triangle (a! b! / (a + b + 2)!); the default ("gauss") is NGSolve's order-2p rule."""
    from ngsolve import TRIG, IntegrationRule

    from workbench import mechanics

    assert len(mechanics.contact_rule(2).points) == len(IntegrationRule(TRIG, 4).points)
    monkeypatch.setattr(mechanics, "CONTACT_RULE", "vertices")
    rule = mechanics.contact_rule(2)
    points = [tuple(round(c, 12) for c in p[:2]) for p in rule.points]
    assert {(0, 0), (1, 0), (0, 1)} <= set(points)
    assert min(rule.weights) > 0
    for a in range(4):
        for b in range(4 - a):
            exact = math.factorial(a) * math.factorial(b) / math.factorial(a + b + 2)
            value = sum(w * p[0] ** a * p[1] ** b for p, w in zip(points, rule.weights))
            assert value == pytest.approx(exact, rel=1e-13), (a, b)


def test_gbe_amplitude_below_minus_one_is_refused():
    with pytest.raises(SceneError, match="alpha_z = -1.5"):
        load_scene(GEOMETRIES / "gbe_bean.toml", ["amplitudes.alpha_z=-1.5"])


@pytest.mark.slow
def test_invagination_depth_converges_under_refinement():
    """The hard-yolk VFI bean's depth at P2 on the scene mesh, at P3 (on the mesh P3 curving needs:
    5 466 tets) and at P2 after one uniform refinement (20 192 tets): P3 is within the 5 % the
    morphogenesis scenes are converged to, and at least 3x closer to the refined mesh than the P2
    preview (measured 0.6484, 0.6987, 0.7138 µm: 9.2 % and 2.1 % low, a factor 4.4; ~8 min)."""
    from workbench.pipeline import StageCache, run_scene
    depths = []
    for overrides in ([], ["order=3", "mechanics.order=3"], ["mesh.refinements=1"]):
        scene = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", overrides)
        depths.append(run_scene(scene, cache=StageCache(), progress=False).summary()["invagination_depth_um"])
    p2, p3, refined = depths
    assert abs(p3 - refined) < 0.05 * abs(refined)
    assert abs(p3 - refined) * 3 < abs(p2 - refined)


def test_the_bordered_solve_is_the_whole_matrix_solve(vfi_bean):
    """Newton's bordered solve (Cholesky of the displacement block, Schur complement of the yolk
    multiplier) against UMFPACK on the whole matrix, at the converged end state of the VFI path: the
    same update to the conditioning of the saddle point (~1e-10 relative; 1e-8 allowed), and the
    multiplier's component too."""
    import numpy as np

    from workbench.mechanics import BorderedSolver, _multiplier_dofs
    problem = vfi_bean.morphogenesis.problem
    free = problem.fes.FreeDofs()
    mat = problem.linearize()
    r = problem.w.vec.CreateVector()
    r.FV().NumPy()[:] = np.random.default_rng(1).normal(size=len(r))
    for i in range(len(r)):
        if not free[i]:
            r[i] = 0.0
    bordered, whole = r.CreateVector(), r.CreateVector()
    solver = BorderedSolver(mat, free, _multiplier_dofs(problem))
    assert solver.ok and len(solver.multipliers) == 2  # the yolk volume and the spin about z
    solver.solve(r, bordered)
    whole.data = mat.Inverse(free, inverse="umfpack") * r
    assert (bordered - whole).Norm() < 1e-8 * whole.Norm()
    m = solver.multipliers[0]
    assert bordered[m] == pytest.approx(whole[m], rel=1e-8)


def test_constrained_eigenvalues_against_a_dense_null_space_solve():
    """workbench.stability's shift-invert Lanczos (bordered solves) against the dense generalized
    eigenproblem Z^T K Z y = mu Z^T M Z y on a null-space basis Z of the constraint rows (the six
    rigid-mode multipliers), at a prestrained state of the slab (load 1/2 of the patch test's Fa,
    one Newton solve): the three eigenvalues nearest zero agree to the Lanczos tolerance (1e-8
    relative asked; 1e-6 allowed for the dense solve's rounding on ~1e3 dofs)."""
    import scipy.linalg as la
    import scipy.sparse as sp

    from workbench.active import homogeneous
    from workbench.meshing import mesh_scene
    from workbench.mechanics import build_problem, solve_load_path
    from workbench.stability import _mass_matrix, constrained_eigenvalues

    scene = _slab_scene(steps=1)
    mesh = mesh_scene(scene).mesh
    problem = build_problem(mesh, homogeneous(FA), scene, contact=False, volume=False, rigid="all",
                            targets={"load": 0.5})
    solve_load_path(problem, progress=False)
    result = constrained_eigenvalues(problem, count=3)
    K = sp.csr_matrix(problem.form.mat.CSR()).toarray()  # a copy, while the form lives
    M = _mass_matrix(problem).toarray()
    free = np.array(problem.fes.FreeDofs(), dtype=bool)
    u_dofs = np.array([d for d in problem.fes.Range(0) if free[d]])
    multipliers = [problem.fes.Range(i).start for i in range(1, len(problem.components) + 1)]
    B = K[np.ix_(u_dofs, multipliers)]  # the constraint columns
    Z = la.null_space(B.T)
    Kz = Z.T @ K[np.ix_(u_dofs, u_dofs)] @ Z
    Mz = Z.T @ M[np.ix_(u_dofs, u_dofs)] @ Z
    dense = la.eigh(Kz, Mz, eigvals_only=True)
    nearest = np.sort(dense[np.argsort(np.abs(dense))[:3]])
    assert result["eigenvalues"] == pytest.approx(nearest, rel=1e-6)
    assert result["lowest"] > 0  # a prestrained but stable body


def _yolk_moduli_solved(vfi_bean, moduli):
    """(pressure, dV/V0, depth) of the default path's end state re-solved at each yolk modulus K in
    turn, each warm-started from the one before (the first from the hard yolk's state), then the hard
    yolk and its state put back; and (pressure, depth) of the hard yolk itself."""
    from workbench.mechanics import enclosed_volume, newton
    from workbench.morphogenesis import invagination_depth

    m = vfi_bean.morphogenesis
    problem, scene = m.problem, vfi_bean.scene
    hard_state = m.states[-1]
    hard = (-problem.multiplier("volume"), invagination_depth(problem, scene)["invagination_depth_um"])
    tol = scene.mechanics.newton_tol * scene.mechanics.E * problem.reference_volume
    rows = []
    try:
        for K in moduli:
            problem.set_yolk_bulk_modulus(K)
            assert newton(problem, 25, tol).converged
            rows.append((-problem.multiplier("volume"), (enclosed_volume(problem) - problem.V0) / problem.V0,
                         invagination_depth(problem, scene)["invagination_depth_um"]))
    finally:
        problem.set_yolk_bulk_modulus(math.inf)
        problem.restore(hard_state)
    return rows, hard


def test_a_compressible_yolk_loses_the_volume_its_pressure_says(vfi_bean):
    """K = 1e3 Pa at the default path's end state (warm-started from the hard yolk): dV/V0 = -p/K
    (the multiplier's stationarity, to Newton accuracy) and the furrow deeper than the hard yolk's.
    The approach to the hard yolk as K grows is the slow test below."""
    [(p, dV, depth)], (_, hard_depth) = _yolk_moduli_solved(vfi_bean, [1e3])
    assert dV == pytest.approx(-p / 1e3, rel=1e-6)
    assert depth > hard_depth


@pytest.mark.slow
def test_a_compressible_yolk_tends_to_the_hard_constraint(vfi_bean):
    """Yolk bulk modulus K (pressure -K dV/V0) from 1e5 down to 1e3 Pa at the default path's end
    state (each solve warm-started from the stiffer one): the yolk's volume change is -p/K exactly
    (the multiplier's stationarity, to Newton accuracy), and the depth and the pressure approach the
    hard yolk's like 1/K (each tenfold K cuts the gap by more than 5: first order in 1/K, whose
    coefficient changes little over this range)."""
    moduli = (1e5, 1e4, 1e3)
    rows, (hard_pressure, hard_depth) = _yolk_moduli_solved(vfi_bean, moduli)
    gaps = []
    for K, (p, dV, depth) in zip(moduli, rows):
        assert dV == pytest.approx(-p / K, rel=1e-6)
        assert depth > hard_depth  # a softer yolk lets the furrow go deeper
        gaps.append((abs(depth - hard_depth), abs(p - hard_pressure)))
    gaps.reverse()  # K ascending
    for (d0, p0), (d1, p1) in zip(gaps, gaps[1:]):
        assert d1 < d0 / 5 and p1 < p0 / 5, gaps


def test_a_saved_state_continues_the_slab_path_to_the_same_answer(tmp_path):
    """The patch test's path (Fa = I + load (A - I), two steps) saved at load 1/2, loaded, and
    continued: the uninterrupted end state to round-off (the same equilibrium, u = (Fa - I) X);
    the bean's path with contact and yolk is the slow test below."""
    from workbench.active import homogeneous
    from workbench.meshing import mesh_scene
    from workbench.mechanics import build_problem, load_state, solve_load_path

    scene = _slab_scene(steps=2)
    problem = build_problem(mesh_scene(scene).mesh, homogeneous(FA), scene, contact=False, volume=False, rigid="all")
    whole = solve_load_path(problem, progress=False)
    state = load_state(whole.states[1].save(tmp_path / "state.npz"))
    resumed = solve_load_path(problem, progress=False, start=state)
    assert resumed.steps[0]["resumed"] and resumed.steps[0]["load"] == 0.5 and resumed.steps[-1]["load"] == 1.0
    end = whole.states[-1].vector
    assert np.linalg.norm(problem.w.vec.FV().NumPy() - end) < 1e-8 * np.linalg.norm(end)


@pytest.mark.slow
def test_a_saved_state_continues_the_path_to_the_same_answer(vfi_bean, tmp_path):
    """The default path's step-1 state, saved and loaded (as a failed run's last_converged.npz
    would be), continued to load 1: the uninterrupted run's end state to the Newton tolerance
    (|du.r| < 1e-16 E|Omega| bounds the error in energy, ~1e-8 relative in the vector)."""
    from workbench.mechanics import load_state, solve_load_path

    m = vfi_bean.morphogenesis
    problem = m.problem
    end = m.states[-1]
    state = load_state(m.states[1].save(tmp_path / "state.npz"))
    try:
        path = solve_load_path(problem, steps=1, progress=False, start=state)
        assert path.steps[0]["resumed"] and path.steps[0]["load"] == state.load
        assert path.steps[-1]["load"] == 1.0
        difference = np.linalg.norm(problem.w.vec.FV().NumPy() - end.vector)
        assert difference < 1e-6 * np.linalg.norm(end.vector)
    finally:
        problem.restore(end)


def test_a_state_of_another_path_is_refused(vfi_bean):
    from workbench.mechanics import State, solve_load_path

    m = vfi_bean.morphogenesis
    state = m.states[1]
    wrong = State(vector=state.vector, load=state.load, amplitudes={"alpha_ac": 2 * state.amplitudes["alpha_ac"]})
    with pytest.raises(MechanicsError, match="alpha_ac = .* this path's targets give"):
        solve_load_path(m.problem, progress=False, start=wrong)
    with pytest.raises(MechanicsError, match="values; this problem has"):
        solve_load_path(m.problem, progress=False, start=State(vector=state.vector[:10], load=0.5, amplitudes={}))


def test_a_warm_start_reaches_the_cold_paths_state(vfi_bean, monkeypatch):
    """LivePath (the amplitude slider's solve) with the path's end state forgotten: alpha_ac = -0.03
    is reached from the step-1 state (-0.015) in one increment, with the secant predictor from the
    state behind it (alpha_ac = 0), and is the cold path's end state to the Newton tolerance
    (|du.r| < 1e-16 E|Omega|: ~1e-8 relative in the vector; 1e-6 allowed as above). A value on
    the path is answered from the stored state without a solve. (Full Newton, a new tangent at
    every iteration, so that its iterations compare with the cold path's; the chord: below.)"""
    from workbench import morphogenesis
    from workbench.morphogenesis import LivePath, invagination_depth

    monkeypatch.setattr(morphogenesis, "LIVE_TANGENT_REUSE", 0.0)
    m = vfi_bean.morphogenesis
    end = m.states[-1]
    live = LivePath(vfi_bean)
    live.states, live.records = live.states[:-1], live.records[:-1]  # as if the path had stopped at step 1
    try:
        answer = live.solve(vfi_bean.scene)
        assert answer.increments == 1 and answer.start_amplitudes["alpha_ac"] == pytest.approx(-0.015)
        assert answer.state.amplitudes["alpha_ac"] == vfi_bean.scene.amplitude("alpha_ac")
        difference = np.linalg.norm(answer.state.vector - end.vector)
        assert difference < 1e-6 * np.linalg.norm(end.vector)
        assert answer.record["invagination_depth_um"] == pytest.approx(m.steps[-1]["invagination_depth_um"], rel=1e-6)
        # the predictor: the first Newton iterate starts on the secant, not at the step-1 state
        assert answer.path.steps[-1]["newton_iterations"] <= m.steps[-1]["newton_iterations"]
        # solved now: asked again, no increment, and the workspace holds that state
        m.problem.restore(m.states[0])
        again = live.solve(vfi_bean.scene)
        assert again.increments == 0 and again.path is None
        assert np.array_equal(m.problem.w.vec.FV().NumPy(), answer.state.vector)
        assert invagination_depth(m.problem, vfi_bean.scene)["invagination_depth_um"] == pytest.approx(
            answer.record["invagination_depth_um"], rel=1e-12)
    finally:
        m.problem.restore(end)
    # the base path's own record is untouched: a warm start has its own targets and origin
    assert m.problem.targets == {"alpha_ac": -0.03, "alpha_ab": 0.0} and m.problem.origin == {}


def test_the_live_chord_iteration_reaches_the_same_state_with_fewer_tangents(vfi_bean):
    """The live answer's Newton keeps its tangent while each step halves the residual
    (LIVE_TANGENT_REUSE = 0.5, Problem.tangent_reuse): the same increment as above reaches the cold
    path's end state to the same 1e-6, assembling and factorizing fewer tangents than it takes
    iterations and no more than the cold step's Newton iterations (on the default VFI bean's
    slider: 3 and 2 tangents in 10 iterations against 6 in 6, 3.1 and 2.6 s instead of 4.2 and
    4.7 s, the same depth to 7 digits; benchmarks/live_answer.py). Step 0 is the start's own
    record, not measured again."""
    from workbench.morphogenesis import LIVE_TANGENT_REUSE, LivePath

    assert 0 < LIVE_TANGENT_REUSE < 1
    m = vfi_bean.morphogenesis
    end = m.states[-1]
    live = LivePath(vfi_bean)
    live.states, live.records = live.states[:-1], live.records[:-1]
    try:
        answer = live.solve(vfi_bean.scene)
    finally:
        m.problem.restore(end)
    assert np.linalg.norm(answer.state.vector - end.vector) < 1e-6 * np.linalg.norm(end.vector)
    assert answer.record["invagination_depth_um"] == pytest.approx(m.steps[-1]["invagination_depth_um"], rel=1e-6)
    newton = answer.path.problem.timings["newton"]
    assert answer.path.problem.tangent_reuse == LIVE_TANGENT_REUSE and m.problem.tangent_reuse == 0.0
    assert newton["tangents"] < newton["iterations"] and newton["tangents"] <= m.steps[-1]["newton_iterations"]
    start = answer.path.steps[0]
    assert start["elastic_energy"] == m.steps[1]["elastic_energy"] and start["load"] == 0.0
    assert start["invagination_depth_um"] == m.steps[1]["invagination_depth_um"]


def test_a_scene_s_tangent_reuse_takes_the_whole_path_to_the_same_state(vfi_bean):
    """mechanics.tangent_reuse = 0.5 (a chord iteration on the whole load path, the scene's choice):
    the fixture's two steps end at its end state to 1e-6 (Newton's stopping test is the same: the
    energy norm |du . r| below the tolerance, whose square root is ~1e-8 of the state), with fewer
    tangents than iterations (on the default VFI path: 49 tangents in 108 iterations against 75 in
    75, 0.69x the time, the same depth to 8 digits; benchmarks/iteration_floor.py)."""
    from workbench.mechanics import build_problem, solve_load_path

    m = vfi_bean.morphogenesis
    chord = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2", "mechanics.tangent_reuse=0.5"])
    problem = build_problem(m.problem.mesh, m.active, chord, targets=m.problem.targets, normal=m.problem.normal)
    assert problem.tangent_reuse == 0.5 and m.problem.tangent_reuse == 0.0
    try:
        path = solve_load_path(problem, progress=False)
        end = problem.w.vec.FV().NumPy().copy()
    finally:
        m.problem.restore(m.states[-1])  # (the active strain is the fixture's)
    assert path.steps[-1]["load"] == 1.0
    assert np.linalg.norm(end - m.states[-1].vector) < 1e-6 * np.linalg.norm(m.states[-1].vector)
    newton = problem.timings["newton"]
    assert newton["tangents"] < newton["iterations"]


def test_a_warm_start_refuses_a_scene_that_changes_more_than_amplitudes(vfi_bean):
    from workbench.morphogenesis import LivePath

    live = LivePath(vfi_bean)
    thicker = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2", "geometry.h=12.5"])
    with pytest.raises(ValueError, match=r"geometry.h = 15.0 -> 12.5.*not only the amplitudes"):
        live.solve(thicker)
    softer = load_scene(GEOMETRIES / "vfi_bean_hard_yolk.toml", ["mechanics.steps=2", "mechanics.E=200"])
    with pytest.raises(ValueError, match=r"mechanics.E = 100.0 -> 200.0"):
        live.solve(softer)
    assert len(live.states) == len(vfi_bean.morphogenesis.states)  # nothing was solved


def test_every_reported_output_is_a_deformation(vfi_bean):
    """Rigid translation: with contact the closed membrane holds the body (most of the outer
    surface touches it, test above; the depth is measured against the fixed membrane), and without
    contact the free rigid modes are removed by multipliers: the mean displacement is zero to
    round-off and every row records it."""
    from workbench.active import homogeneous
    from workbench.meshing import mesh_scene
    from workbench.mechanics import build_problem, solve_load_path

    assert all("mean_displacement_um" in s for s in vfi_bean.morphogenesis.steps)
    scene = _slab_scene(steps=1)
    problem = build_problem(mesh_scene(scene).mesh, homogeneous(FA), scene, contact=False, volume=False)
    assert problem.rotations == ("tx", "ty", "tz", "rx", "ry", "rz")
    path = solve_load_path(problem, progress=False)
    assert path.steps[-1]["mean_displacement_um"] < 1e-9 * 40  # the 40 µm slab


def test_apico_basal_elongation_stretches_the_region_along_n0(vfi_bean):
    """Fa = I + chi (alpha_ac V3 V1(x)V1 + alpha_ab n0(x)n0): at the centre of the region (chi ~ 1),
    n0 . Fa n0 = 1 + chi alpha_ab and V1 . Fa V1 = 1 + chi alpha_ac V3, and n0 . Fa V1 = 0; outside
    the region Fa = I."""
    from ngsolve import InnerProduct

    from workbench.sampling import evaluate_at
    res = vfi_bean
    active, frames, g = res.active, res.frames, res.scene.geometry
    inside, _ = g.outer_surface_point(math.pi, 0.0, inset=g.h / 4)
    outside, _ = g.outer_surface_point(0.0, 0.0, inset=g.h / 4)
    n0, V1, V3 = frames.normal, frames.tangent1, res.potentials["thickness"].gf
    quantities = [InnerProduct(n0, active.Fa * n0), InnerProduct(V1, active.Fa * V1),
                  InnerProduct(n0, active.Fa * V1), active.indicator, V3]
    saved = active.amplitudes()
    try:
        active.set_amplitudes({"alpha_ac": -0.04, "alpha_ab": 0.3})
        nn, vv, nv, chi, v3 = (float(np.ravel(evaluate_at(res.mesh.mesh, q, inside[None, :]))[0]) for q in quantities)
        assert chi > 0.98  # sigmoid(25 deg / 6 deg) = 0.985: the smoothed edge of the 50 deg region
        assert nn == pytest.approx(1 + 0.3 * chi, rel=1e-9)
        assert vv == pytest.approx(1 - 0.04 * chi * v3, rel=1e-9)
        assert abs(nv) < 1e-9
        far = [float(np.ravel(evaluate_at(res.mesh.mesh, q, outside[None, :]))[0]) for q in quantities[:2]]
        assert far == pytest.approx([1.0, 1.0], abs=1e-6)  # chi ~ 1e-8 on the dorsal side
    finally:
        active.set_amplitudes(saved)


def test_the_bean_spin_about_its_axis_is_pinned(vfi_bean):
    """The bean is mirror-symmetric in y, so fix_rotation = auto pins the mean rotation about z:
    the spin inside the frictionless membrane is otherwise an isolated soft mode whose eigenvalue
    falls to ~3e-6 E/h^2 as the furrow deepens (benchmarks/furrow.py, group spin). The pinned
    problem's lowest constrained eigenvalue at the default end state is a deformation's, ~1e-2."""
    from workbench.stability import constrained_eigenvalues
    problem = vfi_bean.morphogenesis.problem
    assert problem.rotations == ("rz",)
    assert problem.geometry.mirror_symmetric_y
    lowest = constrained_eigenvalues(problem, count=1)["lowest_h2_over_E"]
    assert 1e-3 < lowest < 1e-1, lowest


def test_the_load_path_frames_show_the_section_asked_for(vfi_bean, tmp_path):
    """viz.render_state draws the transverse section (the furrow, coloured by |u|) and the sagittal
    one (the germ band's AP extension, coloured by u_z): two different pictures with content; any
    other section is refused before drawing."""
    from workbench.viz import render_state

    m = vfi_bean.morphogenesis
    images = {}
    for section in ("transverse", "sagittal", "ventral"):
        images[section] = render_state(m, tmp_path / f"{section}.png", z_cut=vfi_bean.scene.active.center_z,
                                       section=section)
        assert images[section].std() > 5 and (tmp_path / f"{section}.png").stat().st_size > 10_000
    for a, b in (("transverse", "sagittal"), ("transverse", "ventral"), ("sagittal", "ventral")):
        assert images[a].shape != images[b].shape or np.abs(images[a].astype(float) - images[b]).mean() > 5, (a, b)
    # the ventral view draws the region's outline in black: pixels no other colour of it has
    # (the colour map's darkest green is (0, 69, 41); the axes' ticks and labels are few)
    black = (images["ventral"][..., :3].max(axis=2) < 30).mean()
    assert black > 2e-3, black
    with pytest.raises(ValueError, match="section = 'coronal'"):
        render_state(m, section="coronal")


def test_the_ventral_view_outlines_the_region_before_and_now(vfi_bean):
    """viz.draw_ventral's two outlines are the region's edge chi = 1/2 on the reference surface and
    on the deformed one, which the tissue carries: under u = eps (0, 0, z) (a uniform stretch along
    AP) the deformed outline's AP extent is (1 + eps) times the reference's, to round-off (the
    contour's points are interpolated along the same sub-element edges in both, and u is linear);
    its lift off the surface is radial only. A grid without the indicator is refused by name."""
    from ngsolve import CF, z

    from workbench.viz import _band_outline, draw_ventral, to_pyvista

    m = vfi_bean.morphogenesis
    eps = 0.3
    grid = to_pyvista(m.problem.mesh, {"u": CF((0, 0, eps * z)), "indicator": m.active.indicator}, 1)
    reference = _band_outline(grid.extract_surface(algorithm="dataset_surface"))
    now = _band_outline(grid.warp_by_vector("u").extract_surface(algorithm="dataset_surface"))
    assert reference is not None and now is not None and reference.n_points > 100
    extent = np.ptp(reference.points[:, 2])
    assert extent > 50, extent  # the VFI region is 200 µm long (Table 1): its edge spans it
    assert np.ptp(now.points[:, 2]) == pytest.approx((1 + eps) * extent, rel=1e-9)
    np.testing.assert_allclose(now.points[:, :2], reference.points[:, :2], rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="no point data \\['indicator'\\]"):
        draw_ventral(to_pyvista(m.problem.mesh, {"u": CF((0, 0, 0))}, 0))


def test_the_band_elongation_measures_length_along_the_midline():
    """morphogenesis.band_elongation on the GBE bean's mesh, by fields whose answer is known:
    a uniform dilation u = eps X (exact in the isoparametric P2 space: the mesh is curved at the
    space's order, nothing folds) lengthens the midline by exactly eps, a rigid motion (a finite
    rotation about z and a translation, linear in X: exact too) not at all, to round-off. The
    free elongation with alpha_z = a alone is a times the length-weighted mean of chi along the
    midline, since |Fa t| = 1 + a chi (V2 . t)^2 and V2 is the midline's tangent to the frames'
    discretization error (measured 2e-6 relative: 1e-4 allows 50x); alpha_theta alone acts across
    the midline, (V1 . t)^2 ~ 1e-6 (measured 6e-5 % at alpha_theta = -0.5)."""
    from ngsolve import CF, x, y, z

    from workbench.mechanics import build_problem
    from workbench.morphogenesis import band_elongation, band_midline
    from workbench.pipeline import StageCache, run_scene
    from workbench.sampling import evaluate_at

    scene = load_scene(GEOMETRIES / "gbe_bean.toml", ['needs=["thickness_potential", "frames", "active_strain"]'])
    res = run_scene(scene, cache=StageCache(), progress=False)
    assert res.mesh.mesh.ne and not res.mesh.generation.get("regenerations")  # (isoparametric: see above)
    problem = build_problem(res.mesh.mesh, res.active, scene, targets=scene.active_targets(), normal=res.frames.normal)
    problem.set_load(0.0)
    rest = band_elongation(problem, scene)
    # the region is 200 µm long in z; along the curved midline a little more
    assert 200.0 < rest["band_reference_length_um"] < 210.0
    assert rest["band_elongation_percent"] == 0.0 and rest["band_free_elongation_percent"] == 0.0
    eps = 0.05
    problem.displacement.Set(eps * CF((x, y, z)))
    assert band_elongation(problem, scene)["band_elongation_percent"] == pytest.approx(100 * eps, abs=1e-10)
    c, s = math.cos(0.3), math.sin(0.3)
    problem.displacement.Set(CF((c * x - s * y - x + 3.0, s * x + c * y - y - 2.0, 1.0)))
    assert abs(band_elongation(problem, scene)["band_elongation_percent"]) < 1e-10
    problem.displacement.Set(CF((0.0, 0.0, 0.0)))
    a = 0.6
    problem.active.set_amplitudes({"alpha_z": a, "alpha_theta": 0.0})
    points = band_midline(scene)
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    chi = evaluate_at(problem.mesh, problem.active.indicator, 0.5 * (points[1:] + points[:-1]))[:, 0]
    free = band_elongation(problem, scene)["band_free_elongation_percent"]
    assert free == pytest.approx(100 * a * (chi * lengths).sum() / lengths.sum(), rel=1e-4)
    assert 0.8 * 100 * a < free < 100 * a  # chi is 1/2 at the ends, 1 inside
    problem.active.set_amplitudes({"alpha_z": 0.0, "alpha_theta": -0.5})
    assert abs(band_elongation(problem, scene)["band_free_elongation_percent"]) < 1e-3


@pytest.mark.slow
def test_the_default_gbe_scene_doubles_the_band():
    """geometries/gbe_bean.toml (neo-Hookean, the tissue outside the band at 0.1 E, alpha_z = 1.8
    with det Fa = 1, contact, hard yolk): the band's apical midline doubles (> 100 %), with the
    published numbers (benchmarks/results/germband.json, curve default_scene_alpha_z_1.8, the same
    path) to 1e-5, the yolk volume held, no element near inverting, the shell within the contact
    tolerance of the membrane where the penalty acts (its raised penalty) and every state stable.
    ~4 min."""
    import json

    from workbench.pipeline import StageCache, run_scene
    from workbench.stability import constrained_eigenvalues
    scene = load_scene(GEOMETRIES / "gbe_bean.toml")
    res = run_scene(scene, cache=StageCache(), progress=False)
    summary = res.summary()
    assert summary["completed"] and summary["steps"][-1]["amplitudes"]["alpha_z"] == 1.8
    last = summary["steps"][-1]["amplitudes"]
    assert (1 + last["alpha_z"]) * (1 + last["alpha_theta"]) == pytest.approx(1.0, rel=1e-12)
    published = json.loads((GEOMETRIES.parent / "benchmarks/results/germband.json").read_text())
    (curve,) = [c for c in published["curves"] if c["curve"] == "default_scene_alpha_z_1.8"]
    assert summary["posterior_tip_shift_um"] == pytest.approx(curve["rows"][-1]["tip_shift_um"], rel=1e-5)
    assert summary["band_elongation_percent"] == pytest.approx(curve["rows"][-1]["band_elongation_percent"], rel=1e-5)
    assert summary["band_elongation_percent"] > 100.0
    # the band lengthens at every step, and by less than its cells ask for: the membrane, the yolk
    # and the tissue around it take part of it back
    steps = summary["steps"]
    grown = [s["band_elongation_percent"] for s in steps]
    assert all(b > a for a, b in zip(grown, grown[1:]))
    assert all(0 < s["band_elongation_percent"] < s["band_free_elongation_percent"] for s in steps[1:])
    assert summary["max_volume_rel_error"] < 1e-8 and summary["min_det_F"] > 0.5
    # the contact at 49 points per triangle (contact_quadrature_bonus = 8): the points see the
    # pressure's peak, 0.149 µm beyond the membrane at 200 E/h, twice the tolerance, and the run says
    # to raise the penalty (10x: 0.060 µm in 2x the time, docs/theory.md §7.8), and nothing else; the
    # surface between the points goes 0.31 µm out (0.79 µm with NGSolve's 6 points)
    tolerance = res.morphogenesis.problem.contact_tolerance
    held = max(s["max_penetration_quadrature_um"] for s in steps)
    assert tolerance < held < 2.5 * tolerance  # (measured 2.0 tolerances)
    assert max(s["max_penetration_um"] for s in steps) < 0.5  # µm (measured 0.313)
    assert constrained_eigenvalues(res.morphogenesis.problem)["lowest"] > 0
    warnings = res.morphogenesis.warnings()
    assert warnings and all("at the contact's quadrature points" in w and "raise mechanics.penalty" in w
                            for w in warnings), warnings


@pytest.mark.slow
def test_the_default_scene_folds_the_furrow_one_thickness_deep():
    """geometries/vfi_bean.toml (60 % apical shortening, contact, yolk K = 10 Pa, the 14-point bulk
    quadrature): the published 1.92 h (28.8 µm; benchmarks/results/furrow.json, curve K = 10 Pa,
    quadrature +2, the same path) to 1 % (the same mesh and steps: only the Newton tolerance's and
    the thread order's rounding differ), every state stable and uninverted, the yolk's volume change
    -p/K (~7 %); its quadrature check (order +2 again) moves the depth by less than 5 % (measured
    +0.9 % by a whole path at 24 points), so it does not warn; at its contact rule (25 points per
    triangle, mechanics.contact_quadrature_bonus = 4) the surface stays within the tolerance on the
    lattice (measured 63 nm of 75), so the run does not warn of the membrane either. ~100 s."""
    from workbench.pipeline import StageCache, run_scene
    from workbench.stability import constrained_eigenvalues
    scene = load_scene(GEOMETRIES / "vfi_bean.toml")
    res = run_scene(scene, cache=StageCache(), progress=False)
    summary = res.summary()
    assert summary["completed"]
    curve = next(c for c in json.loads((ROOT / "benchmarks/results/furrow.json").read_text())["curves"]
                 if c["curve"] == "svk contact+yolk K=10 Pa, quadrature +2")
    assert summary["invagination_depth_over_h"] == pytest.approx(curve["rows"][-1]["depth_over_h"], rel=0.01)
    assert summary["invagination_depth_over_h"] >= 1.0
    check = summary["quadrature_check"]
    assert check["quadrature_bonus"] == 4 and abs(check["relative_change"]) < 0.05
    assert not any("quadrature" in w for w in res.morphogenesis.warnings())
    tolerance = res.morphogenesis.problem.contact_tolerance
    assert max(s["max_penetration_um"] for s in summary["steps"]) <= tolerance
    assert not any("vitelline membrane" in w for w in res.morphogenesis.warnings())
    assert summary["min_det_F"] > 0.4
    last = summary["steps"][-1]
    assert last["volume_rel_error"] == pytest.approx(last["yolk_pressure_Pa"] / 10.0, rel=1e-6)
    assert constrained_eigenvalues(res.morphogenesis.problem)["lowest"] > 0
