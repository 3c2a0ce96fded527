"""No runaway, no lost work (issue 16): bounded meshing in a worker that Ctrl-C, SIGTERM and a time
limit stop; a load path interrupted keeps what converged; stale files go; sweeps heal."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# an ellipsoid mesh of ~7e5 elements (estimated 2.9e6, under the default bound): Netgen takes > 10 s
SLOW_MESH = ["geometries/ellipsoid.toml", "--set", "order=1", "--set", "mesh.maxh=2.2", "--no-files"]


def _interactive_signals():
    """In the child before exec: SIGINT as an interactive shell gives it. A process that inherits an
    ignored SIGINT keeps ignoring it (Python installs its KeyboardInterrupt handler only over the
    default), and this pytest worker may have been left so by an earlier test (measured in the full
    suite: SIGINT was SIG_IGN in the worker, the SIGINT case ran into its 60 s timeout; alone it passes)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "workbench.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_interactive_signals, **kwargs)


def wait_for_child(proc, timeout=60):
    """The first child process of ``proc`` (the meshing worker)."""
    psutil = pytest.importorskip("psutil")
    parent = psutil.Process(proc.pid)
    deadline = time.time() + timeout
    while time.time() < deadline:
        children = parent.children(recursive=True)
        if children:
            return children[0]
        time.sleep(0.05)
    raise AssertionError("no meshing worker appeared")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_netgen_and_the_run_says_where(signum, tmp_path):
    proc = start(["run", *SLOW_MESH, "--out", str(tmp_path)])
    worker = wait_for_child(proc)
    time.sleep(0.5)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("workbench: interrupted in stage mesh after"), err
    assert not worker.is_running() or worker.status() == "zombie"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped"]["reason"] == "interrupted" and summary["stopped"]["stage"] == "mesh"


def test_the_time_limit_stops_meshing(tmp_path):
    proc = start(["run", *SLOW_MESH, "--out", str(tmp_path), "--time-limit", "2"])
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 4, err
    assert "time limit" in err and "stage mesh" in err
    assert json.loads((tmp_path / "summary.json").read_text())["stopped"]["reason"] == "time limit"


TINY_VFI = '''name = "tiny_vfi"
kind = "ellipsoid"
order = 2
needs = ["morphogenesis"]
[geometry]
a = 60.0
b = 30.0
c = 30.0
h = 10.0
[mesh]
min_layers = 1
curvature_safety = 1.0
[amplitudes]
alpha_ac = -0.03
[active]
kind = "vfi"
length = 60.0
edge_length = 10.0
[mechanics]
order = 1
steps = 12
'''


def test_sigterm_during_a_load_path_keeps_the_converged_steps(tmp_path):
    from workbench.mechanics import load_state
    scene = tmp_path / "tiny_vfi.toml"
    scene.write_text(TINY_VFI)
    out = tmp_path / "out"
    proc = start(["run", str(scene), "--out", str(out)])
    seen = []
    for line in proc.stderr:  # the load path's progress
        seen.append(line)
        if "step 3 load" in line:
            proc.send_signal(signal.SIGTERM)
            break
    rest, err = proc.communicate(timeout=60)
    err = "".join(seen) + err
    assert proc.returncode == 130, err
    assert "workbench: interrupted in stage morphogenesis after" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"]["stage"] == "morphogenesis"
    assert len(summary["steps"]) >= 4  # step 0 and at least three converged increments
    state = load_state(out / "last_converged.npz")
    assert state.load == pytest.approx(summary["steps"][-1]["load"])
    assert np.isfinite(state.vector).all() and np.abs(state.vector).max() > 0


def test_a_stopped_run_resumed_from_its_state_gives_the_uninterrupted_answer(tmp_path):
    """SIGTERM after three increments, then ``--resume`` with the state it saved, into the same
    folder: the path continues from that load to the uninterrupted run's depth (to the Newton
    tolerance, ~1e-8 relative; measured 2e-14), and the start stays with the results."""
    from workbench.mechanics import load_state
    scene = tmp_path / "tiny_vfi.toml"
    scene.write_text(TINY_VFI)
    whole = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(scene), "--out", str(tmp_path / "whole"),
                            "--no-files"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr
    out = tmp_path / "out"
    proc = start(["run", str(scene), "--out", str(out)])
    for line in proc.stderr:
        if "step 3 load" in line:
            proc.send_signal(signal.SIGTERM)
            break
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    stopped_at = load_state(out / "last_converged.npz").load
    assert 0 < stopped_at < 1
    again = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(scene), "--out", str(out), "--resume",
                            str(out / "last_converged.npz")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    summary = json.loads((out / "summary.json").read_text())
    reference = json.loads((tmp_path / "whole" / "summary.json").read_text())
    assert summary["completed"] and summary["final_load"] == 1.0
    assert summary["steps"][0]["resumed"] and summary["steps"][0]["load"] == pytest.approx(stopped_at, rel=1e-15)
    assert summary["invagination_depth_um"] == pytest.approx(reference["invagination_depth_um"], rel=1e-8)
    assert summary["resumed_from"] == str(out / "last_converged.npz")
    assert load_state(out / "resumed_from.npz").load == pytest.approx(stopped_at, rel=1e-15)
    assert not (out / "last_converged.npz").exists()  # the run completed: no stopped state of its own


