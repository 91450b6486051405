"""The problems: built for all pieces at once as for each alone, their rows against toppra's
own torque constraint and against each other (compiled, pinocchio)."""

from __future__ import annotations

import numpy as np
import pytest
import toppra.constraint as tcon

from planner.retime import RetimeSettings, build_problem, plan_pieces
from planner.retime.problem import point_data
from planner.types import JointPlan
from robot.dynamics import rnea
from robot.model import RobotModel


@pytest.mark.parametrize("compiled", [False, True])
def test_a_piece_gets_the_problem_it_gets_alone(
    wave: tuple[JointPlan, RobotModel], compiled: bool
) -> None:
    # Caps, zone ends and first grids of all pieces at once, against each piece built alone.
    plan, robot = wave
    settings = RetimeSettings()
    pieces = plan_pieces(plan, robot, settings)
    whole = build_problem(pieces, plan, robot, settings, compiled)
    assert len(whole) == len(pieces) - len(whole.static) and len(whole) > 2
    for p, k in enumerate(whole.index.tolist()):
        alone = build_problem([pieces[k]], plan, robot, settings, compiled)
        np.testing.assert_array_equal(
            alone.grid, whole.grid[whole.grid_off[p] : whole.grid_off[p + 1]]
        )
        np.testing.assert_array_equal(alone.owners(0), whole.owners(p))
        np.testing.assert_array_equal(alone.press[0], whole.press[p])


def test_torque_rows_equal_toppras_torque_constraint(wave: tuple[JointPlan, RobotModel]) -> None:
    # Independent check: toppra's JointTorqueConstraint (RNEA by robot.dynamics) on the
    # same path and grid, interpolation discretisation, against our rows made the same way.
    plan, robot = wave
    settings = RetimeSettings()
    problem = build_problem(plan_pieces(plan, robot, settings), plan, robot, settings, False)
    _, _, tau = settings.limits(robot)
    reference = tcon.JointTorqueConstraint(
        lambda q, qd, qdd: rnea(robot, q, qd, qdd), np.column_stack([-tau, tau]), np.zeros(6),
        tcon.DiscretizationType.Interpolation,
    )  # fmt: skip
    grid = problem.grid[problem.grid_off[0] : problem.grid_off[1]]
    r = point_data(problem, np.zeros(len(grid), dtype=np.int64), grid)
    F = np.vstack([np.eye(6), -np.eye(6)])
    ours = tcon.canlinear_colloc_to_interpolate(
        r.ta, r.tb, r.tc, F, np.concatenate((tau, tau)), None, None, grid, identical=True
    )
    theirs = reference.compute_constraint_params(problem.paths[0], grid)
    for x, y in zip(ours, theirs, strict=True):
        if x is None:
            assert y is None
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)


def test_compiled_rows_equal_pinocchios(wave: tuple[JointPlan, RobotModel]) -> None:
    # The same rows to round-off (the chain's RNEA and Horner's rule against pinocchio and
    # scipy), the same flags exactly.
    plan, robot = wave
    settings = RetimeSettings()
    pieces = plan_pieces(plan, robot, settings)
    a, b = (build_problem(pieces, plan, robot, settings, c) for c in (False, True))
    pid = np.repeat(np.arange(len(a)), np.diff(a.grid_off))
    ra, rb = point_data(a, pid, a.grid), point_data(b, pid, a.grid)
    for name in ("qs", "qss", "ta", "tb", "tc", "tcp_ps", "tcp_pss"):
        x, y = getattr(ra, name), getattr(rb, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * max(np.abs(x).max(), 1.0))
    np.testing.assert_allclose(ra.x_tcp, rb.x_tcp, rtol=1e-9)
    np.testing.assert_array_equal(ra.paint, rb.paint)
    assert ra.paint.any() and not ra.paint.all()
