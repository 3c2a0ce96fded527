"""The notebooks run top to bottom, on small settings, and show the numbers they should; in
JupyterLab in Chromium (the ``browser`` marker) they also answer their sliders, with interactive 3D.

Each notebook ends with a cell printing ``WORKBENCH_CHECK {json}``: the numbers its cells computed.
The expected values come from the stage tests and the published benchmark tables (cited per case).

Where Debian's chromium and Playwright are installed (README's install command installs both) each
notebook runs in a real browser: JupyterLab on 127.0.0.1, Run All, the saved notebook read back
from disk; no cell may have an error output or stderr text; then sliders are moved through the
page and the latency until the readout and the 3D picture change is recorded
(``browser-artifacts/slider_latency.jsonl``, with screenshots). Without a browser the notebooks run
through nbclient with the PNG fallback of the 3D views.
"""
import json
import time
from pathlib import Path

import pytest

import browser as B

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def _have_browser() -> bool:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return False
    return B.CHROMIUM.exists()


HAVE_BROWSER = _have_browser()


@pytest.fixture(scope="session")
def lab(tmp_path_factory):
    if not HAVE_BROWSER:
        yield None
        return
    server = B.Lab(tmp_path_factory.mktemp("lab"))
    yield server
    server.close()


@pytest.fixture(scope="session")
def chromium(lab):
    if lab is None:
        yield None
        return
    from playwright.sync_api import sync_playwright
    with sync_playwright() as playwright:
        browser = B.launch_browser(playwright)
        yield browser
        browser.close()


class Run:
    """One executed notebook: its WORKBENCH_CHECK numbers, its PNG outputs and, in the browser, the
    page still open on it (sliders can be moved)."""

    def __init__(self, check, images, page=None, seconds=None):
        self.check, self.images, self.page, self.seconds = check, images, page, seconds


def _pngs(nb: dict) -> list:
    return [o for c in nb["cells"] if c["cell_type"] == "code" for o in c.get("outputs", [])
            if "image/png" in o.get("data", {})]


@pytest.fixture
def execute(lab, chromium, monkeypatch, request):
    pages = []

    def run(name: str) -> Run:
        if lab is None:
            monkeypatch.setenv("WORKBENCH_NOTEBOOK_SMALL", "1")
            nb = nbformat.read(NOTEBOOKS / name, as_version=4)
            nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                    resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
            nb = json.loads(nbformat.writes(nb))
            assert B.problems(nb) == []
            return Run(B.check_numbers(nb), _pngs(nb))
        page = chromium.new_page(viewport={"width": 1400, "height": 1000})
        pages.append(page)
        B.open_notebook(page, lab, name)
        seconds = B.run_all(page)
        nb = B.save_and_read(page, lab, name)
        B.ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(B.ARTIFACTS / f"{Path(name).stem}.png"))
        assert B.problems(nb) == [], "cells with errors or stderr output in the browser"
        # every 3D view is the interactive one (a trame iframe), not the PNG fallback
        assert page.locator(".jp-OutputArea-output iframe").count() >= 1
        return Run(B.check_numbers(nb), _pngs(nb), page, seconds)

    yield run
    for page in pages:
        try:  # the kernel goes with its page: the next notebook gets the cores
            page.evaluate("() => window.jupyterapp.commands.execute('kernelmenu:shutdown')")
            time.sleep(1.0)
        except Exception:
            pass
        page.close()


def move_slider(run: Run, notebook: str, description: str, values: list[str], readout: str = ".wb-readout",
                timeout_s: float = 120) -> list[dict]:
    """Type each value into the slider, wait for the notebook's readout and then the 3D view in the
    same output to change; record both latencies. Returns the rows."""
    page = run.page
    output = page.locator(".jp-OutputArea-output", has=page.locator(readout)).last
    frame = output.locator("iframe").first
    rows = []
    for value in values:
        readout_s, picture_s = B.move_and_time(page, frame, description, value, readout, timeout_s)
        stem = f"{Path(notebook).stem}_{description.split()[0]}_{value}"
        frame.screenshot(path=str(B.ARTIFACTS / f"{stem}.png"))
        row = {"notebook": notebook, "slider": description, "value": value, "readout_s": round(readout_s, 3),
               "picture_s": None if picture_s is None else round(picture_s, 3),
               "readout": B.text_of(page, readout)}
        B.record_latency(row)
        rows.append(row)
    return rows