def test_a_state_file_saved_again_is_another_cache_key(tmp_path):
    """The stage cache keys a resumed path by its state file's version too, not by the name alone."""
    import os

    from workbench.scene import scene_from_dict
    from workbench.stages import cache_key, closure

    path = tmp_path / "state.npz"
    np.savez(path, vector=np.zeros(3), load=0.25, amplitudes=json.dumps({"alpha_ac": -0.0075}))
    scene = scene_from_dict({**_tiny_vfi_data(), "mechanics": {"order": 1, "resume_from": str(path)}})

    def key():
        keys = {}
        for name in closure(scene.needs, scene):
            keys[name] = cache_key(name, scene, keys)
        return keys["morphogenesis"]

    before = key()
    assert key() == before
    np.savez(path, vector=np.ones(3), load=0.5, amplitudes=json.dumps({"alpha_ac": -0.015}))
    os.utime(path, ns=(0, os.stat(path).st_mtime_ns + 1))
    assert key() != before


def _tiny_vfi_data():
    import tomllib
    return tomllib.loads(TINY_VFI)


def test_a_successful_run_removes_the_stale_state_of_an_earlier_one(tmp_path):
    stale = tmp_path / "last_converged.npz"
    stale.write_bytes(b"from an earlier, failed run")
    (tmp_path / "sphere.png").write_bytes(b"old picture")
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "run", "geometries/sphere.toml", "--set", "order=2",
                           "--set", "mesh.min_layers=1", "--out", str(tmp_path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert not stale.exists()
    # the scene draws no picture: the old one must not pass for this run's
    assert not (tmp_path / "sphere.png").exists()


# ---- sweeps that heal


def write_sweep(tmp_path, radii):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'''name = "t"
base = "{ROOT / 'geometries' / 'sphere.toml'}"
[set]
order = 2
"mesh.min_layers" = 1
[axes]
"geometry.R" = {radii!r}
''')
    return sweep


@pytest.mark.parametrize("damage", ["truncate", "empty", "garble", "braces", "wrong id"])
def test_a_damaged_point_file_is_reported_moved_aside_and_recomputed(damage, tmp_path):
    from workbench.sweeps import completed, run_sweep
    sweep = write_sweep(tmp_path, [60.0, 30.0])
    out = tmp_path / "out"
    run_sweep(sweep, out, progress=lambda *_: None)
    files = sorted((out / "points").glob("*.json"))
    target = files[0]
    text = target.read_text()
    target.write_text({"truncate": text[: len(text) // 2], "empty": "", "garble": "\x00\x01 not json",
                       "braces": "{}", "wrong id": text.replace(target.stem, "0" * 12)}[damage])
    messages = []
    rows = run_sweep(sweep, out, progress=messages.append)
    assert any(str(target) in m and "moved to" in m for m in messages), messages
    assert target.with_suffix(".json.bad").exists()
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)
    assert set(completed(out)) == {f.stem for f in files}


def test_failed_points_give_a_nonzero_exit_and_can_be_retried(tmp_path):
    # R = 5 < h / 2: the point fails validation; the other runs
    sweep = write_sweep(tmp_path, [60.0, 5.0])
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "workbench.cli", "sweep", str(sweep), "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and "1 points ok, 1 failed" in proc.stdout, proc.stdout + proc.stderr
    failed = [json.loads(p.read_text()) for p in (out / "points").glob("*.json")]
    stamp = {r["id"]: r["finished_at"] for r in failed}
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert "0 to run" in again.stdout  # a rerun skips stored points, failed ones too
    retried = subprocess.run(cmd + ["--retry-failed"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert "1 to run" in retried.stdout and retried.returncode == 1
    after = {json.loads(p.read_text())["id"]: json.loads(p.read_text())["finished_at"]
             for p in (out / "points").glob("*.json")}
    changed = [k for k in after if after[k] != stamp[k]]
    assert len(changed) == 1  # only the failed point ran again


# ---- accuracy warnings


def test_a_poorly_resolved_run_warns(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "run", "geometries/sphere.toml", "--set", "order=1",
                           "--set", "mesh.min_layers=1", "--out", str(tmp_path), "--no-files"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # measured: mean drift 0.164 h against the closed form's 0.0375 h
    assert any("closed form" in w and "off" in w for w in summary["warnings"])
    assert "workbench: warning:" in proc.stderr
    good = subprocess.run([sys.executable, "-m", "workbench.cli", "run", "geometries/sphere.toml", "--out",
                           str(tmp_path / "good"), "--no-files"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stderr
    assert json.loads((tmp_path / "good" / "summary.json").read_text())["warnings"] == []
