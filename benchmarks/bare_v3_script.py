"""The yardstick of benchmarks/run_vs_script.py: what a user would write by hand with NGSolve to get
V3 and the capacitance of the Table 1 ellipsoid (a = 250, b = c = 75, h = 15 µm) to 1e-6: Netgen
CSG, quartic curved elements on the default scene's mesh (curvature safety 1.5), CG + BDDC on the
condensed system. Prints the capacitance and its error against the reference of
benchmarks/results/thickness.json. Nothing of the workbench is imported. Netgen's own three
mesh-optimization passes, or ``--optimize-steps N`` (the default scene takes 1: the same mesh as
the workbench's, to compare the work around it).

    python benchmarks/bare_v3_script.py [--optimize-steps N]
"""
import sys

from netgen.csg import CSGeometry, Ellipsoid, Pnt, Vec
from ngsolve import (BilinearForm, GridFunction, H1, Integrate, LinearForm, Mesh, Preconditioner, TaskManager,
                     dx, grad)
from ngsolve.solvers import BVP

A, B, C, H, ORDER = 250.0, 75.0, 75.0, 15.0, 4
C_REF = 13531.137789158873  # thickness.json: quintic, refined cs = 2 mesh, 1.6e6 dofs
STEPS = int(sys.argv[sys.argv.index("--optimize-steps") + 1]) if "--optimize-steps" in sys.argv else 3


def semi_axes(offset):
    return Vec(0, 0, A + offset), Vec(B + offset, 0, 0), Vec(0, C + offset, 0)


geo = CSGeometry()
outer = Ellipsoid(Pnt(0, 0, 0), *semi_axes(H / 2)).bc("outer")
inner = Ellipsoid(Pnt(0, 0, 0), *semi_axes(-H / 2)).bc("inner")
geo.Add(outer - inner)
with TaskManager():
    mesh = Mesh(geo.GenerateMesh(maxh=1e10, curvaturesafety=1.5, optsteps2d=STEPS, optsteps3d=STEPS))
    mesh.Curve(ORDER)
    fes = H1(mesh, order=ORDER, dirichlet="outer|inner")
    u, v = fes.TnT()
    a = BilinearForm(grad(u) * grad(v) * dx, condense=True)
    pre = Preconditioner(a, "bddc")
    a.Assemble()
    gf = GridFunction(fes)
    gf.Set(mesh.BoundaryCF({"outer": H / 2, "inner": -H / 2}), definedon=mesh.Boundaries("outer|inner"))
    f = LinearForm(fes).Assemble()
    BVP(bf=a, lf=f, gf=gf, pre=pre, tol=1e-12, maxsteps=2000, print=False)
    capacitance = Integrate(grad(gf) * grad(gf), mesh, order=2 * ORDER) / H ** 2
print(f"ndof {fes.ndof}  capacitance {capacitance:.10g}  rel. error {abs(capacitance / C_REF - 1):.2e}")
