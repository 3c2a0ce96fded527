"""JupyterLab in Chromium for the browser tests: a lab server on 127.0.0.1 over a copy of the
notebooks, Playwright driving Debian's chromium (Playwright's own browser download cannot work
offline), Run All, slider moves, screenshots.

Screenshots and the latency table go to ``$WORKBENCH_BROWSER_ARTIFACTS`` (default
``browser-artifacts/`` at the repository root; CI keeps that folder)."""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path(os.environ.get("WORKBENCH_CHROMIUM", "/usr/bin/chromium"))
ARTIFACTS = Path(os.environ.get("WORKBENCH_BROWSER_ARTIFACTS", ROOT / "browser-artifacts"))
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lab:
    """A JupyterLab server over ``folder`` (notebooks/, geometries/ and benchmarks/results/ copied there,
    the repository's layout); kernels start
    with ``WORKBENCH_NOTEBOOK_SMALL=1`` and the interactive 3D view (``WORKBENCH_VIEW`` unset)."""

    def __init__(self, folder: Path, small: bool = True):
        self.folder = folder
        shutil.copytree(ROOT / "notebooks", folder / "notebooks", ignore=shutil.ignore_patterns("*.py", ".ipynb_*"))
        shutil.copytree(ROOT / "geometries", folder / "geometries")
        # the published tables a notebook quotes (07: benchmarks/results/shell.json)
        shutil.copytree(ROOT / "benchmarks" / "results", folder / "benchmarks" / "results")
        self.port = free_port()
        env = dict(os.environ)
        env.pop("WORKBENCH_VIEW", None)
        env.pop("PYTEST_CURRENT_TEST", None)
        env["WORKBENCH_OFFSCREEN"] = "1"  # pyvista renders offscreen (EGL); trame ships the scene to vtk.js
        env["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
        # trame_vtklocal (a pyvista[jupyter] dependency) would download its wasm from the internet
        wasm = folder / "no-vtk-wasm"
        wasm.mkdir()
        env["VTK_WASM_DIR_OVERRIDE"] = str(wasm)
        if small:
            env["WORKBENCH_NOTEBOOK_SMALL"] = "1"
        # no "get notified about Jupyter news?" toast over the page
        settings = folder / "lab-settings" / "@jupyterlab" / "apputils-extension"
        settings.mkdir(parents=True)
        (settings / "notification.jupyterlab-settings").write_text('{"fetchNews": "false", "checkForUpdates": false}')
        env["JUPYTERLAB_SETTINGS_DIR"] = str(folder / "lab-settings")
        self.log = open(folder / "jupyter.log", "w")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--allow-root", f"--port={self.port}",
             "--ip=127.0.0.1", "--ServerApp.token=", "--ServerApp.password=", "--ServerApp.disable_check_xsrf=True",
             f"--ServerApp.root_dir={folder}", "--LabApp.expose_app_in_browser=True",
             "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"],
            env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                urllib.request.urlopen(f"{self.url}/api/status", timeout=2)
                return
            except OSError:
                if self.process.poll() is not None:
                    break
                time.sleep(0.5)
        self.close()
        raise RuntimeError(f"JupyterLab did not start: {(folder / 'jupyter.log').read_text()[-2000:]}")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def shutdown_kernels(self) -> int:
        """Shut down every running kernel (Jupyter's REST API); returns how many there were."""
        import json
        with urllib.request.urlopen(f"{self.url}/api/kernels", timeout=10) as response:
            kernels = json.loads(response.read())
        for kernel in kernels:
            request = urllib.request.Request(f"{self.url}/api/kernels/{kernel['id']}", method="DELETE")
            urllib.request.urlopen(request, timeout=30).close()
        return len(kernels)

    def close(self):
        self.process.terminate()
        try:
            self.process.wait(20)
        except subprocess.TimeoutExpired:
            self.process.kill()
        self.log.close()


def launch_browser(playwright):
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)


def open_notebook(page, lab: Lab, name: str):
    # a workspace of its own, reset: JupyterLab would otherwise reopen (and start kernels for) the
    # notebooks earlier pages had open
    workspace = "wb-" + Path(name).stem.replace("_", "-")
    page.goto(f"{lab.url}/lab/workspaces/{workspace}/tree/notebooks/{name}?reset", wait_until="domcontentloaded")
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget"
                           " && window.jupyterapp.shell.currentWidget.sessionContext"
                           " && window.jupyterapp.shell.currentWidget.sessionContext.session"
                           " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel"
                           " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel.status === 'idle'",
                           timeout=120_000)


