"""V3 (Eq. 19) against exact solutions: slab (linear), sphere shell (A/r + B), confocal prolate shell."""
import math

import numpy as np
import pytest

from conftest import rate
from workbench import scene_from_dict
from workbench.exact import potential_errors
from workbench.pipeline import StageCache, run_scene

# the sphere for rates: thick (h/R = 1/2) so that a few refinements reach the asymptotic range;
# maxh = h/2 gives ~1 element across, every refinement halves h and doubles the layers
SPHERE = {"kind": "sphere", "geometry": {"R": 1.0, "h": 0.5}, "mesh": {"maxh": 0.25, "min_layers": 1}}


def solve(data, cache=None):
    scene = scene_from_dict(data)
    return scene, run_scene(scene, cache or StageCache())


def sphere_run(order, level, needs=("thickness_potential",)):
    data = dict(SPHERE, order=order, needs=list(needs))
    data["mesh"] = dict(SPHERE["mesh"], refinements=level)
    return solve(data)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_slab_linear_potential_to_rounding(order):
    scene, res = solve({"kind": "slab", "order": order, "geometry": {"Lx": 100.0, "Ly": 80.0, "h": 15.0},
                        "mesh": {"maxh": 25.0}})
    from ngsolve import CF, Integrate
    mesh = res.mesh.mesh
    err = potential_errors(res.thickness_potential, scene.geometry.exact_thickness_potential(), mesh, order)
    volume = Integrate(CF(1), mesh)
    # V3 = z is in every H1 space of order >= 1: only rounding of a ~1e4-dof solve remains
    assert err["l2"] / math.sqrt(volume) < 1e-10 * scene.geometry.h
    assert err["h1"] / math.sqrt(volume) < 1e-10
    assert res.thickness_potential.capacitance == pytest.approx(scene.geometry.exact_capacitance(), rel=1e-12)
    assert res.thickness_potential.residual < 1e-12


def test_errors_and_norms_in_one_integration_are_the_separate_integrals():
    """exact.potential_errors integrates the errors and the closed form's own norms as one vector
    field (one evaluation of the element maps per point): the same rule, so the same sums as four
    separate integrals, to rounding (measured 4e-16)."""
    from ngsolve import Integrate, InnerProduct
    scene, res = sphere_run(2, 0)
    mesh, sol = res.mesh.mesh, res.thickness_potential
    exact = scene.geometry.exact_thickness_potential()
    together = potential_errors(sol, exact, mesh, 2, norms=True)
    e_value, e_grad = sol.value - exact[0], sol.gradient - exact[1]
    separate = {"l2": Integrate(e_value * e_value, mesh, order=8), "h1": Integrate(InnerProduct(e_grad, e_grad), mesh, order=8),
                "l2_exact": Integrate(exact[0] * exact[0], mesh, order=8),
                "h1_exact": Integrate(InnerProduct(exact[1], exact[1]), mesh, order=8)}
    for key, value in separate.items():
        assert together[key] ** 2 == pytest.approx(value, rel=1e-12), key
    assert sol.exact_errors["l2_rel"] == pytest.approx(together["l2"] / together["l2_exact"], rel=1e-15)


# (order, coarse level, fine level): levels chosen where the observed order has settled
# (measured: p=1 L2 rates 1.50, 1.64, 1.81 over levels 0..3; p=2 2.60, 2.96; p=3 3.39, 3.89)
# p = 3 needs levels (1, 2) (45 s; at (0, 1) it is pre-asymptotic: measured L2 3.39, H1 2.34, n0 2.16):
# under -m slow, with the p = 2 angle pair
# p = 1 needs levels (2, 3) (32 s): under -m slow too; p = 2 keeps the rate test in the default suite
RATE_CASES = [pytest.param(1, 2, 3, marks=pytest.mark.slow), (2, 1, 2), pytest.param(3, 1, 2, marks=pytest.mark.slow)]


@pytest.mark.parametrize("order, coarse, fine", RATE_CASES)
def test_sphere_rates(order, coarse, fine):
    errors, normal_errors = [], []
    for level in (coarse, fine):
        scene, res = sphere_run(order, level, needs=("frames",))
        mesh = res.mesh.mesh
        errors.append(potential_errors(res.thickness_potential, scene.geometry.exact_thickness_potential(),
                                       mesh, order))
        from ngsolve import CF, Integrate, InnerProduct, sqrt, x, y, z
        e_r = CF((x, y, z)) / sqrt(x * x + y * y + z * z)
        d = res.frames.normal - e_r
        normal_errors.append(math.sqrt(Integrate(InnerProduct(d, d), mesh, order=2 * order + 2)))
    # one-sided rate tests (Firedrake style): optimal orders p+1 (L2) and p (H1), 0.3 slack
    assert rate(errors[0]["l2"], errors[1]["l2"]) >= order + 1 - 0.3
    assert rate(errors[0]["h1"], errors[1]["h1"]) >= order - 0.3
    # n0 = grad V3/|grad V3| converges like the gradient
    assert rate(normal_errors[0], normal_errors[1]) >= order - 0.3


