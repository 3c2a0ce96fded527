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


class SolverError(WorkbenchError, RuntimeError):
    """A linear solve did not reach its tolerance; ``history`` holds the residuals."""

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
