"""One large V3 solve serially (2 threads) and on MPI ranks, on this machine (2 cores).

The scaling benchmark's 7.2e5-dof problem (Table 1 ellipsoid, order 3, curvature safety 1, two
uniform refinements; ``--refinements 3`` for 5.6e6 dofs): ``workbench run`` serially and under
``mpirun -np 2`` and ``-np 3`` (NGSolve's rank 0 holds no elements: N ranks compute on N - 1;
3 ranks oversubscribe the 2 cores). Reports the wall time of the whole command, the stage times,
the capacitance against the serial one and the peak memory of every rank; writes
benchmarks/results/mpi.json. Needs Debian's openmpi-bin and mpi4py.

    python benchmarks/mpi.py [--refinements 2]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def command(refinements: int, out: str) -> list[str]:
    return [sys.executable, "-m", "workbench.cli", "run", str(ROOT / "geometries" / "ellipsoid.toml"),
            "--set", 'needs=["thickness_potential"]', "--set", "order=3", "--set", "mesh.curvature_safety=1.0",
            "--set", "mesh.min_layers=1", "--set", f"mesh.refinements={refinements}", "--set", "mesh.curving='keep'",
            "--set", "mesh.max_elements=1e7", "--set", "solver.method='cg+bddc'",
            # Netgen's three optimization passes, as the stored rows were measured (the default scene
            # takes one since; the solve this benchmark is about does not depend on it)
            "--set", "mesh.optimize_steps=3", "--no-files", "--out", out]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--refinements", type=int, default=2)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for ranks in (1, 2, 3):
            out = f"{tmp}/np{ranks}"
            cmd = command(args.refinements, out)
            if ranks > 1:
                cmd = ["mpirun", "-np", str(ranks)] + cmd
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=ENV)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
            summary = json.loads(Path(out, "summary.json").read_text())
            t = summary["timings"]
            rows.append({"ranks": ranks, "ndof": summary["ndof"], "wall_s": wall, "mesh_s": t["mesh"],
                         "assemble_s": t["assemble"], "solve_s": t["solve"],
                         "iterations": summary["potentials"]["thickness"]["iterations"],
                         "capacitance": summary["capacitance"],
                         "peak_rss_mb_per_rank": summary.get("peak_rss_mb_per_rank")})
    serial = rows[0]
    print(f"{'ranks':>5s} {'ndof':>8s} {'wall s':>7s} {'mesh s':>7s} {'assemble s':>10s} {'solve s':>8s} {'its':>4s} "
          f"{'speed-up':>8s} {'|C/C1 - 1|':>11s}  peak MB per rank")
    for r in rows:
        r["speedup"] = serial["wall_s"] / r["wall_s"]
        r["capacitance_rel_diff"] = abs(r["capacitance"] / serial["capacitance"] - 1)
        memory = r["peak_rss_mb_per_rank"] or []
        print(f"{r['ranks']:5d} {r['ndof']:8d} {r['wall_s']:7.2f} {r['mesh_s']:7.2f} {r['assemble_s']:10.2f} "
              f"{r['solve_s']:8.2f} {r['iterations']:4d} {r['speedup']:8.2f} {r['capacitance_rel_diff']:11.1e}  "
              + ", ".join(f"{m:.0f}" for m in memory))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "mpi.json").write_text(json.dumps({"machine": platform.platform(), "cpus": os.cpu_count(),
                                                  "refinements": args.refinements, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
