"""Electric-potential curvilinear coordinates for thick biological shells (Allena & Aubry 2011).

Importing the package is cheap: NGSolve, pyvista and ipywidgets are imported by the stage modules
that need them (``workbench.geometry``, ``workbench.potentials``, ``workbench.viz``...), never here.
"""
from .errors import GeometryError, MeshingError, SceneError, SolverError, WorkbenchError
from .scene import Scene, load_scene, scene_from_dict

__version__ = "0.1.0"

__all__ = [
    "Scene", "load_scene", "scene_from_dict",
    "WorkbenchError", "SceneError", "GeometryError", "MeshingError", "SolverError",
]
