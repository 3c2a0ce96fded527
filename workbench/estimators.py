"""A posteriori error estimation and adaptive refinement on curved meshes (docs/theory.md §8).

Two estimators of the H1-seminorm error |V - V_h|, each eta = sqrt(sum eta_T^2),
eta_T = ||sigma - grad V_h||_T for a recovered flux sigma:

- ``equilibrated`` (the default): sigma is *equilibrated*, div sigma = 0 in every element, normal
  component continuous across every interior face (the slit included: the flux is continuous
  there) and zero on the faces with natural conditions. It is the hybridized dual mixed solution
  (broken H(div) of order p with divergence-free high-order shapes, a P0 multiplier for the
  divergence, a facet multiplier for the normal continuity; everything but the facet multiplier is
  condensed element by element). Prager-Synge: for any such sigma,
  |V - V_h|^2 + ||grad V - sigma||^2 = ||sigma - grad V_h||^2, so eta is an upper bound (up to the
  geometry and quadrature errors) and, because the mixed flux of order p converges one order faster
  than grad V_h, eta / |V - V_h| -> 1 at every order. Measured efficiency 1.00-1.01 on the sphere,
  0.92-1.53 for V_theta at tight polar openings, p = 1..6.
- ``zz`` (Zienkiewicz-Zhu): sigma is the averaged projection of grad V_h into vector H1 of the same
  order (``GridFunction.Set``). Cheap, but the averaging of high-order dofs is not consistent: it
  overestimates more and more with p (measured efficiency 0.44, 0.76, 1.0, 1.5, 2.0, 2.7 at
  p = 1..6 on the sphere; 13 at p = 6 on V_theta).

``adaptive_solve(scene, solve, exact=None, ...)`` runs solve -> estimate -> Dörfler mark -> bisect
and curve again (or, where curved children fold, generate the shell again with half the local size
on the marked elements) until a tolerance, a dof budget or a time budget is reached. Every step is
recorded and reported through ``progress``.

hp variant (``hp=True``): each marked element is either p-refined (its order + 1) where the
solution is locally smooth, or bisected where it is not. Smoothness is read from the decay of the
hierarchical parts of grad V_h on the element: with g_k its element-wise L2 projection onto
polynomials of degree k, c_k = ||g_k - g_{k-1}||_T, the ratio r_T = c_{p-1} / c_{p-2} estimates the
factor by which one more degree would reduce the element's error (for an analytic V with local
length scale rho, r_T ~ p h_T / rho). r_T < ``smooth_threshold`` -> raise the order, else bisect;
the default 0.5 is below one bisection's error factor at p = 2 (2^(-p/3) = 0.63 for an h reduced by
2^(1/3)). Children inherit their parent's order; after a remesh, each new element takes the order
of the old element nearest to it.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

__all__ = ["zz_estimator", "equilibrated_estimator", "estimate", "ESTIMATORS", "true_h1_error", "dorfler_mark",
           "refine_marked", "smoothness_ratio", "adaptive_solve", "element_sizes", "transfer_orders"]

from .scene import STUDY_ESTIMATORS as ESTIMATORS  # noqa: E402  (one table of the names)


def estimate(kind: str, solution, mesh, order: int, element_orders=None):
    """(eta, eta_T^2 per element) of the named estimator (module docstring)."""
    if kind == "equilibrated":
        return equilibrated_estimator(solution, mesh, order, element_orders)
    if kind == "equilibrated_fast":  # the flux one order lower: ~3x cheaper, efficiency ~1.3
        return equilibrated_estimator(solution, mesh, order, element_orders, flux_shift=-1)
    if kind == "zz":
        return zz_estimator(solution, mesh, order, element_orders)
    raise ValueError(f"unknown estimator {kind!r}: {', '.join(ESTIMATORS)}")


def equilibrated_estimator(solution, mesh, order: int, element_orders=None, flux_shift: int = 0):
    """(eta, eta_T^2 per element as numpy) from the equilibrated flux of the module docstring, of the
    solution's (possibly variable) order. The faces where the solution has Dirichlet values carry
    no flux condition; with none (V_theta) the facet multiplier is fixed at one dof."""
    from ngsolve import (BitArray, BilinearForm, FacetFESpace, GridFunction, HDiv, InnerProduct, Integrate,
                         L2, LinearForm, Preconditioner, TaskManager, div, dx, specialcf)

    from .potentials import most_common_order, node_orders, rx, set_element_orders

    if element_orders is not None:
        order = int(max(element_orders))
    flux_order = max(order + flux_shift, 0)
    dirichlet = "|".join(rx(f) for f in getattr(solution, "dirichlet", ()))
    if element_orders is None:
        V = HDiv(mesh, order=flux_order, discontinuous=True, hodivfree=True)
        F = FacetFESpace(mesh, order=flux_order, dirichlet=dirichlet)
    else:  # each cell its own order, each face the largest around it
        nodes = node_orders(mesh, np.maximum(np.asarray(element_orders) + flux_shift, 0))
        facet = "face" if mesh.dim == 3 else "edge"
        V = HDiv(mesh, order=most_common_order(nodes), discontinuous=True, hodivfree=True)
        set_element_orders(V, mesh, None, nodes, kinds=("cell", facet))
        F = FacetFESpace(mesh, order=most_common_order({facet: nodes[facet]}), dirichlet=dirichlet)
        set_element_orders(F, mesh, None, nodes, kinds=(facet,))
    Q = L2(mesh, order=0)
    X = V * Q * F
    (s, q, lam), (t, r, mu) = X.TnT()
    n = specialcf.normal(mesh.dim)
    a = BilinearForm(X, condense=True)
    a += (InnerProduct(s, t) + div(t) * q + div(s) * r) * dx
    a += (-(t * n) * lam - (s * n) * mu) * dx(element_boundary=True)
    # the condensed facet system: sparse Cholesky while it is small, CG + BDDC beyond (measured on
    # 1e5 P2 tets: 1.3e6 facet dofs, BDDC 33 s against Cholesky's memory-bound 60 s)
    iterative = F.ndof > FACET_DIRECT_LIMIT and bool(dirichlet)
    if not iterative and F.ndof > FACET_DIRECT_MAX:
        # no Dirichlet face (V_theta: one pinned dof) leaves the singular facet system to the direct
        # factorization, whose memory grows faster than the dofs (measured: 273k facet dofs peak at
        # 1.6 GB; 2.2M dofs passed 21 GB and were stopped)
        from .errors import BudgetError
        raise BudgetError(f"the equilibrated estimator's facet system has {F.ndof} dofs ({mesh.ne} elements at "
                          f"order {flux_order}) with no Dirichlet face, above the {FACET_DIRECT_MAX} a direct "
                          "factorization fits in memory here; use study.estimator = 'zz' or lower study.max_ndof "
                          "or study.levels")
    pre = Preconditioner(a, "bddc") if iterative else None
    f = LinearForm(InnerProduct(solution.gradient, t) * dx(bonus_intorder=2))
    sol = GridFunction(X)
    with TaskManager():
        a.Assemble()
        f.Assemble()
        free = BitArray(X.FreeDofs(True))
        if not dirichlet:  # pure Neumann: the multiplier is fixed up to a constant
            offset = V.ndof + Q.ndof
            first = next(i for i in range(F.ndof) if free[offset + i])
            free[offset + first] = False
        rhs = f.vec.CreateVector()
        rhs.data = f.vec + a.harmonic_extension_trans * f.vec
        if iterative:
            from ngsolve.krylovspace import CGSolver
            inverse = CGSolver(a.mat, pre.mat, tol=1e-10, maxiter=1000)
        else:
            inverse = a.mat.Inverse(free, inverse="sparsecholesky")
        sol.vec.data = inverse * rhs
        sol.vec.data += a.harmonic_extension * sol.vec
        sol.vec.data += a.inner_solve * rhs
        diff = sol.components[0] - solution.gradient
        local = np.asarray(Integrate(InnerProduct(diff, diff), mesh, element_wise=True, order=2 * order + 2))
    return math.sqrt(max(local.sum(), 0.0)), local


# facet dofs above which the equilibration's condensed system is solved by CG + BDDC
FACET_DIRECT_LIMIT = 300_000
# facet dofs above which a system that must be factorized (no Dirichlet face) is refused
FACET_DIRECT_MAX = 800_000


def zz_estimator(solution, mesh, order: int, element_orders=None):
    """(eta, eta_T^2 per element as numpy) of a solved potential (value + gradient CFs); the
    recovered flux has the solution's (possibly variable) order."""
    from ngsolve import GridFunction, InnerProduct, Integrate, TaskManager, VectorH1

    from .potentials import variable_order_space

    if element_orders is not None:
        order = int(max(element_orders))
    with TaskManager():
        flux = GridFunction(variable_order_space(VectorH1, mesh, order, element_orders))
        flux.Set(solution.gradient)
        diff = flux - solution.gradient
        local = np.asarray(Integrate(InnerProduct(diff, diff), mesh, element_wise=True, order=2 * order + 2))
    return math.sqrt(max(local.sum(), 0.0)), local


