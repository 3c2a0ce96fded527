"""The workbench's exceptions: one module, each class subclassing a builtin so callers can
catch either the specific class or the builtin (``except ValueError`` still works)."""


class WorkbenchError(Exception):
    """Base of every error the workbench raises on purpose."""


class SceneError(WorkbenchError, ValueError):
    """A scene file or override is malformed: unknown key, wrong type, bad value.

    Raised before any meshing; the message names the offending key and value."""


class GeometryError(WorkbenchError, ValueError):
    """Geometry parameters describe no valid shell (h <= 0, degenerate inner surface, NaN...)."""


class MeshingError(WorkbenchError, RuntimeError):
    """Netgen failed to mesh a geometry that passed validation."""


class NetgenFailure(MeshingError):
    """Netgen itself gave up on a geometry (its surface or volume mesher raised); the mesher tries
    finer curvature-driven sizes before it raises this. ``curvature_safety`` is the value it failed
    at."""

    def __init__(self, message, curvature_safety=None):
        super().__init__(message)
        self.curvature_safety = curvature_safety


class SolverError(WorkbenchError, RuntimeError):
    """A solve did not reach its tolerance (a linear solve: ``history`` holds the residuals; the
    middle surface's roots along the lattice edges)."""

    def __init__(self, message, history=()):
        super().__init__(message)
        self.history = list(history)


class MechanicsError(SolverError):
    """The load path stopped: Newton failed at the smallest allowed increment, or the elements
    would invert. ``step`` and ``load`` name where; ``history`` is the per-step record so far;
    ``last_converged`` is the last converged state (a :class:`~workbench.mechanics.State`) and
    ``state_path`` where it was saved (None if not saved)."""

    def __init__(self, message, history=(), step=None, load=None, last_converged=None):
        super().__init__(message, history)
        self.step = step
        self.load = load
        self.last_converged = last_converged
        self.state_path = None


class BudgetError(WorkbenchError, RuntimeError):
    """A run would exceed, or did exceed, a bound it was given: the element count a mesh is expected
    to reach (``mesh.max_elements``) or the wall time (``--time-limit``)."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived. ``stage`` names the stage that was running and ``seconds`` how long
    the run had been going; ``results`` holds what the run had finished (a partial
    :class:`~workbench.pipeline.Results`), ``history`` and ``last_converged`` what a load path had
    converged (or None)."""

    def __init__(self, message="interrupted", stage=None, seconds=None, results=None, history=None,
                 last_converged=None):
        super().__init__(message)
        self.stage = stage
        self.seconds = seconds
        self.results = results
        self.history = history
        self.last_converged = last_converged
