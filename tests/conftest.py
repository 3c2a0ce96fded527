import os

# headless rendering through EGL/Mesa, before pyvista or VTK is imported anywhere
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("WORKBENCH_OFFSCREEN", "1")
# notebook kernels started by the tests draw PNGs (the browser tests start theirs without it)
os.environ.setdefault("WORKBENCH_VIEW", "png")
# pytest-xdist runs one worker per core: each NGSolve (and every notebook kernel, CLI subprocess or
# Dask worker it starts) then uses one thread. Two workers of two threads each on two cores ran the
# morphogenesis tests 3x slower than one worker (measured).
if os.environ.get("PYTEST_XDIST_WORKER"):
    for variable in ("NGS_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(variable, "1")  # NGSolve's tasks, and the BLAS under UMFPACK/Cholesky

import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _offscreen():
    try:
        import pyvista
        pyvista.OFF_SCREEN = True
    except ImportError:
        pass
    yield


@pytest.fixture
def meshing_guard(monkeypatch):
    """Replace the mesher (in process and in the worker): a run that reaches it raises
    AssertionError (not a WorkbenchError, so the CLI does not turn it into exit status 2).
    Yields the list of calls, so a test can also show that a valid run does reach it."""
    import workbench.meshing as meshing
    calls = []

    def guarded(*args, **kwargs):
        calls.append(args)
        raise AssertionError("meshing was attempted")

    monkeypatch.setattr(meshing, "generate_mesh", guarded)
    monkeypatch.setattr(meshing, "_generate_in_worker", guarded)
    return calls


def rate(coarse: float, fine: float, ratio: float = 2.0) -> float:
    """Observed order between two uniform refinements that divide h by ``ratio``."""
    import math
    return math.log(coarse / fine) / math.log(ratio)


# ---- scheduling on the two xdist workers (`--dist loadgroup` in pyproject.toml) -----------------
# The browser tests share one JupyterLab and one Chromium per worker (session fixtures): kept on one
# worker they start them once. The tests of one module-scoped load path (the VFI bean, ~40 s) stay on
# one worker so that the path is solved once. The long tests go first, so that no worker idles at
# the end while the other finishes a long one (longest-first scheduling; measured durations).
GROUPS = {"tests/test_morphogenesis.py": "vfi_bean_path"}
LONG_FIRST = ("tests/test_notebooks.py", "tests/test_estimators.py", "tests/test_morphogenesis.py",
              "tests/test_thickness_potential.py", "tests/test_shell_mechanics.py", "tests/test_meshing.py")


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        if item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.xdist_group("browser"))
        elif path in GROUPS and "vfi_bean" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group(GROUPS[path]))

    def rank(item):
        path = item.nodeid.split("::", 1)[0]
        return LONG_FIRST.index(path) if path in LONG_FIRST else len(LONG_FIRST)
    items.sort(key=rank)  # stable: the order within a module is kept
