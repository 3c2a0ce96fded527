"""Netgen's mesh generation with and without NGSolve's task manager (workbench.meshing.PARALLEL_MESHING),
on a quiet machine and with one busy process beside it (a core taken, as a browser redrawing a 3D
view or a Jupyter server takes one beside a notebook's kernel; notebook 01's thickness slider
re-meshes at every move).

For each scene's whole mesh stage (``workbench.meshing.mesh_scene``: Netgen, curving, the fold
checks and any regeneration, in process): the two settings alternated ``--repeats`` times in each
condition, the medians, their ratio, and whether both settings give the same mesh (the points, to
the last bit). The scenes: the default ellipsoid (Table 1), notebook 01's slider at h = 20 µm and
12.5 µm (order 3, ``mesh.curving = "local"``: at 12.5 µm its folded elements are meshed again,
finer), and the bean.

    python benchmarks/parallel_meshing.py [--repeats N]

Prints a table and writes benchmarks/results/parallel_meshing.json.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
CONDITIONS = ("quiet", "one busy process")


def _busy(stop) -> None:  # a core taken: a pure-Python loop until told to stop
    n = 0
    while not stop.is_set():
        n += 1


def cases():
    """(label, scene) of each mesh measured."""
    import dataclasses

    from workbench.scene import load_scene
    ellipsoid = load_scene(ROOT / "geometries" / "ellipsoid.toml")
    live = ellipsoid.replace(order=3, mesh=dataclasses.replace(ellipsoid.mesh, curving="local"))
    out = [("ellipsoid.toml (default run)", ellipsoid)]
    for h in (20.0, 12.5):
        out.append((f"notebook 01 slider, h = {h:g} µm", live.replace(geometry=dataclasses.replace(live.geometry, h=h))))
    out.append(("bean.toml", load_scene(ROOT / "geometries" / "bean.toml")))
    return out


def measure(scene, parallel: bool) -> tuple[float, "object", int]:
    """The scene's whole mesh stage (workbench.meshing.mesh_scene: Netgen, curving, the fold checks
    and any regeneration, what the pipeline's mesh stage pays); its wall time, points, elements."""
    import numpy as np

    from workbench import meshing
    meshing.PARALLEL_MESHING = parallel
    t0 = time.perf_counter()
    result = meshing.mesh_scene(scene)
    wall = time.perf_counter() - t0
    return wall, np.array([p.point for p in result.mesh.vertices]), result.mesh.ne


def main(repeats: int) -> None:
    import numpy as np

    from workbench import meshing
    default = meshing.PARALLEL_MESHING
    rows = []
    try:
        measured = cases()
        for condition in CONDITIONS:
            stop = mp.Event()
            load = mp.Process(target=_busy, args=(stop,)) if condition != "quiet" else None
            if load is not None:
                load.start()
                time.sleep(0.5)
            try:
                for label, scene in measured:
                    times = {True: [], False: []}
                    same = True
                    for _ in range(repeats):
                        walls = {}
                        for parallel in (True, False):
                            walls[parallel], pts, ne = measure(scene, parallel)
                            times[parallel].append(walls[parallel])
                            if parallel:
                                first = pts
                            else:
                                same = same and first.shape == pts.shape and bool(np.array_equal(first, pts))
                    row = {"condition": condition, "mesh": label, "elements": ne, "repeats": repeats,
                           "parallel_s": statistics.median(times[True]), "serial_s": statistics.median(times[False]),
                           "parallel_all_s": times[True], "serial_all_s": times[False], "same_mesh": same}
                    row["parallel_over_serial"] = row["parallel_s"] / row["serial_s"]
                    rows.append(row)
                    print(f"{condition:17s} {label:34s} parallel {row['parallel_s']:6.3f} s  serial "
                          f"{row['serial_s']:6.3f} s  ratio {row['parallel_over_serial']:5.2f}  same mesh {same}",
                          flush=True)
            finally:
                if load is not None:
                    stop.set()
                    load.join()
    finally:
        meshing.PARALLEL_MESHING = default
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "parallel_meshing.json"
    out.write_text(json.dumps({"benchmark": "parallel_meshing", "machine": platform.node(),
                               "cpus": mp.cpu_count(), "rows": rows}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    main(parser.parse_args().repeats)