def test_sphere_capacitance_and_mid_radius():
    scene, res = sphere_run(3, 1, needs=("middle_surface",))
    g = scene.geometry
    # energy error = H1 error^2 (Galerkin): ~(3.5e-3)^2 / (C h^2) ~ 2e-5 at this level
    assert res.thickness_potential.capacitance == pytest.approx(g.exact_capacitance(), rel=5e-5)
    points = np.asarray(res.middle_surface.surface.points)
    radius = np.linalg.norm(points, axis=1)
    # the V3 = 0 surface is the sphere of the closed form's zero up to the FE error
    # |V3 - V3h| / |grad V3| ~ L2-level error 7e-5 (tests/test_shells.py checks mid_radius is that zero)
    assert np.abs(radius - g.mid_radius).max() < 5e-4 * g.R
    # and the drift statistics against the true middle surface r = R measure exactly r0 - R
    drift = res.middle_surface.drift
    assert drift["mean_drift_over_h"] == pytest.approx(g.exact_mean_drift_over_h(), rel=1e-2)
    # n0 against e_r pointwise: the worst element's gradient error (measured 0.57 deg, mean ~0.05)
    assert res.middle_surface.normal_angle_deg["max"] < 1.0
    assert res.middle_surface.normal_angle_deg["mean"] < 0.2


def test_sphere_mid_radius_converges():
    gaps = []
    for level in (0, 1):
        scene, res = sphere_run(2, level, needs=("middle_surface",))
        radius = np.linalg.norm(np.asarray(res.middle_surface.surface.points), axis=1)
        gaps.append(np.abs(radius - scene.geometry.mid_radius).max())
    # the worst vertex converges at O(h) here: measured 6.93e-3 -> 3.47e-3 (ratio 2.0; vertices on
    # element faces, where n0 and the projection switch element); the mean drift converges faster
    assert gaps[1] < gaps[0] / 1.8


def test_prolate_shell_against_closed_form():
    from ngsolve import CF, Integrate
    previous = None
    for order in (2, 3, 4):
        scene, res = solve({"kind": "prolate", "order": order,
                            "geometry": {"a": 250.0, "b": 75.0, "h": 15.0}, "mesh": {"min_layers": 1}})
        mesh = res.mesh.mesh
        err = potential_errors(res.thickness_potential, scene.geometry.exact_thickness_potential(), mesh, order)
        rel_l2 = err["l2"] / math.sqrt(Integrate(CF(1), mesh)) / scene.geometry.h
        if previous is not None:
            # p-refinement on a fixed curved mesh: measured factors 10.6 and 8.0 per order
            assert rel_l2 < previous / 4
        previous = rel_l2
    assert rel_l2 < 2e-5  # measured 7.7e-6 at p = 4
    c_exact = scene.geometry.exact_capacitance()
    assert abs(res.thickness_potential.capacitance / c_exact - 1) < 1e-6  # measured 1.5e-7


def test_iterative_solver_matches_the_direct_one_and_the_closed_form():
    """CG + BDDC or the two-level Schwarz preconditioner to tol 1e-12 and sparse Cholesky solve the
    same discrete system: their capacitances agree to ~tol (the energy is quadratic in the solution
    error: 1e-12 relative is generous), and all sit at the discretization error from the closed form
    (measured 2e-4 at this coarse level)."""
    results = {}
    for method in ("direct", "cg+bddc", "cg+schwarz"):
        scene, res = solve(dict(SPHERE, order=3, solver={"method": method, "tol": 1e-12}))
        tp = res.thickness_potential
        assert tp.method == method
        assert tp.residual < 1e-10
        results[method] = tp
    assert 0 < results["cg+bddc"].iterations < 200
    assert 0 < results["cg+schwarz"].iterations < 200
    assert results["direct"].iterations == 0
    for method in ("cg+bddc", "cg+schwarz"):
        assert results[method].capacitance == pytest.approx(results["direct"].capacitance, rel=1e-10)
    c_exact = scene.geometry.exact_capacitance()
    for tp in results.values():
        assert 1e-6 < abs(tp.capacitance / c_exact - 1) < 1e-3  # not the exact value: a discrete one


