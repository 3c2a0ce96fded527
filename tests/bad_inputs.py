"""The catalogue of bad and extreme inputs (docs/bad_input.md is made from it by
``python docs/make_bad_input_table.py``; tests/test_bad_inputs.py holds the workbench to it).

Each entry: (command arguments after ``workbench``, expected exit status, text the message must
contain). ``{tmp}`` stands for a fresh temporary folder, ``{file}`` for an existing plain file in it,
``{bad_toml}`` for a scene file that is not TOML, ``{dup_toml}`` for one with a key given twice,
``{bad_sweep}`` for a sweep file that is not TOML, ``{state}`` for a saved load-path state at
load 0.5 and ``{done_state}`` for one at load 1 (:func:`materialize` writes them). Every case must
exit before any meshing.
"""
import json
from pathlib import Path

G = "geometries/"


def materialize(args, tmp) -> list:
    """The arguments of a case with its placeholders filled by files written into ``tmp``."""
    import numpy as np

    tmp = Path(tmp)
    (tmp / "plain.txt").write_text("not a folder")
    (tmp / "bad.toml").write_text("kind = \n")
    (tmp / "dup.toml").write_text('kind = "sphere"\n[geometry]\nR = 10.0\nR = 20.0\n')
    (tmp / "bad_sweep.toml").write_text("base = [unclosed\n")
    for name, load in (("state.npz", 0.5), ("done_state.npz", 1.0)):  # (as mechanics.State.save writes them)
        np.savez(tmp / name, vector=np.zeros(3), load=load, amplitudes=json.dumps({"alpha_ac": -0.04 * load}))
    files = {"tmp": str(tmp), "file": str(tmp / "plain.txt"), "bad_toml": str(tmp / "bad.toml"),
             "dup_toml": str(tmp / "dup.toml"), "bad_sweep": str(tmp / "bad_sweep.toml"),
             "state": str(tmp / "state.npz"), "done_state": str(tmp / "done_state.npz")}
    return [a.format(**files) for a in args]


def run(scene, *sets, out="{tmp}/out"):
    args = ["run", G + scene, "--out", out, "--no-files"]
    for s in sets:
        args += ["--set", s]
    return args


def study(scene, *sets):
    args = ["study", G + scene, "--out", "{tmp}/study"]
    for s in sets:
        args += ["--set", s]
    return args


