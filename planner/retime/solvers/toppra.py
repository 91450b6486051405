"""The toppra solver: toppra's ``TOPPRA`` (Pham & Pham 2018) on each problem, over the same
constraint rows as every solver (:class:`~planner.retime.problem.Rows`).

toppra reads its joint velocity and acceleration constraints (its own
``JointVelocityConstraint``, ``JointAccelerationConstraint``, interpolation discretisation)
from a path stand-in that answers ``q'`` and ``q''`` at the gridpoints from the rows, and
the torque and TCP constraints as canonical linear rows built from them; the solver
wrapper is constructed directly (:class:`_Toppra`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import toppra.algorithm as talgo
import toppra.constraint as tcon
from toppra.algorithm.algorithm import ParameterizationAlgorithm
from toppra.constraint import canlinear_colloc_to_interpolate
from toppra.exceptions import ToppraError

from planner.retime.problem import Problem, Rows
from planner.retime.refine import Solve

__all__ = ["solver"]


class _Precomputed(tcon.LinearConstraint):
    """A canonical linear constraint with its coefficients computed already (for the
    problem's grid)."""

    def __init__(self, params: tuple[Any, ...], interp: bool, identical: bool, label: str) -> None:
        super().__init__()
        self.params = params
        self.identical = identical
        self.dof = 6
        if interp:
            self.discretization_type = tcon.DiscretizationType.Interpolation
        self._format_string = f"    {label}\n"

    def compute_constraint_params(
        self, path: object, gridpoints: np.ndarray, *a: object, **k: object
    ) -> tuple[Any, ...]:
        return self.params


class _KnownPath:
    """What toppra reads of a path: its interval, and ``q'``, ``q''`` at the grid (from the
    rows: toppra only ever asks at the gridpoints it was given)."""

    dof = 6

    def __init__(self, grid: np.ndarray, qs: np.ndarray, qss: np.ndarray) -> None:
        self.path_interval = np.array([grid[0], grid[-1]])
        self._derivatives = {1: qs, 2: qss}

    def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        return self._derivatives[order]


class _Toppra(talgo.TOPPRA):
    """toppra's ``TOPPRA`` with the solver wrapper given rather than looked up: toppra asks
    importlib which wrappers are installed for every problem it sets up, as long as
    solving a short path takes."""

    def __init__(
        self, constraints: list[Any], path: Any, grid: np.ndarray, wrapper: Callable[..., Any]
    ) -> None:
        ParameterizationAlgorithm.__init__(self, constraints, path, gridpoints=grid)
        self.solver_wrapper = wrapper(self.constraints, self.path, self.gridpoints)


def _wrapper(name: str) -> Callable[..., Any]:
    """toppra's solver wrapper class called ``name`` (as ``TOPPRA(solver_wrapper=name)``)."""
    if name == "seidel":
        from toppra.solverwrapper.cy_seidel_solverwrapper import seidelWrapper

        return functools.partial(seidelWrapper, solve_lp1d=True)
    if name == "hotqpoases":
        from toppra.solverwrapper.hot_qpoases_solverwrapper import hotqpOASESSolverWrapper

        return hotqpOASESSolverWrapper
    if name == "qpoases":
        from toppra.solverwrapper.qpoases_solverwrapper import qpOASESSolverWrapper

        return qpOASESSolverWrapper
    if name == "ecos":
        from toppra.solverwrapper.ecos_solverwrapper import ecosWrapper

        return ecosWrapper
    if name == "cvxpy":
        from toppra.solverwrapper.cvxpy_solverwrapper import cvxpyWrapper

        return cvxpyWrapper
    raise ValueError(f"toppra has no solver wrapper {name!r}")


def _rows(grid: np.ndarray, r: Rows, tau_lim: np.ndarray, a_tcp: float) -> list[Any]:
    """The torque and TCP constraints of one problem over its ``grid``: torque
    ``|a u + b x + c| <= tau_max`` and, with a painted gridpoint, TCP acceleration
    ``|p' u + p'' x| <= a_tcp`` per axis (interpolation discretisation); TCP speed
    ``x <= x_tcp``."""
    F = np.vstack([np.eye(6), -np.eye(6)])
    g = np.concatenate((tau_lim, tau_lim))
    torque = canlinear_colloc_to_interpolate(
        r.ta, r.tb, r.tc, F, g, None, None, grid, identical=True
    )
    xbound = np.column_stack([np.zeros(len(grid)), r.x_tcp])
    out: list[Any] = [
        _Precomputed(torque, True, True, "torque limit"),
        _Precomputed((None, None, None, None, None, None, xbound), False, False, "TCP speed"),
    ]
    if r.paint.any():
        F = np.vstack([np.eye(3), -np.eye(3)])
        params = canlinear_colloc_to_interpolate(
            r.tcp_ps, r.tcp_pss, np.zeros_like(r.tcp_ps), F, np.full(6, a_tcp), None, None,
            grid, identical=True,
        )  # fmt: skip
        out.append(_Precomputed(params, True, True, "TCP acceleration"))
    return out


def solver(name: str = "seidel") -> Solve:
    """The toppra solver with toppra's solver wrapper ``name``."""
    wrapper = _wrapper(name)

    def solve(
        problem: Problem, active: np.ndarray, s: np.ndarray, off: np.ndarray, rows: Rows
    ) -> tuple[np.ndarray, np.ndarray, list[tuple[int, str]]]:
        """TOPP-RA of problems ``active`` one after the other: ``(x, sd, failures)``, at
        the first failure (the others unsolved)."""
        settings = problem.settings
        v_lim, a_lim, tau_lim = settings.limits(problem.robot)
        interp = tcon.DiscretizationType.Interpolation  # collocation misses violations (#198)
        joint = [
            tcon.JointVelocityConstraint(np.column_stack([-v_lim, v_lim])),
            tcon.JointAccelerationConstraint(np.column_stack([-a_lim, a_lim]), interp),
        ]
        sd_all = np.zeros(len(s))
        for j in range(len(off) - 1):
            a, b = int(off[j]), int(off[j + 1])
            grid, r = s[a:b], Rows(*(x[a:b] for x in rows))
            path = _KnownPath(grid, r.qs, r.qss)
            constraints = joint + _rows(grid, r, tau_lim, settings.tcp_acceleration)
            try:
                algo = _Toppra(constraints, path, grid, wrapper)
                sdd, sd, _ = algo.compute_parameterization(0.0, 0.0)
            except (ToppraError, ValueError) as exc:  # bad input to toppra
                return sd_all**2, sd_all, [(j, str(exc))]
            if sd is None or np.isnan(sd).any() or np.isnan(sdd).any():
                length = problem.paths[int(active[j])].knots[-1]
                reason = (
                    f"TOPP-RA found no feasible parametrisation ({algo.problem_data.return_code}) "
                    f"over {len(grid)} gridpoints, path length {length:.4g} rad"
                )
                return sd_all**2, sd_all, [(j, reason)]
            sd_all[a:b] = sd
            sd_all[a] = sd_all[b - 1] = 0.0
        return sd_all**2, sd_all, []

    return solve
