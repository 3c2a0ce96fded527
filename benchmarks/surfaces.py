"""Your own geometry measured (issue #15; docs/theory.md §10): the Table 1 ellipsoid (a = 250,
b = c = 75, h = 15 µm) given as triangulated outer and inner surfaces (vertices on the exact
ellipsoids, icosphere subdivisions k = 2..5), meshed by Netgen's STL route, against the CSG run of
the same scene (order 4, one layer, curvature safety 1.5: its capacitance is 2.3e-7 from the
reference, negligible here).

For each triangle size, with the mesh curved onto Netgen's smoothed STL surface (order 4) and
straight (the same quartic elements on the uncurved mesh: what curving buys):
- the capacitance against the CSG run's;
- the geometry: the largest distance of the mesh's boundary from the exact ellipsoids, and from the
  given triangles;
- the middle surface: the mean drift of V3 = 0 from the nominal middle ellipsoid over h (the CSG run's
  is the model's own, 0.0297) and the n0 angle against the exact normal of that ellipsoid;
- the wall time of the run (reading and checking the files, meshing, V3, frames, middle surface).

Then the triangle size a given capacitance accuracy needs, from the fitted error ~ C e^2.
Prints the table, writes benchmarks/results/surfaces.json.

    python benchmarks/surfaces.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
A, B, H = 250.0, 75.0, 15.0
ORDER = 4
MESH = {"curvature_safety": 1.5, "min_layers": 1}
NEEDS = ["thickness_potential", "frames", "middle_surface"]


def exact_errors(mesh, midsurface, middle_distance) -> dict:
    """The boundary's distance from the exact ellipsoids; drift and n0 angle of the middle surface."""
    from workbench.sampling import boundary_rule_points
    from workbench.shells.ellipsoid import ellipsoid_distance
    xyz, per = boundary_rule_points(mesh, ORDER + 1)
    worst = 0.0
    for face, d in (("outer", H / 2), ("inner", -H / 2)):
        dist, _ = ellipsoid_distance(xyz[per == face], (B + d, B + d, A + d))
        worst = max(worst, float(np.abs(dist).max()))
    points, n0 = midsurface.points, midsurface.point_data["n0"]
    dist, normal = middle_distance(points)
    ok = np.isfinite(n0).all(axis=1)
    angle = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", n0[ok], normal[ok])), 0, 1)))
    return {"boundary_to_exact_um": worst, "mean_drift_over_h": float(np.mean(np.abs(dist)) / H),
            "n0_angle_max_deg": float(angle.max()), "n0_angle_mean_deg": float(angle.mean())}


def run(geometry: dict, kind: str, curved: bool) -> dict:
    """One run of the V3 stages, by hand so the mesh can be straightened before V3 is solved."""
    from workbench import scene_from_dict
    from workbench.frames import frames
    from workbench.meshing import mesh_scene
    from workbench.midsurface import middle_surface
    from workbench.potentials import thickness_potential
    from workbench.shells.ellipsoid import EllipsoidShell

    t0 = time.perf_counter()
    scene = scene_from_dict({"kind": kind, "order": ORDER, "needs": NEEDS, "geometry": geometry, "mesh": MESH})
    t_read = time.perf_counter() - t0
    meshed = mesh_scene(scene)
    if not curved:
        meshed.mesh.Curve(1)
    deviation = scene.geometry.surface_deviation(meshed.mesh, ORDER if curved else 1)
    v3 = thickness_potential(scene, mesh=meshed)
    fr = frames(scene, mesh=meshed, thickness_potential=v3)
    mid = middle_surface(scene, mesh=meshed, thickness_potential=v3, frames=fr)
    seconds = time.perf_counter() - t0
    distance, _ = EllipsoidShell(a=A, b=B, c=B, h=H).middle_surface()
    return {"capacitance": v3.capacitance, "ne": meshed.mesh.ne, "ndof": v3.gf.space.ndof, "seconds": seconds,
            "read_and_check_s": t_read, **exact_errors(meshed.mesh, mid, distance),
            "boundary_to_triangles_um": deviation.get("max_distance_um")}