CASES = [
    # ---- geometry values
    (run("ellipsoid.toml", "geometry.h=-2"), 2, "geometry.h = -2.0"),
    (run("ellipsoid.toml", "geometry.h=0"), 2, "geometry.h = 0.0"),
    (run("ellipsoid.toml", "geometry.h=nan"), 2, "geometry.h = nan"),
    (run("ellipsoid.toml", "geometry.h=inf"), 2, "geometry.h = inf"),
    (run("ellipsoid.toml", "geometry.h=150"), 2, "h must be < 2*min(a, b, c) = 150.0"),
    (run("ellipsoid.toml", "geometry.a=-250"), 2, "geometry.a = -250.0"),
    (run("ellipsoid.toml", "geometry.b=1e300"), 2, "geometry.b = 1e+300"),
    (run("ellipsoid.toml", "geometry.c='wide'"), 2, "geometry.c = 'wide': must be a number"),
    (run("ellipsoid.toml", "geometry.slit=true"), 2, "slit = true with closed poles"),
    (run("ellipsoid.toml", "geometry.slit=true", "geometry.pole_cut=0.99"), 2, "pole_cut < (semi-axis - h/2) / semi-axis"),
    (run("ellipsoid.toml", "geometry.pole_cut=0.3"), 2, "geometry.pole_cut = 0.3"),
    (run("ellipsoid.toml", "geometry.half=true", "geometry.slit=true", "geometry.pole_cut=0.9"), 2, "half = true with geometry.slit"),
    (run("ellipsoid.toml", "geometry.q=1"), 2, "unknown key 'q'"),
    (run("sphere.toml", "geometry.R=10", "geometry.h=20"), 2, "h must be < 2*R = 20.0"),
    (run("sphere.toml", "geometry.R=inf"), 2, "geometry.R = inf"),
    (run("sphere.toml", "geometry.R=1e300"), 2, "geometry.R = 1e+300"),
    (run("sphere.toml", "geometry.R=-1"), 2, "geometry.R = -1.0"),
    (run("torus.toml", "geometry.r=10", "geometry.h=30"), 2, "2*r = 20.0"),
    (run("torus.toml", "geometry.R=50", "geometry.r=45"), 2, "self-intersects"),
    (run("torus.toml", "geometry.R=nan"), 2, "geometry.R = nan"),
    (run("prolate.toml", "geometry.a=50"), 2, "a prolate shell needs a > b"),
    (run("prolate.toml", "geometry.b=5"), 2, "2*b = 10.0"),
    (run("slab.toml", "geometry.Lx=-3"), 2, "geometry.Lx = -3.0"),
    (run("slab.toml", "geometry.Lx=inf"), 2, "geometry.Lx = inf"),
    (run("slab.toml", "geometry.Ly=0"), 2, "geometry.Ly = 0.0"),
    (run("cylinder.toml", "geometry.L=0"), 2, "geometry.L = 0.0"),
    (run("cylinder.toml", "geometry.h=100"), 2, "h must be < 2*R"),
    (run("bean.toml", "geometry.ventral=-1"), 2, "geometry.ventral = -1.0"),
    (run("bean.toml", "geometry.h=200"), 2, "the smallest semi-axis"),
    (run("patch.toml", "geometry.theta_min=40"), 2, "theta_min, theta_max = 40.0"),
    (run("patch.toml", "geometry.z_max=300"), 2, "z_min, z_max"),
    (run("annulus_appendix.toml", "geometry.re=0.5"), 2, "geometry.re = 0.5: must exceed ri"),
    # ---- runaway meshes inside the validated ranges
    (run("ellipsoid.toml", "order=2", "geometry.h=149"), 2, "mesh.max_elements"),
    (run("torus.toml", "order=2", "geometry.h=99"), 2, "mesh.max_elements"),
    (run("sphere.toml", "geometry.R=1e5"), 2, "mesh.max_elements"),
    (run("ellipsoid.toml", "mesh.maxh=0.5"), 2, "mesh.max_elements"),
    (run("ellipsoid.toml", "mesh.refinements=6"), 2, "mesh.max_elements"),
    # ---- scene structure
    (["run", G + "nothing.toml", "--out", "{tmp}/out"], 2, "does not exist"),
    (["run", "{bad_toml}", "--out", "{tmp}/out"], 2, "is not valid TOML"),
    (["run", "{dup_toml}", "--out", "{tmp}/out"], 2, "the key 'R' is given twice"),
    (run("ellipsoid.toml", "order"), 2, "expected KEY=VALUE"),
    (run("ellipsoid.toml", "order=0"), 2, "order = 0"),
    (run("ellipsoid.toml", "order=9"), 2, "order = 9"),
    (run("ellipsoid.toml", "order=2.5"), 2, "order = 2.5"),
    (run("ellipsoid.toml", "kind=cube"), 2, "kind = 'cube'"),
    (run("ellipsoid.toml", "colour=red"), 2, "unknown top-level key 'colour'"),
    (run("ellipsoid.toml", "needs=['stress']"), 2, "unknown stage 'stress'"),
    (run("ellipsoid.toml", "needs=frames"), 2, "must be a list"),
    (run("ellipsoid.toml", "needs=['angular_potential']"), 2, "requires a slit"),
    (run("ellipsoid.toml", "needs=['axial_potential']"), 2, "requires polar faces"),
    (run("sphere.toml", "needs=['basis']"), 2, "requires two tangential potentials"),
    (run("sphere.toml", "needs=['face_potentials']"), 2, "requires face pairs"),
    (run("annulus_appendix.toml", "needs=['frames']"), 2, "requires a 3D geometry"),
    (run("half_ellipsoid.toml", "needs=['active_strain']"), 2, "requires an ellipsoid or bean shell"),
    (run("ellipsoid.toml", "mesh.x=1"), 2, "[mesh] unknown key 'x'"),
    (run("ellipsoid.toml", "mesh=fine"), 2, "[mesh] must be a table"),
    # ---- numerical settings
    (run("ellipsoid.toml", "mesh.min_layers=0"), 2, "mesh.min_layers = 0"),
    (run("ellipsoid.toml", "mesh.min_layers=true"), 2, "must be an integer"),
    (run("ellipsoid.toml", "mesh.maxh=-1"), 2, "mesh.maxh = -1.0"),
    (run("ellipsoid.toml", "mesh.curvature_safety=0"), 2, "mesh.curvature_safety = 0.0"),
    (run("ellipsoid.toml", "mesh.curvature_safety=inf"), 2, "mesh.curvature_safety = inf"),
    (run("ellipsoid.toml", "mesh.refinements=9"), 2, "mesh.refinements = 9"),
    (run("ellipsoid.toml", "mesh.curving=straight"), 2, "mesh.curving = 'straight'"),
    (run("ellipsoid.toml", "mesh.optimize_steps=-1"), 2, "mesh.optimize_steps = -1"),
    (run("ellipsoid.toml", "mesh.optimize_steps=1.5"), 2, "mesh.optimize_steps = 1.5: must be an integer"),
    (run("ellipsoid.toml", "mesh.smooth_refined=11"), 2, "mesh.smooth_refined = 11: must be between 0"),
    (run("ellipsoid.toml", "mesh.max_elements=0"), 2, "mesh.max_elements = 0"),
    (run("ellipsoid.toml", "solver.method=lu"), 2, "solver.method = 'lu'"),
    (run("ellipsoid.toml", "solver.tol=2"), 2, "solver.tol = 2.0"),
    (run("ellipsoid.toml", "solver.maxsteps=0"), 2, "solver.maxsteps = 0"),
    (run("ellipsoid.toml", "frames.kind=frenet"), 2, "frames.kind = 'frenet'"),
    (run("ellipsoid.toml", "frames.degeneracy_tol=0"), 2, "frames.degeneracy_tol = 0.0"),
    (run("ellipsoid.toml", "viz.subdivision=9"), 2, "viz.subdivision = 9"),
    (run("ellipsoid.toml", "amplitudes.alpha_el=inf"), 2, "amplitudes.alpha_el = inf"),
    # ---- studies
    (study("sphere_study.toml", "study.levels=[]"), 2, "study.levels = []"),
    (study("sphere_study.toml", "study.orders=[]"), 2, "study.orders = []"),
    (study("sphere_study.toml", "study.orders=[0]"), 2, "study.orders contains 0"),
    (study("sphere_study.toml", "study.levels=[9]"), 2, "study.levels contains 9"),
    (study("sphere_study.toml", "study.max_ndof=-5"), 2, "study.max_ndof = -5"),
    (study("sphere_study.toml", "study.max_steps=0"), 2, "study.max_steps = 0"),
    (study("sphere_study.toml", "study.time_budget=-1"), 2, "study.time_budget = -1.0"),
    (study("sphere_study.toml", "study.bulk=0"), 2, "study.bulk = 0.0"),
    (study("sphere_study.toml", "study.potential=theta"), 2, "study.potential = 'theta' requires a slit"),
    (study("sphere_study.toml", "study.potential=pressure"), 2, "study.potential = 'pressure'"),
    (study("sphere_study.toml", "study.estimator=guess"), 2, "study.estimator = 'guess'"),
    (study("sphere_study.toml", "study.quantities=['stress']"), 2, "study.quantities contains 'stress'"),
    (study("sphere_study.toml", "study.smooth_threshold=1.5"), 2, "study.smooth_threshold = 1.5"),
    (study("sphere_study.toml", "study.max_order=12"), 2, "study.max_order = 12"),
    # ---- morphogenesis
    (run("vfi_bean.toml", "amplitudes.alpha_ac=-0.2"), 2, "alpha_ac = -0.2"),
    (run("vfi_bean.toml", "amplitudes.alpha_theta=0.1"), 2, "amplitudes.alpha_theta"),
    (run("gbe_bean.toml", "amplitudes.alpha_z=-1.5"), 2, "alpha_z = -1.5"),
    (run("vfi_bean.toml", "mechanics.nu=0.5"), 2, "mechanics.nu = 0.5"),
    (run("vfi_bean.toml", "mechanics.E=-100"), 2, "mechanics.E = -100"),
    (run("vfi_bean.toml", "mechanics.E=inf"), 2, "mechanics.E = inf"),
    (run("vfi_bean.toml", "mechanics.material=rubber"), 2, "mechanics.material = 'rubber'"),
    (run("vfi_bean.toml", "mechanics.penalty=inf"), 2, "mechanics.penalty = inf"),
    (run("vfi_bean.toml", "mechanics.penalty=-1"), 2, "mechanics.penalty = -1"),
    (run("vfi_bean.toml", "mechanics.steps=0"), 2, "mechanics.steps = 0"),
    (run("vfi_bean.toml", "mechanics.yolk_bulk_modulus=-5"), 2, "mechanics.yolk_bulk_modulus = -5"),
    (run("vfi_bean.toml", "mechanics.quadrature_bonus=-1"), 2, "mechanics.quadrature_bonus = -1"),
    (run("gbe_bean.toml", "mechanics.passive_stiffness=0"), 2, "mechanics.passive_stiffness = 0"),
    (run("gbe_bean.toml", "mechanics.contact_ramp=1"), 2, "mechanics.contact_ramp = 1.0 µm: at most 0.05 h"),
    (run("vfi_bean.toml", "mechanics.contact_quadrature_bonus=-2"), 2, "mechanics.contact_quadrature_bonus = -2"),
    (run("vfi_bean.toml", "mechanics.tangent_reuse=1"), 2, "mechanics.tangent_reuse = 1"),
    (run("vfi_bean.toml", "amplitudes.alpha_ab=-1"), 2, "amplitudes.alpha_ab = -1"),
    (run("vfi_bean.toml", "mechanics.order=7"), 2, "mechanics.order = 7"),
    (run("vfi_bean.toml", "active.kind=gastrulation"), 2, "active.kind = 'gastrulation'"),
    (run("vfi_bean.toml", "active.cell_contrast=1.5"), 2, "active.cell_contrast = 1.5"),
    (run("vfi_ellipsoid.toml", "geometry.slit=false"), 2, "needs the electric coordinates"),
    # ---- your own geometry (the surfaces kind; the defects of the files themselves: tests/test_surfaces.py)
    (run("segmented_bean.toml", "geometry.scale=1000"), 2, "set geometry.scale (e.g. scale = 0.001)"),
    (run("segmented_bean.toml", "geometry.inner='data/missing.ply'"), 2, "missing.ply': no such file"),
    (run("segmented_bean.toml", "geometry.surface='data/bean_outer.ply'"), 2, "give either both surfaces"),
    (run("segmented_bean.toml", "geometry.pole_cut=0.3"), 2, "geometry.pole_cut = 0.3"),
    (run("segmented_bean.toml", "needs=['angular_potential']"), 2, "requires a slit"),
    # ---- the command line
    (run("ellipsoid.toml", out="{file}"), 2, "is an existing file"),
    (run("ellipsoid.toml", out="{file}/below"), 2, "is a file, not a folder"),
    (run("ellipsoid.toml", out="/proc/workbench-out"), 2, "is not writable"),
    (["run", G + "ellipsoid.toml", "--out", "{tmp}/out", "--time-limit", "-1"], 2, "--time-limit -1.0"),
    (["run", G + "vfi_bean.toml", "--out", "{tmp}/out", "--resume", "{tmp}/missing.npz"], 2,
     "missing.npz': no such file"),
    (["run", G + "vfi_bean.toml", "--out", "{tmp}/out", "--resume", "{file}"], 2, "plain.txt': not a saved state"),
    (["run", G + "vfi_bean.toml", "--out", "{tmp}/out", "--resume", "{done_state}"], 2,
     "its load is 1.0; a state to continue from has a load in [0, 1)"),
    (["run", G + "ellipsoid.toml", "--out", "{tmp}/out", "--resume", "{state}"], 2, "has no load path to continue"),
    (["sweep", "{bad_sweep}", "--out", "{tmp}/sweep"], 2, "is not valid TOML"),
    (["sweep", G + "nothing.toml", "--out", "{tmp}/sweep"], 2, "does not exist"),
    (["sweep", G + "sweeps/sphere_kh.toml", "--out", "{tmp}/sweep", "--workers", "4", "--threads", "4"], 2,
     "oversubscribe"),
]
