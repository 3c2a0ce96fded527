"""Error against run time for V3: uniform h, p and adaptive refinement (SPEC §8).

Scenes: the Table 1 ellipsoid and the bean embryo (the hardest one we found for V3: its tangential
joints are C1 only, so the curvature jumps across z = 0 and x = 0 and the solution is less regular
there). The error is the capacitance's, |C / C_ref - 1|, with C_ref from the finest run of all
strategies (the ellipsoid: the reference of benchmarks/thickness.py, 13531.13778915887); the
estimate is the ZZ estimator relative to |V3|_H1. Reports the wall time each strategy needs to
reach 1e-4 and 1e-6, and the dof ratio adaptive / uniform-h at equal estimated error.
Prints a table and writes benchmarks/results/error_vs_time.json.

    python benchmarks/error_vs_time.py
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
C_REF_ELLIPSOID = 13531.13778915887
SCENES = {
    "ellipsoid": {"kind": "ellipsoid", "order": 2, "needs": ["thickness_potential"],
                  "mesh": {"curvature_safety": 1.0, "min_layers": 1}},
    "bean": {"kind": "bean", "order": 2, "needs": ["thickness_potential"],
             "mesh": {"curvature_safety": 1.0, "min_layers": 1}},
}
STUDY = {"levels": [0, 1, 2], "orders": [1, 2, 3, 4, 5, 6], "max_steps": 7, "max_ndof": 400_000,
         "time_budget": 200.0, "bulk": 0.5}


def first_reaching(rows, key, target):
    hits = [r for r in rows if r[key] <= target]
    return min(hits, key=lambda r: r["wall_s"]) if hits else None


def main():
    from workbench import scene_from_dict
    from workbench.studies import convergence_study

    report = {}
    for name, data in SCENES.items():
        scene = scene_from_dict(dict(data, study=dict(STUDY, kind="all")))
        print(f"{name}:")
        rows = convergence_study(scene, progress=print)
        c_ref = C_REF_ELLIPSOID if name == "ellipsoid" else \
            max((r for r in rows if r["strategy"] == "p"), key=lambda r: r["ndof"])["capacitance"]
        energy = c_ref * scene.geometry.h ** 2
        for r in rows:
            r["rel_error"] = abs(r["capacitance"] / c_ref - 1)
            r["rel_estimate"] = r["estimate"] / math.sqrt(energy)
        times = {}
        for strategy in ("h", "p", "adaptive"):
            rs = [r for r in rows if r["strategy"] == strategy]
            times[strategy] = {}
            for target in (1e-4, 1e-6):
                hit = first_reaching(rs, "rel_error", target)
                times[strategy][f"{target:.0e}"] = None if hit is None else {
                    "wall_s": hit["wall_s"], "ndof": hit["ndof"], "order": hit["order"]}
        # dof ratio adaptive / uniform h at the adaptive run's final estimate (log-log interpolation)
        h_rows = sorted((r for r in rows if r["strategy"] == "h"), key=lambda r: r["ndof"])
        a_last = [r for r in rows if r["strategy"] == "adaptive"][-1]
        est = np.log([r["rel_estimate"] for r in h_rows])[::-1]
        dofs = np.log([r["ndof"] for r in h_rows])[::-1]
        h_ndof = float(np.exp(np.interp(math.log(a_last["rel_estimate"]), est, dofs)))
        ratio = a_last["ndof"] / h_ndof
        report[name] = {"rows": rows, "c_ref": c_ref, "time_to": times,
                        "dof_ratio_adaptive_over_h": ratio, "at_rel_estimate": a_last["rel_estimate"]}
    print()
    print(f"{'scene':10s} {'strategy':9s} {'to 1e-4':>22s} {'to 1e-6':>22s}")
    for name, rep in report.items():
        for strategy, t in rep["time_to"].items():
            cells = []
            for target in ("1e-04", "1e-06"):
                v = t[target]
                cells.append("not reached" if v is None else f"{v['wall_s']:.2f} s (p={v['order']}, {v['ndof']})")
            print(f"{name:10s} {strategy:9s} {cells[0]:>22s} {cells[1]:>22s}")
        print(f"{name:10s} dof ratio adaptive/uniform at estimate {rep['at_rel_estimate']:.2e}: "
              f"{rep['dof_ratio_adaptive_over_h']:.2f}")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "error_vs_time.json").write_text(json.dumps(report, indent=1, default=float))
    print(f"wrote {RESULTS / 'error_vs_time.json'}")


if __name__ == "__main__":
    main()
