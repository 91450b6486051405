"""The exported URDF loads back into pinocchio as the same robot."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robot.model import RobotModel, build_model
from robot.tool import Brush
from robot.urdf import UrdfExportError, urdf_string, write_urdf

N_SAMPLES = 200
FRAMES = ["flange", "tcp"] + [f"dh_{i}" for i in range(1, 7)] + [f"link_{i}" for i in range(1, 7)]

CASES = {
    "default": (Brush(), 0.0),
    "long_brush_payload": (Brush(length=0.2, mass=0.35, com_fraction=0.5), 3.0),
}


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def models(request: pytest.FixtureRequest) -> tuple[pin.Model, pin.Model]:
    brush, payload = CASES[request.param]
    original = build_model(brush, payload)
    return original, pin.buildModelFromXML(urdf_string(brush, payload))


def test_same_frames_and_rnea(models: tuple[pin.Model, pin.Model]) -> None:
    original, loaded = models
    d0, d1 = original.createData(), loaded.createData()
    ids0 = [original.getFrameId(n) for n in FRAMES]
    ids1 = [loaded.getFrameId(n) for n in FRAMES]
    assert all(i < loaded.nframes for i in ids1)
    rng = np.random.default_rng(0)
    pose_err, tau_err = 0.0, 0.0
    for _ in range(N_SAMPLES):
        q = rng.uniform(original.lowerPositionLimit, original.upperPositionLimit)
        qd = rng.uniform(-1.0, 1.0, 6) * original.velocityLimit
        qdd = rng.uniform(-30.0, 30.0, 6)
        pin.framesForwardKinematics(original, d0, q)
        pin.framesForwardKinematics(loaded, d1, q)
        for i0, i1 in zip(ids0, ids1, strict=True):
            diff = d0.oMf[i0].homogeneous - d1.oMf[i1].homogeneous
            pose_err = max(pose_err, float(np.abs(diff).max()))
        tau0 = pin.rnea(original, d0, q, qd, qdd)
        tau1 = pin.rnea(loaded, d1, q, qd, qdd)
        tau_err = max(tau_err, float(np.linalg.norm(tau1 - tau0) / np.linalg.norm(tau0)))
    assert pose_err < 1e-12
    assert tau_err < 1e-9


def test_same_limits(models: tuple[pin.Model, pin.Model]) -> None:
    original, loaded = models
    assert list(loaded.names) == list(original.names)
    for attr in ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit"):
        np.testing.assert_array_equal(getattr(loaded, attr), getattr(original, attr), err_msg=attr)


def test_last_link_is_the_flange(models: tuple[pin.Model, pin.Model]) -> None:
    _, loaded = models
    flange = loaded.frames[loaded.getFrameId("flange")]
    assert flange.type == pin.FrameType.BODY
    assert flange.parentJoint == 6
    assert flange.placement.isIdentity()  # the joint_6 child link frame is DH frame 6
    root = ET.fromstring(urdf_string())
    joint6 = root.find("joint[@name='joint_6']")
    assert joint6 is not None
    assert joint6.find("child").get("link") == "flange"  # type: ignore[union-attr]
    tcp = root.find("joint[@name='flange-tcp']")
    assert tcp is not None and tcp.get("type") == "fixed"
    revolute = root.findall("joint[@type='revolute']")
    assert len(revolute) == 6 and all(j.find("limit") is not None for j in revolute)


def test_accepts_robot_model_and_pin_model() -> None:
    robot = RobotModel(Brush(), 1.0)
    assert urdf_string(robot) == urdf_string(robot.model) == urdf_string(Brush(), 1.0)
    with pytest.raises(UrdfExportError):
        urdf_string(robot, payload_mass=1.0)


def test_write_file_and_load(tmp_path: Path) -> None:
    path = write_urdf(Brush(), tmp_path / "irb120.urdf", 2.0)
    assert path.read_text() == urdf_string(Brush(), 2.0)
    loaded = pin.buildModelFromUrdf(str(path))
    original = build_model(Brush(), 2.0)
    q = np.linspace(-1.0, 1.0, 6)
    np.testing.assert_allclose(
        pin.rnea(loaded, loaded.createData(), q, q, q),
        pin.rnea(original, original.createData(), q, q, q),
        rtol=1e-12,
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["irb120.urdf"]


def test_failed_write_leaves_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "irb120.urdf"
    path.write_text("old")

    def boom(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_urdf(None, path)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["irb120.urdf"]
