"""Sweep speed-up: the three Fig. 5 sweeps with 1 and 2 Dask workers (1 NGSolve thread each).

Each configuration writes to a fresh store, so every point is computed; the wall time includes
starting the local cluster. Prints a table and writes benchmarks/results/sweeps.json and the
per-point tables benchmarks/results/sweeps/<name>.csv (from the 1-worker run).

    python benchmarks/sweeps.py
"""
from __future__ import annotations

import json
import shutil
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SWEEPS = HERE.parent / "geometries" / "sweeps"


def main():
    from workbench.sweeps import run_sweep

    rows = []
    for name in ("sphere_kh", "torus_kh", "ellipsoid_bh"):
        walls = {}
        for workers in (1, 2):
            store = Path(tempfile.mkdtemp())
            t0 = time.perf_counter()
            run_sweep(SWEEPS / f"{name}.toml", store, workers=workers, threads=1, progress=lambda *_: None)
            walls[workers] = time.perf_counter() - t0
            if workers == 1:
                (HERE / "results" / "sweeps").mkdir(parents=True, exist_ok=True)
                shutil.copy(store / "results.csv", HERE / "results" / "sweeps" / f"{name}.csv")
            shutil.rmtree(store)
        rows.append({"sweep": name, "wall_1_worker_s": walls[1], "wall_2_workers_s": walls[2],
                     "speedup": walls[1] / walls[2]})
        print(f"{name:14s} 1 worker {walls[1]:7.1f} s   2 workers {walls[2]:7.1f} s   speed-up {walls[1] / walls[2]:.2f}")
    (HERE / "results" / "sweeps.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
