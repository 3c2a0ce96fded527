"""Where the sparse Cholesky stops paying: ``solver.method = "auto"``'s threshold, measured.

For shells of one to four element layers through the thickness (the Table 1 ellipsoid, the bean
and the thick sphere of the rate tests, at orders 2-5 and 0-2 uniform refinements: 1e4 to 2.3e5
dofs), V3 is solved with the sparse Cholesky on the condensed system and with the iterative method
``auto`` takes above its threshold (CG + two-level Schwarz at orders 2-3, CG + BDDC from order 4),
in one process per case, the two methods alternating, medians of ``--repeats``. Reports
assembly + solve (the preconditioner's set-up or the factorization included), the ratio
direct / iterative, the capacitances of both, and which method ``auto`` picks at the default
``solver.auto_threshold``; writes benchmarks/results/solver_choice.json.

    python benchmarks/solver_choice.py [--repeats 3]
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import statistics
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"

ELLIPSOID = {"kind": "ellipsoid", "geometry": {"a": 250.0, "b": 75.0, "c": 75.0, "h": 15.0},
             "mesh": {"curvature_safety": 1.5, "min_layers": 1}}
BEAN = {"kind": "bean", "geometry": {"anterior": 265.0, "posterior": 235.0, "dorsal": 80.0, "ventral": 95.0,
                                     "lateral": 82.5, "h": 15.0},
        "mesh": {"curvature_safety": 1.0, "min_layers": 1}}
# tests/test_thickness_potential.py's sphere for rates: h/R = 1/2, about one element across
THICK_SPHERE = {"kind": "sphere", "geometry": {"R": 1.0, "h": 0.5}, "mesh": {"maxh": 0.25, "min_layers": 1}}

# (label, scene, order, uniform refinements)
CASES = [
    ("ellipsoid", ELLIPSOID, 2, 0), ("ellipsoid", ELLIPSOID, 3, 0), ("ellipsoid", ELLIPSOID, 4, 0),
    ("ellipsoid", ELLIPSOID, 5, 0), ("ellipsoid", ELLIPSOID, 2, 1), ("ellipsoid", ELLIPSOID, 3, 1),
    ("bean", BEAN, 2, 0), ("bean", BEAN, 3, 0), ("bean", BEAN, 4, 0),
    ("thick sphere", THICK_SPHERE, 2, 1), ("thick sphere", THICK_SPHERE, 3, 1), ("thick sphere", THICK_SPHERE, 2, 2),
]


def scene_for(data: dict, order: int, refinements: int, method: str):
    from workbench import scene_from_dict
    return scene_from_dict(dict(data, order=order, needs=["thickness_potential"], solver={"method": method},
                                mesh=dict(data["mesh"], refinements=refinements)))


def iterative_method(order: int) -> str:
    """The method ``auto`` takes above its threshold at ``order``: choose_method's own answer with
    the threshold at 0 (the cases are of order >= 2; order 1 always goes direct)."""
    from workbench.potentials import choose_method
    from workbench.scene import SolverSpec
    return choose_method(SolverSpec(auto_threshold=0), 1, order)


def one_case(data, order, refinements, repeats, queue):
    import ngsolve

    from workbench.meshing import mesh_scene
    from workbench.potentials import choose_method, thickness_potential
    from workbench.scene import SolverSpec

    ngsolve.SetNumThreads(2)
    mesh = mesh_scene(scene_for(data, order, refinements, "direct"))  # one mesh for both methods
    iterative = iterative_method(order)
    seconds = {"direct": [], iterative: []}
    capacitance = {}
    for _ in range(repeats):
        for method in seconds:
            solution = thickness_potential(scene_for(data, order, refinements, method), mesh=mesh)
            seconds[method].append(solution.timings["assemble"] + solution.timings["solve"])
            capacitance[method] = solution.capacitance
            ndof = solution.ndof
    direct, iter_s = statistics.median(seconds["direct"]), statistics.median(seconds[iterative])
    queue.put({"ndof": ndof, "layers": mesh.layers.get("median"), "ne": mesh.mesh.ne, "iterative": iterative,
               "direct_s": direct, "iterative_s": iter_s, "direct_over_iterative": direct / iter_s,
               "capacitance_direct": capacitance["direct"], "capacitance_iterative": capacitance[iterative],
               "auto_picks": choose_method(SolverSpec(), ndof, order),
               "faster": "direct" if direct < iter_s else iterative})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from workbench.scene import SolverSpec
    ctx = mp.get_context("spawn")  # a fresh process per case: no factor or cache carried over
    rows = []
    print(f"{'scene':<13} {'p':>2} {'ref':>3} {'ndof':>8} {'layers':>6} {'direct s':>9} {'iterative s':>12} "
          f"{'ratio':>6}  auto picks")
    for label, data, order, refinements in CASES:
        queue = ctx.Queue()
        proc = ctx.Process(target=one_case, args=(data, order, refinements, args.repeats, queue))
        proc.start()
        row = queue.get()
        proc.join()
        row = {"scene": label, "order": order, "refinements": refinements, **row}
        rows.append(row)
        print(f"{label:<13} {order:>2} {refinements:>3} {row['ndof']:>8} {row['layers'] or 0:>6.2f} "
              f"{row['direct_s']:>9.2f} {row['iterative_s']:>8.2f} {row['iterative'][3:]:>3} "
              f"{row['direct_over_iterative']:>6.2f}  {row['auto_picks']}", flush=True)
    out = {"machine": platform.platform(), "cpus": mp.cpu_count(), "repeats": args.repeats,
           "auto_threshold": SolverSpec().auto_threshold, "rows": rows}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "solver_choice.json").write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {RESULTS / 'solver_choice.json'}")


if __name__ == "__main__":
    main()
