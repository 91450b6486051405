"""The independent validator: a planned trajectory checked at the controller period.

The last gate before export, and ``paintplan check``'s whole job. It shares no code path
with the planner (:mod:`planner.ik`, :mod:`planner.path`, :mod:`planner.retime`,
:mod:`planner.io`): it has its own forward kinematics from the DH table (:mod:`.fk`, not
pinocchio), its own distance geometry (:mod:`.geometry`, not fcl), its own dynamics
(:mod:`.dynamics`, the thesis' Lagrangian, not the RNEA the retimer uses) and its own reader
of the plan folder (:mod:`.reader`). What it shares is the robot's *data*: the DH table,
the limits (:mod:`.limits`) and the collision capsules of :mod:`robot.irb120`.

Modules:

* :mod:`.report`: :class:`ValidationSettings` (the tolerances), :class:`Violation`,
  :class:`ValidationReport`;
* :mod:`.limits`, :mod:`.scene`: what a trajectory is checked against;
* :mod:`.checks`: one function a check (position, velocity, acceleration, torque, torque
  model, continuity, period, stroke index, contact, lift, tilt, tracking, coverage,
  clearance), each adding its failures to the report;
* :mod:`.audit`: plan.json's copies of the limits, tool, scene and tolerances against the
  sources the checker trusts (the named robot model and cell preset);
* :mod:`.rapid`, :mod:`.program`: the exported RAPID program read back from its files and
  checked against the samples (targets through FK onto the strokes, confdata, sizes);
* :mod:`.shipped`: ``trajectory.npz``, ``egm.mod`` and ``replay.html`` against the samples;
* :mod:`.validate`: :func:`validate` runs them all; :func:`validate_plan` for a
  :class:`~planner.types.JointPlan`, :func:`check_folder` (and its report,
  :func:`validate_files`) for a written plan folder.

To add a check: write one function in :mod:`.checks` (its docstring states the inequality
and the violation kind it reports), call it from :func:`validate`, and add a planted-fault
test in ``tests/planner/check``.
"""

from planner.check.limits import JointLimits
from planner.check.report import ValidationReport, ValidationSettings, Violation
from planner.check.scene import Shape, ValidationScene
from planner.check.validate import (
    CheckedFolder,
    check_folder,
    validate,
    validate_files,
    validate_plan,
)

__all__ = [
    "JointLimits",
    "Shape",
    "ValidationScene",
    "ValidationSettings",
    "Violation",
    "ValidationReport",
    "CheckedFolder",
    "check_folder",
    "validate",
    "validate_plan",
    "validate_files",
]
