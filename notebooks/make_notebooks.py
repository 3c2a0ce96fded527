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

The slider at the bottom changes the thickness h: the shell is re-meshed and V3 re-solved live
(about a second per value with the default settings)."""),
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
    new_markdown_cell("""## The tangents V1 and V2 (robust frame)
V1 = i_z ^ n0 / |i_z ^ n0| runs along the parallels, V2 = n0 ^ V1 along the meridians. Near the
poles i_z ^ n0 vanishes: the report below says how much of the volume that is."""),
    new_code_cell("""from workbench.sampling import evaluate_at
import numpy as np
points = np.asarray(mid.points)
for name, field in (("V1", results.frames.tangent1), ("V2", results.frames.tangent2)):
    mid.point_data[name] = evaluate_at(results.mesh.mesh, field, points)
    viz.render(grid, scalars="V3", surface=mid, vectors=name, path=out / f"{name}.png",
               title=f"arrows: {name}")
    display(Image(filename=str(out / f"{name}.png")))
results.frames.degeneracy"""),
    new_markdown_cell("""## Thickness slider
Each value re-meshes and re-solves (thickness changes the geometry); the stage cache keeps the
last few, so going back to a value already seen is instant."""),
    new_code_cell("""import dataclasses
import ipywidgets as widgets

h_slider = widgets.FloatSlider(value=scene.geometry.h, min=5.0, max=30.0, step=2.5,
                               description="h [µm]", continuous_update=False)
picture = widgets.Image(format="png")
label = widgets.HTML()

def update(change=None):
    s = scene.replace(geometry=dataclasses.replace(scene.geometry, h=h_slider.value))
    r = run_scene(s)
    viz.render(viz.result_grid(r), scalars="V3", surface=r.middle_surface.surface, vectors="n0",
               path=out / "live.png", title=f"h = {h_slider.value:g} µm")
    picture.value = (out / "live.png").read_bytes()
    d = r.summary()
    label.value = (f"h = {h_slider.value:g}: C = {d['capacitance']:.6g}, "
                   f"max drift/h = {d['mid_surface']['max_drift_over_h']:.3e}, "
                   f"max angle(n0, true normal) = {d['normal_angle_deg']['max']:.2f} deg, "
                   f"{d['timings']['total']:.2f} s")

h_slider.observe(update, names="value")
update()
widgets.VBox([h_slider, label, picture])"""),
    new_code_cell("""# what the slider does, run here so a headless run checks it: a thinner shell
before = label.value
h_slider.value = 10.0
assert label.value != before and "h = 10" in label.value, label.value
print(label.value)"""),
]


def write(name, cells):
    nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                            "language": "python"}})
    nbformat.write(nb, HERE / name)


if __name__ == "__main__":
    write("01_thickness_potential.ipynb", THICKNESS)
