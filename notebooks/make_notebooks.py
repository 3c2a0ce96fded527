"""Writes the notebooks from their cell sources (kept here so diffs stay readable).

Run `python notebooks/make_notebooks.py` after editing; the tests execute the .ipynb files."""
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).parent

THICKNESS = [
    new_markdown_cell("""# 01 · The thickness potential V3 and its frames

Allena & Aubry (2011), Eqs. 19-22: solve a Laplace problem in the Table 1 hollow ellipsoid with
V3 = +h/2 on the outer and -h/2 on the inner surface. Its gradient gives the normal n0, its zero
isosurface the middle surface, and cross products with i_z give the tangents V1, V2.

The 3D view below can be rotated and zoomed with the mouse; pick the field, cut the shell with a
plane through its thickness, switch the arrows. The thickness slider at the bottom re-meshes the
shell and re-solves V3 live, at a cheaper notebook resolution (order 3), and moves the 3D view in
place."""),
    new_code_cell("""import os, tempfile
from pathlib import Path
from IPython.display import Image, display
import workbench
from workbench import load_scene
from workbench.pipeline import run_scene, CACHE
from workbench.cli import table
from workbench import viz

# the test suite runs this notebook headless with WORKBENCH_NOTEBOOK_SMALL=1 (a cheaper order)
SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
overrides = ["order=2"] if SMALL else []
scene = load_scene(Path("..") / "geometries" / "ellipsoid.toml", overrides)
scene"""),
    new_code_cell("""results = run_scene(scene)
summary = results.summary()
print(table(summary))"""),
    new_markdown_cell("""## V3 through the thickness, the middle surface and n0
Top: the shell cut by the plane y = 0. Bottom: the V3 = 0 surface coloured by its distance from
the nominal middle ellipsoid (a, b, c), divided by h, with n0 arrows."""),
    new_code_cell("""out = Path(tempfile.mkdtemp())
grid = viz.result_grid(results)
mid = results.middle_surface.surface
viz.render(grid, scalars="V3", surface=mid, vectors="n0", path=out / "v3.png",
           title="V3 (cut y = 0)")
display(Image(filename=str(out / "v3.png")))"""),
    new_markdown_cell("""## In 3D
Drag to rotate, scroll to zoom. `clip` cuts the shell with a plane (x, y or z) at a position
between the shell's extremes; the cut face shows V3 through the thickness. `middle surface`
replaces the shell by its V3 = 0 surface coloured by drift / h."""),
    new_code_cell("""from workbench.live import ShellView
view = ShellView(grid, ["V3", "n0", "V1", "V2"], units={"V3": "µm"}, arrows=["n0", "V1", "V2"],
                 surface=mid, surface_field="drift_over_h",
                 title=f"{scene.name}: a = {scene.geometry.a:g}, b = {scene.geometry.b:g}, h = {scene.geometry.h:g} µm")
view"""),
    new_markdown_cell("""## The tangents V1 and V2 (robust frame)
V1 = i_z ^ n0 / |i_z ^ n0| runs along the parallels, V2 = n0 ^ V1 along the meridians. Near the
poles i_z ^ n0 vanishes: the report below says how much of the volume that is."""),
    new_code_cell("""from workbench.sampling import evaluate_at
import numpy as np
mid = mid.copy()  # the cached result stays as it was: draw on a copy
points = np.asarray(mid.points)
for name, field in (("V1", results.frames.tangent1), ("V2", results.frames.tangent2)):
    mid.point_data[name] = evaluate_at(results.mesh.mesh, field, points)
    viz.render(grid, scalars="V3", surface=mid, vectors=name, path=out / f"{name}.png",
               title=f"arrows: {name}")
    display(Image(filename=str(out / f"{name}.png")))
results.frames.degeneracy"""),
    new_markdown_cell("""## Thickness slider
Each value re-meshes and re-solves V3 at order 3 (thickness changes the geometry) and moves the
3D view below in place; the stage cache keeps the last few, so going back to a value already seen
is instant."""),
    new_code_cell("""import dataclasses, time
import ipywidgets as widgets

# the slider's resolution: order 3; where a thinner shell's curved elements fold, the mesh is made
# finer there only (mesh.curving = "local"), not everywhere; the middle surface and the 3D view on
# one subdivision of each element instead of two (0.4-0.5 s less per move; max drift/h the same to
# 5 digits, the max normal angle 1 % higher: docs/performance.md)
live_scene = scene.replace(order=min(scene.order, 3), mesh=dataclasses.replace(scene.mesh, curving="local"),
                           viz=dataclasses.replace(scene.viz, subdivision=1))
h_slider = widgets.FloatSlider(value=scene.geometry.h, min=5.0, max=30.0, step=2.5, readout_format=".1f",
                               description="h [µm]", continuous_update=False)
label = widgets.HTML()
label.add_class("wb-readout")
live = ShellView(viz.result_grid(run_scene(live_scene)), ["V3", "n0"], units={"V3": "µm"}, arrows=["n0"],
                 title=f"{scene.name}, order {live_scene.order}: h = {scene.geometry.h:g} µm")

def update(change=None):
    t0 = time.perf_counter()
    h = round(h_slider.value, 1)
    s = live_scene.replace(geometry=dataclasses.replace(live_scene.geometry, h=h))
    try:
        r = run_scene(s)
    except workbench.WorkbenchError as exc:  # say it where the numbers go, keep the last picture
        label.value = f"h = {h:g} µm: {type(exc).__name__}: {exc}"
        return
    live.set_grid(viz.result_grid(r), title=f"{scene.name}, order {s.order}: h = {h:g} µm")
    d = r.summary()
    label.value = (f"h = {h:g} µm: C = {d['capacitance']:.6g}, "
                   f"max drift/h = {d['mid_surface']['max_drift_over_h']:.3e}, "
                   f"max angle(n0, true normal) = {d['normal_angle_deg']['max']:.2f} deg; "
                   f"solve {d['timings']['total']:.2f} s, with the 3D update {time.perf_counter() - t0:.2f} s")

h_slider.observe(update, names="value")
update()
widgets.VBox([h_slider, label, live.widget])"""),
    new_code_cell("""# what the slider does, run here so a headless run checks it: a thinner shell
before = label.value
h_slider.value = 10.0
assert label.value != before and "h = 10" in label.value, label.value
print(label.value)"""),
    new_code_cell("""# the numbers this notebook showed, for the test suite (tests/test_notebooks.py)
import json
check = {"ndof": summary["ndof"], "capacitance": summary["capacitance"], "order": scene.order,
         "capacitance_h10": run_scene(scene.replace(geometry=dataclasses.replace(scene.geometry, h=10.0))).summary()["capacitance"]}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]


COORDINATES = [
    new_markdown_cell("""# 02 · Electric coordinates: V_theta, V_z, V1, V2, V3 (Figs. 4, 6, 8)

The slit ellipsoid (a slit face at theta = 0 across the thickness, polar openings) carries the angular
potential V_theta, which jumps by 2 pi across the slit (Eq. 27), and the axial potential V_z (Eq. 28).
The six-face patch carries the face-pair potentials V1, V2 (Eqs. 25-26). The bean embryo of
Sect. 5.2 gets the same three potentials: on it V_theta is *not* the polar angle."""),
    new_code_cell("""import os, tempfile
from pathlib import Path
from IPython.display import Image, display
from workbench import load_scene
from workbench.pipeline import run_scene
from workbench.cli import table
from workbench import viz

SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
small = ["order=2", "mesh.min_layers=1"] if SMALL else []
out = Path(tempfile.mkdtemp())

def show(scene_file, fields):
    scene = load_scene(Path("..") / "geometries" / scene_file, small)
    results = run_scene(scene)
    print(table(results.summary()))
    grid = viz.result_grid(results)
    for name in fields:
        viz.render_isolines(grid, name, path=out / f"{scene.name}_{name}.png", title=f"{scene.name}: {name}")
        display(Image(filename=str(out / f"{scene.name}_{name}.png")))
    return results"""),
    new_code_cell("""ellipsoid = show("ellipsoid_slit.toml", ["Vtheta", "Vz", "V3"])
ellipsoid.slit_jump"""),
    new_markdown_cell("""In 3D: pick V_theta, V_z or V3, cut the shell (the slit face is at theta = 0, the plane
y = 0 on the side x > 0), show the frame's arrows."""),
    new_code_cell("""from workbench.live import ShellView
ShellView(viz.result_grid(ellipsoid), ["Vtheta", "Vz", "V3"], units={"Vz": "µm", "V3": "µm"},
          arrows=["n0", "V1", "V2"], clip_axis="z",
          title=f"{ellipsoid.scene.name}: electric coordinates")"""),
    new_code_cell("""patch = show("patch.toml", ["V1", "V2", "V3"])"""),
    new_markdown_cell("""## The bean
Its V_theta differs from atan2(y, x): the lifting plus the harmonic correction makes the isolines
follow the flatter dorsal and rounder ventral sides."""),
    new_code_cell("""bean = show("bean.toml", ["Vtheta", "Vz"])
bean.basis.diagnostics"""),
    new_code_cell("""import json
check = {"jump_min": ellipsoid.slit_jump["min"], "jump_max": ellipsoid.slit_jump["max"],
         "bean_duality_error": bean.basis.diagnostics["duality_error"], "bean_min_J": bean.basis.diagnostics["min_J"],
         "bean_nonpositive_J_fraction": bean.basis.diagnostics["nonpositive_J_fraction"]}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]

DEFORMATIONS = [
    new_markdown_cell("""# 03 · Elementary deformations (Sect. 2 and 3.1, Fig. 2)

Electric elongation F = I + a_el V2 (x) V2 and bending F = I + a_ben V3 V1 (x) V1 (Eqs. 24-25), turned
into displacements by least squares. Both are linear in the amplitude, so the sliders below scale
precomputed unit solutions: no potential and no displacement is re-solved while you drag."""),
    new_code_cell("""import os, tempfile
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from pathlib import Path
from IPython.display import Image, display
import ipywidgets as widgets
from workbench import load_scene
from workbench.pipeline import run_scene, CACHE
import time
from workbench.analytic import EllipsoidCoordinates
from workbench import viz

SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
scene = load_scene(Path("..") / "geometries" / "ellipsoid.toml",
                   ["order=2" if SMALL else "order=3", "needs=['elementary_deformations']"])
results = run_scene(scene)
d = results.deformations
results.summary()["deformations"]"""),
    new_markdown_cell("""## Fig. 2: quarter sections, undeformed / electric / analytic
Elongation in the meridian section y = 0 (x >= 0, z >= 0); bending in the equatorial section z = 0
(x >= 0, y >= 0), where it turns the outer layers further round than the inner ones. Both
amplitudes drive the 3D view below as well (the displacement drawn at its true size)."""),
    new_code_cell("""from workbench.live import ShellView
grid = viz.to_pyvista(results.mesh.mesh, {"u_elongation": d.displacements["elongation"],
                                          "u_bending": d.displacements["bending"]}, subdivision=1)
coords = EllipsoidCoordinates(scene.geometry.a, scene.geometry.b)
out = Path(tempfile.mkdtemp())
computed_before = dict(CACHE.computed)

def quarter_section(normal, keep):
    # the boundary curves of a plane section (outer and inner surface, the cut ends), as segments
    # points are per element: merge them, or every element's piece of the cut has a boundary
    cut = grid.slice(normal=normal, origin=(0, 0, 0)).clean(tolerance=1e-9 * scene.geometry.a, absolute=True)
    edges = cut.extract_feature_edges(boundary_edges=True, feature_edges=False, manifold_edges=False,
                                      non_manifold_edges=False)
    points = np.asarray(edges.points)
    segments = np.asarray(edges.lines).reshape(-1, 3)[:, 1:]
    segments = segments[keep(points[segments]).all(axis=1)]
    return points, segments, {k: np.asarray(edges.point_data[k]) for k in ("u_elongation", "u_bending")}

tol = 1e-6 * scene.geometry.a
meridian = quarter_section("y", lambda p: (p[..., 0] >= -tol) & (p[..., 2] >= -tol))
equator = quarter_section("z", lambda p: (p[..., 0] >= -tol) & (p[..., 1] >= -tol))

def draw(ax, points, segments, axes, **style):
    from matplotlib.collections import LineCollection
    ok = np.isfinite(points[segments]).all(axis=(1, 2))
    ax.add_collection(LineCollection(points[segments[ok]][:, :, axes], **style))

def panel(ax, section, unit_name, analytic_map, amplitude, axes):
    points, segments, unit = section
    th, z, ze = coords.coordinates(points)
    analytic, _ = analytic_map(th, z, ze, amplitude)
    draw(ax, points, segments, axes, colors="grey", linewidths=1, label="undeformed")
    draw(ax, points + amplitude * unit[unit_name], segments, axes, colors="tab:blue", linewidths=1.5,
         label="electric")
    draw(ax, analytic, segments, axes, colors="tab:red", linewidths=1, linestyles="--", label="analytic")
    ax.autoscale(); ax.set_aspect("equal"); ax.grid(alpha=0.3)

def figure2(a_el, a_ben, path):
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [2.2, 1]})
    panel(left, meridian, "u_elongation", coords.elongation, a_el, [2, 0])
    left.set_title(f"elongation, alpha_el = {a_el:.2f} (section y = 0)")
    left.set_xlabel("z [µm]"); left.set_ylabel("x [µm]"); left.legend(loc="lower left", fontsize=8)
    panel(right, equator, "u_bending", coords.bending, a_ben, [0, 1])
    right.set_title(f"bending, alpha_ben = {a_ben:.3f} /µm (section z = 0)")
    right.set_xlabel("x [µm]"); right.set_ylabel("y [µm]")
    fig.suptitle(f"{scene.name}: a = {scene.geometry.a:g}, b = {scene.geometry.b:g}, h = {scene.geometry.h:g} µm, "
                 f"order {scene.order}; displacements at true size", fontsize=9)
    fig.savefig(path, dpi=90, bbox_inches="tight"); plt.close(fig)

picture = widgets.Image(format="png")
a_el = widgets.FloatSlider(value=0.05, min=0.0, max=0.2, step=0.01, readout_format=".2f", description="alpha_el")
a_ben = widgets.FloatSlider(value=0.0, min=-0.05, max=0.05, step=0.005, readout_format=".3f", description="alpha_ben")
timing = widgets.HTML()
timing.add_class("wb-readout")
grid.point_data["u"] = np.zeros((grid.n_points, 3))
view = ShellView(grid, ["u"], units={"u": "µm"}, title=f"{scene.name}: elongation + bending, true size")

def redraw(change=None):
    t0 = time.perf_counter()
    figure2(a_el.value, a_ben.value, out / "section.png")
    picture.value = (out / "section.png").read_bytes()
    t1 = time.perf_counter()
    u = a_el.value * view.grid.point_data["u_elongation"] + a_ben.value * view.grid.point_data["u_bending"]
    view.set_displacement(u, fields={"u": u})
    timing.value = (f"alpha_el = {a_el.value:.2f}, alpha_ben = {a_ben.value:.3f}: Fig. 2 in {t1 - t0:.2f} s, "
                    f"3D view in {time.perf_counter() - t1:.2f} s")

for w in (a_el, a_ben):
    w.observe(redraw, names="value")
redraw()
widgets.VBox([a_el, a_ben, timing, picture, view.widget])"""),
    new_code_cell("""# dragging a slider re-solves nothing: the stage cache counts no new computation
a_el.value = 0.1
a_ben.value = 0.02
assert dict(CACHE.computed) == computed_before, (CACHE.computed, computed_before)
display(Image(data=picture.value))"""),
    new_code_cell("""import json
rows = {r["deformation"]: r for r in results.summary()["deformations"]["comparison"]}
check = {"elongation_F_rel": rows["elongation"]["F_rel_L2"], "bending_F_rel": rows["bending"]["F_rel_L2"],
         "order": scene.order}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]


