"""Writes docs/bad_input.md: every case of the bad-input catalogue (tests/bad_inputs.py) run as a user
would (``python -m workbench.cli ...`` in a fresh process), with its exit status, the first line of
its message and its time. A case is *answered* when it exits with the catalogue's status, prints a
message containing the catalogue's text, shows no traceback and ends before any meshing (within the
20 s a case is given: a runaway mesh is killed there).

    python docs/make_bad_input_table.py [--workbench PATH] [--out FILE]

``--workbench PATH`` runs another checkout of the package (the counts before a change).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests"))
from bad_inputs import CASES, materialize  # noqa: E402

TIMEOUT = 20.0


def run_case(args, package_root: Path):
    with tempfile.TemporaryDirectory() as folder:
        argv = materialize(args, Path(folder))
        env = dict(os.environ, PYTHONPATH=str(package_root))
        t0 = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, "-m", "workbench.cli", *argv], cwd=package_root, env=env,
                                  capture_output=True, text=True, timeout=TIMEOUT)
            status, err = proc.returncode, proc.stderr
        except subprocess.TimeoutExpired as exc:
            status, err = None, (exc.stderr or b"").decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        return status, err, time.perf_counter() - t0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workbench", default=str(ROOT), help="the checkout whose workbench package runs")
    parser.add_argument("--out", default=str(HERE / "bad_input.md"))
    args = parser.parse_args(argv)
    rows, answered = [], 0
    for case, status, text in CASES:
        got, err, seconds = run_case(case, Path(args.workbench))
        lines = [line for line in err.splitlines() if line.strip()]
        message = next((line for line in lines if line.startswith("workbench:")), lines[-1] if lines else "")
        ok = got == status and text in err and "Traceback" not in err
        answered += ok
        rows.append((case, status, got, message, seconds, ok))
        print(f"{'ok ' if ok else 'BAD'} {got!s:>4} {seconds:5.1f} s  workbench {' '.join(case)}", flush=True)
    body = ["# The bad-input catalogue", "",
            "Every case of `tests/bad_inputs.py`, run as `workbench ARGS` in a fresh process by "
            "`python docs/make_bad_input_table.py`. Exit statuses: 2 bad input (nothing meshed), 4 a time "
            "limit, 130 interrupted; `tests/test_bad_inputs.py` holds the workbench to every row. "
            "`{tmp}` is a fresh folder, `{file}` a plain file in it.", "",
            f"**{answered} of {len(rows)} answered** (expected status, a message naming the value, no "
            f"traceback, no meshing).", "",
            "| command | expected | got | s | message |", "|---|---|---|---|---|"]
    for case, status, got, message, seconds, ok in rows:
        shown = " ".join(case).replace("|", "\\|")
        msg = message.replace("|", "\\|")
        if len(msg) > 160:
            msg = msg[:157] + "..."
        body.append(f"| `{shown}` | {status} | {got if got is not None else 'killed'}{'' if ok else ' ✗'} | "
                    f"{seconds:.1f} | {msg} |")
    Path(args.out).write_text("\n".join(body) + "\n")
    print(f"{answered} of {len(rows)} answered; wrote {args.out}")


if __name__ == "__main__":
    main()
