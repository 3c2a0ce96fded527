"""Writes the sample "segmented" embryo: bean_outer.ply and bean_inner.ply (µm).

What a segmentation pipeline hands over, made from the bean of Sect. 5.2 (workbench's ``bean`` shell,
h = 15 µm): each surface is the marching-cubes isosurface of the bean's level set on a 5 µm voxel
grid with voxel noise (a Gaussian of 0.5 µm on every voxel's signed distance), then Taubin smoothing
(2-3 x 10^4 triangles each), checked as the workbench checks any surface. (VTK's decimation
filters were tried and left out: both opened holes or made non-manifold edges here, which the
workbench's checks refuse.) Seeded: the
same files every run. Run from anywhere: ``python geometries/data/make_segmented_bean.py``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

VOXEL_UM = 5.0
NOISE_UM = 0.5
HERE = Path(__file__).resolve().parent


def bean_level_set(points: np.ndarray, offset: float) -> np.ndarray:
    """An approximate signed distance (µm, negative inside) to the bean's surface moved outwards by
    ``offset`` from the middle surface: the ellipsoid piece of each point's signs of x and z."""
    from workbench.shells.bean import BeanShell
    bean = BeanShell()
    x, y, z = points.T
    A = np.where(z > 0, bean.anterior, bean.posterior) + offset
    B = np.where(x > 0, bean.dorsal, bean.ventral) + offset
    C = bean.lateral + offset
    phi = np.sqrt((x / B) ** 2 + (y / C) ** 2 + (z / A) ** 2)
    # (phi - 1) x the local radius is a distance to first order near the surface
    # (far inside, near the centre, it is just "inside": no level crosses zero there)
    radius = np.sqrt(x ** 2 + y ** 2 + z ** 2) / np.maximum(phi, 1e-12)
    return np.where(phi > 0.5, (phi - 1.0) * radius, -50.0)


def segmented_surface(offset: float, seed: int):
    import pyvista as pv
    rng = np.random.default_rng(seed)
    pad = 10 * VOXEL_UM
    lo = np.array([-95 - offset - pad, -82.5 - offset - pad, -235 - offset - pad])
    hi = -lo * np.array([80 / 95, 1, 265 / 235]) + pad
    dims = np.ceil((hi - lo) / VOXEL_UM).astype(int) + 1
    grid = pv.ImageData(dimensions=dims, spacing=(VOXEL_UM,) * 3, origin=lo)
    values = bean_level_set(np.asarray(grid.points), offset) + rng.normal(0.0, NOISE_UM, grid.n_points)
    grid.point_data["d"] = values
    surface = grid.contour([0.0], scalars="d", method="marching_cubes").triangulate().clean()
    surface = surface.smooth_taubin(n_iter=40, pass_band=0.05)
    faces = surface.faces.reshape(-1, 4)[:, 1:]
    return np.asarray(surface.points, dtype=float), faces.astype(np.int64)


def main() -> None:
    import meshio

    from workbench import trisurface as ts
    h = 15.0
    for name, offset, seed in (("outer", h / 2, 1), ("inner", -h / 2, 2)):
        points, triangles = segmented_surface(offset, seed)
        surface = ts.check_closed(ts.TriSurface(points=points, triangles=triangles, path=name))
        ts.check_no_intersections(surface, name)
        path = HERE / f"bean_{name}.ply"
        cells = [("triangle", surface.triangles.astype(np.int32))]  # PLY indices are 32-bit
        meshio.write(path, meshio.Mesh(surface.points, cells), binary=True)
        print(f"{path.name}: {len(surface.triangles)} triangles, median edge {surface.edge_length:.2f} µm, "
              f"volume {surface.volume:.4g} µm^3")


if __name__ == "__main__":
    main()