def test_schwarz_solves_refined_meshes_and_leaves_pure_neumann_problems_to_bddc():
    """The two-level Schwarz preconditioner does not use the mesh hierarchy: on the sphere refined
    once (a two-level mesh) it gives BDDC's capacitance (both CG to 1e-12: 1e-10 relative) with
    fewer iterations (measured 44 against 70: a one-sided check with the margin of BDDC's own
    count), and ``auto`` takes it there above its threshold; a potential without Dirichlet faces (singular coarse P1 Laplacian) is solved by BDDC
    and says so."""
    from workbench.potentials import solve_laplace
    from workbench.scene import SolverSpec

    data = dict(SPHERE, order=3, mesh=dict(SPHERE["mesh"], refinements=1))
    cache = StageCache()  # one mesh for both: the mesh stage does not read the solver
    results = {m: solve(dict(data, solver={"method": m, "tol": 1e-12}), cache)[1] for m in ("cg+bddc", "cg+schwarz")}
    # auto above its threshold (0 here) takes Schwarz at order 3, the same answer
    auto = solve(dict(data, solver={"method": "auto", "auto_threshold": 0, "tol": 1e-12}), cache)[1].thickness_potential
    assert auto.method == "cg+schwarz"
    assert auto.capacitance == pytest.approx(results["cg+schwarz"].thickness_potential.capacitance, rel=1e-12)
    assert results["cg+schwarz"].mesh.mesh.levels == 2
    tp = {m: r.thickness_potential for m, r in results.items()}
    assert tp["cg+schwarz"].method == "cg+schwarz" and tp["cg+schwarz"].residual < 1e-10
    assert tp["cg+schwarz"].capacitance == pytest.approx(tp["cg+bddc"].capacitance, rel=1e-10)
    assert tp["cg+schwarz"].iterations < tp["cg+bddc"].iterations
    mesh = results["cg+schwarz"].mesh.mesh
    neumann = solve_laplace(mesh, 2, {}, SolverSpec(method="cg+schwarz"))
    assert neumann.method == "cg+bddc" and neumann.residual == 0.0
    # and auto there, too: no Dirichlet faces, no Schwarz
    assert solve_laplace(mesh, 2, {}, SolverSpec(auto_threshold=0)).method == "cg+bddc"


def test_schwarz_preconditioner_keeps_its_coarse_level_alive():
    """The returned preconditioner owns its P1 space, form and AMG (the AMG's matrix refers to them:
    its CreateColVector crashed the process once they were collected), and its pieces add up: the
    whole is the patch blocks plus the coarse correction on the first ``low_dofs`` (P1) dofs."""
    import gc

    from ngsolve import BilinearForm, H1, TaskManager, dx, grad

    from workbench.potentials import schwarz_preconditioner

    scene, res = sphere_run(3, 0, needs=("mesh",))
    mesh = res.mesh.mesh
    with TaskManager():
        fes = H1(mesh, order=3, dirichlet="outer|inner")
        u, v = fes.TnT()
        a = BilinearForm(grad(u) * grad(v) * dx, condense=True).Assemble()
        pre = schwarz_preconditioner(a, fes, mesh, "outer|inner")
        gc.collect()
        r_low = pre.coarse_inverse.CreateColVector()  # (crashed before)
        assert pre.low_dofs == H1(mesh, order=1).ndof == len(r_low)
        b = a.mat.CreateColVector()
        b.FV().NumPy()[:] = np.random.default_rng(1).standard_normal(len(b))
        whole, parts, x_low = b.CreateVector(), b.CreateVector(), r_low.CreateVector()
        pre.Mult(b, whole)
        parts.data = pre.patches * b
        r_low.data = b[0:pre.low_dofs]
        x_low.data = pre.coarse_inverse * r_low
        parts[0:pre.low_dofs] += x_low
        parts.data -= whole
        assert parts.Norm() <= 1e-14 * whole.Norm()  # the same operations in the same order: round-off at most


def test_auto_solver_switches_by_size():
    from workbench.potentials import choose_method
    from workbench.scene import SolverSpec
    spec = SolverSpec(auto_threshold=1000)
    assert choose_method(spec, 999) == "direct"
    # above the threshold: the two-level Schwarz at orders 2-3, BDDC from order 4 (docs/performance.md)
    assert choose_method(spec, 1001, order=2) == "cg+schwarz"
    assert choose_method(spec, 1001, order=3) == "cg+schwarz"
    assert choose_method(spec, 1001, order=4) == "cg+bddc"
    assert choose_method(SolverSpec(method="direct"), 10 ** 7) == "direct"
    assert choose_method(spec, 10 ** 6, order=1) == "direct"  # P1: BDDC coarse problem = whole system