def true_h1_error(solution, exact, mesh, order: int) -> float:
    """|V - V_h|_H1 against ``exact = (value, gradient)`` CFs (:func:`workbench.exact.potential_errors`)."""
    from .exact import potential_errors
    return potential_errors(solution, exact, mesh, order)["h1"]


def dorfler_mark(local: np.ndarray, bulk: float) -> np.ndarray:
    """The smallest set of elements whose eta_T^2 add up to ``bulk`` of the total (boolean mask)."""
    order = np.argsort(local)[::-1]
    cumulative = np.cumsum(local[order])
    count = int(np.searchsorted(cumulative, bulk * cumulative[-1]) + 1)
    mask = np.zeros(len(local), dtype=bool)
    mask[order[:count]] = True
    return mask


def refine_marked(mesh, mask: np.ndarray, order: int, element_orders=None):
    """Bisect the marked elements (and what conformity needs), then curve again. With
    ``element_orders`` the children inherit their parent's order; returns the new orders.
    No variable-order space may be alive here (measured: Refine then corrupts the heap)."""
    from ngsolve import ElementId, VOL
    for el in mesh.Elements(VOL):
        mesh.SetRefinementFlag(el, bool(mask[el.nr]))
    ne_before = mesh.ne
    mesh.Refine()
    mesh.Curve(order)
    if element_orders is None:
        return None
    orders = np.empty(mesh.ne, dtype=int)
    orders[:ne_before] = element_orders
    for i in range(ne_before, mesh.ne):  # a parent is older than its child, possibly new itself
        orders[i] = orders[mesh.GetParentElement(ElementId(VOL, i)).nr]
    return orders