KERNEL_BUSY = """() => {
  const w = window.jupyterapp.shell.currentWidget;
  const k = w.sessionContext.session && w.sessionContext.session.kernel;
  const prompts = Array.from(document.querySelectorAll('.jp-Notebook .jp-InputPrompt')).map(p => p.textContent);
  return (k && k.status !== 'idle') || prompts.some(t => t.includes('*'));
}"""


def run_all(page, timeout_s: float = 600) -> float:
    """Run All and wait until every cell ran; returns the seconds it took."""
    t0 = time.perf_counter()
    page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
    page.wait_for_function(f"() => !({KERNEL_BUSY})()", timeout=int(timeout_s * 1000), polling=500)
    time.sleep(1.0)  # a widget's last message; then the kernel must still be idle
    page.wait_for_function(f"() => !({KERNEL_BUSY})()", timeout=int(timeout_s * 1000), polling=500)
    return time.perf_counter() - t0


def save_and_read(page, lab: Lab, name: str) -> dict:
    """Save the notebook from the page and read it back from disk (outputs included)."""
    page.evaluate("() => window.jupyterapp.commands.execute('docmanager:save')")
    time.sleep(1.0)
    return json.loads((lab.folder / "notebooks" / name).read_text())


def problems(nb: dict) -> list[str]:
    """Error outputs and stderr text of every code cell."""
    found = []
    for k, cell in enumerate(nb["cells"]):
        for out in cell.get("outputs", []) if cell["cell_type"] == "code" else []:
            if out["output_type"] == "error":
                found.append(f"cell {k}: {out['ename']}: {out['evalue']}")
            elif out["output_type"] == "stream" and out["name"] == "stderr":
                found.append(f"cell {k} stderr: {''.join(out['text'])[:500]}")
    return found


def check_numbers(nb: dict) -> dict:
    lines = [line for cell in nb["cells"] if cell["cell_type"] == "code" for out in cell.get("outputs", [])
             if out["output_type"] == "stream" and out["name"] == "stdout"
             for line in "".join(out["text"]).splitlines() if line.startswith("WORKBENCH_CHECK ")]
    assert len(lines) == 1, f"the notebook prints WORKBENCH_CHECK once, not {len(lines)} times"
    return json.loads(lines[0].split(" ", 1)[1])


def set_slider(page, description: str, value: str, nth: int = 0):
    """Type ``value`` into the readout of the slider labelled ``description`` and press Enter, as a
    user does (the readout is editable)."""
    slider = page.locator(".widget-slider", has=page.locator(".widget-label", has_text=description)).nth(nth)
    slider.scroll_into_view_if_needed()
    readout = slider.locator(".widget-readout")
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(value)
    page.keyboard.press("Enter")


def wait_for_change(page, selector: str, before: str, timeout_s: float = 60) -> float:
    """Seconds until the text of ``selector`` (a readout the notebook writes after a redraw) differs
    from ``before``."""
    t0 = time.perf_counter()
    page.wait_for_function("([sel, old]) => { const e = document.querySelector(sel); return e && e.textContent !== old; }",
                           arg=[selector, before], timeout=int(timeout_s * 1000), polling=50)
    return time.perf_counter() - t0


def move_and_time(page, frame, description: str, value: str, readout: str = ".wb-readout",
                  timeout_s: float = 120, picture_after_s: float = 60) -> tuple[float, float | None]:
    """Set a slider and return (seconds until the readout changes, seconds until the 3D view's
    pixels in ``frame`` change, or None if they did not within ``picture_after_s`` of the readout).

    The picture lags the readout by the transfer of the new grid and vtk.js's software rendering in
    the page: 0.4-4.5 s on the machine of notebook_latency.json (the thinner shell of notebook 01
    has the most cells), over 15 s once on CI while two test workers shared its two cores. The wait
    only decides "did it move"; the latency it took is what the benchmark reports."""
    before_text = text_of(page, readout)
    frame.scroll_into_view_if_needed()
    before_picture = frame.screenshot()
    t0 = time.perf_counter()
    set_slider(page, description, value)
    readout_s = wait_for_change(page, readout, before_text, timeout_s)
    while time.perf_counter() - t0 < readout_s + picture_after_s:
        if frame.screenshot() != before_picture:
            return readout_s, time.perf_counter() - t0
        time.sleep(0.05)
    return readout_s, None


def text_of(page, selector: str) -> str:
    return page.evaluate("(sel) => { const e = document.querySelector(sel); return e ? e.textContent : null; }", selector)


def record_latency(row: dict):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with (ARTIFACTS / "slider_latency.jsonl").open("a") as fh:
        fh.write(json.dumps(row) + "\n")