CONVERGENCE = [
    new_markdown_cell("""# 04 · Convergence: the Appendix study and error against run time

1. The paper's Appendix on the annulus 0.9 <= r <= 1: the electric radial coordinate r_h and the
   one-parameter Galerkin value a_h of u_h = a_h ln(r_h) + b_h (boundary fluxes 1 and -0.9).
2. V3 on a thick sphere shell by uniform h-, p-, adaptive h- and hp-refinement (ZZ estimator,
   Dörfler marking; hp raises the order where grad V_h's hierarchical parts decay): true and
   estimated error against ndof and against wall time, and the mid-surface drift at every step
   against its closed form h / (4R)."""),
    new_code_cell("""import os, tempfile
from pathlib import Path
from IPython.display import Image, display
from workbench import load_scene
from workbench.studies import (appendix_study, convergence_study, format_rows, plot_error_vs_cost, verdict)

SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
out = Path(tempfile.mkdtemp())
appendix = load_scene(Path("..") / "geometries" / "annulus_appendix.toml",
                      ["study.orders=[2, 3]"] if SMALL else [])
rows = appendix_study(appendix, progress=lambda *_: None)
print(format_rows(rows, ["mesh", "order", "ndof", "a_h", "a_exact_rh", "a_exact", "error_vs_exact_rh", "model_error"]))"""),
    new_markdown_cell("""a_h converges to the value with the exact harmonic r_h (1D quadrature), not to -0.9: the
difference, 8.3e-4, is the model error of using r_h in place of r."""),
    new_code_cell("""sphere = load_scene(Path("..") / "geometries" / "sphere_study.toml",
                    (["study.levels=[0, 1]", "study.orders=[1, 2, 3]", "study.max_steps=2"] if SMALL else [])
                    + ['study.quantities=["midsurface_drift"]'])
study = convergence_study(sphere, progress=lambda *_: None)
plot_error_vs_cost(study, out / "error_vs_cost.png")
display(Image(filename=str(out / "error_vs_cost.png")))
print(verdict(study))
print("closed-form drift/h:", sphere.geometry.h / (4 * sphere.geometry.R))
print(format_rows(study, ["strategy", "step", "order", "ndof", "wall_s", "estimate", "error_h1", "efficiency",
                          "mean_drift_over_h"]))"""),
    new_markdown_cell("""The study's shell in 3D: V3 and n0 on its first mesh (rotate, cut, pick)."""),
    new_code_cell("""from workbench.pipeline import run_scene
from workbench.live import ShellView
from workbench import viz
first = run_scene(sphere.replace(needs=("frames", "middle_surface")), progress=False)
ShellView(viz.result_grid(first), ["V3", "n0"], units={"V3": "µm"}, arrows=["n0"],
          surface=first.middle_surface.surface, surface_field="drift_over_h",
          title=f"{sphere.name}: R = {sphere.geometry.R:g}, h = {sphere.geometry.h:g}, order {sphere.order}")"""),
    new_code_cell("""import json
coarse2 = [r for r in rows if r["mesh"] == "coarse" and r["order"] == 2][0]
h_rows = [r for r in study if r["strategy"] == "h"]
check = {"a_h_coarse_p2": coarse2["a_h"], "a_exact_rh": coarse2["a_exact_rh"],
         "h_errors": [r["error_h1"] for r in h_rows], "order": sphere.order}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]

SWEEPS = [
    new_markdown_cell("""# 05 · Model error against curvature x thickness (Fig. 5)

How far the V3 = 0 surface drifts from the true middle surface (divided by h), and how far n0 turns
from the true normal, as kappa*h grows: spheres (closed form drift/h = kappa h / 4), tori and
ellipsoids. The sweeps run on a local Dask cluster; each point is stored as it finishes."""),
    new_code_cell("""import os, tempfile
from pathlib import Path
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from IPython.display import Image, display
from workbench.sweeps import run_sweep
from workbench.studies import format_rows

SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
out = Path(tempfile.mkdtemp())
sweeps = Path("..") / "geometries" / "sweeps"
names = ["sphere_kh"] if SMALL else ["sphere_kh", "torus_kh", "ellipsoid_bh"]
tables = {}
for name in names:
    src = sweeps / f"{name}.toml"
    if SMALL:  # three points per family, a cheaper order
        text = src.read_text().replace("order = 3", "order = 2").replace("order = 4", "order = 2")
        lines = [l for l in text.splitlines() if not l.startswith(('"geometry.R" = [', '"geometry.h" = ['))]
        lines.append('"geometry.R" = [60.0, 30.0, 15.0]' if name == "sphere_kh" else '"geometry.h" = [10.0, 30.0]')
        text = chr(10).join(lines).replace('base = "../', f'base = "{sweeps.resolve().parent}/')
        src = out / f"{name}.toml"
        src.write_text(text)
    rows = run_sweep(src, out / name, workers=1, progress=lambda *_: None)
    tables[name] = [r for r in rows if r["status"] == "ok"]
print(format_rows(tables["sphere_kh"], ["kappa_h", "mean_drift_over_h", "closed_form_drift_over_h",
                                        "max_drift_over_h", "max_normal_angle_deg"]))"""),
    new_code_cell("""fig, axes = plt.subplots(1, 2, figsize=(11, 4))
def col(rows, key):
    return [r[key] for r in rows]
for name, t in tables.items():
    axes[0].plot(col(t, "kappa_h"), col(t, "max_drift_over_h"), "o-", label=f"{name} max")
    axes[0].plot(col(t, "kappa_h"), col(t, "mean_drift_over_h"), "x--", label=f"{name} mean")
    axes[1].plot(col(t, "kappa_h"), col(t, "max_normal_angle_deg"), "o-", label=name)
t = tables["sphere_kh"]
axes[0].plot(col(t, "kappa_h"), [k / 4 for k in col(t, "kappa_h")], "k:", label="sphere closed form kappa h / 4")
axes[0].set_xlabel("kappa h"); axes[0].set_ylabel("drift / h"); axes[0].legend(fontsize=8)
axes[1].set_xlabel("kappa h"); axes[1].set_ylabel("max angle(n0, true normal) [deg]"); axes[1].legend(fontsize=8)
fig.savefig(out / "fig5.png", dpi=90, bbox_inches="tight")
display(Image(filename=str(out / "fig5.png")))"""),
    new_markdown_cell("""One torus of the sweep in 3D (the thickest, h = 30 µm at order 2): the drift of its middle
surface is largest on the inner equator, where kappa h is largest."""),
    new_code_cell("""from workbench import load_scene, viz
from workbench.pipeline import run_scene
from workbench.live import ShellView
torus = load_scene(Path("..") / "geometries" / "torus.toml", ["order=2", "geometry.h=30.0"])
t = run_scene(torus, progress=False)
ShellView(viz.result_grid(t), ["V3", "n0"], units={"V3": "µm"}, arrows=["n0"], clip_axis="z",
          surface=t.middle_surface.surface, surface_field="drift_over_h",
          title=f"{torus.name}: h = {torus.geometry.h:g} µm, order {torus.order}")"""),
    new_code_cell("""import json
check = {"sphere": [(r["kappa_h"], r["mean_drift_over_h"], r["closed_form_drift_over_h"]) for r in tables["sphere_kh"]]}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]


MORPHOGENESIS = [
    new_markdown_cell("""# 06 · Morphogenesis: ventral furrow invagination on the bean embryo

Allena & Aubry (2011), Sect. 5 (docs/theory.md §7): an active strain Fa (here the reduced VFI form
Fa = I + chi alpha_ac V3 V1(x)V1 on the ventral side) drives a nonlinear SVK shell, F = Fm Fa, in
frictionless contact with the vitelline membrane and around the yolk. The amplitude is ramped in
load steps (Newton, automatic cut-back). The scene (`geometries/vfi_bean.toml`) is the top of the
biological range, 60 % apical shortening, with a slightly compressible yolk (K = 10 Pa): the
paper's hard yolk stops the furrow at 0.15 h (docs/theory.md §7.4), this one lets it fold.

1. Run the load path and read its per-step record.
2. The furrow's cross-section, drawn to scale.
3. Scrub through the converged steps with a slider (nothing is re-solved).
4. Change the amplitude (solved from the nearest solved state: a warm start) or the thickness
   (a new mesh: the mechanics re-runs from the cached or new potentials)."""),
    new_code_cell("""import os, tempfile, time
from pathlib import Path
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from IPython.display import Image, display
import ipywidgets as widgets
from workbench import load_scene
from workbench.pipeline import run_scene, CACHE
from workbench.cli import table
from workbench.live import ShellView
from workbench.morphogenesis import LivePath
from workbench import viz

# the test suite runs this notebook with WORKBENCH_NOTEBOOK_SMALL=1: an eighth of the amplitude in
# one of the scene's own increments (the same state as the first step of the scene's path)
SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
base = ["mechanics.steps=1", "amplitudes.alpha_ac=-0.01"] if SMALL else []
SCENE_FILE = Path("..") / "geometries" / "vfi_bean.toml"
scene = load_scene(SCENE_FILE, base)

# the load path reports each converged step here, in the notebook (not as a stderr stream)
bar = widgets.FloatProgress(value=0.0, min=0.0, max=1.0, description="load")
step_text = widgets.HTML()
step_text.add_class("wb-progress")
display(widgets.HBox([bar, step_text]))

def show_progress(fraction, text):
    bar.value, step_text.value = fraction, f"<small>{text}</small>"

results = run_scene(scene, progress=show_progress)
summary = results.summary()
print(table(summary))"""),
    new_code_cell("""steps = summary["steps"]
h = scene.geometry.h
fig, axes = plt.subplots(1, 3, figsize=(12, 3))
shortening = [-100 * s["amplitudes"]["alpha_ac"] * h / 2 for s in steps]
axes[0].plot(shortening, [s["invagination_depth_um"] / h for s in steps], "o-"); axes[0].set_ylabel("invagination depth / h")
axes[1].plot(shortening, [100 * s["volume_rel_error"] for s in steps], "o-"); axes[1].set_ylabel("yolk |dV|/V0 [%]")
axes[2].plot(shortening, [s["newton_iterations"] for s in steps], "o-"); axes[2].set_ylabel("Newton iterations")
for ax in axes:
    ax.set_xlabel("apical shortening -alpha_ac h/2 [%]"); ax.grid(alpha=0.3)
fig.suptitle(f"{scene.name}: alpha_ac = {scene.amplitude('alpha_ac'):g} /µm, h = {h:g} µm, "
             f"yolk K = {scene.mechanics.yolk_bulk_modulus:g} Pa", fontsize=9)
out = Path(tempfile.mkdtemp())
fig.savefig(out / "record.png", dpi=90, bbox_inches="tight"); plt.close(fig)
display(Image(filename=str(out / "record.png")))"""),
    new_markdown_cell("""## The furrow in the cross-section, to scale
The apical (outer) and basal (inner) curves of the section z = center_z over 90 degrees about the
ventral midline, before (dashed) and after the load path: equal axes in µm, nothing magnified."""),
    new_code_cell("""m = results.morphogenesis
fig, ax = plt.subplots(figsize=(6, 4.5))
for side, colour in (("apical", "C0"), ("basal", "C1")):
    rows = [r for r in m.profile if r["side"] == side]
    ax.plot([r["y"] for r in rows], [r["x"] for r in rows], "--", color=colour, lw=1, label=f"{side}, reference")
    ax.plot([r["y_deformed"] for r in rows], [r["x_deformed"] for r in rows], "-", color=colour, lw=2,
            label=f"{side}, deformed")
ax.set_aspect("equal"); ax.set_xlabel("y [µm]"); ax.set_ylabel("x [µm] (ventral down)"); ax.grid(alpha=0.3)
ax.legend(fontsize=7, loc="upper right")
ax.set_title(f"z = {scene.active.center_z:g} µm: depth {summary['invagination_depth_um']:.2f} µm "
             f"({summary['invagination_depth_over_h']:.2f} h)", fontsize=9)
fig.savefig(out / "section.png", dpi=90, bbox_inches="tight"); plt.close(fig)
display(Image(filename=str(out / "section.png")))"""),
    new_markdown_cell("""## Scrub through the load path, in 3D
The slider restores a converged state (a stored coefficient vector) and moves the 3D view: the
shell deformed by u (to scale), coloured by |u|, det F or the active-strain indicator; the default
cut z = 0 shows the furrow's cross-section."""),
    new_code_cell("""states = m.path.states
MAGNIFICATION = 1.0  # the furrow is a fold of the order of h: drawn to scale

def state_grid(morph):
    return viz.to_pyvista(morph.problem.mesh, viz.morphogenesis_fields(morph), subdivision=1)

grid = state_grid(m)
# looking along -z at the cut z = 0, ventral side down: the furrow's cross-section
view = ShellView(grid, ["u", "det_F", "indicator"], units={"u": "µm"}, clip_axis="z",
                 title=f"{scene.name}", magnification=MAGNIFICATION, view_vector=(0.35, 0.25, 1.0),
                 view_up=(-1.0, 0.0, 0.0))
step = widgets.IntSlider(value=len(states) - 1, min=0, max=len(states) - 1, description="step")

def show_step(change=None):
    m.problem.restore(states[step.value])
    fresh = state_grid(m)
    view.title = f"{scene.name}: step {step.value}, load {states[step.value].load:.2f}"
    view.set_displacement(fresh.point_data["u"], fields={k: fresh.point_data[k] for k in ("u", "det_F")})

step.observe(show_step, names="value")
show_step()
computed = dict(CACHE.computed)
step.value = 0
step.value = len(states) - 1
assert dict(CACHE.computed) == computed  # scrubbing solves nothing
widgets.VBox([step, view.widget])"""),
    new_markdown_cell("""## Amplitude and thickness
A new alpha_ac is solved from the nearest state already solved (`LivePath`: a warm start, in
increments no longer than the scene's load step), not from the reference configuration: one
increment for one slider step. A new h re-meshes and re-solves V3 and the load path once per value
(then it is cached too). A value already solved is not solved again."""),
    new_code_cell("""alpha = widgets.FloatSlider(value=scene.amplitude("alpha_ac"), min=-0.08, max=0.0, step=0.005,
                            readout_format=".3f", description="alpha_ac", continuous_update=False)
thickness = widgets.FloatSlider(value=scene.geometry.h, min=10.0, max=20.0, step=2.5, readout_format=".1f",
                                description="h [µm]", continuous_update=False)
rerun_bar = widgets.FloatProgress(value=0.0, min=0.0, max=1.0, description="load path")
report = widgets.HTML()
report.add_class("wb-readout")
solved = {}
live = {scene.geometry.h: LivePath(results)}  # one warm-start path per thickness (per mesh)

def key():
    # the slider's value on its step grid: -0.020000000000000004 and -0.02 are one value
    return round(alpha.value, 3), round(thickness.value, 1)

def fields_of(grid):
    return {k: np.asarray(grid.point_data[k]).copy() for k in ("u", "det_F")}

def rerun(change=None):
    a, h = key()
    title = f"{scene.name}: alpha_ac = {a:.3f} /µm, h = {h:.1f} µm"
    if (a, h) in solved:
        text, shown = solved[(a, h)]
        if shown["u"].shape[0] == view.grid.n_points:
            view.title = title
            view.set_displacement(shown["u"], fields=shown)
        report.value = text + " (already solved)"
        return
    t0 = time.perf_counter()
    s = load_scene(SCENE_FILE, base + [f"amplitudes.alpha_ac={a}", f"geometry.h={h}"])
    rerun_bar.value = 0.0
    if h in live:  # the same mesh: from the nearest solved state
        answer = live[h].solve(s, progress=lambda fraction, text: setattr(rerun_bar, "value", fraction))
        record, morph = answer.record, live[h].morphogenesis
        how = ("a state of the load path above" if answer.path is None else
               f"from alpha_ac = {answer.start_amplitudes['alpha_ac']:+.3f} in {answer.increments} increment(s), "
               f"{sum(st['newton_iterations'] for st in answer.path.steps)} Newton its "
               f"({answer.path.problem.timings['newton']['tangents']} tangents)")
    else:  # a new thickness: a new mesh and a load path from the reference configuration
        r = run_scene(s, progress=lambda fraction, text: setattr(rerun_bar, "value", fraction))
        live[h] = LivePath(r)
        record, morph = r.summary()["steps"][-1], r.morphogenesis
        how = f"a new load path ({len(r.morphogenesis.steps) - 1} steps)"
    solve_s = time.perf_counter() - t0
    rerun_bar.value = 1.0
    fresh = state_grid(morph)
    shown = fields_of(fresh)
    if fresh.n_points == view.grid.n_points:  # the same mesh: move the view in place
        view.title = title
        view.set_displacement(shown["u"], fields=shown)
    else:  # a new thickness, a new mesh
        view.set_grid(fresh, title=title)
    text = (f"alpha_ac = {a:+.3f} /µm, h = {h:.1f} µm: depth {record['invagination_depth_um']:.3f} µm "
            f"({record['invagination_depth_um'] / h:.2f} h), yolk |dV|/V0 {100 * record['volume_rel_error']:.2f} %; {how}")
    solved[(a, h)] = (text, shown)
    report.value = text + f"; solve {solve_s:.2f} s, with the 3D update {time.perf_counter() - t0:.2f} s"

solved[key()] = (f"alpha_ac = {key()[0]:+.3f} /µm, h = {key()[1]:.1f} µm: depth {summary['invagination_depth_um']:.3f} µm "
                 f"(the run above)", fields_of(grid))
for w in (alpha, thickness):
    w.observe(rerun, names="value")
solved_before = CACHE.computed["thickness_potential"]
runs = CACHE.computed["morphogenesis"]
alpha.value = round(scene.amplitude("alpha_ac") + 0.005, 3)  # one slider step back: one warm increment
assert CACHE.computed["thickness_potential"] == solved_before  # the amplitude re-used V3
assert CACHE.computed["morphogenesis"] == runs  # and the load path: a warm start, not a new path
warm = dict(live[scene.geometry.h].records[-1])
known = len(live[scene.geometry.h].states)
alpha.value = alpha.value + 1e-12  # the same value on the slider's grid: no second solve
assert len(live[scene.geometry.h].states) == known
widgets.VBox([alpha, thickness, rerun_bar, report, view.widget])"""),
    new_code_cell("""import json
check = {"depth_um": summary["invagination_depth_um"], "max_volume_rel_error": summary["max_volume_rel_error"],
         "yolk_pressure_Pa": summary["yolk_pressure_Pa"], "min_det_F": summary["min_det_F"],
         "steps": len(summary["steps"]) - 1, "alpha_ac": scene.amplitude("alpha_ac"),
         "warm_alpha_ac": warm["amplitudes"]["alpha_ac"], "warm_depth_um": warm["invagination_depth_um"],
         "warm_newton": warm["newton_iterations"]}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]


SHELL = [
    new_markdown_cell("""# 07 · Thick-shell mechanics from the electric coordinates (Sect. 4, Eqs. 32-36, Fig. 9)

The double-curvature patch of the Table 1 ellipsoid under its own weight: Reissner-Mindlin kinematics
x = X + zeta n0, u = u0 + zeta theta ^ n0 on the face-pair coordinates (V1, V2), with the middle
surface X, its tangents (Eq. 31) and n0 = grad V3 / |grad V3| (Eq. 20) taken from the potentials.
Clamped on the z- and z+ faces, free on theta- and theta+; the weight acts along -x. The same body as
a 3D solid is the reference (`solid_reference`). docs/theory.md §6 says what the stage computes."""),
    new_code_cell("""import os, tempfile, json, time, dataclasses
from pathlib import Path
from IPython.display import Image, display
import numpy as np
from workbench import load_scene, viz
from workbench.pipeline import run_scene
from workbench.cli import table
from workbench.vtu import SampledGrid

# the test suite runs this notebook headless with WORKBENCH_NOTEBOOK_SMALL=1 (cheaper orders)
SMALL = os.environ.get("WORKBENCH_NOTEBOOK_SMALL") == "1"
small = ["order=3", "shell.order=3", "shell.elements=[6, 6]", "shell.solid_order=2"] if SMALL else []
scene = load_scene(Path("..") / "geometries" / "shell_weight.toml", small)
scene.shell"""),
    new_code_cell("""results = run_scene(scene)
summary = results.summary()
print(table(summary))"""),
    new_markdown_cell("""## The deflection
The middle surface deformed by u0 (magnified to a tenth of the patch's extent; the factor is in the
title) over the undeformed one in grey, coloured by |u0| in µm. The free edges sag most."""),
    new_code_cell("""out = Path(tempfile.mkdtemp())
shell = results.outputs["shell_mechanics"]
points, triangles, data = shell.sampled()
up = -scene.shell.unit_direction   # against the weight
viz.render_shell(points, triangles, data["u0"], up, path=out / "deflection.png", title=scene.name)
display(Image(filename=str(out / "deflection.png")))"""),
    new_markdown_cell("""## In 3D, and a thickness slider
Drag to rotate. The slider re-solves the patch at another thickness: re-mesh, V1, V2, V3, then the
shell (the solid reference is left out here: it is the slow part). The weight grows like h, the
bending stiffness like h^3 and the membrane stiffness like h: a flat plate would deflect like h^-2,
a pure membrane the same at every h. The readout's w h^2 / (w h^2 at the scene's h) says where the
curved patch lies between them (1: bending alone; measured 0.68 at h = 10 µm)."""),
    new_code_cell("""import ipywidgets as widgets
from workbench.live import ShellView

MAGNIFICATION = 10.0

def deformed_grid(solution):
    points, triangles, data = solution.sampled()
    return SampledGrid(points + MAGNIFICATION * data["u0"], triangles, data).to_pyvista()

view = ShellView(deformed_grid(shell), ["u0"], units={"u0": "µm"}, clip_axis="off", magnification=MAGNIFICATION,
                 title=f"{scene.name}: h = {scene.geometry.h:g} µm", view_vector=tuple(0.7 * up + (0.0, 1.0, 0.6)),
                 view_up=tuple(up))
h_slider = widgets.FloatSlider(value=scene.geometry.h, min=7.5, max=20.0, step=2.5, readout_format=".1f",
                               description="h [µm]", continuous_update=False)
label = widgets.HTML()
label.add_class("wb-readout")
h0, w0 = scene.geometry.h, summary["shell"]["max_deflection"]

def update(change=None):
    t0 = time.perf_counter()
    h = round(h_slider.value, 1)
    s = scene.replace(geometry=dataclasses.replace(scene.geometry, h=h), needs=("shell_mechanics",))
    r = run_scene(s)
    d = r.summary()["shell"]
    view.set_grid(deformed_grid(r.outputs["shell_mechanics"]), title=f"{scene.name}: h = {h:g} µm")
    label.value = (f"h = {h:g} µm: max deflection {d['max_deflection']:.4g} µm, centre {d['centre_deflection']:.4g} µm, "
                   f"w h^2 / (w h^2 at h = {h0:g}) = {d['max_deflection'] * h ** 2 / (w0 * h0 ** 2):.3f}; "
                   f"{time.perf_counter() - t0:.1f} s")

h_slider.observe(update, names="value")
update()
widgets.VBox([h_slider, label, view.widget])"""),
    new_code_cell("""# what the slider does, run here so a headless run checks it: a thinner patch deflects more
before = label.value
h_slider.value = 10.0
assert label.value != before and "h = 10" in label.value, label.value
print(label.value)"""),
    new_markdown_cell("""## The shell against the 3D solid
This run's difference, then the table of benchmarks/shell.py (the scene's own resolution, four
thicknesses). The difference stays near 1.5 % in L2 as h falls from 20 to 7.5 µm: at the smaller h
the order-3 solid on two layers limits it, so this table does not show the model error vanishing
(see docs/theory.md §6)."""),
    new_code_cell("""c = summary["shell"]["shell_vs_solid"]
print(f"this run: rel. L2 {c['rel_l2']:.3e}, at the solid's largest deflection {c['rel_difference_at_max']:.3e}")
bench = json.loads((Path("..") / "benchmarks" / "results" / "shell.json").read_text())
print(f"{'h [µm]':>7} {'shell max':>10} {'solid max':>10} {'rel. L2':>9} {'at max':>9}")
for row in bench["shell_vs_solid"]:
    print(f"{row['h']:>7g} {row['max_deflection']:>10.4f} {row['solid_max_deflection']:>10.4f} "
          f"{row['rel_l2']:>9.2e} {row['rel_difference_at_max']:>9.2e}")"""),
    new_code_cell("""check = {"max_deflection": summary["shell"]["max_deflection"], "rel_l2": c["rel_l2"],
         "small": SMALL, "h10": float(label.value.split("max deflection ")[1].split(" ")[0])}
print("WORKBENCH_CHECK " + json.dumps(check))""")
]


def write(name, cells):
    nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                            "language": "python"}})
    nbformat.write(nb, HERE / name)


if __name__ == "__main__":
    write("01_thickness_potential.ipynb", THICKNESS)
    write("02_coordinates.ipynb", COORDINATES)
    write("03_elementary_deformations.ipynb", DEFORMATIONS)
    write("04_convergence.ipynb", CONVERGENCE)
    write("05_sweeps.ipynb", SWEEPS)
    write("06_morphogenesis.ipynb", MORPHOGENESIS)
    write("07_shell_mechanics.ipynb", SHELL)
