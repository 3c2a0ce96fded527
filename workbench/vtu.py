"""VTU files (ParaView's XML unstructured grid) written from numpy arrays, without VTK.

One cell type per file (triangles or tetrahedra), point fields of 1 or 3 components, raw binary
in an appended block: the default scene's 32 MB grid is written in 0.02 s, where VTK's writer
with its default zlib compression took 0.9 s (measured, and importing VTK costs 0.3 s more).
``compress=True`` writes VTK's zlib block format instead (about half the size; compressed on every
core, ~0.25 s for 32 MB on 2 cores). The files read back in ParaView, VTK and pyvista.
"""
from __future__ import annotations

import os
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SampledGrid", "write_vtu"]

VTK_TRIANGLE, VTK_TETRA = 5, 10
_CELL_TYPES = {3: VTK_TRIANGLE, 4: VTK_TETRA}
_VTK_TYPES = {np.dtype("float64"): "Float64", np.dtype("float32"): "Float32", np.dtype("int64"): "Int64",
              np.dtype("int32"): "Int32", np.dtype("uint8"): "UInt8"}
_BLOCK = 1 << 20  # bytes per zlib block: small enough to share among threads


@dataclass(frozen=True)
class SampledGrid:
    """Fields sampled on the (subdivided, curved) mesh: ``points`` (n, 3), ``cells`` (k, 3)
    triangles or (k, 4) tetrahedra indexing them, ``point_data`` name -> (n,) or (n, 3)."""

    points: np.ndarray
    cells: np.ndarray
    point_data: dict = field(default_factory=dict)

    def to_pyvista(self):
        """The same grid as a pyvista UnstructuredGrid (imports pyvista)."""
        import pyvista as pv

        cell_type = pv.CellType.TETRA if self.cells.shape[1] == 4 else pv.CellType.TRIANGLE
        grid = pv.UnstructuredGrid({cell_type: np.asarray(self.cells)}, np.asarray(self.points, dtype=float))
        for name, values in self.point_data.items():
            grid.point_data[name] = values
        return grid


def _blocks(data: bytes, compress: bool) -> bytes:
    """One appended array: its UInt64 byte count, or VTK's zlib header and blocks."""
    if not compress:
        return np.uint64(len(data)).tobytes() + data
    chunks = [data[i:i + _BLOCK] for i in range(0, len(data), _BLOCK)] or [b""]
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:  # zlib releases the GIL
        packed = list(pool.map(lambda chunk: zlib.compress(chunk, 1), chunks))
    header = [len(chunks), _BLOCK, len(chunks[-1])] + [len(p) for p in packed]
    return np.asarray(header, dtype=np.uint64).tobytes() + b"".join(packed)


def write_vtu(path, points: np.ndarray, cells: np.ndarray, point_data: dict | None = None,
              compress: bool = False) -> Path:
    """Write an unstructured grid of one cell type (3 corners: triangles, 4: tetrahedra)."""
    path = Path(path)
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    cells = np.ascontiguousarray(cells)
    corners = cells.shape[1] if cells.ndim == 2 else 0
    if corners not in _CELL_TYPES:
        raise ValueError(f"cells of shape {cells.shape}: expected (k, 3) triangles or (k, 4) tetrahedra")
    index_type = np.int32 if len(points) < 2 ** 31 else np.int64
    arrays = []  # (section, name, components, array)
    for name, values in (point_data or {}).items():
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.shape[0] != len(points):
            raise ValueError(f"point field {name!r} has {values.shape[0]} values for {len(points)} points")
        arrays.append(("point", name, 1 if values.ndim == 1 else values.shape[1], values))
    arrays.append(("points", "Points", 3, points))
    arrays.append(("cells", "connectivity", 1, cells.astype(index_type, copy=False).ravel()))
    arrays.append(("cells", "offsets", 1, np.arange(1, len(cells) + 1, dtype=index_type) * corners))
    arrays.append(("cells", "types", 1, np.full(len(cells), _CELL_TYPES[corners], dtype=np.uint8)))
    blobs, offset, tags = [], 0, {"point": [], "points": [], "cells": []}
    for section, name, components, values in arrays:
        blob = _blocks(values.tobytes(), compress)
        tags[section].append(f'<DataArray type="{_VTK_TYPES[values.dtype]}" Name="{name}" '
                             f'NumberOfComponents="{components}" format="appended" offset="{offset}"/>')
        blobs.append(blob)
        offset += len(blob)
    compressor = ' compressor="vtkZLibDataCompressor"' if compress else ""
    head = (f'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
            f'header_type="UInt64"{compressor}>\n<UnstructuredGrid>\n'
            f'<Piece NumberOfPoints="{len(points)}" NumberOfCells="{len(cells)}">\n'
            '<PointData>\n' + "\n".join(tags["point"]) + '\n</PointData>\n'
            '<Points>\n' + "\n".join(tags["points"]) + '\n</Points>\n'
            '<Cells>\n' + "\n".join(tags["cells"]) + '\n</Cells>\n'
            '</Piece>\n</UnstructuredGrid>\n<AppendedData encoding="raw">\n_')
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        fh.write(head.encode())
        for blob in blobs:
            fh.write(blob)
        fh.write(b"\n</AppendedData>\n</VTKFile>\n")
    return path


def write_pieces(path, grid: SampledGrid, comm, compress: bool = False) -> Path:
    """A distributed grid (MPI): every rank with cells writes ``<stem>_<rank>.vtu`` beside ``path``,
    rank 0 writes ``path`` (.pvtu), the ParaView file that reads the pieces as one grid. Returns
    ``path``. Collective: every rank must call it."""
    path = Path(path)
    piece = path.with_name(f"{path.stem}_{comm.rank}.vtu")
    if len(grid.cells):
        write_vtu(piece, grid.points, grid.cells, grid.point_data, compress=compress)
    written = comm.gather(piece.name if len(grid.cells) else None, root=0)
    if comm.rank == 0:
        fields = {name: 1 if np.ndim(v) == 1 else np.shape(v)[1] for name, v in grid.point_data.items()}
        arrays = "\n".join(f'<PDataArray type="Float64" Name="{name}" NumberOfComponents="{k}"/>'
                           for name, k in fields.items())
        pieces = "\n".join(f'<Piece Source="{name}"/>' for name in written if name is not None)
        path.write_text('<?xml version="1.0"?>\n<VTKFile type="PUnstructuredGrid" version="1.0" '
                        'byte_order="LittleEndian" header_type="UInt64">\n<PUnstructuredGrid GhostLevel="0">\n'
                        f'<PPointData>\n{arrays}\n</PPointData>\n'
                        '<PPoints>\n<PDataArray type="Float64" NumberOfComponents="3"/>\n</PPoints>\n'
                        f'{pieces}\n</PUnstructuredGrid>\n</VTKFile>\n')
    comm.barrier()
    return path
