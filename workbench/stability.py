"""The stability of a converged morphogenesis state (docs/theory.md §7.4): the eigenvalues of the
tangent stiffness restricted to the constraints.

At a state u of the Lagrangian L(u, lambda) the constrained tangent is the Hessian K = d2L/du2 (the
multipliers' curvature terms lambda V''(u) included) on the subspace {v : B^T v = 0} of the
linearized constraints (yolk volume, rigid modes; a compressible yolk adds its stiffness
(K_yolk/V0) b b^T instead), with the pressure of the mixed form eliminated. Its eigenvalues mu,
K v = mu M v with M the L2 mass of the displacement (so mu is in Pa/µm^2, reported as mu h^2/E),
are computed by shift-invert Lanczos about 0 (scipy's ARPACK): each application of the inverse is
one solve of the saddle point [[K, B], [B^T, D]] (the Newton solve of :mod:`workbench.mechanics`),
so the constraints are kept exactly. The state is stable while the lowest mu is > 0; at a limit point or a
bifurcation of the load path it passes through 0.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .mechanics import Problem

__all__ = ["constrained_eigenvalues"]


def _mass_matrix(problem):
    """The L2 mass of the displacement component, on the whole compound space (scipy CSR)."""
    import scipy.sparse as sp
    from ngsolve import BilinearForm, InnerProduct, dx
    trial, test = problem.fes.TnT()
    if len(problem.components):
        trial, test = trial[0], test[0]
    mass = BilinearForm(problem.fes, symmetric=True)
    mass += InnerProduct(trial, test) * dx
    mass.Assemble()
    # CSR() views NGSolve's arrays, which die with the form: copy
    return sp.csr_matrix(mass.mat.CSR()).copy()


def constrained_eigenvalues(problem: "Problem", count: int = 3) -> dict:
    """The ``count`` eigenvalues nearest 0 of the constrained tangent at the problem's current state
    (module docstring), ascending, in Pa/µm^2 and as mu h^2/E; ``lowest`` is the first.
    The matrix is the Newton matrix at the state (assembled here)."""
    import scipy.sparse.linalg as sla
    from ngsolve import TaskManager

    from .mechanics import SaddleSolver, _multiplier_dofs

    w = problem.w
    with TaskManager():
        solver = SaddleSolver(problem.linearize(), problem.fes.FreeDofs(), _multiplier_dofs(problem))
    free = np.array(problem.fes.FreeDofs(), dtype=bool)
    u_range = problem.fes.Range(0) if len(problem.components) else range(problem.fes.ndof)
    u_dofs = u_range.start + np.flatnonzero(free[u_range.start:u_range.stop])
    M = _mass_matrix(problem)[u_dofs][:, u_dofs]
    rhs, out = w.vec.CreateVector(), w.vec.CreateVector()
    rhs_np, out_np = rhs.FV().NumPy(), out.FV().NumPy()

    def inverse(v):
        # (K - 0 M)^-1 applied on the displacement dofs: the multiplier and pressure entries of the
        # right-hand side are zero (the constraints hold), those of the solution are dropped
        rhs_np[:] = 0.0
        rhs_np[u_dofs] = np.ravel(v)
        with TaskManager():
            solver.solve(rhs, out)
        return out_np[u_dofs].copy()

    n = len(u_dofs)
    op_inv = sla.LinearOperator((n, n), matvec=inverse, dtype=float)
    # A is not applied in shift-invert mode (ARPACK's mode 3 uses OPinv and M only)
    A = sla.LinearOperator((n, n), matvec=lambda v: np.zeros_like(v), dtype=float)
    values = sla.eigsh(A, k=count, M=M, sigma=0.0, which="LM", OPinv=op_inv, return_eigenvectors=False,
                       tol=1e-8, v0=np.ones(n))
    values = np.sort(values)
    scale = problem.geometry.h ** 2 / problem.spec.E
    return {"eigenvalues": values.tolist(), "lowest": float(values[0]),
            "lowest_h2_over_E": float(values[0] * scale)}
