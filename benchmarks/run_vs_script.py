"""The whole default run against a bare NGSolve script, side by side.

Alternates ``workbench run geometries/ellipsoid.toml`` (V3, frames, middle surface, both VTU files;
the default scene draws no PNG) with ``benchmarks/bare_v3_script.py`` (the same geometry, order and
V3 to the same capacitance, nothing else; Netgen's default mesh optimization, as a user writes it),
each a fresh process, and reports the median wall time and peak memory of each, their ratios, and
the workbench's own stage timings (medians). The bare script is also timed with the default
scene's single optimization pass (``--optimize-steps 1``): the very mesh of the run, so that ratio
is what the workbench's own work costs around the same V3.
Also times the run with the PNG (``--png``), with compressed VTU, with the coarser drawing and
middle-surface lattice (``viz.subdivision = 1``), without files (``--no-files``) and with the sparse
Cholesky instead of ``auto``'s CG + BDDC (``solver.method = "direct"``), for the record.
Goal (issue #17): median wall ratio <= 1.0.

    python benchmarks/run_vs_script.py [--repeats 7]
"""
from __future__ import annotations

import argparse
import compileall
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
SCRIPT = ROOT / "benchmarks" / "bare_v3_script.py"
SCENE = ROOT / "geometries" / "ellipsoid.toml"


def run_child(cmd: list[str]) -> tuple[float, float, str]:
    """(wall s, peak RSS MiB, stdout) of one fresh process (peak from wait4 of that child alone)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow"))
    out = proc.stdout.read()
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{err.decode()}")
    return wall, usage.ru_maxrss / 1024, out.decode()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    # the workbench's bytecode, as an installed package has it (an editable install writes it at the
    # first import, unless PYTHONDONTWRITEBYTECODE is set, as on the benchmark's machine: then every
    # run would compile the ~30 modules it imports again, 0.15 s, measured); the bare script is compiled each run
    compileall.compile_dir(str(ROOT / "workbench"), quiet=1)
    workbench = [sys.executable, "-m", "workbench.cli", "run", str(SCENE)]
    variants = {"bare script": [sys.executable, str(SCRIPT)],
                "bare script, the run's mesh (--optimize-steps 1)": [sys.executable, str(SCRIPT), "--optimize-steps", "1"]}
    samples: dict[str, list] = {}
    stage_times: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        variants["workbench run"] = workbench + ["--out", f"{tmp}/default"]
        variants["workbench run --png"] = workbench + ["--png", "--out", f"{tmp}/png"]
        variants["workbench run, compressed VTU"] = workbench + ["--set", "viz.compress_vtu=true", "--out", f"{tmp}/z"]
        variants["workbench run, viz.subdivision=1"] = workbench + ["--set", "viz.subdivision=1", "--out", f"{tmp}/s1"]
        variants["workbench run --no-files"] = workbench + ["--no-files", "--out", f"{tmp}/nofiles"]
        # auto solves the default scene's 69 420 dofs by CG + BDDC (above solver.auto_threshold)
        variants["workbench run, solver.method=direct"] = workbench + ["--set", "solver.method='direct'",
                                                                       "--out", f"{tmp}/direct"]
        for _ in range(args.repeats):  # alternate, so that drifts of the machine hit every variant alike
            for name, cmd in variants.items():
                wall, mib, _ = run_child(cmd)
                samples.setdefault(name, []).append((wall, mib))
                if name == "workbench run":
                    summary = json.loads(Path(f"{tmp}/default/summary.json").read_text())
                    for stage, seconds in summary["timings"].items():
                        stage_times.setdefault(stage, []).append(seconds)
        sizes = {p.name: p.stat().st_size for p in Path(f"{tmp}/default").iterdir()}
        sizes_z = {p.name: p.stat().st_size for p in Path(f"{tmp}/z").iterdir()}
    rows = []
    base_wall = statistics.median(w for w, _ in samples["bare script"])
    base_mib = statistics.median(m for _, m in samples["bare script"])
    for name, values in samples.items():
        wall = statistics.median(w for w, _ in values)
        mib = statistics.median(m for _, m in values)
        rows.append({"variant": name, "median_wall_s": wall, "min_wall_s": min(w for w, _ in values),
                     "peak_rss_mib": mib, "wall_ratio": wall / base_wall, "memory_ratio": mib / base_mib})
    stages = {stage: statistics.median(v) for stage, v in stage_times.items()}
    by_name = {r["variant"]: r for r in rows}
    ratio = by_name["workbench run"]["wall_ratio"]
    same_mesh = by_name["workbench run"]["median_wall_s"] / by_name[
        "bare script, the run's mesh (--optimize-steps 1)"]["median_wall_s"]
    result = {"machine": platform.platform(), "cpus": os.cpu_count(), "repeats": args.repeats, "rows": rows,
              "workbench_stage_median_s": stages, "files_bytes": sizes, "files_bytes_compressed": sizes_z,
              "goal": {"wall_ratio_max": 1.0, "met": ratio <= 1.0, "wall_ratio": ratio,
                       "wall_ratio_same_mesh": same_mesh}}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "run_vs_script.json").write_text(json.dumps(result, indent=2))
    print(f"{'variant':36s} {'median s':>9s} {'min s':>7s} {'MiB':>7s} {'wall ratio':>10s} {'mem ratio':>9s}")
    for r in rows:
        print(f"{r['variant']:36s} {r['median_wall_s']:9.3f} {r['min_wall_s']:7.3f} {r['peak_rss_mib']:7.0f} "
              f"{r['wall_ratio']:10.2f} {r['memory_ratio']:9.2f}")
    print("workbench stages (median s): " + ", ".join(f"{k} {v:.3f}" for k, v in stages.items()))
    print("files: " + ", ".join(f"{k} {v / 1e6:.1f} MB" for k, v in sizes.items()))
    print(f"goal wall ratio <= 1.0: {'met' if ratio <= 1.0 else 'NOT met'} ({ratio:.2f}; "
          f"{same_mesh:.2f} against the script on the run's mesh)")


if __name__ == "__main__":
    main()
