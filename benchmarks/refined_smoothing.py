"""What one pass of Netgen's face swaps and node moves after each uniform refinement
(``mesh.smooth_refined = 1``) does to the curved geometry of a refined coarse mesh.

The 324-tet default sphere (R = 75 µm, h = 15 µm, curvature safety 2, one layer), refined once and
twice, curved at orders 3, 4, 5, kept as it is where curved elements fold (``mesh.curving =
"keep"``): the relative volume error against 4/3 pi (Ro^3 - Ri^3), the folded curved elements
and the meshing time, nested (``smooth_refined = 0``) and smoothed. Prints the table and writes
benchmarks/results/refined_smoothing.json (about 30 s on 2 cores).

    python benchmarks/refined_smoothing.py
"""
from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
SPHERE = {"kind": "sphere", "geometry": {"R": 75.0, "h": 15.0}, "mesh": {"min_layers": 1, "curving": "keep"}}


def row(refinements: int, order: int, passes: int) -> dict:
    from ngsolve import CF, Integrate, TaskManager

    from workbench import scene_from_dict
    from workbench.meshing import mesh_scene

    scene = scene_from_dict(dict(SPHERE, order=order,
                                 mesh=dict(SPHERE["mesh"], refinements=refinements, smooth_refined=passes)))
    t0 = time.perf_counter()
    result = mesh_scene(scene)
    mesh_s = time.perf_counter() - t0
    with TaskManager():
        volume = Integrate(CF(1), result.mesh, order=2 * order + 2)
    return {"refinements": refinements, "order": order, "smooth_refined": passes, "ne": result.mesh.ne,
            "volume_rel_error": abs(volume / scene.geometry.exact_volume() - 1),
            "inverted_elements": result.quality["inverted_elements"], "mesh_s": mesh_s}


def main() -> None:
    import ngsolve

    ngsolve.SetNumThreads(2)
    rows = []
    print(f"{'refinements':>11s} {'order':>5s} {'ne nested':>9s} {'error nested':>12s} {'folded':>6s} "
          f"{'ne smoothed':>11s} {'error smoothed':>14s} {'folded':>6s} {'mesh s':>13s}", flush=True)
    for refinements in (1, 2):
        for order in (3, 4, 5):
            nested, smoothed = row(refinements, order, 0), row(refinements, order, 1)
            rows += [nested, smoothed]
            print(f"{refinements:11d} {order:5d} {nested['ne']:9d} {nested['volume_rel_error']:12.1e} "
                  f"{nested['inverted_elements']:6d} {smoothed['ne']:11d} {smoothed['volume_rel_error']:14.1e} "
                  f"{smoothed['inverted_elements']:6d} {nested['mesh_s']:6.2f}/{smoothed['mesh_s']:6.2f}", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "refined_smoothing.json").write_text(json.dumps(
        {"machine": platform.platform(), "cpus": os.cpu_count(), "threads": 2, "scene": SPHERE, "rows": rows},
        indent=2))
    print(f"wrote {RESULTS / 'refined_smoothing.json'}")


if __name__ == "__main__":
    main()
