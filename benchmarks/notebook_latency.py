"""Slider latency in a real browser, at the notebooks' own resolution (not the test suite's small one).

JupyterLab on 127.0.0.1, Debian's chromium driven by Playwright (tests/browser.py does the driving),
Run All on notebooks 01 (thickness slider: re-mesh and re-solve V3 at order 3, move the 3D view),
03 (amplitude sliders: rescale precomputed unit displacements, redraw Fig. 2 and the 3D view) and
06 (the VFI amplitude: one warm-started load increment from the nearest solved state, issue #11's
goal <= 5 s).
For each slider move, after the page has been left idle for ``SETTLE_S``: the seconds until the
notebook's readout changes (the kernel's work and the round trip) and until the 3D view's picture
changes in the page (vtk.js has the new geometry), and the kernel-side seconds the readout itself
reports. Goals (the browser-workbench issue): amplitude
<= 0.3 s in the kernel, thickness re-solve <= 1.5 s.

    python benchmarks/notebook_latency.py [NOTEBOOK ...] [--runs N]   # table, benchmarks/results/notebook_latency.json

``--runs N`` repeats the whole measurement (a fresh JupyterLab each time) and tags each row with its
run; the summary's medians are over all runs (on this VM one run's moves can take 2x another's).
"""
from __future__ import annotations

import json
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
RESULTS = ROOT / "benchmarks" / "results"

import browser as B  # noqa: E402

# seconds the page is left idle before each move (measured on notebook 01: without it the first move
# after Run All took up to 3.6 s in the kernel, vtk.js still drawing in software; with it 1.0-1.9 s)
SETTLE_S = 5.0
MOVES = {
    "01_thickness_potential.ipynb": [("h [µm]", v) for v in ("20.0", "12.5", "10.0", "17.5")],
    "03_elementary_deformations.ipynb": [("alpha_el", v) for v in ("0.15", "0.05", "0.12")]
    + [("alpha_ben", v) for v in ("-0.03", "0.01", "0.04")],
    # half a load step from solved states: one warm-started increment each (docs/theory.md §7.5)
    "06_morphogenesis.ipynb": [("alpha_ac", v) for v in ("-0.065", "-0.055", "-0.045")],
}


def kernel_seconds(readout: str) -> dict:
    """The seconds the readout reports: 'solve 1.2 s, with the 3D update 1.5 s' (01) or
    'Fig. 2 in 0.2 s, 3D view in 0.2 s' (03)."""
    found = {}
    for key, pattern in (("solve_s", r"solve ([0-9.]+) s"), ("solve_and_view_s", r"3D update ([0-9.]+) s"),
                         ("figure_s", r"Fig\. 2 in ([0-9.]+) s"), ("view_s", r"3D view in ([0-9.]+) s")):
        m = re.search(pattern, readout)
        if m:
            found[key] = float(m.group(1))
    return found


def main(names: list[str], runs: int = 1):
    from playwright.sync_api import sync_playwright
    unknown = set(names) - set(MOVES)
    if unknown:
        raise SystemExit(f"unknown notebooks {sorted(unknown)}; known: {', '.join(MOVES)}")
    plan = {name: MOVES[name] for name in (names or MOVES)}
    path = RESULTS / "notebook_latency.json"
    # the rows of the notebooks not run now are kept
    rows = [r for r in json.loads(path.read_text())["rows"] if r["notebook"] not in plan] if path.exists() else []
    for run in range(runs):  # each a fresh JupyterLab and browser: the spread between runs is this machine's
        folder = Path(tempfile.mkdtemp(prefix="workbench-latency-"))
        lab = B.Lab(folder, small=False)
        try:
            with sync_playwright() as playwright:
                browser = B.launch_browser(playwright)
                for name, moves in plan.items():
                    page = browser.new_page(viewport={"width": 1400, "height": 1000})
                    B.open_notebook(page, lab, name)
                    run_all_s = B.run_all(page, timeout_s=900)
                    output = page.locator(".jp-OutputArea-output", has=page.locator(".wb-readout")).last
                    frame = output.locator("iframe").first
                    for description, value in moves:
                        # the page left to settle first: after Run All (and after a picture) vtk.js may still
                        # be drawing in software on one of the 2 cores while the next move's kernel works
                        page.wait_for_timeout(1000 * SETTLE_S)
                        readout_s, picture_s = B.move_and_time(page, frame, description, value)
                        readout = B.text_of(page, ".wb-readout")
                        row = {"notebook": name, "slider": description, "value": value, "run_all_s": run_all_s,
                               "readout_s": readout_s, "picture_s": picture_s, **kernel_seconds(readout),
                               "readout": readout, "run": run}
                        rows.append(row)
                        print(f"{name:34s} {description:9s} {value:>6s}  readout {readout_s:5.2f} s  picture "
                              + ("   -  " if picture_s is None else f"{picture_s:5.2f} s")
                              + "  kernel " + ", ".join(f"{k} {v:.2f}" for k, v in kernel_seconds(readout).items()))
                    page.close()
                    # each notebook measured as a user with it alone open has it: the kernels of the ones
                    # before (their 3D views' servers with them) do not compete with the next one's
                    lab.shutdown_kernels()
                browser.close()
        finally:
            lab.close()
    print()
    print(f"{'notebook':34s} {'slider':9s} {'moves':>5s} {'readout median':>15s} {'picture median':>15s} {'kernel median':>14s}")
    summary = {}
    for name, moves in MOVES.items():
        for description in dict.fromkeys(d for d, _ in moves):
            rs = [r for r in rows if r["notebook"] == name and r["slider"] == description]
            if not rs:  # not measured yet
                continue
            kernel_key = "solve_and_view_s" if "solve_and_view_s" in rs[0] else "view_s"

            def median(values):
                values = sorted(v for v in values if v is not None)
                return values[len(values) // 2] if values else None
            entry = {"moves": len(rs), "readout_median_s": median(r["readout_s"] for r in rs),
                     "picture_median_s": median(r["picture_s"] for r in rs),
                     "kernel_median_s": median(r.get(kernel_key) for r in rs), "kernel_measure": kernel_key}
            summary[f"{name} {description}"] = entry
            print(f"{name:34s} {description:9s} {entry['moves']:5d} {entry['readout_median_s']:14.2f}s "
                  f"{entry['picture_median_s'] or float('nan'):14.2f}s {entry['kernel_median_s']:13.2f}s")
    RESULTS.mkdir(exist_ok=True)
    path.write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    import argparse
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*")
    parser.add_argument("--runs", type=int, default=1, help="Run All and the moves this many times (medians)")
    args = parser.parse_args()
    main(args.notebooks, args.runs)
