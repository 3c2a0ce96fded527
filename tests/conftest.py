import os

# headless rendering through EGL/Mesa, before pyvista or VTK is imported anywhere
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("WORKBENCH_OFFSCREEN", "1")

import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _offscreen():
    try:
        import pyvista
        pyvista.OFF_SCREEN = True
    except ImportError:
        pass
    yield


def rate(coarse: float, fine: float, ratio: float = 2.0) -> float:
    """Observed order between two uniform refinements that divide h by ``ratio``."""
    import math
    return math.log(coarse / fine) / math.log(ratio)