@pytest.mark.browser
def test_01_thickness_potential(execute):
    run = execute("01_thickness_potential.ipynb")
    check, images = run.check, run.images
    assert images
    # order 2 on the default scene's mesh (one optimization pass): the P2 error of that row of
    # benchmarks/results/mesh_optimization.json (the same mesh and direct solve: the error, 7e-5,
    # to 1e-4 of itself, the capacitance to 1e-8)
    results = NOTEBOOKS.parent / "benchmarks" / "results"
    c_ref = json.loads((results / "thickness.json").read_text())["reference"]["capacitance"]
    row = next(r for r in json.loads((results / "mesh_optimization.json").read_text())["rows"]
               if r["optimize_steps"] == 1)["errors"]["2"]
    assert check["order"] == 2 and check["ndof"] == row["ndof"]
    assert abs(check["capacitance"] / c_ref - 1) == pytest.approx(row["capacitance_rel_error"], rel=1e-4)
    # C ~ area / h for a thin shell: the h = 10 µm shell has ~1.5x the capacitance
    assert 1.4 < check["capacitance_h10"] / check["capacitance"] < 1.6
    if run.page is not None:
        rows = move_slider(run, "01_thickness_potential", "h [µm]", ["20.0", "12.5"])
        assert "h = 20 µm" in rows[0]["readout"] and "h = 12.5 µm" in rows[1]["readout"]
        assert all(r["picture_s"] is not None for r in rows), rows  # the 3D view moved


@pytest.mark.browser
def test_02_coordinates(execute):
    import math
    run = execute("02_coordinates.ipynb")
    check, images = run.check, run.images
    assert len(images) >= 7  # V_theta, V_z, V3; V1, V2, V3; bean V_theta, V_z
    # the 2 pi jump across the slit, Taylor-corrected samples: measured 1.8e-3 off at the notebook's
    # quick order 2 on one layer (1e-4 at order 3: tests/test_coordinates.py)
    assert abs(check["jump_min"] - 2 * math.pi) < 5e-3 and abs(check["jump_max"] - 2 * math.pi) < 5e-3
    assert check["bean_duality_error"] < 1e-10
    # (V_theta, V_z, V3) fold at a few quadrature points of the bean (J <= 0: measured 2 of 10 260 at
    # the quick order 2 on one layer, min J -1.3e-3; 12 of 287 280 at the scene's order 3, two layers)
    assert check["bean_nonpositive_J_fraction"] < 1e-3


@pytest.mark.browser
def test_03_elementary_deformations(execute):
    run = execute("03_elementary_deformations.ipynb")
    check, images = run.check, run.images
    assert images
    # benchmarks/results/deformations.txt (order 3): elongation F_rel 0.553 at alpha 0.05 (a model
    # difference of the electric field, not a discretization error: it barely moves with the mesh),
    # bending 0.9999; the notebook's quick order 2 must agree to a few percent
    assert check["elongation_F_rel"] == pytest.approx(0.553, rel=0.05)
    assert check["bending_F_rel"] == pytest.approx(1.0, rel=0.05)
    if run.page is not None:
        rows = move_slider(run, "03_elementary_deformations", "alpha_el", ["0.15", "0.05"])
        rows += move_slider(run, "03_elementary_deformations", "alpha_ben", ["-0.03"])
        assert "alpha_el = 0.15" in rows[0]["readout"] and "alpha_ben = -0.030" in rows[2]["readout"]
        assert all(r["picture_s"] is not None for r in rows), rows


@pytest.mark.browser
def test_04_convergence(execute):
    run = execute("04_convergence.ipynb")
    check, images = run.check, run.images
    assert images
    # README's Appendix table: coarse mesh, order 2: a_h = -0.899167759534 (1.39e-7 from a(r_ex))
    assert check["a_h_coarse_p2"] == pytest.approx(-0.899167759534, abs=1e-10)
    assert check["a_exact_rh"] == pytest.approx(-0.899167899034, abs=1e-11)
    errors = check["h_errors"]
    assert all(b < a / 2 for a, b in zip(errors, errors[1:]))  # P2: the H1 error at least halves per level


@pytest.mark.browser
def test_05_sweeps(execute):
    run = execute("05_sweeps.ipynb")
    check, images = run.check, run.images
    assert images
    for kappa_h, drift, closed_form in check["sphere"]:
        assert closed_form == pytest.approx(kappa_h / 4, rel=1e-12)
        # the V3 = 0 sphere against r = R at the notebook's quick order 2: within 1 % up to kappa h =
        # 0.5; at kappa h = 1 (R = h = 15, a mesh of a few hundred elements) the FE error of the
        # isosurface is 12 % (measured 0.219 against 0.25)
        assert drift == pytest.approx(closed_form, rel=0.01 if kappa_h <= 0.5 else 0.15)


