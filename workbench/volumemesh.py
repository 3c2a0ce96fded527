"""A labelled tetrahedral mesh from another mesher (gmsh ``.msh``, VTU, ...) as a shell (docs/theory.md
§10): read with meshio, its boundary markers mapped to face names, checked, and handed to NGSolve as a
Netgen mesh. It has no geometry behind it: it is used as it is (straight elements, refinement
splits them straight), and a scene's curving order has no effect on it.

NumPy only; Netgen is imported where the mesh is built.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import GeometryError
from .trisurface import TriSurface, _fmt, check_scale, read_mesh_file

__all__ = ["LabelledMesh", "read_volume_mesh", "MARKER_KEYS"]

# the cell-data arrays that carry boundary markers, in the order they are looked for
MARKER_KEYS = ("gmsh:physical", "medit:ref", "gmsh:geometrical", "CellEntityIds", "marker", "markers")


@dataclass(frozen=True)
class LabelledMesh:
    """``points`` (n, 3) µm, ``tets`` (m, 4) positively oriented, boundary ``triangles`` (k, 3) with
    ``names`` (k,) of their faces; ``notes`` on what was fixed."""

    points: np.ndarray
    tets: np.ndarray
    triangles: np.ndarray
    names: np.ndarray
    path: str
    notes: tuple[str, ...] = ()

    def face(self, name: str) -> TriSurface:
        """The triangles of one face as a surface (for distances and the thickness)."""
        t = self.triangles[self.names == name]
        used, index = np.unique(t, return_inverse=True)
        return TriSurface(points=self.points[used], triangles=index.reshape(-1, 3), path=f"{self.path} [{name}]")

    @property
    def volume(self) -> float:
        p = self.points
        a, b, c, d = (p[self.tets[:, k]] for k in range(4))
        return float(np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)).sum() / 6)

    def netgen(self):
        """The Netgen mesh: one material "shell", a face descriptor per face name (domain 1 inside,
        the triangles' right-hand normals pointing out of it, Netgen's convention)."""
        import netgen.meshing as nm
        mesh = nm.Mesh(dim=3)
        mesh.AddPoints(np.ascontiguousarray(self.points, dtype=float))
        mesh.SetMaterial(1, "shell")
        mesh.AddElements(dim=3, index=1, data=np.ascontiguousarray(self.tets, dtype=np.int32), base=0)
        for k, name in enumerate(sorted(set(self.names.tolist()))):
            mesh.Add(nm.FaceDescriptor(bc=k + 1, domin=1, domout=0, surfnr=k + 1))
            mesh.SetBCName(k, name)
            mine = np.ascontiguousarray(self.triangles[self.names == name], dtype=np.int32)
            mesh.AddElements(dim=2, index=k + 1, data=mine, base=0)
        return mesh


def read_volume_mesh(path: str | Path, faces: dict[str, int], scale: float = 1.0, role: str = "volume") -> LabelledMesh:
    """Read a tetrahedral mesh whose boundary triangles carry integer markers; ``faces`` maps face
    names (outer, inner, pole-, pole+, ...) to markers. Checks, naming the file and the defect:
    tetrahedra present, markers found and mapped, every boundary triangle marked, no marked triangle
    off the boundary, no flat tetrahedron, an embryo's scale; inverted tetrahedra are turned (and said)."""
    path = Path(path)
    where = f"geometry.{role} = {str(path)!r}"
    data = read_mesh_file(path, where, "a volume mesh", "gmsh .msh, VTU, XDMF and MEDIT .mesh")
    tets = [np.asarray(b.data, dtype=np.int64) for b in data.cells if b.type == "tetra"]
    if not tets:
        raise GeometryError(f"{where}: holds no tetrahedra (cells: {', '.join(b.type for b in data.cells) or 'none'}); "
                            "a labelled volume mesh is linear tetrahedra with marked boundary triangles")
    key = next((k for k in MARKER_KEYS if k in data.cell_data), None)
    if key is None:
        int_keys = [k for k, arrays in data.cell_data.items()
                    if all(np.issubdtype(np.asarray(a).dtype, np.integer) for a in arrays)]
        key = int_keys[0] if len(int_keys) == 1 else None
    if key is None:
        raise GeometryError(f"{where}: no boundary markers (cell data {sorted(data.cell_data) or 'none'}; looked for "
                            f"{', '.join(MARKER_KEYS)} or a single integer array)")
    triangles, markers = [], []
    for block, values in zip(data.cells, data.cell_data[key]):
        if block.type == "triangle":
            triangles.append(np.asarray(block.data, dtype=np.int64))
            markers.append(np.asarray(values, dtype=np.int64).reshape(-1))
    if not triangles:
        raise GeometryError(f"{where}: no boundary triangles carry markers ({key}); mark the outer and inner faces")
    points = np.asarray(data.points, dtype=float)[:, :3] * scale
    tets, triangles, markers = np.concatenate(tets), np.concatenate(triangles), np.concatenate(markers)
    check_scale(float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))), where, "mesh")
    found = {int(m): int(c) for m, c in zip(*np.unique(markers, return_counts=True))}
    missing = {name: m for name, m in faces.items() if m not in found}
    if missing:
        raise GeometryError(f"{where}: geometry.faces maps {', '.join(f'{n} = {m}' for n, m in missing.items())}, "
                            f"but its triangles carry the markers {found} (marker: count)")
    notes = []
    a, b, c, d = (points[tets[:, k]] for k in range(4))
    signed = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))
    scale6 = np.median(np.abs(signed))
    flat = np.abs(signed) <= 1e-10 * scale6
    if flat.any():
        i = int(np.argmax(flat))
        raise GeometryError(f"{where}: {int(flat.sum())} flat tetrahedra (zero volume), e.g. tetrahedron {i} at "
                            f"{_fmt(points[tets[i]].mean(axis=0))} µm")
    if (signed < 0).any():
        tets = tets.copy()
        turned = signed < 0
        tets[turned] = tets[turned][:, [1, 0, 2, 3]]
        notes.append(f"{path.name}: {int(turned.sum())} tetrahedra were negatively oriented and were turned")
    # the boundary of the tetrahedra: faces used once
    local = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])  # outward for a positive tetrahedron
    all_faces = tets[:, local].reshape(-1, 3)
    key_all = np.sort(all_faces, axis=1)
    _, first, inverse, counts = np.unique(key_all, axis=0, return_index=True, return_inverse=True, return_counts=True)
    boundary = all_faces[first[counts == 1]]
    boundary_keys = {tuple(k) for k in np.sort(boundary, axis=1).tolist()}
    marked_keys = [tuple(k) for k in np.sort(triangles, axis=1).tolist()]
    off = [i for i, k in enumerate(marked_keys) if k not in boundary_keys]
    if off:
        raise GeometryError(f"{where}: {len(off)} marked triangles are not on the boundary of the tetrahedra (an "
                            f"interior face or another mesh), e.g. at {_fmt(points[triangles[off[0]]].mean(axis=0))} µm; "
                            "interior faces (a slit) are not supported for volume meshes")
    names_by_marker = {m: n for n, m in faces.items()}
    label = {}
    for k, m in zip(marked_keys, markers.tolist()):
        label[k] = names_by_marker.get(m, f"marker{m}")
    unmarked = [k for k in boundary_keys if k not in label]
    if unmarked:
        raise GeometryError(f"{where}: {len(unmarked)} boundary triangles carry no marker, e.g. at "
                            f"{_fmt(points[list(unmarked[0])].mean(axis=0))} µm; mark every boundary face")
    names = np.array([label[tuple(k)] for k in np.sort(boundary, axis=1).tolist()])
    unmapped = sorted({n for n in names.tolist() if n.startswith("marker")})
    if unmapped:
        notes.append(f"{path.name}: boundary markers without a face name kept as {', '.join(unmapped)}")
    used, index = np.unique(np.concatenate([tets.ravel(), boundary.ravel()]), return_inverse=True)
    tets_new = index[:tets.size].reshape(-1, 4)
    boundary_new = index[tets.size:].reshape(-1, 3)
    return LabelledMesh(points=points[used], tets=tets_new, triangles=boundary_new, names=names, path=str(path),
                        notes=tuple(notes))
