"""Error against run time: uniform h, p, adaptive h and adaptive hp refinement (docs/theory.md §8).

Scenes:
  ellipsoid        V3 on the Table 1 ellipsoid; error |C / C_ref - 1| of the capacitance, C_ref the
                   reference of benchmarks/thickness.py (13531.13778915887).
  bean             V3 on the bean embryo (C1-only joints: the curvature jumps across z = 0, x = 0);
                   C_ref from its finest p-run (p = 7), whose distance to p = 6 says how far the
                   1e-6 entries can be trusted (printed).
  ellipsoid_theta  V_theta on the slit Table 1 ellipsoid with polar openings at 0.95 a. The exact
                   V_theta = theta has |grad| = 1/rho, 5.5x larger at the inner rims (rho = 13.6 µm)
                   than at the equator, and its energy concentrates there. Error: the relative
                   energy error |e|_H1^2 / E (for V3 the capacitance error is the same quantity to
                   leading order).
  ellipsoid_theta_tight  the same with openings at 0.965 a (inner rims rho = 6.8 µm, |grad| 11x the
                   equator's): the hardest scene here, the one of goal G-P3. The study's estimator is
                   the equilibrated flux one order lower (efficiency 1.2-1.6, a third of the cost),
                   hp may raise orders to 8 and uniform p runs to 7.
The estimate is the study's estimator (the equilibrated Prager-Synge flux by default), squared and
relative to the energy (same scale as the error). Wall time is cumulative from the first mesh of
each strategy (meshing counted once; one mesh for p, one base mesh refined for h).
Reports the wall time each strategy needs to reach 1e-4, 1e-6 and 1e-8 (the first step from which
its error stays below), the dof ratio of adaptive (h and hp) to uniform-h refinement at equal
estimated error, and goal G-P3: at each target, hp's dofs and wall time against the best uniform
strategy's (the one that reaches it first). Prints a table and writes
benchmarks/results/error_vs_time.json.

    python benchmarks/error_vs_time.py [scene ...] [--replay]   # --replay: table from the stored rows
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
C_REF_ELLIPSOID = 13531.13778915887
MESH = {"curvature_safety": 1.0, "min_layers": 1}
SCENES = {
    "ellipsoid": {"kind": "ellipsoid", "order": 2, "needs": ["thickness_potential"], "mesh": MESH},
    "bean": {"kind": "bean", "order": 2, "needs": ["thickness_potential"], "mesh": MESH},
    "ellipsoid_theta": {"kind": "ellipsoid", "order": 2, "needs": ["thickness_potential"], "mesh": MESH,
                        "geometry": {"slit": True, "pole_cut": 0.95}},
    "ellipsoid_theta_tight": {"kind": "ellipsoid", "order": 2, "needs": ["thickness_potential"], "mesh": MESH,
                              "geometry": {"slit": True, "pole_cut": 0.965}},
}
STUDY = {"levels": [0, 1, 2], "orders": [1, 2, 3, 4, 5, 6], "max_steps": 7, "max_ndof": 400_000,
         "time_budget": 200.0, "bulk": 0.5}
EXTRA = {"bean": {"orders": [1, 2, 3, 4, 5, 6, 7]}, "ellipsoid_theta": {"potential": "theta", "orders": [2, 3, 4, 5, 6]},
         "ellipsoid_theta_tight": {"potential": "theta", "orders": [2, 3, 4, 5, 6, 7], "max_order": 8,
                                   "estimator": "equilibrated_fast"}}
STRATEGIES = ("h", "p", "adaptive", "hp")
TARGETS = (1e-4, 1e-6, 1e-8)


def first_reaching(rows, key, target):
    """The first row (in wall time) from which the strategy's error stays at or below ``target``:
    a capacitance error changes sign under refinement (the curved domain changes too), and a
    sequence crossing zero must not count as having reached the target."""
    rows = sorted(rows, key=lambda r: r["wall_s"])
    for i, r in enumerate(rows):
        if all(later[key] <= target for later in rows[i:]):
            return r
    return None


def relative_errors(name, scene, rows):
    """rel_error and rel_estimate per row (module docstring); returns notes on the reference."""
    notes = {}
    if name.startswith("ellipsoid_theta"):
        for r in rows:
            energy = r["energy"]
            r["rel_error"] = r["error_h1"] ** 2 / energy
            r["rel_estimate"] = r["estimate"] ** 2 / energy
        return notes
    p_rows = sorted((r for r in rows if r["strategy"] == "p"), key=lambda r: r["ndof"])
    c_ref = C_REF_ELLIPSOID if name == "ellipsoid" else p_rows[-1]["capacitance"]
    if name == "bean":
        notes["reference_p6_vs_p7"] = abs(p_rows[-2]["capacitance"] / c_ref - 1)
    notes["c_ref"] = c_ref
    energy = c_ref * scene.geometry.h ** 2
    for r in rows:
        r["rel_error"] = abs(r["capacitance"] / c_ref - 1)
        r["rel_estimate"] = r["estimate"] ** 2 / energy
    return notes


def dof_ratio(rows, strategy):
    """ndof of ``strategy``'s last step whose estimate uniform h also reaches, over the uniform-h
    ndof at that estimate (log-log interpolation; None where uniform h reaches none of its steps)."""
    # (a row whose estimate did not fit in memory has none: estimate NaN)
    h_rows = sorted((r for r in rows if r["strategy"] == "h" and math.isfinite(r["rel_estimate"])),
                    key=lambda r: r["ndof"])
    est = np.log([r["rel_estimate"] for r in h_rows])[::-1]
    dofs = np.log([r["ndof"] for r in h_rows])[::-1]
    within = [r for r in rows if r["strategy"] == strategy and math.isfinite(r["rel_estimate"])
              and est[0] <= math.log(r["rel_estimate"]) <= est[-1]]
    if not within:
        return None, None
    last = within[-1]
    h_ndof = float(np.exp(np.interp(math.log(last["rel_estimate"]), est, dofs)))
    return last["ndof"] / h_ndof, last["rel_estimate"]


def time_to(rows) -> dict:
    """strategy -> target ("1e-04", ...) -> the first row from which the relative error stays below
    it ({wall_s, ndof, order}), or None."""
    times = {}
    for strategy in STRATEGIES:
        rs = [r for r in rows if r["strategy"] == strategy]
        times[strategy] = {}
        for target in TARGETS:
            hit = first_reaching(rs, "rel_error", target)
            times[strategy][f"{target:.0e}"] = None if hit is None else {
                "wall_s": hit["wall_s"], "ndof": hit["ndof"], "order": hit["order"]}
    return times


def g_p3(times):
    """Per target: hp against the uniform strategy (h or p) that reaches it first; ratios > 1 favour hp."""
    out = {}
    for target in (f"{t:.0e}" for t in TARGETS):
        hp = times["hp"][target]
        uniform = [(s, times[s][target]) for s in ("h", "p") if times[s][target] is not None]
        if hp is None or not uniform:
            out[target] = None
            continue
        best, hit = min(uniform, key=lambda sv: sv[1]["wall_s"])
        out[target] = {"best_uniform": best, "dof_ratio": hit["ndof"] / hp["ndof"],
                       "time_ratio": hit["wall_s"] / hp["wall_s"],
                       "met": hit["ndof"] >= 3 * hp["ndof"] and hp["wall_s"] < hit["wall_s"]}
    return out


def main(names):
    from workbench import scene_from_dict
    from workbench.studies import convergence_study

    path = RESULTS / "error_vs_time.json"
    previous = json.loads(path.read_text()) if path.exists() else {}
    report = {k: v for k, v in previous.items() if "dof_ratio_over_h" in v and k not in names}
    replay = "--replay" in names  # recompute the table from the stored rows, solve nothing
    names = [n for n in names if not n.startswith("--")] or list(SCENES)
    if replay:
        report = previous
    for name in names:
        scene = scene_from_dict(dict(SCENES[name], study=dict(STUDY, kind="all", **EXTRA.get(name, {}))))
        if replay:
            rows = previous[name]["rows"]
            notes = {k: v for k, v in previous[name].items() if k not in ("rows", "time_to", "g_p3", "dof_ratio_over_h")}
        else:
            print(f"{name}:")
            rows = convergence_study(scene, STRATEGIES, progress=print)
            notes = relative_errors(name, scene, rows)
        times = time_to(rows)
        ratios = {s: dof_ratio(rows, s) for s in ("adaptive", "hp")}
        report[name] = {"rows": rows, "time_to": times, **notes, "g_p3": g_p3(times),
                        "dof_ratio_over_h": {s: {"ratio": r, "at_rel_estimate": e} for s, (r, e) in ratios.items()}}
    print()
    print(f"{'scene':22s} {'strategy':9s}" + "".join(f"{'to ' + format(t, '.0e'):>25s}" for t in TARGETS)
          + "  best error (ndof, wall)")
    for name, rep in report.items():
        for strategy, t in rep["time_to"].items():
            cells = []
            for target in (f"{t:.0e}" for t in TARGETS):
                v = t.get(target)
                cells.append("not reached" if v is None else f"{v['wall_s']:.2f} s (p={v['order']}, {v['ndof']})")
            rs = [r for r in rep["rows"] if r["strategy"] == strategy]
            best = min(rs, key=lambda r: r["rel_error"])
            print(f"{name:22s} {strategy:9s}" + "".join(f"{c:>25s}" for c in cells)
                  + f"  {best['rel_error']:.2e} ({best['ndof']}, {best['wall_s']:.1f} s)")
        for s, d in rep["dof_ratio_over_h"].items():
            print(f"{name:22s} dof ratio {s}/uniform h " + ("not measured: no common estimate" if d["ratio"] is None
                  else f"at estimate {d['at_rel_estimate']:.2e}: {d['ratio']:.2f}"))
        for target, g in rep.get("g_p3", {}).items():
            if g is not None:
                print(f"{name:22s} G-P3 at {target}: {g['best_uniform']} needs {g['dof_ratio']:.2f}x hp's dofs and "
                      f"{g['time_ratio']:.2f}x its time: {'met' if g['met'] else 'not met'}")
        if "reference_p6_vs_p7" in rep:
            print(f"{name:22s} reference: p = 6 differs from p = 7 by {rep['reference_p6_vs_p7']:.1e}")
    RESULTS.mkdir(exist_ok=True)
    path.write_text(json.dumps(report, indent=1, default=float))
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1:])