def smoothness_ratio(solution, mesh, element_orders) -> np.ndarray:
    """r_T = c_{p-1} / c_{p-2} per element (module docstring): small where V_h is locally smooth.
    Three element-wise projections of grad V_h, each element onto its own degrees p_T - 1, p_T - 2
    and p_T - 3 (variable-order L2 spaces): the projections are nested, so c_k = ||g_k - g_{k-1}||
    needs no other degree (projecting every element onto every degree up to the largest cost 4.5 s
    on 6 806 tets with a few at p = 6, measured)."""
    from ngsolve import GridFunction, InnerProduct, Integrate, L2, TaskManager

    from .potentials import most_common_order, set_element_orders

    p = np.asarray(element_orders, dtype=np.int64)
    q = 2 * int(p.max())

    def projection(shift):
        degrees = np.maximum(p - shift, 0)
        nodes = {"cell": degrees}
        space = L2(mesh, order=most_common_order(nodes))
        set_element_orders(space, mesh, None, nodes, kinds=("cell",))
        g = GridFunction(space ** mesh.dim)
        g.Set(solution.gradient)  # L2 spaces: Set is the element-wise L2 projection
        return g

    def norms(cf):
        return np.sqrt(np.maximum(np.asarray(Integrate(InnerProduct(cf, cf), mesh, element_wise=True, order=q)), 0.0))

    with TaskManager():
        g1, g2, g3 = projection(1), projection(2), projection(3)
        top = norms(g1 - g2)                                    # c_{p-1}
        below = np.where(p >= 3, norms(g2 - g3), norms(g2))     # c_{p-2}; g_{-1} = 0 where p = 2
        scale = norms(g1)                                       # ~ ||grad V_h||_T
    # a top part at round-off level is resolved (ratio 0), whatever the part below it is
    resolved = top <= 1e-10 * scale
    ratio = np.where(resolved, 0.0, top / np.maximum(below, 1e-300))
    return np.where(p >= 2, ratio, 1.0)  # p = 1 has a single part: no decay to judge, not smooth


