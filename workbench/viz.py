"""Drawing: curved meshes and fields to pyvista, VTU for ParaView, offscreen PNG.

pyvista is imported here only, on first use.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from . import vtu
from .sampling import evaluate_mapped, subdivided_tets, subdivided_triangles
from .stages import POTENTIALS
from .vtu import SampledGrid

__all__ = ["render_shell", "sample_fields", "to_pyvista", "result_fields", "result_arrays", "result_grid", "write_vtu", "render", "render_isolines", "morphogenesis_fields",
           "write_time_series", "render_state", "render_ventral", "draw_ventral", "nice_range", "arrow_glyphs"]


def _pyvista():
    # headless: render through EGL (Mesa) rather than an X server
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv
    if os.environ.get("WORKBENCH_OFFSCREEN", "1") != "0":
        pv.OFF_SCREEN = True
    return pv


def _axes(plotter) -> None:
    """Axes with ticks in µm around what is drawn (VTK's axis font has no µ: "um")."""
    plotter.show_bounds(grid=False, location="outer", xtitle="x [um]", ytitle="y [um]", ztitle="z [um]",
                        color="black", font_size=9, fmt="%.0f")


def nice_range(values: np.ndarray) -> tuple[float, float]:
    """A colour range rounded to 3 significant digits of its span, so that the bar's ticks read
    0 where they mean 0 (the raw range of V3 on [-h/2, h/2] put 2.13e-14 in the middle)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 0.0, 1.0
    low, high = float(values.min()), float(values.max())
    span = high - low
    if span <= 1e-12 * max(abs(low), abs(high), 1e-300):
        return low - 0.5 * max(abs(low), 1.0), high + 0.5 * max(abs(high), 1.0)
    step = 10.0 ** (math.floor(math.log10(span)) - 2)
    # outwards to the next step, except where the value already sits on one (7.5000001 -> 7.5)
    low_r, high_r = round(low / step) * step, round(high / step) * step
    if low_r > low + 1e-3 * step:
        low_r -= step
    if high_r < high - 1e-3 * step:
        high_r += step
    return low_r, high_r


def arrow_glyphs(surface, vectors: str, bounds, count: int):
    """About ``count`` arrows of the point field ``vectors`` on ``surface``, each 4 % of the largest
    extent of ``bounds`` long."""
    pv = _pyvista()
    step = max(1, surface.n_points // count)
    sub = pv.PolyData(np.asarray(surface.points)[::step])
    sub.point_data[vectors] = np.asarray(surface.point_data[vectors])[::step]
    size = 0.04 * max(bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4])
    return sub.glyph(orient=vectors, scale=False, factor=size)


def _bar(scalars: str, values, unit: str = "", **extra) -> dict:
    """Colour-bar arguments: round limits (a middle tick of 0 reads 0, not 2.13e-14), 3 digits."""
    title = scalars + (f" [{unit}]" if unit else "")
    return {"clim": nice_range(values),
            "scalar_bar_args": {"title": title, "color": "black", "fmt": "%.3g", "n_labels": 5, **extra}}


UNITS = {"V3": "µm", "Vz": "µm", "u": "µm", "|u|": "µm", "drift_over_h": ""}


def sample_fields(mesh, fields: dict, subdivision: int = 2) -> SampledGrid:
    """The curved mesh with each element split 2**subdivision times per edge (points per element,
    so discontinuous fields like n0 stay exact at element level) and ``fields`` (names to
    CoefficientFunctions) evaluated at its points, as arrays (nothing of VTK is imported). A key
    may be a tuple of names: its field stacks theirs, of equal size (as ``Frames.stacked``)."""
    if mesh.dim == 2:
        xyz, cells, mapped = subdivided_triangles(mesh, subdivision)
    else:
        xyz, cells, mapped = subdivided_tets(mesh, subdivision)
    data = {}
    if fields:
        from ngsolve import CF

        # all fields in one evaluation: each point's element map is computed once, not once per
        # field (0.15 s against 0.22 s for V3, n0, V1, V2 on the default mesh, measured; the same
        # values; compiling the tuple is slower)
        values = evaluate_mapped(CF(tuple(fields.values())), mapped)
        start = 0
        for key, cf in fields.items():
            names = key if isinstance(key, tuple) else (key,)
            if cf.dim % len(names):
                raise ValueError(f"field {key!r} has {cf.dim} components: not {len(names)} fields of equal size")
            width = cf.dim // len(names)
            for name in names:
                mine = values[:, start:start + width]
                start += width
                data[name] = mine[:, 0].copy() if width == 1 else np.ascontiguousarray(mine)
    return SampledGrid(points=xyz, cells=cells, point_data=data)


def to_pyvista(mesh, fields: dict, subdivision: int = 2):
    """:func:`sample_fields` as a pyvista UnstructuredGrid."""
    return sample_fields(mesh, fields, subdivision).to_pyvista()


def _potential_fields(results) -> dict:
    fields = {POTENTIALS[name].field: sol.value for name, sol in results.potentials.items()}
    if results.thickness_potential is not None:
        fields["V3"] = results.thickness_potential.gf
    return fields


def _frame_names(potentials: dict) -> tuple[str, str, str]:
    """n0 and the frame's tangents: t1, t2 where face-pair potentials V1, V2 exist, else V1, V2."""
    return ("n0", "t1", "t2") if "V1" in potentials else ("n0", "V1", "V2")


def result_fields(results) -> dict:
    """The fields of a pipeline :class:`~workbench.pipeline.Results` worth drawing: every solved
    potential (V3, Vtheta, Vz, Vphi, face-pair V1/V2), and n0, V1, V2 of the frame where computed
    (the frame's tangents are named t1, t2 when face-pair potentials V1, V2 exist)."""
    fields = _potential_fields(results)
    frame = results.frames
    if frame is not None:
        fields.update(zip(_frame_names(fields), (frame.normal, frame.tangent1, frame.tangent2)))
    return fields


def result_arrays(results) -> SampledGrid:
    """:func:`result_fields` sampled on the scene's ``viz.subdivision``, as arrays (the frame's
    three vectors through its stacked field: the same values, grad V3 evaluated once)."""
    fields = _potential_fields(results)
    if results.frames is not None:
        fields[_frame_names(fields)] = results.frames.stacked
    return sample_fields(results.mesh.mesh, fields, results.scene.viz.subdivision)


def result_grid(results):
    """:func:`result_arrays` as a pyvista UnstructuredGrid."""
    return result_arrays(results).to_pyvista()


def write_vtu(grid, path, compress: bool = False) -> Path:
    """A :class:`~workbench.vtu.SampledGrid` (raw binary, or zlib with ``compress``) or any
    pyvista dataset, to a VTU file."""
    path = Path(path)
    if isinstance(grid, SampledGrid):
        return vtu.write_vtu(path, grid.points, grid.cells, grid.point_data, compress=compress)
    path.parent.mkdir(parents=True, exist_ok=True)
    grid.save(str(path))
    return path


def render(grid, scalars: str | None = "V3", surface=None, vectors: str | None = None,
           path=None, window_size=(1200, 900), title: str | None = None, clip: bool = True,
           glyph_count: int = 300):
    """Offscreen picture. Top: the shell cut open by the plane y = 0, coloured by ``scalars``
    (the cut face shows the field through the thickness). Bottom, if ``surface`` is given: that
    surface (the middle surface) coloured by its drift / h, with arrows of ``vectors`` on it.
    Writes ``path`` (PNG) if given and returns the image as an (h, w, 3) array."""
    pv = _pyvista()
    if isinstance(grid, SampledGrid):
        grid = grid.to_pyvista()
    rows = 2 if surface is not None and surface.n_points else 1
    plotter = pv.Plotter(off_screen=True, shape=(rows, 1),
                         window_size=[window_size[0], window_size[1] * rows // 2])
    plotter.set_background("white")
    bar = {"color": "black", "vertical": True, "position_x": 0.86, "position_y": 0.2, "height": 0.6}

    def camera():
        if planar:  # 2D: from above
            plotter.view_xy()
            return
        # look at the cut face from +y and a little above, the long axis z horizontal
        plotter.view_vector((0.5, 1.0, 0.15), viewup=(1, 0, 0))
        plotter.camera.zoom(1.5)

    planar = bool(np.allclose(grid.points[:, 2], 0.0))
    if planar:
        clip = False
    # keep the half y <= 0: its cut face y = 0 shows the potential through the thickness
    shown = grid.clip(normal=(0, 1, 0), origin=(0, 0, 0), invert=True) if clip else grid
    if shown.n_points == 0:  # nothing on that side (the half ellipsoid y >= 0): draw it whole
        shown = grid
    shown = shown.extract_surface(algorithm="dataset_surface")
    if scalars is not None and scalars in grid.point_data:
        plotter.add_mesh(shown, scalars=scalars, cmap="coolwarm",
                         **_bar(scalars, shown.point_data[scalars], UNITS.get(scalars, ""), **bar))
    else:
        plotter.add_mesh(shown, color="lightgrey")
    if title:
        plotter.add_text(title, font_size=10, color="black")
    _axes(plotter)
    camera()
    if rows == 2:
        plotter.subplot(1, 0)
        if "drift_over_h" in surface.point_data:
            args = _bar("drift / h", surface.point_data["drift_over_h"], **bar)
            plotter.add_mesh(surface, scalars="drift_over_h", cmap="viridis", **args)
        else:
            plotter.add_mesh(surface, color="gold")
        if vectors is not None and vectors in surface.point_data:
            plotter.add_mesh(arrow_glyphs(surface, vectors, surface.bounds, glyph_count), color="black")
        plotter.add_text(f"middle surface V3 = 0, arrows: {vectors}", font_size=10, color="black")
        _axes(plotter)
        camera()
    image = plotter.screenshot(str(path) if path is not None else None, return_img=True)
    plotter.close()
    return image


def render_isolines(grid, scalars: str, path=None, levels: int = 16, window_size=(1200, 500),
                    title: str | None = None):
    """The outer boundary of the grid coloured by ``scalars`` with ``levels`` isolines in black
    (Figs. 4, 6, 8 of the paper). Returns the image array; writes ``path`` (PNG) if given."""
    pv = _pyvista()
    surface = grid.extract_surface(algorithm="dataset_surface")
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    plotter.set_background("white")
    plotter.add_mesh(surface, scalars=scalars, cmap="viridis",
                     **_bar(scalars, surface.point_data[scalars], UNITS.get(scalars, "")))
    lines = surface.contour(isosurfaces=levels, scalars=scalars)
    if lines.n_points:
        plotter.add_mesh(lines, color="black", line_width=2)
    if title:
        plotter.add_text(title, font_size=10, color="black")
    _axes(plotter)
    plotter.view_vector((0.5, 1.0, 0.15), viewup=(1, 0, 0))
    plotter.camera.zoom(1.4)
    image = plotter.screenshot(str(path) if path is not None else None, return_img=True)
    plotter.close()
    return image


def morphogenesis_fields(result) -> dict:
    """Fields of the current state of a :class:`~workbench.morphogenesis.Morphogenesis`: u, its
    tangential part (the flow field of GBE), det F, the indicator chi."""
    from ngsolve import Det, Grad, Id, InnerProduct
    problem = result.problem
    u = problem.displacement
    fields = {"u": u, "det_F": Det(Id(3) + Grad(u)), "indicator": result.active.indicator}
    normal = problem.normal
    if normal is not None:
        fields["u_tangential"] = u - InnerProduct(u, normal) * normal
    return fields


def write_time_series(result, folder, name: str, subdivision: int = 1) -> Path:
    """One VTU per converged step (``folder/name_NNN.vtu``) and the ParaView collection
    ``folder/name.pvd`` (time = load factor). The problem is left in its last state."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    problem = result.problem
    states = result.states
    entries = []
    for k, state in enumerate(states):
        problem.restore(state)
        grid = to_pyvista(problem.mesh, morphogenesis_fields(result), subdivision)
        vtu = folder / f"{name}_{k:03d}.vtu"
        grid.save(str(vtu))
        entries.append(f'    <DataSet timestep="{state.load:.6g}" part="0" file="{vtu.name}"/>')
    pvd = folder / f"{name}.pvd"
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                   + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return pvd


# render_state's sections: the cutting plane (normal, origin; z_cut moves the transverse one), the
# field coloured, its map (a diverging one centred on 0 for a signed field), the view and its label
SECTIONS = {
    "transverse": {"normal": (0, 0, 1), "field": "|u|", "cmap": "magma", "centred": False,
                   "view": (0.35, 0.25, 1.0), "label": "cut z = {z_cut:g} µm"},
    "sagittal": {"normal": (0, 1, 0), "field": "u_z", "cmap": "coolwarm", "centred": True,
                 "view": (0.0, 1.0, 0.0), "label": "cut y = 0 µm (sagittal)"},
}
# the ventral view's outlines are lifted off the surface they lie on by this fraction of their
# distance to the AP axis (about 1 µm on the bean: invisible at the picture's scale, enough for the
# depth test not to hide them in the surface's own pixels)
OUTLINE_LIFT = 0.012


def _band_outline(surface, lift: float = OUTLINE_LIFT):
    """The edge chi = 1/2 of the active region on ``surface`` (a pyvista surface with point data
    "indicator"), moved outwards from the AP axis by ``lift`` of its radius; None where the region
    has no edge on it."""
    lines = surface.contour([0.5], scalars="indicator")
    if lines.n_points == 0:
        return None
    lines.points[:, :2] *= 1.0 + lift
    return lines


def render_state(result, path=None, z_cut: float = 0.0, subdivision: int = 1, window_size=(1000, 800),
                 title: str | None = None, scale: float = 1.0, section: str = "transverse"):
    """The deformed shell (displacement x ``scale``) cut open and seen across the cut. ``section =
    "transverse"``: by the plane z = ``z_cut``, seen along -z (the furrow's cross-section), coloured
    by |u|; ``"sagittal"``: by the plane y = 0 through the ventral and dorsal midlines, seen along
    -y with AP (z) across the picture, coloured by the AP displacement u_z (the germ band's
    extension: its anterior part moves to +z, its posterior tip to -z). The ventral side (-x) is
    up in both. ``"ventral"``: no cut, the shell seen from the ventral side with the active
    region's outline before and now (:func:`draw_ventral`). Returns the image; writes ``path`` if
    given."""
    if section == "ventral":
        return render_ventral(result, path, subdivision, window_size, title, scale)
    if section not in SECTIONS:
        raise ValueError(f"section = {section!r}: {' or '.join(repr(k) for k in (*SECTIONS, 'ventral'))}")
    spec = SECTIONS[section]
    pv = _pyvista()
    grid = to_pyvista(result.problem.mesh, {"u": result.problem.displacement}, subdivision)
    grid.point_data["|u|"] = np.linalg.norm(grid.point_data["u"], axis=1)
    grid.point_data["u_z"] = np.ascontiguousarray(grid.point_data["u"][:, 2])
    warped = grid.warp_by_vector("u", factor=scale)
    origin = (0, 0, z_cut) if section == "transverse" else (0, 0, 0)
    shown = warped.clip(normal=spec["normal"], origin=origin, invert=True)
    if shown.n_points == 0:
        shown = warped
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    plotter.set_background("white")
    surface = shown.extract_surface(algorithm="dataset_surface")
    field = spec["field"]
    values = surface.point_data[field]
    bar = _bar(field, values, "µm")
    if spec["centred"]:
        largest = float(np.abs(values).max()) or 1.0
        bar["clim"] = nice_range(np.array([-largest, largest]))
    plotter.add_mesh(surface, scalars=field, cmap=spec["cmap"], **bar)
    title = (title + ", " if title else "") + f"displacement x{scale:g}, " + spec["label"].format(z_cut=z_cut)
    plotter.add_text(title, font_size=10, color="black")
    _axes(plotter)
    plotter.view_vector(spec["view"], viewup=(-1, 0, 0))
    plotter.camera.zoom(0.85)  # the ventral side (up) clear of the title and the frame's edge
    image = plotter.screenshot(str(path) if path is not None else None, return_img=True)
    plotter.close()
    return image


def render_ventral(result, path=None, subdivision: int = 1, window_size=(1000, 800), title: str | None = None,
                   scale: float = 1.0):
    """The state of a :class:`~workbench.morphogenesis.Morphogenesis` seen from the ventral side:
    :func:`draw_ventral` of its displacement and active-region indicator."""
    problem = result.problem
    grid = to_pyvista(problem.mesh, {"u": problem.displacement, "indicator": result.active.indicator}, subdivision)
    return draw_ventral(grid, path, window_size, title, scale)


def draw_ventral(grid, path=None, window_size=(1000, 800), title: str | None = None, scale: float = 1.0):
    """The deformed shell (``grid``: point data "u" and "indicator", as in the load path's VTU
    files; displacement x ``scale``) seen from the ventral side (along +x), anterior (+z) to the
    left, coloured by the active region's indicator chi, which the tissue carries with it: the
    band (or the furrow's region) where it is now. The black line is the region's edge chi = 1/2
    in the reference configuration, where it started; the white one, its edge now. A germ band
    that extends along AP and narrows across is seen longer and thinner than its black outline.
    Returns the image; writes ``path`` if given."""
    pv = _pyvista()
    missing = [name for name in ("u", "indicator") if name not in grid.point_data]
    if missing:
        raise ValueError(f"the grid has no point data {missing}: it has {sorted(grid.point_data)}")
    reference = grid.extract_surface(algorithm="dataset_surface")
    surface = grid.warp_by_vector("u", factor=scale).extract_surface(algorithm="dataset_surface")
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    plotter.set_background("white")
    plotter.add_mesh(surface, scalars="indicator", cmap="YlGn", clim=(0.0, 1.0),
                     scalar_bar_args={"title": "chi (active region)", "color": "black", "fmt": "%.1f"})
    for outline, colour in ((_band_outline(reference), "black"), (_band_outline(surface), "white")):
        if outline is not None:
            plotter.add_mesh(outline, color=colour, line_width=4, render_lines_as_tubes=True)
    label = (f"displacement x{scale:g}, ventral view (anterior left); "
             "black: the region's edge at the start, white: now")
    plotter.add_text((title + "\n" if title else "") + label, font_size=10, color="black")
    _axes(plotter)
    # from -x (the ventral side), y down so that +z (anterior) is on the left
    plotter.view_vector((-1.0, 0.0, 0.0), viewup=(0.0, -1.0, 0.0))
    plotter.camera.zoom(1.15)  # the egg across the picture, its axes inside it
    image = plotter.screenshot(str(path) if path is not None else None, return_img=True)
    plotter.close()
    return image


def nice_scale(target: float) -> float:
    """The 1-2-5 number nearest below ``target`` (a displacement magnification)."""
    if not (target > 0 and math.isfinite(target)):
        return 1.0
    decade = 10.0 ** math.floor(math.log10(target))
    return max(m for m in (1.0, 2.0, 5.0, 10.0) if m * decade <= target * (1 + 1e-12)) * decade


def render_shell(points, triangles, displacement, up, path=None, title: str = "", window_size=(1000, 800)):
    """The shell's middle surface deformed (magnified so the largest displacement is a tenth of
    the surface's extent, a 1-2-5 factor), coloured by |u0|, over the undeformed surface in grey,
    seen obliquely from above (``up``: against the load) and from the side of its shorter extent.
    Returns the image; writes ``path`` (PNG) if given."""
    pv = _pyvista()
    faces = np.column_stack([np.full(len(triangles), 3), triangles]).ravel()
    undeformed = pv.PolyData(np.asarray(points, dtype=float), faces)
    size = np.ptp(np.asarray(points), axis=0).max()
    largest = float(np.linalg.norm(displacement, axis=1).max())
    scale = nice_scale(0.1 * size / largest) if largest > 0 else 1.0
    deformed = pv.PolyData(np.asarray(points) + scale * np.asarray(displacement), faces)
    deformed.point_data["|u0|"] = np.linalg.norm(displacement, axis=1)
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    plotter.set_background("white")
    plotter.add_mesh(undeformed, color="lightgrey", opacity=0.35, show_edges=False)
    plotter.add_mesh(deformed, scalars="|u0|", cmap="viridis", **_bar("|u0|", deformed.point_data["|u0|"], "µm"))
    plotter.add_text((title + ", " if title else "") + f"middle surface, displacement x{scale:g} (grey: undeformed)",
                     font_size=10, color="black")
    _axes(plotter)
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    across = np.asarray(points) - np.mean(points, axis=0)
    across -= np.outer(across @ up, up)
    # the horizontal directions of the largest and smallest extent (principal axes)
    _, _, axes = np.linalg.svd(across, full_matrices=False)
    plotter.view_vector(tuple(0.7 * up + 1.0 * axes[1] + 0.6 * axes[0]), viewup=tuple(up))
    image = plotter.screenshot(str(path) if path is not None else None, return_img=True)
    plotter.close()
    return image
