"""``paintplan robot``: outputs parse back and agree with the library; errors are one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from planner.cli.main import main
from robot.kinematics import fk
from robot.model import RobotModel


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_lists_limits_and_cell(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "robot", "info")
    assert code == 0
    assert "joint_6" in out and "-400 .. 400" in out and "canvas 297 x 210 mm" in out
    code, out, _ = run(capsys, "robot", "info", "--json", "--preset", "easel")
    info = json.loads(out)
    assert info["cell"]["name"] == "easel"
    assert len(info["torque_limits_Nm (estimates)"]) == 6


def test_fk_json_matches_library(capsys: pytest.CaptureFixture[str], robot: RobotModel) -> None:
    q = [10.0, 20.0, -30.0, 40.0, 50.0, 60.0]
    code, out, _ = run(capsys, "robot", "fk", *map(str, q), "--deg", "--json")
    assert code == 0
    np.testing.assert_allclose(
        json.loads(out)["matrix"], fk(robot, np.deg2rad(q), "tcp"), atol=1e-12
    )


def test_ik_json_round_trips_fk(capsys: pytest.CaptureFixture[str], robot: RobotModel) -> None:
    q = np.array([0.3, 0.4, -0.2, 0.5, 0.6, -0.4])
    T = fk(robot, q, "tcp")
    quat = pin.Quaternion(T[:3, :3])
    argv = [*map(str, T[:3, 3]), str(quat.w), str(quat.x), str(quat.y), str(quat.z)]
    code, out, _ = run(capsys, "robot", "ik", *argv, "--json")
    assert code == 0
    sols = json.loads(out)["solutions"]
    assert len(sols) >= 2
    for s in sols:
        np.testing.assert_allclose(fk(robot, np.array(s), "tcp"), T, atol=1e-6)


def test_ik_out_of_reach(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "robot", "ik", "2", "0", "0", "1", "0", "0", "0", "--json")
    assert code == 1 and json.loads(out) == {"solutions": []}


def test_urdf_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], robot: RobotModel
) -> None:
    path = tmp_path / "irb120.urdf"
    code, _, _ = run(capsys, "robot", "urdf", "-o", str(path))
    assert code == 0
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(6))
    np.testing.assert_allclose(
        data.oMf[model.getFrameId("flange")].homogeneous,
        fk(robot, np.zeros(6), "flange"),
        atol=1e-12,
    )


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["robot", "ik", "0.4", "0", "0.3", "2", "0", "0", "0"], "unit norm"),
        (["robot", "info", "--config", "/nonexistent/cell.toml"], "cannot read"),
    ],
)
def test_user_errors_are_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("paintplan: error:") and needle in err


def test_typo_in_config_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "cell.toml"
    cfg.write_text("[canvas]\nwidht = 0.2\n")
    code, _, err = run(capsys, "robot", "info", "--config", str(cfg))
    assert code == 2 and "canvas.widht" in err


def test_console_script_runs_as_module() -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "planner.cli.main",
            "robot",
            "fk",
            "0",
            "0",
            "0",
            "0",
            "0",
            "0",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    T = np.array(json.loads(proc.stdout)["matrix"])
    assert T.shape == (4, 4)


# ---------------------------------------------------------------------------------------------
# fk in the units ik takes (issue 23, section 6): failed before the fix (a 4x4 in metres)


def test_fk_prints_mm_and_the_abb_quaternion_of_the_named_frame(
    capsys: pytest.CaptureFixture[str], robot: RobotModel
) -> None:
    q = [10.0, 20.0, -30.0, 40.0, 50.0, 60.0]
    T = fk(robot, np.deg2rad(q), "tcp")
    code, out, _ = run(capsys, "robot", "fk", *map(str, q), "--deg")
    assert code == 0 and "TCP (brush tip) in the base frame" in out
    mm = [float(v) for v in out.split("position [mm]")[1].split()[:3]]
    np.testing.assert_allclose(mm, T[:3, 3] * 1e3, atol=1e-3)
    wxyz = [float(v) for v in out.split("quaternion")[1].split()[:4]]
    assert wxyz[0] >= 0 and "w, x, y, z" in out
    R = pin.Quaternion(*wxyz).toRotationMatrix()  # pinocchio's constructor is (w, x, y, z)
    np.testing.assert_allclose(R, T[:3, :3], atol=2e-6)
    # the printed inverse gives the joints back
    inverse = out.split("inverse:")[1].split()[2:]  # after "paintplan robot"
    code, out, _ = run(capsys, "robot", *inverse, "--json")
    sols = np.array(json.loads(out)["solutions"])
    assert code == 0 and np.abs(sols - np.deg2rad(q)).max(axis=1).min() < 1e-4


def test_fk_json_states_frames_and_units(
    capsys: pytest.CaptureFixture[str], robot: RobotModel
) -> None:
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5, 0.6])
    code, out, _ = run(capsys, "robot", "fk", *map(str, q), "--frame", "flange", "--json")
    doc = json.loads(out)
    T = fk(robot, q, "flange")
    assert code == 0 and doc["frame"] == "flange" and doc["reference"] == "base"
    np.testing.assert_allclose(doc["position_mm"], T[:3, 3] * 1e3, atol=1e-9)
    np.testing.assert_allclose(doc["matrix"], T, atol=1e-12)
    w, x, y, z = doc["quaternion_wxyz"]
    np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), T[:3, :3], atol=1e-9)
    pose = [*map(str, doc["position_mm"]), *map(str, doc["quaternion_wxyz"])]
    code, out, _ = run(capsys, "robot", "ik", "--mm", *pose, "--frame", "flange", "--json")
    sols = np.array(json.loads(out)["solutions"])
    assert np.abs(sols - q).max(axis=1).min() < 1e-6


def test_ik_refuses_nonfinite_values(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "robot", "ik", "0.4", "0", "nan", "1", "0", "0", "0")
    assert code == 2 and err.startswith("paintplan: error:") and "finite" in err
