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


def potential_errors(solution, exact: "ExactPotential", mesh: "Mesh", order: int) -> dict:
    """L2 and H1-seminorm errors of ``solution`` (a solved potential with ``value`` and ``gradient``,
    or a GridFunction) against ``exact = (value, gradient)``, by a quadrature of order 2 order + 4
    (the exact solutions are not polynomials)."""
    from ngsolve import Integrate, InnerProduct, TaskManager, grad

    value, gradient = (solution.value, solution.gradient) if hasattr(solution, "gradient") else (solution, grad(solution))
    e_value, e_grad = value - exact[0], gradient - exact[1]
    with TaskManager():  # (summed over the ranks of a distributed mesh)
        l2 = Integrate(e_value * e_value, mesh, order=2 * order + 4)
        h1 = Integrate(InnerProduct(e_grad, e_grad), mesh, order=2 * order + 4)
    return {"l2": math.sqrt(max(l2, 0.0)), "h1": math.sqrt(max(h1, 0.0))}