def _furrow_curve(label: str) -> dict:
    """{alpha_ac: row} of a curve of benchmarks/results/furrow.json."""
    curves = json.loads((NOTEBOOKS.parent / "benchmarks/results/furrow.json").read_text())["curves"]
    (curve,) = [c for c in curves if c["curve"] == label]
    return {round(r["alpha_ac"], 6): r for r in curve["rows"]}


@pytest.mark.browser
def test_06_morphogenesis(execute):
    run = execute("06_morphogenesis.ipynb")
    check, images = run.check, run.images
    assert images
    # the small settings: the scene (contact, yolk K = 10 Pa) to alpha_ac = -0.01 in one step, the
    # same increment as the first of the furrow benchmark's K = 10 Pa curve on the same mesh, with
    # the scene's quadrature: the same state (Newton to 1e-16 E|Omega|; 1e-4 allows for the thread
    # order's rounding)
    curve = _furrow_curve("svk contact+yolk K=10 Pa, quadrature +2")
    assert check["steps"] == 1 and check["alpha_ac"] == -0.01
    assert check["depth_um"] == pytest.approx(curve[-0.01]["depth_um"], rel=1e-4)
    assert check["yolk_pressure_Pa"] == pytest.approx(curve[-0.01]["yolk_pressure_Pa"], rel=1e-4)
    # a compressible yolk: |dV|/V0 = p/K, exactly (the constraint is linear in the multiplier)
    assert check["max_volume_rel_error"] == pytest.approx(check["yolk_pressure_Pa"] / 10.0, rel=1e-6)
    assert 0 < check["min_det_F"] < 1
    # one slider step back, warm-started: an equilibrium between its neighbours on the curve, the
    # reference state (depth 0) and alpha_ac = -0.01 (the depth grows with |alpha_ac| along the path)
    assert check["warm_alpha_ac"] == pytest.approx(-0.005, abs=1e-12)
    assert 0 < check["warm_depth_um"] < curve[-0.01]["depth_um"]
    if run.page is not None:
        # back to the scene's own amplitude: solved already (the run above), so the readout says so
        # and the 3D view shows that state again without a solve; then a new value, warm-started
        rows = move_slider(run, "06_morphogenesis", "alpha_ac", ["-0.010", "-0.015"], timeout_s=300)
        assert "alpha_ac = -0.010" in rows[0]["readout"] and "(already solved)" in rows[0]["readout"]
        assert rows[0]["picture_s"] is not None, rows
        assert "alpha_ac = -0.015" in rows[1]["readout"] and "from alpha_ac = -0.010 in 1 increment" in rows[1]["readout"]


@pytest.mark.browser
def test_07_shell_mechanics(execute):
    run = execute("07_shell_mechanics.ipynb")
    check, images = run.check, run.images
    assert images and check["small"]
    # the small settings (V3 at order 3, a 6 x 6 shell at p = 3, a quadratic solid) against the
    # scene's own resolution in benchmarks/results/shell.json: measured 0.67 % (h = 15) and 0.37 %
    # (h = 10) below it; 1.5 % leaves a factor 2
    rows = {r["h"]: r for r in json.loads((NOTEBOOKS.parent / "benchmarks/results/shell.json").read_text())["shell_vs_solid"]}
    assert check["max_deflection"] == pytest.approx(rows[15.0]["max_deflection"], rel=0.015)
    assert check["h10"] == pytest.approx(rows[10.0]["max_deflection"], rel=0.015)
    # the shell against the solid at these settings: measured 1.57e-2 (tests/test_shell_mechanics.py
    # bounds the scene's own at 3e-2)
    assert check["rel_l2"] < 3e-2
    if run.page is not None:
        rows = move_slider(run, "07_shell_mechanics", "h [µm]", ["12.5"])
        assert "h = 12.5 µm" in rows[0]["readout"]
        assert rows[0]["picture_s"] is not None, rows  # the 3D view moved

def test_tracked_notebooks_have_no_outputs():
    """Autosave writes outputs into the notebooks a user opened: they are not committed (run
    ``python notebooks/make_notebooks.py`` to write them clean again)."""
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        nb = json.loads(path.read_text())
        dirty = [k for k, c in enumerate(nb["cells"]) if c["cell_type"] == "code"
                 and (c.get("outputs") or c.get("execution_count") is not None)]
        assert dirty == [], f"{path.name}: cells {dirty} hold outputs"
