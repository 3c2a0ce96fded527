"""The command line: ``workbench run``, ``workbench study``, ``workbench sweep``.

``run`` prints a short table and writes DIR/summary.json, DIR/<scene>.vtu and <scene>_mid.vtu
(ParaView), <scene>_shell.vtu for the shell stage, and, where the scene asks for it (``viz.png = true``, or ``--png``), DIR/<scene>.png and <scene>_shell.png. Exit statuses: 0 done, 2 bad input (a message naming the value; nothing was
meshed), 3 a load path stopped early (its last converged state saved), 4 the time limit ran out
(what finished saved), 130 interrupted (Ctrl-C or SIGTERM; what finished saved), 1 an unexpected
error (a bug: please report the traceback).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

from .errors import BudgetError, Interrupted, SceneError, WorkbenchError
from .scene import STUDY_KINDS, load_scene

__all__ = ["main", "table"]


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


def table(summary: dict) -> str:
    """The few numbers a user reads first, one per line."""
    rows = [("scene", summary["scene"]), ("order", summary["order"])]
    if "mesh" in summary:
        m = summary["mesh"]
        rows += [("elements", m["ne"]), ("uniform refinements (1 -> 8)", m["refinements"]),
                 ("layers (median/mean)", f"{m['layers']['median']:g} / {m['layers']['mean']:.2f}")]
        if m.get("quality", {}).get("sampled_elements"):
            q = m["quality"]
            rows.append(("curved elements: min det J ratio, folded",
                         f"{q['min_jacobian_ratio']:.3g}, {q['inverted_elements']}"
                         + (f" (base mesh regenerated {m['regenerations']}x, curvature_safety {m['curvature_safety']:g})"
                            if m.get("regenerations") else "")))
    for key in ("ndof", "capacitance", "residual", "degenerate_fraction"):
        if key in summary:
            rows.append((key, summary[key]))
    for name, pot in summary.get("potentials", {}).items():
        rows.append((f"potential {name}: ndof, s", f"{pot['ndof']}, {pot['time_s']:.3f}"))
        if "jump" in pot:
            rows.append((f"  [{name}] across slit min, max", f"{pot['jump']['min']:.8f}, {pot['jump']['max']:.8f}"))
    if "basis" in summary:
        rows.append(("basis duality error, min J", f"{summary['basis']['duality_error']:.2e}, "
                                                   f"{summary['basis']['min_J']:.4g}"))
    if "mid_surface" in summary:
        rows.append(("drift/h max, mean", f"{summary['mid_surface']['max_drift_over_h']:.3e}, "
                                          f"{summary['mid_surface']['mean_drift_over_h']:.3e}"))
        rows.append(("normal angle max, mean [deg]",
                     f"{summary['normal_angle_deg']['max']:.3g}, {summary['normal_angle_deg']['mean']:.3g}"))
    exact = summary.get("exact_errors", {})
    if "capacitance_rel" in exact:
        rows.append(("capacitance rel. error (closed form)", f"{exact['capacitance_rel']:.3e}"))
    for name in ("V3", "Vtheta"):
        if name in exact:
            rows.append((f"{name} L2, H1 rel. error (closed form)", f"{exact[name]['l2_rel']:.3e}, {exact[name]['h1_rel']:.3e}"))
    if "mean_drift_rel" in exact:
        rows.append(("mean drift rel. error (closed form)", f"{exact['mean_drift_rel']:.3e}"))
    for key in ("ndof_mechanics", "completed", "final_load", "newton_iterations_total", "invagination_depth_um",
                "invagination_depth_over_h", "posterior_tip_percent_el", "band_elongation_percent",
                "band_free_elongation_percent", "yolk_pressure_Pa",
                "max_volume_rel_error", "max_penetration_um", "contact_mean_gap_um", "min_det_F"):
        if key in summary:
            rows.append((key, summary[key]))
    if "quadrature_check" in summary:
        q = summary["quadrature_check"]
        rows.append((f"quadrature check: {q['output']} at quadrature_bonus {q['quadrature_bonus']}",
                     f"{q['change']:+.4g} ({100 * q['relative_change']:+.2f} %)"))
    if "shell" in summary:
        sh = summary["shell"]
        rows.append(("shell: geometry, thickness, ndof", f"{sh['geometry']}, {sh['thickness']:g}, {sh['ndof']}"))
        rows.append(("shell: max deflection (at V1, V2)",
                     f"{sh['max_deflection']:.6g} ({sh['max_deflection_at'][0]:.3f}, {sh['max_deflection_at'][1]:.3f})"))
        for name, value in sh.items():
            if name.endswith("_deflection") and name != "max_deflection":
                rows.append((f"shell: {name}", value))
        if "shell_vs_solid" in sh:
            c = sh["shell_vs_solid"]
            rows.append(("shell vs solid: rel. L2, at the solid's max",
                         f"{c['rel_l2']:.3e}, {c['rel_difference_at_max']:.3e} (solid {sh['solid']['ndof']} dofs)"))
    if "error" in summary:
        rows.append(("stopped", summary["error"]))
    for stage, seconds in summary["timings"].items():
        rows.append((f"time {stage} [s]", f"{seconds:.3f}"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {_fmt(v)}" for k, v in rows)


def _json_safe(obj):
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "item"):  # numpy scalars
        return _json_safe(obj.item())
    return obj


# exit statuses (README, docs/bad_input.md)
EXIT_OK, EXIT_BUG, EXIT_INPUT, EXIT_STOPPED, EXIT_TIME, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


def output_folder(path: str | None, scene_name: str, check: bool = True) -> Path:
    """The output folder, checked before anything runs: not a file, not below a file, writable
    (``check = False``: the other MPI ranks, which must not race rank 0's write probe)."""
    out = Path(path) if path else Path("out") / scene_name
    if not check:
        return out
    if out.exists() and not out.is_dir():
        raise SceneError(f"--out {str(out)!r} is an existing file, not a folder")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise SceneError(f"--out {str(out)!r}: {str(parent)!r} is a file, not a folder")
            break
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".workbench-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise SceneError(f"--out {str(out)!r} is not writable ({exc.strerror or exc})") from None
    return out


def remove_stale_outputs(out: Path, scene_name: str) -> None:
    """Files an earlier run of this scene left in ``out`` (a stale last_converged.npz would pass for
    this run's), removed before this run writes its own."""
    import shutil
    for pattern in ("summary.json", "last_converged.npz", "resumed_from.npz", "furrow_profile.csv", f"{scene_name}.vtu",
                    f"{scene_name}_mid.vtu", f"{scene_name}_shell.vtu", f"{scene_name}*.png"):
        for path in out.glob(pattern):
            path.unlink()
    if (out / "steps").is_dir():
        shutil.rmtree(out / "steps")


def run(args) -> int:
    from . import parallel, runtime
    from .meshing import check_element_budget
    from .pipeline import run_scene

    t_start = time.perf_counter()
    overrides = args.set + (["viz.png=true"] if args.png else [])
    resume = Path(args.resume).resolve() if args.resume is not None else None
    if resume is not None:
        # (a TOML string: the path quoted as TOML quotes it, for any characters it holds)
        overrides.append("mechanics.resume_from=" + json.dumps(str(resume)))
    scene = load_scene(args.scene, overrides)
    if args.resume is not None and "morphogenesis" not in scene.stages():
        raise SceneError(f"--resume {args.resume!r}: scene {scene.name!r} has no load path to continue "
                         "(its needs do not include morphogenesis)")
    parallel.check_scene(scene)  # under mpirun: only what a distributed run computes
    root = parallel.is_root()
    out = output_folder(args.out, scene.name, check=root)
    check_element_budget(scene)  # refuse a runaway mesh before any stage runs
    if args.time_limit is not None and not (args.time_limit > 0 and math.isfinite(args.time_limit)):
        raise SceneError(f"--time-limit {args.time_limit!r}: must be a positive number of seconds")
    if root:
        start_state = Path(scene.mechanics.resume_from).read_bytes() if scene.mechanics.resume_from else None
        remove_stale_outputs(out, scene.name)
        if start_state is not None:
            # the start, kept in the output folder (the stale-file cleaning may just have removed
            # it there, as last_converged.npz): what this run continued from stays with its results
            kept = out / "resumed_from.npz"
            kept.write_bytes(start_state)
            scene = scene.replace(mechanics=dataclasses.replace(scene.mechanics, resume_from=str(kept.resolve())))
    if parallel.world() is not None:
        parallel.world().barrier()  # the folder exists and is clean before any rank writes into it
    try:
        with runtime.interruptible(), runtime.budget(args.time_limit):
            results = run_scene(scene, progress=root)
    except (Interrupted, BudgetError) as exc:
        if not hasattr(exc, "results") or exc.results is None:  # refused before it ran
            raise
        return _stopped(exc, scene, out, time.perf_counter() - t_start, args.no_files)
    summary = results.summary()
    summary["mpi_ranks"] = parallel.ranks()
    if resume is not None:
        summary["resumed_from"] = str(resume)
    if parallel.world() is not None:  # memory is per rank: rank 0 holds the whole mesh once, no elements
        import resource
        summary["peak_rss_mb_per_rank"] = parallel.world().gather(
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, root=0)
    t0 = time.perf_counter()
    written = []
    state_path = None
    if results.morphogenesis is not None and not args.no_files:
        files, state_path = write_morphogenesis(results, out)
        written += files
    elif results.mesh is not None and not args.no_files:
        written += write_fields(results, out)
    if results.outputs.get("shell_mechanics") is not None and not args.no_files:
        written += write_shell(results, out)
    summary["timings"]["output"] = time.perf_counter() - t0
    # total: every stage of the run, drawing and files included (imports excluded)
    summary["timings"]["total"] += summary["timings"]["output"]
    summary["files"] = [str(p) for p in written]
    if not root:  # rank 0 alone reports
        return EXIT_OK
    (out / "summary.json").write_text(json.dumps(_json_safe(summary), indent=2))
    print(table(summary))
    print(f"wrote {out / 'summary.json'}" + "".join(f", {p}" for p in written))
    for warning in summary.get("warnings", []):
        print(f"workbench: warning: {warning}", file=sys.stderr)
    m = results.morphogenesis
    if m is not None and m.error is not None:
        print(f"workbench: error: {m.error}; the last converged state is in "
              f"{state_path or '(not saved: --no-files)'}", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK


def _stopped(exc, scene, out: Path, seconds: float, no_files: bool) -> int:
    """An interrupted or timed-out run: the summary of what finished, the load path's record and
    its last converged state, and one line saying where it stopped."""
    interrupted = isinstance(exc, Interrupted)
    summary = exc.results.summary()
    what = "interrupted" if interrupted else "time limit"
    summary["stopped"] = {"reason": what, "stage": exc.stage, "after_s": seconds, "message": str(exc)}
    history = getattr(exc, "history", None)
    last = getattr(exc, "last_converged", None)
    if history:
        summary["steps"] = history
    if last is not None and not no_files:
        summary["last_converged"] = str(last.save(out / "last_converged.npz"))
    (out / "summary.json").write_text(json.dumps(_json_safe(summary), indent=2))
    saved = f"; saved {out / 'summary.json'}" + (f" and {summary['last_converged']}" if "last_converged" in summary else "")
    if interrupted:
        print(f"workbench: interrupted in stage {exc.stage} after {seconds:.1f} s{saved}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"workbench: {exc} (in stage {exc.stage} after {seconds:.1f} s){saved}", file=sys.stderr)
    return EXIT_TIME


def write_fields(results, out: Path) -> list:
    """The potentials and frames on the subdivided curved mesh (<scene>.vtu), the middle surface
    (<scene>_mid.vtu) and, if the scene asks for it (``viz.png``), the picture (<scene>.png).
    VTK and pyvista are imported only to draw (0.8 s of imports and 0.6 s of rendering: measured)."""
    from . import parallel, vtu
    from .viz import result_arrays, write_vtu

    scene = results.scene
    grid = result_arrays(results)
    if parallel.world() is not None:  # every rank its piece, rank 0 the file that joins them
        return [vtu.write_pieces(out / f"{scene.name}.pvtu", grid, parallel.world(), compress=scene.viz.compress_vtu)]
    written = [write_vtu(grid, out / f"{scene.name}.vtu", compress=scene.viz.compress_vtu)]
    mid = results.middle_surface
    if mid is not None:
        written.append(vtu.write_vtu(out / f"{scene.name}_mid.vtu", mid.points, mid.triangles, mid.point_data,
                                     compress=scene.viz.compress_vtu))
    if scene.viz.png:
        from .viz import render

        png = out / f"{scene.name}.png"
        render(grid, scalars="V3" if results.thickness_potential is not None else None,
               surface=mid.surface if mid is not None else None, vectors="n0", path=png,
               title=f"{scene.name}: thickness potential V3 (cut y = 0)")
        written.append(png)
    return written


def write_shell(results, out: Path) -> list:
    """The shell's middle surface with u0, |u0| and theta (<scene>_shell.vtu) and, if the scene asks
    for it (``viz.png``), the deformed surface (<scene>_shell.png)."""
    from . import vtu

    scene = results.scene
    points, triangles, data = results.outputs["shell_mechanics"].sampled()
    written = [vtu.write_vtu(out / f"{scene.name}_shell.vtu", points, triangles, data, compress=scene.viz.compress_vtu)]
    if scene.viz.png:
        from .viz import render_shell

        png = out / f"{scene.name}_shell.png"
        render_shell(points, triangles, data["u0"], -scene.shell.unit_direction, png, title=scene.name)
        written.append(png)
    return written


# the morphogenesis frames are drawn to scale when the end state's depth or tip travel is at least
# this fraction of h (a quarter of the thickness is plain in a cross-section of the whole embryo)
TO_SCALE_FROM = 0.25


def _frame_readout(record: dict) -> str:
    """What a load-path frame's title says of its state: the furrow's depth, or the germ band's tip
    shift and elongation (render_state adds the cut and the scale)."""
    if "invagination_depth_um" in record:
        return f", depth {record['invagination_depth_um']:.3g} µm ({record['invagination_depth_over_h']:.2f} h)"
    if "band_elongation_percent" in record:
        return (f", tip {record['posterior_tip_shift_um']:+.3g} µm, band {record['band_elongation_percent']:+.1f} % "
                f"(its cells: {record['band_free_elongation_percent']:+.1f} %)")
    return ""


def write_morphogenesis(results, out: Path) -> list:
    """The load path as a ParaView series (steps/<scene>.pvd), PNG frames of the cross-section
    (``viz.png``),
    the furrow profile (VFI) and, if the path stopped early, the last converged state (.npz,
    :func:`workbench.mechanics.load_state`). Returns (files, the state's path or None)."""
    import csv

    from .viz import render_state, write_time_series

    m = results.morphogenesis
    scene = results.scene
    written = [write_time_series(m, out / "steps", scene.name)]
    states = m.states
    count = min(len(states), max(scene.mechanics.frames, 1))
    picks = sorted({round(i * (len(states) - 1) / max(count - 1, 1)) for i in range(count)})
    z_cut = scene.active.center_z
    # to scale once the furrow (or the tip's travel) is a visible part of the thickness; a shallow
    # one is magnified 5x, and the title says so
    travel = max(abs(m.steps[-1].get(k, 0.0)) for k in ("invagination_depth_um", "posterior_tip_shift_um"))
    scale = 1.0 if travel >= TO_SCALE_FROM * scene.geometry.h else 5.0
    # the states are the steps' (a stopped path keeps its last converged state only: no readout)
    records = m.steps if len(m.steps) == len(states) else [{}] * len(states)
    for k in picks if scene.viz.png else []:
        m.problem.restore(states[k])
        png = out / f"{scene.name}_frame_{k:03d}.png"
        # the furrow is seen in the cross-section; the germ band from the ventral side, its outline at
        # the start beside the tissue it is now (its extension is tangential: a section shows it as
        # colour only)
        render_state(m, png, z_cut=z_cut, scale=scale, section="transverse" if scene.active.kind == "vfi" else "ventral",
                     title=f"{scene.name}: load {states[k].load:.3f}{_frame_readout(records[k])}")
        written.append(png)
    m.problem.restore(states[-1])
    if m.profile:
        path = out / "furrow_profile.csv"
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(m.profile[0]))
            writer.writeheader()
            writer.writerows(m.profile)
        written.append(path)
    state_path = None
    if m.error is not None:
        state_path = m.error.last_converged.save(out / "last_converged.npz")
        written.append(state_path)
    return written, state_path


def study(args) -> int:
    from .studies import appendix_study, write_csv

    overrides = list(args.set) + ([f"study.kind={args.kind}"] if args.kind else [])
    scene = load_scene(args.scene, overrides)
    out = output_folder(args.out or str(Path("out") / f"{scene.name}_study"), scene.name)
    print(f"study {scene.study.kind} on {scene.name}: levels {list(scene.study.levels)}, "
          f"orders {list(scene.study.orders)}"
          + (f", potential {scene.study.potential}" if scene.study.kind != "appendix" else ""))
    if scene.study.kind != "appendix":
        return convergence(scene, out)
    t0 = time.perf_counter()
    rows = appendix_study(scene)
    path = write_csv(rows, out / "study.csv")
    width = max(len(r["mesh"]) for r in rows)
    print(f"a with the exact r_h (1D quadrature) = {rows[0]['a_exact_rh']:.12f}; with r_h = r: "
          f"{rows[0]['a_exact']:.12f} (model error {rows[0]['model_error']:.2e})")
    print(f"{'mesh':<{width}}  order  {'ndof':>6s}  {'a_h':>16s}  {'exact r_h, mesh':>16s}  {'|a_h - a(r_ex)|':>15s}")
    for r in rows:
        print(f"{r['mesh']:<{width}}  {r['order']:5d}  {r['ndof']:6d}  {r['a_h']:16.12f}  "
              f"{r['a_rh_mesh']:16.12f}  {r['error_vs_exact_rh']:15.2e}")
    summary = {"scene": scene.name, "study": scene.study.kind, "a_exact": rows[0]["a_exact"],
               "rows": rows, "timings": {"total": time.perf_counter() - t0}}
    (out / "summary.json").write_text(json.dumps(_json_safe(summary), indent=2))
    print(f"wrote {path}, {out / 'summary.json'}")
    return 0


def convergence(scene, out) -> int:
    from .studies import STRATEGIES, convergence_study, plot_error_vs_cost, verdict, write_csv

    kinds = STRATEGIES if scene.study.kind == "all" else (scene.study.kind,)
    t0 = time.perf_counter()
    rows = convergence_study(scene, kinds)
    path = write_csv(_union_columns(rows), out / "study.csv")
    from .stages import POTENTIALS
    label = POTENTIALS[scene.study.potential].label
    png = plot_error_vs_cost(rows, out / "error_vs_cost.png", label)
    text = verdict(rows)
    print(text)
    (out / "summary.json").write_text(json.dumps(_json_safe(
        {"scene": scene.name, "study": scene.study.kind, "verdict": text, "rows": rows,
         "timings": {"total": time.perf_counter() - t0}}), indent=2))
    print(f"wrote {path}, {png}, {out / 'summary.json'}")
    return 0


def _union_columns(rows):
    """Rows with every column (missing values empty), so the CSV stays tidy across strategies."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    return [{k: r.get(k, "") for k in columns} for r in rows]


def sweep(args) -> int:
    """Exit status 0 if every point is ok, 1 if any failed (the summary line says how many)."""
    from .sweeps import run_sweep
    out = output_folder(args.out or str(Path("out") / Path(args.sweep).stem), "sweep")
    rows = run_sweep(args.sweep, out, workers=args.workers, threads=args.threads, scheduler=args.scheduler,
                     retry_failed=args.retry_failed)
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{len(rows) - len(failed)} points ok, {len(failed)} failed"
          + (" (rerun with --retry-failed to compute them again)" if failed else ""))
    return 1 if failed else EXIT_OK


DESCRIPTION = """Electric-potential coordinates and mechanics of thick biological shells (NGSolve).

Exit statuses: 0 done; 2 bad input (nothing meshed); 3 a load path stopped early (state saved);
4 the time limit ran out; 130 interrupted (Ctrl-C, SIGTERM); 1 a sweep with failed points, or a bug."""


def main(argv=None) -> int:
    from . import __version__
    parser = argparse.ArgumentParser(prog="workbench", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="run a scene's stages and write summary.json, VTU (and PNG)")
    p_run.add_argument("scene", help="scene TOML file, e.g. geometries/ellipsoid.toml")
    p_run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scene value, e.g. --set geometry.h=10 --set order=3")
    p_run.add_argument("--out", help="output folder (default out/<scene name>)")
    p_run.add_argument("--no-files", action="store_true", help="summary.json only, no VTU/PNG")
    p_run.add_argument("--png", action="store_true", help="draw the PNG as well (the same as --set viz.png=true)")
    p_run.add_argument("--time-limit", type=float, metavar="SECONDS",
                       help="stop the run after this many seconds (exit status 4), keeping what finished")
    p_run.add_argument("--resume", metavar="STATE",
                       help="continue the load path from a stopped run's state (its last_converged.npz)")
    p_study = sub.add_parser("study", help="run a scene's [study] and write study.csv")
    p_study.add_argument("scene", help="scene TOML file, e.g. geometries/annulus_appendix.toml")
    p_study.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p_study.add_argument("--out", help="output folder (default out/<scene name>_study)")
    p_study.add_argument("--kind", choices=STUDY_KINDS,
                         help="override the scene's study.kind")
    p_sweep = sub.add_parser("sweep", help="run a sweep file's points on Dask, resumable")
    p_sweep.add_argument("sweep", help="sweep TOML file, e.g. geometries/sweeps/sphere_kh.toml")
    p_sweep.add_argument("--out", help="results store (default out/<sweep name>)")
    p_sweep.add_argument("--workers", type=int, default=1, help="Dask worker processes (local cluster)")
    p_sweep.add_argument("--threads", type=int, default=1, help="NGSolve threads per worker")
    p_sweep.add_argument("--scheduler", help="address of an existing Dask scheduler")
    p_sweep.add_argument("--retry-failed", action="store_true", help="run again the points that failed before")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    try:
        return {"run": run, "study": study, "sweep": sweep}[args.command](args)
    except Interrupted as exc:
        where = f" in stage {exc.stage}" if getattr(exc, "stage", None) else ""
        _say(f"workbench: interrupted{where} after {time.perf_counter() - t0:.1f} s")
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        _say(f"workbench: interrupted after {time.perf_counter() - t0:.1f} s")
        return EXIT_INTERRUPTED
    except BudgetError as exc:
        _say(f"workbench: error: {exc}")
        return EXIT_TIME
    except WorkbenchError as exc:
        _say(f"workbench: error: {exc}")
        return EXIT_INPUT


def _say(message: str) -> None:
    """One line on stderr, from rank 0 only under MPI (every rank meets the same error)."""
    from .parallel import is_root
    if is_root():
        print(message, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