def write_surfaces(k: int, folder: str) -> tuple[dict, float, int]:
    """The Table 1 outer and inner ellipsoids triangulated at subdivision k, as binary PLY files:
    (geometry paths, the larger median edge in µm, the triangle count of both)."""
    import meshio

    from workbench import trisurface as ts
    files, edge, count = {}, 0.0, 0
    for name, d in (("outer", H / 2), ("inner", -H / 2)):
        s = ts.ellipsoid_surface((B + d, B + d, A + d), k)
        files[name] = str(Path(folder) / f"{name}{k}.ply")
        meshio.write(files[name], meshio.Mesh(s.points, [("triangle", s.triangles.astype(np.int32))]), binary=True)
        edge, count = max(edge, s.edge_length), count + len(s.triangles)
    return files, edge, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="k = 2, 3 only (a smoke run)")
    args = parser.parse_args()
    levels = (2, 3) if args.quick else (2, 3, 4, 5)

    reference = run({"a": A, "b": B, "c": B, "h": H}, "ellipsoid", True)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for k in levels:
            files, edge, count = write_surfaces(k, folder)
            for curved in (True, False):
                r = run({**files, "h": H}, "surfaces", curved)
                r.update(subdivisions=k, triangles=count, median_edge_um=edge, curved=curved,
                         capacitance_rel_error=abs(r["capacitance"] / reference["capacitance"] - 1))
                rows.append(r)
                print(f"k={k} {'curved' if curved else 'straight'}: {r['capacitance_rel_error']:.2e}", flush=True)

    # the triangle size a capacitance accuracy needs: error = C e^2 fitted on the curved runs
    curved = [r for r in rows if r["curved"]]
    e = np.array([r["median_edge_um"] for r in curved])
    err = np.array([r["capacitance_rel_error"] for r in curved])
    slope, intercept = np.polyfit(np.log(e), np.log(err), 1)
    needs = {f"{target:g}": float(math.exp((math.log(target) - intercept) / slope)) for target in (1e-2, 1e-3, 1e-4)}

    head = (f"{'k':>2} {'tris':>6} {'edge um':>8} {'mesh':>8} {'ne':>6} {'C rel err':>10} {'bnd-exact um':>12} "
            f"{'bnd-tris um':>11} {'drift/h':>8} {'n0 max':>7} {'n0 mean':>8} {'s':>6}")
    print(head)
    print(f"{'CSG':>2} {'':>6} {'':>8} {'curved':>8} {reference['ne']:>6} {'-':>10} "
          f"{reference['boundary_to_exact_um']:>12.2e} {'-':>11} {reference['mean_drift_over_h']:>8.4f} "
          f"{reference['n0_angle_max_deg']:>7.3f} {reference['n0_angle_mean_deg']:>8.4f} {reference['seconds']:>6.2f}")
    for r in rows:
        print(f"{r['subdivisions']:>2} {r['triangles']:>6} {r['median_edge_um']:>8.2f} "
              f"{'curved' if r['curved'] else 'straight':>8} {r['ne']:>6} {r['capacitance_rel_error']:>10.2e} "
              f"{r['boundary_to_exact_um']:>12.2e} {r['boundary_to_triangles_um']:>11.2e} {r['mean_drift_over_h']:>8.4f} "
              f"{r['n0_angle_max_deg']:>7.3f} {r['n0_angle_mean_deg']:>8.4f} {r['seconds']:>6.2f}")
    print(f"capacitance error ~ edge^{slope:.2f} (curved); median edge needed for 1e-2 / 1e-3 / 1e-4: "
          + " / ".join(f"{v:.3g} µm" for v in needs.values()))
    RESULTS.mkdir(exist_ok=True)
    out = {"benchmark": "surfaces", "machine": platform.node(), "order": ORDER, "mesh": MESH,
           "reference_csg": reference, "rows": rows, "capacitance_error_exponent": float(slope),
           "median_edge_needed_um": needs}
    (RESULTS / "surfaces.json").write_text(json.dumps(out, indent=1))
    print(f"wrote {RESULTS / 'surfaces.json'}")


if __name__ == "__main__":
    main()
