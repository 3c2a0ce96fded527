"""Errors against closed forms (docs/theory.md §8). The closed forms themselves belong to the shells
(``shell.exact_thickness_potential()``, ``exact_angular_potential()``, ``exact_capacitance()``,
``middle_surface()``); this module measures a computed potential against them, in one place.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from ngsolve import Mesh

    from .shells import Shell
    from .shells.base import ExactPotential

__all__ = ["exact_potential", "potential_errors"]


def exact_potential(potential: str, shell: "Shell") -> "ExactPotential | None":
    """(value, gradient) of the named potential (``thickness`` or ``theta``) where the shell knows it."""
    if potential == "thickness":
        return shell.exact_thickness_potential()
    if potential == "theta":
        return shell.exact_angular_potential()
    return None


def potential_errors(solution, exact: "ExactPotential", mesh: "Mesh", order: int, norms: bool = False) -> dict:
    """L2 and H1-seminorm errors of ``solution`` (a solved potential with ``value`` and ``gradient``,
    or a GridFunction) against ``exact = (value, gradient)``, by a quadrature of order 2 order + 4
    (the exact solutions are not polynomials). With ``norms``, the exact solution's own L2 and
    H1-seminorm norms too (``l2_exact``, ``h1_exact``), by the same rule.

    All of them in one integration of one compiled vector field: the element maps and the closed
    form are evaluated once per point, not once per integral (the prolate shell at p = 4: 1.4 s
    against 3.4-3.7 s for the four integrals one by one, measured on one thread; the same values)."""
    from ngsolve import CF, Integrate, InnerProduct, TaskManager, grad

    value, gradient = (solution.value, solution.gradient) if hasattr(solution, "gradient") else (solution, grad(solution))
    e_value, e_grad = value - exact[0], gradient - exact[1]
    parts = [e_value * e_value, InnerProduct(e_grad, e_grad)]
    if norms:
        parts += [exact[0] * exact[0], InnerProduct(exact[1], exact[1])]
    with TaskManager():  # (summed over the ranks of a distributed mesh)
        sums = Integrate(CF(tuple(parts)).Compile(), mesh, order=2 * order + 4)
    out = {"l2": math.sqrt(max(sums[0], 0.0)), "h1": math.sqrt(max(sums[1], 0.0))}
    if norms:
        out.update(l2_exact=math.sqrt(max(sums[2], 0.0)), h1_exact=math.sqrt(max(sums[3], 0.0)))
    return out