def element_sizes(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(centroids (ne, 3), mean edge length (ne,)) of the straight elements: the local h Netgen
    reproduces when it is given as a size restriction (the longest edge lets it coarsen: measured,
    6 858 elements came back as 3 595)."""
    from .meshing import element_corners

    corners = element_corners(mesh)
    edges = [np.linalg.norm(corners[:, i] - corners[:, j], axis=1)
             for i in range(corners.shape[1]) for j in range(i + 1, corners.shape[1])]
    centroids = corners.mean(axis=1)
    if centroids.shape[1] == 2:
        centroids = np.column_stack([centroids, np.zeros(len(centroids))])
    return centroids, np.mean(edges, axis=0)


def transfer_orders(orders: np.ndarray, old_centroids: np.ndarray, new_mesh) -> np.ndarray:
    """Each new element takes the order of the old element whose centroid is nearest to its own
    (point location in the curved old mesh misses centroids near the boundary, where the two meshes'
    curved faces differ; measured: a third of the orders fell back to the default)."""
    from scipy.spatial import cKDTree
    new_centroids, _ = element_sizes(new_mesh)
    _, nearest = cKDTree(old_centroids).query(new_centroids)
    return np.asarray(orders)[nearest].astype(int)


# Netgen's mean edge per unit of the local size h it is given (measured 1.46 and 1.43 on the
# sphere shell at maxh 0.25 and 0.12): a size restriction of sizes / 1.45 gives back mean edges ~sizes
NETGEN_EDGE_PER_H = 1.45


def adaptive_solve(scene, solve, exact=None, estimator: str = "equilibrated", bulk: float = 0.5,
                   tol: float = 0.0, max_ndof: int = 200_000, max_steps: int = 12, time_budget: float = 120.0,
                   hp: bool = False, smooth_threshold: float = 0.5, max_order: int = 6,
                   measure=None, progress=print) -> list[dict]:
    """The adaptive loop on the scene's shell: solve -> estimate -> Dörfler mark -> refine, until a
    tolerance, a dof budget, a step budget or a time budget. ``solve(mesh, element_orders) ->
    LaplaceSolution`` (``element_orders`` None for pure h); ``exact`` = (value, gradient) CFs for the
    true error; ``estimator`` one of :data:`ESTIMATORS`; ``measure(mesh, solution) -> dict`` adds
    the scene's own quantities to each record.

    h-refinement bisects the marked elements (``Mesh.Refine``) and curves again. Where curved
    children fold (det J < 0; on the slit Table 1 shell 37 of 54 448 children folded and the V_theta
    error rose from 0.64 to 9.0, measured) the step *remeshes* instead: Netgen generates the shell
    again with the current mean edge everywhere and half of it on the marked elements (a size field
    of ``RestrictH`` points), curved and checked like every mesh. Remeshing is the fallback, not the
    rule: a new mesh perturbs the whole solution (measured: the error can rise by 10-30 % after one)
    and Netgen's size field is only approximate (halving it everywhere gave 1.8x, not 8x, the
    elements). ``hp``: marked elements where the solution is smooth
    (:func:`smoothness_ratio` < ``smooth_threshold``) get their order + 1 (capped at ``max_order``),
    the others are bisected (children inherit the order; after a remesh, orders pass by location).

    One record per step. ``wall_s`` is the method's cost, cumulative from the first mesh: meshing,
    solves, estimates, marking, refining, remeshing and curving; the diagnostics (true error, volume,
    curved-element quality, the scene's quantities) are computed outside it."""
    import gc

    from ngsolve import CF, Integrate, InnerProduct, Mesh

    from .errors import BudgetError
    from .meshing import curve_without_folds, curved_quality, mesh_scene

    rows = []
    t0 = time.perf_counter()
    mr = mesh_scene(scene)
    mesh = mr.mesh
    cost = time.perf_counter() - t0
    order = scene.order
    orders = np.full(mesh.ne, order, dtype=int) if hp else None
    geometry_order = order  # the curving's order: the highest element order, or above it where that folds
    remeshes = kept_parent = 0

    def remesh(old, centroids, sizes, curve_order):
        """A new mesh whose mean edge is ``sizes`` at ``centroids``, at the curvature safety the old
        mesh needed."""
        spec = dataclasses.replace(scene.mesh, min_layers=1, refinements=0,
                                   curvature_safety=old.generation.get("curvature_safety", scene.mesh.curvature_safety))
        return mesh_scene(scene.replace(mesh=spec, order=curve_order), restrictions=np.column_stack([centroids, sizes / NETGEN_EDGE_PER_H]))

    for step in range(max_steps):
        t0 = time.perf_counter()
        sol = solve(mesh, orders)
        p_max = order if orders is None else int(orders.max())
        t1 = time.perf_counter()
        try:
            eta, local = estimate(estimator, sol, mesh, order, orders)
        except BudgetError as exc:  # the estimate does not fit: the loop ends at the last estimated step
            progress(f"  {'hp' if hp else 'adaptive'} step {step}: stopped, {exc}")
            if rows:
                rows[-1]["stopped"] = str(exc)
            break
        t_est = time.perf_counter() - t1
        cost += time.perf_counter() - t0
        row = {"step": step, "ne": mesh.ne, "ndof": sol.ndof, "estimate": eta, "estimator": estimator,
               "order": p_max, "geometry_order": geometry_order, "remeshes": remeshes,
               "bisections_undone": kept_parent, "assemble_s": sol.timings.get("assemble", 0.0),
               "solve_s": sol.timings.get("solve", 0.0), "estimate_s": t_est,
               "volume": Integrate(CF(1), mesh, order=2 * p_max),
               "energy": Integrate(InnerProduct(sol.gradient, sol.gradient), mesh, order=2 * p_max),
               **{f"curved_{k}": v for k, v in curved_quality(mesh, geometry_order).items()}}
        if orders is not None:
            row["mean_order"] = float(orders.mean())
        if exact is not None:
            row["error_h1"] = true_h1_error(sol, exact, mesh, p_max)
            row["efficiency"] = eta / row["error_h1"] if row["error_h1"] > 0 else float("nan")
        if measure is not None:
            row.update(measure(mesh, sol))
        row["wall_s"] = cost
        rows.append(row)
        progress(f"  {'hp' if hp else 'adaptive'} step {step}: ne {mesh.ne}, ndof {sol.ndof}, estimate {eta:.3e}"
                 + (f", true {row['error_h1']:.3e}, efficiency {row['efficiency']:.2f}" if exact is not None else ""))
        if eta <= tol or sol.ndof >= max_ndof or cost >= time_budget or step == max_steps - 1:
            break
        t0 = time.perf_counter()
        marked = dorfler_mark(local, bulk)
        if orders is not None:
            smooth = smoothness_ratio(sol, mesh, orders) < smooth_threshold
            raise_order = marked & smooth & (orders < max_order)
            marked = marked & ~raise_order
            orders = orders + raise_order
            row["p_refined"], row["h_refined"] = int(raise_order.sum()), int(marked.sum())
        del sol
        gc.collect()  # the variable-order spaces of this step go before the mesh changes
        top = order if orders is None else int(orders.max())
        parent = None
        if marked.any():
            centroids, sizes = element_sizes(mesh)
            target = np.where(marked, sizes / 2, sizes)
            orders_before = orders
            if orders is not None:  # hp: the mesh before the bisection, in case its children fold
                parent = (mesh.ngmesh.Copy(), geometry_order)
            orders = refine_marked(mesh, marked, top, orders)
            geometry_order = top
        elif top > geometry_order:
            (centroids, target), orders_before = element_sizes(mesh), orders
            mesh.Curve(top)  # the geometry follows the highest order
            geometry_order = top
        else:
            target = None
        if target is not None and curved_quality(mesh, geometry_order)["inverted_elements"]:
            # bisected or re-curved elements fold: a geometry an order or two higher often does not
            # (meshing.curve_without_folds); else generate the shell again with these local sizes
            higher = curve_without_folds(mesh, geometry_order + 1)
            raisable = None if parent is None else marked & (orders_before < max_order)
            if higher is not None:
                geometry_order = higher
            elif raisable is not None and raisable.any():
                # hp: a remesh throws the orders away (measured on V_theta at 0.965 a: 4 bisected
                # rim elements folded, the new mesh had 5.7x the elements and the step took 40 s);
                # keep the parent mesh and raise these elements' orders instead
                mesh = Mesh(parent[0])
                orders = orders_before + raisable
                geometry_order = curve_without_folds(mesh, int(orders.max()))
                if geometry_order is None:  # the parent's own curving did not fold
                    geometry_order = parent[1]
                    mesh.Curve(geometry_order)
                kept_parent += 1
            else:
                new = remesh(mr, centroids, target, geometry_order)
                if orders is not None:
                    orders = transfer_orders(orders_before, centroids, new.mesh)
                mr, mesh = new, new.mesh
                remeshes += 1
        cost += time.perf_counter() - t0
    return rows
