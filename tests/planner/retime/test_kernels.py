"""A small plan is timed without numba (no compile to wait for on a first run); a big one
compiles its kernels, the same values either way (the kernels' own tests compare them)."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np

from planner.retime import kernels
from planner.types import JointPlan
from robot.model import RobotModel
from tests.strokes.test_kernels import twice

_RETIME = """
import pickle, sys
from planner.retime import RetimeSettings, retime
plan, robot = pickle.load(open(sys.argv[1], "rb"))
retime(plan, robot, RetimeSettings(solver=sys.argv[2]))
print("numba" in sys.modules)
"""


_COMPILE_LOG = """
import logging, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import loopmod
from planner.retime import kernels
logging.basicConfig(level=logging.INFO, format="%(message)s")
run = kernels.compiled(loopmod.total)
print(run(np.arange(4.0)), run(np.arange(3.0)))
"""


def _loads_numba(tmp_path: Path, plan: JointPlan, robot: RobotModel, solver: str) -> bool:
    path = tmp_path / "plan.pkl"
    path.write_bytes(pickle.dumps((plan, robot)))
    out = subprocess.run([sys.executable, "-c", _RETIME, str(path), solver],
                         capture_output=True, text=True, check=True)  # fmt: skip
    return out.stdout.strip().splitlines()[-1] == "True"


def test_a_small_plan_never_loads_numba(wave: tuple[JointPlan, RobotModel], tmp_path: Path) -> None:
    plan, robot = wave
    assert not _loads_numba(tmp_path, plan, robot, "auto")
    assert _loads_numba(tmp_path, plan, robot, "compiled")  # (the probe can tell)


def test_the_builtins_keep_a_tie_as_a_compiled_loop_does() -> None:
    # max(a, b) keeps a on a tie (signed zeros), as Python and numba do; np.maximum keeps b.
    a, b = np.array([-0.0, 0.0, 1.0]), np.array([0.0, -0.0, 2.0])
    assert np.signbit(kernels.maximum(a, b)).tolist() == [True, False, False]
    assert np.signbit(kernels.minimum(a, b)).tolist() == [True, False, False]
    assert kernels.select(a > 0.5, a, b).tolist() == [0.0, -0.0, 1.0]


def test_a_retime_kernel_says_when_it_compiled(tmp_path: Path) -> None:
    first, second = twice(tmp_path, _COMPILE_LOG)
    assert first.stdout.split() == second.stdout.split() == ["6.0", "3.0"]
    assert "compiled loopmod.total with numba in" in first.stderr
    assert "compiled" not in second.stderr
