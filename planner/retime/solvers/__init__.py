"""Solvers: one formulation, two backends.

Every solver consumes the same problem (:func:`planner.retime.problem.build_problem`) and
the same constraint rows at the same gridpoints (:func:`planner.retime.problem.point_data`),
and returns the rest-to-rest path velocity of each problem (:data:`planner.retime.refine.Solve`);
the refinement (:mod:`planner.retime.refine`) is the same for both.

* :mod:`~planner.retime.solvers.compiled`: TOPP-RA (Pham & Pham 2018) compiled, the
  controllable sets of every stage found exactly, all problems of a round in one call.
* :mod:`~planner.retime.solvers.toppra`: toppra's ``TOPPRA`` with one of its solver
  wrappers ("seidel", the default's, an exact 2-D LP), one problem after the other.

The tests hold the two to each other on the same rows.
"""

from __future__ import annotations

from planner.retime.refine import Solve
from planner.retime.solvers import compiled, toppra

__all__ = ["solver"]


def solver(name: str) -> Solve:
    """The solve of ``RetimeSettings.solver`` ``name`` ("compiled" or a toppra solver
    wrapper; "auto" is resolved before: :func:`planner.retime.settings.solver_for`)."""
    return compiled.solve if name == "compiled" else toppra.solver(name)
