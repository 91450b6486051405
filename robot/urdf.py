"""Export the pinocchio model of the IRB120 (with its brush) as an equivalent URDF.

The URDF is generated from the pinocchio model itself -- joint placements
(``model.jointPlacements``), lumped body inertias (``model.inertias``), limits and operational
frames -- so it describes exactly the model the planner uses, not the ROS-I package's files.

Loading the string back with ``pinocchio.buildModelFromXML`` gives the same frame poses and
the same RNEA torques (see ``tests/robot/test_urdf.py``).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TypeAlias

import numpy as np
import pinocchio as pin

import safeio
from robot.errors import RobotError
from robot.model import RobotModel, build_model
from robot.tool import Brush

#: What :func:`urdf_string` accepts: a model, a :class:`RobotModel`, or a brush to build one.
ModelSource: TypeAlias = RobotModel | pin.Model | Brush | None

_AXES = {
    "JointModelRX": np.array([1.0, 0.0, 0.0]),
    "JointModelRY": np.array([0.0, 1.0, 0.0]),
    "JointModelRZ": np.array([0.0, 0.0, 1.0]),
}


class UrdfExportError(RobotError, ValueError):
    """The model cannot be written as a URDF (e.g. a joint type URDF has no equivalent)."""


def _num(x: float) -> str:
    """Shortest decimal that reads back as the same double (exact round trip)."""
    v = float(x)
    return repr(0.0 if v == 0.0 else v)


def _vec(v: np.ndarray) -> str:
    return " ".join(_num(x) for x in v)


def _origin(parent: ET.Element, placement: pin.SE3) -> None:
    ET.SubElement(
        parent,
        "origin",
        xyz=_vec(placement.translation),
        rpy=_vec(pin.rpy.matrixToRpy(placement.rotation)),
    )


def _inertial(link: ET.Element, inertia: pin.Inertia) -> None:
    """URDF inertial: COM in the link frame, tensor about the COM in link axes."""
    if inertia.mass <= 0.0:
        return
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=_vec(inertia.lever), rpy="0 0 0")
    ET.SubElement(el, "mass", value=_num(inertia.mass))
    I = np.asarray(inertia.inertia)  # noqa: E741 (the usual symbol)
    ET.SubElement(
        el,
        "inertia",
        ixx=_num(I[0, 0]),
        ixy=_num(I[0, 1]),
        ixz=_num(I[0, 2]),
        iyy=_num(I[1, 1]),
        iyz=_num(I[1, 2]),
        izz=_num(I[2, 2]),
    )


def _as_model(source: ModelSource, payload_mass: float) -> pin.Model:
    if source is None or isinstance(source, Brush):
        return build_model(source or Brush(), payload_mass)
    if payload_mass != 0.0:
        raise UrdfExportError("payload_mass only applies when a Brush (or None) is given")
    if isinstance(source, RobotModel):
        return source.model
    return source


def _preserves_axis(joint_T_frame: pin.SE3, axis: np.ndarray) -> bool:
    """True if the frame lies on the joint axis with the axis fixed: it turns with the joint."""
    R, p = joint_T_frame.rotation, joint_T_frame.translation
    return bool(
        np.allclose(R @ axis, axis, atol=1e-12) and np.allclose(np.cross(p, axis), 0, atol=1e-12)
    )


def _link_name(joint_name: str) -> str:
    return "body_" + joint_name[6:] if joint_name.startswith("joint_") else joint_name + "_body"


def _moving_links(model: pin.Model, flange: str) -> tuple[list[str], list[pin.SE3]]:
    """Per joint (the universe first): its link's name and ``joint_T_link``, the identity
    or, for a last joint whose axis the ``flange`` frame lies on, the flange frame."""
    children = {
        j: [c for c in range(1, model.njoints) if model.parents[c] == j]
        for j in range(model.njoints)
    }
    link_names = ["base"]
    anchors = [pin.SE3.Identity()]
    flange_id = model.getFrameId(flange) if model.existFrame(flange) else None
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in _AXES:
            raise UrdfExportError(f"joint {model.names[j]!r}: {kind} has no URDF equivalent here")
        anchor, lname = pin.SE3.Identity(), _link_name(model.names[j])
        if flange_id is not None:
            fr = model.frames[flange_id]
            if (
                fr.parentJoint == j
                and not children[j]
                and _preserves_axis(fr.placement, _AXES[kind])
            ):
                anchor, lname = fr.placement, flange
        link_names.append(lname)
        anchors.append(anchor)
    return link_names, anchors


def _revolute(
    robot: ET.Element, model: pin.Model, j: int, link_names: list[str], anchors: list[pin.SE3]
) -> None:
    """Joint ``j``'s link (with its lumped inertial) and its revolute joint with limits.

    The joint origin is ``parent_T_link = anchor_parent^-1 * jointPlacement_j * anchor_j``.
    """
    link = ET.SubElement(robot, "link", name=link_names[j])
    _inertial(link, anchors[j].actInv(model.inertias[j]))
    joint = ET.SubElement(robot, "joint", name=model.names[j], type="revolute")
    parent = model.parents[j]
    _origin(joint, anchors[parent].actInv(model.jointPlacements[j] * anchors[j]))
    ET.SubElement(joint, "parent", link=link_names[parent])
    ET.SubElement(joint, "child", link=link_names[j])
    ET.SubElement(joint, "axis", xyz=_vec(_AXES[model.joints[j].shortname()]))
    iq, iv = model.joints[j].idx_q, model.joints[j].idx_v
    ET.SubElement(
        joint,
        "limit",
        effort=_num(model.effortLimit[iv]),
        velocity=_num(model.velocityLimit[iv]),
        lower=_num(model.lowerPositionLimit[iq]),
        upper=_num(model.upperPositionLimit[iq]),
    )
    damping, friction = float(model.damping[iv]), float(model.friction[iv])
    if damping or friction:
        ET.SubElement(joint, "dynamics", damping=_num(damping), friction=_num(friction))


def _fixed_frames(
    robot: ET.Element, model: pin.Model, link_names: list[str], anchors: list[pin.SE3]
) -> None:
    """Every other named frame as a massless link on a fixed joint ``<parent>-<frame>``."""
    taken = set(link_names) | set(model.names)
    for fr in model.frames:
        if fr.type in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT) or fr.name in taken:
            continue
        taken.add(fr.name)
        j = fr.parentJoint
        ET.SubElement(robot, "link", name=fr.name)
        joint = ET.SubElement(robot, "joint", name=f"{link_names[j]}-{fr.name}", type="fixed")
        _origin(joint, anchors[j].actInv(fr.placement))
        ET.SubElement(joint, "parent", link=link_names[j])
        ET.SubElement(joint, "child", link=fr.name)


def urdf_element(
    source: ModelSource = None,
    payload_mass: float = 0.0,
    *,
    name: str | None = None,
    flange: str = "flange",
) -> ET.Element:
    """The URDF ``<robot>`` element of a pinocchio model.

    Layout of the generated tree (for :func:`robot.model.build_model`):

    * root link ``base`` (the base frame; it carries no inertial: a fixed base's mass does not
      enter the dynamics, and the pinocchio model has none);
    * one link per revolute joint, its frame the joint frame (z = joint axis): ``body_1`` ..
      ``body_5``, and for the last joint ``flange``, whose frame is **DH frame 6** (the joint
      origin is slid along the joint axis onto the flange frame, which leaves the motion and the
      torques unchanged). Inertials are the model's lumped bodies, so ``flange`` carries link 6
      *plus the brush and the payload*;
    * every other named frame of the model as a massless link on a fixed joint named
      ``<parent>-<frame>``: the ROS-I link frames ``link_1`` .. ``link_6`` (where the ROS-I meshes
      attach), the DH frames ``dh_1`` .. ``dh_6`` and the brush tip ``tcp``;
    * revolute joints ``joint_1`` .. ``joint_6`` with ``<limit effort velocity lower upper>`` from
      the model (effort = the estimated torque limits of :mod:`robot.irb120`).

    Args:
        source: a ``pin.Model``, a :class:`RobotModel`, or a :class:`Brush` (or None for the
            default brush) from which :func:`robot.model.build_model` builds one.
        payload_mass: point mass at the TCP [kg]; only with a brush / None source.
        name: robot name (default: the model's name).
        flange: name of the frame that becomes the last moving link's frame, if it sits on
            the axis of a joint with no child joint.

    Raises:
        UrdfExportError: a joint is not a revolute joint about a frame axis, or the
            arguments conflict.
    """
    model = _as_model(source, payload_mass)
    robot = ET.Element("robot", name=name or model.name or "robot")
    robot.append(
        ET.Comment(
            " Generated by paintplan (robot.urdf) from its pinocchio model. Inertials are"
            " lumped estimates (ROS-I CAD values; the last link includes brush and payload);"
            " effort limits are derived estimates, not ABB figures. "
        )
    )
    link_names, anchors = _moving_links(model, flange)
    ET.SubElement(robot, "link", name=link_names[0])
    for j in range(1, model.njoints):
        _revolute(robot, model, j, link_names, anchors)
    _fixed_frames(robot, model, link_names, anchors)
    return robot


def urdf_string(
    source: ModelSource = None,
    payload_mass: float = 0.0,
    *,
    name: str | None = None,
    flange: str = "flange",
) -> str:
    """The URDF text of a pinocchio model; arguments as :func:`urdf_element`."""
    robot = urdf_element(source, payload_mass, name=name, flange=flange)
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def write_urdf(
    source: ModelSource,
    path: str | os.PathLike[str],
    payload_mass: float = 0.0,
    *,
    name: str | None = None,
    flange: str = "flange",
) -> Path:
    """Write the URDF of a model to ``path`` atomically; returns the path.

    The text goes to a temporary file in the same directory, is flushed to disk, then
    renamed over ``path`` (``os.replace``), so readers never see a half-written file and a
    failed write leaves any previous file untouched. Only a regular file is replaced.

    Raises:
        safeio.RefusedFileError: ``path`` exists and is not a regular file.
        OSError: cannot be written (named after ``path``, never the temporary).
    """
    text = urdf_string(source, payload_mass, name=name, flange=flange)
    path = Path(path)
    safeio.check_output_file(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
