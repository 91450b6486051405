"""``paintplan robot ...``: the arm model from the command line (a thin layer over robot/)."""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from robot import irb120
from robot.cell_file import load_cell
from robot.errors import RobotError
from robot.ik import ik
from robot.kinematics import fk, manipulability
from robot.model import RobotModel


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``robot info|fk|ik|urdf`` on the main parser's subcommands."""
    p = subparsers.add_parser("robot", help="the IRB120 model: info, fk, ik, urdf")
    sub = p.add_subparsers(dest="robot_command", required=True, metavar="{info,fk,ik,urdf}")

    info = sub.add_parser("info", help="limits, reach and the cell summary")
    _add_cell_args(info)
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=_info)

    f = sub.add_parser(
        "fk",
        help="pose of the TCP (or flange) in the base frame for joint angles Q1..Q6",
        description="Forward kinematics: the position [mm] and the orientation as an ABB "
        "quaternion q1..q4 = w, x, y, z (a RAPID robtarget's order, w >= 0) of the TCP (the "
        "brush tip of the cell's brush) or the flange, in the robot's base frame. --json adds "
        "the 4x4 base_T_frame in metres.",
    )
    f.add_argument(
        "q", nargs=6, type=float, metavar="Q", help="joint angles [rad, or deg with --deg]"
    )
    f.add_argument("--deg", action="store_true", help="joint angles in degrees")
    f.add_argument("--frame", default="tcp", choices=["tcp", "flange"], help="frame (default tcp)")
    f.add_argument(
        "--json",
        action="store_true",
        help='print {"frame", "reference": "base", "position_mm", "quaternion_wxyz", '
        '"matrix" (4x4 base_T_frame, metres)}',
    )
    _add_cell_args(f)
    f.set_defaults(func=_fk)

    i = sub.add_parser(
        "ik", help="all joint solutions for a pose X Y Z [m, or mm with --mm] QW QX QY QZ"
    )
    i.add_argument("pose", nargs=7, type=float, metavar="V", help="X Y Z QW QX QY QZ")
    i.add_argument("--mm", action="store_true", help="X Y Z in millimetres (as fk prints them)")
    i.add_argument(
        "--seed", nargs=6, type=float, metavar="Q", help="order by distance to this q [rad]"
    )
    i.add_argument("--frame", default="tcp", choices=["tcp", "flange"], help="frame (default tcp)")
    i.add_argument("--deg", action="store_true", help="print solutions in degrees")
    i.add_argument("--json", action="store_true", help='print {"solutions": [[q1..q6], ...]}')
    _add_cell_args(i)
    i.set_defaults(func=_ik)

    u = sub.add_parser("urdf", help="write an equivalent URDF (last link frame: flange)")
    u.add_argument("-o", "--output", required=True, help="URDF file to write")
    _add_cell_args(u)
    u.set_defaults(func=_urdf)


def _add_cell_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="cell TOML file (default: built-in table cell)")
    p.add_argument("--preset", choices=["table", "easel"], help="built-in cell preset")


def _robot(args: argparse.Namespace) -> tuple[RobotModel, object]:
    cell = load_cell(args.config, preset=args.preset)
    return RobotModel.for_cell(cell), cell


def _info(args: argparse.Namespace) -> int:
    robot, cell = _robot(args)
    deg = np.rad2deg
    info = {
        "robot": irb120.NAME,
        "joint_names": list(irb120.JOINT_NAMES),
        "position_limits_deg": deg(irb120.POSITION_LIMITS).round(1).tolist(),
        "velocity_limits_deg_s": deg(irb120.VELOCITY_LIMITS).round(1).tolist(),
        "acceleration_limits_deg_s2": deg(irb120.ACCELERATION_LIMITS).round(1).tolist(),
        "torque_limits_Nm (estimates)": irb120.TORQUE_LIMITS.tolist(),
        "reach_wrist_centre_m": round(irb120.REACH_WRIST_CENTRE, 4),
        "rated_payload_kg": irb120.RATED_PAYLOAD,
        "cell": cell.summary(),  # type: ignore[attr-defined]
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    reach, payload = irb120.REACH_WRIST_CENTRE, irb120.RATED_PAYLOAD
    print(f"{irb120.NAME}  (reach {reach:.3f} m to the wrist centre, payload {payload:g} kg)")
    head = f"{'axis':<8}{'range [deg]':>18}{'speed [deg/s]':>15}"
    print(f"{head}{'accel [deg/s2]':>16}{'torque [N m]*':>15}")
    for k in range(6):
        lo, hi = deg(irb120.POSITION_LIMITS[k])
        speed, acc = deg(irb120.VELOCITY_LIMITS[k]), deg(irb120.ACCELERATION_LIMITS[k])
        print(
            f"{irb120.JOINT_NAMES[k]:<8}{lo:>8.0f} .. {hi:<6.0f}{speed:>15.0f}"
            f"{acc:>16.0f}{irb120.TORQUE_LIMITS[k]:>15.1f}"
        )
    print("* acceleration and torque limits are estimates derived from the dynamic model")
    s = cell.summary()  # type: ignore[attr-defined]
    c = s["canvas"]
    o = cell.canvas.origin  # type: ignore[attr-defined]
    print(
        f"cell '{s['name']}': canvas {c['width'] * 1000:.0f} x {c['height'] * 1000:.0f} mm at "
        f"({o[0]:.3f}, {o[1]:.3f}, {o[2]:.3f}) m, pots {', '.join(s['pots']) or 'none'}, "
        f"brush {s['brush']['length'] * 1000:.0f} mm, clearance {s['clearance'] * 1000:.0f} mm"
    )
    return 0


#: What ``--frame`` names, in words.
FRAME_NAMES = {"tcp": "TCP (brush tip)", "flange": "flange (DH frame 6)"}


def joint_angles(values: list[float], deg: bool) -> np.ndarray:
    """``values`` as joint angles [rad] (degrees when ``deg``), finite and within each
    axis's range.

    Raises:
        RobotError: a value is not finite, or an axis is out of its range (named).
    """
    q = np.deg2rad(values) if deg else np.asarray(values, float)
    unit, scale = ("deg", 1.0) if deg else ("rad", math.pi / 180)
    for k, (v, (lo, hi)) in enumerate(zip(q, irb120.POSITION_LIMITS, strict=True)):
        shown = float(values[k])
        if not math.isfinite(shown):
            raise RobotError(f"axis {k + 1}: not a finite angle ({shown})")
        if not lo - 1e-9 <= v <= hi + 1e-9:
            a, b = math.degrees(lo) * scale, math.degrees(hi) * scale
            raise RobotError(
                f"axis {k + 1} at {shown:g} {unit} is outside its range {a:.4g} .. {b:.4g} {unit}"
            )
    return q


def _fk(args: argparse.Namespace) -> int:
    from planner.io.rapid_program import quaternions

    q = joint_angles(args.q, args.deg)
    robot, _ = _robot(args)
    T = fk(robot, q, args.frame)
    position_mm = T[:3, 3] * 1e3
    quat = quaternions(T[None, :3, :3])[0]  # ABB's order and sign: w, x, y, z, w >= 0
    if args.json:
        doc = {
            "frame": args.frame,
            "reference": "base",
            "position_mm": position_mm.tolist(),
            "quaternion_wxyz": quat.tolist(),
            "matrix": T.tolist(),
        }
        print(json.dumps(doc))
        return 0
    # (rounded first: -1e-17 prints 0, not -0)
    xyz = " ".join(f"{v + 0.0:.3f}" for v in np.round(position_mm, 3))
    wxyz = " ".join(f"{v + 0.0:.6f}" for v in np.round(quat, 6))
    print(f"{FRAME_NAMES[args.frame]} in the base frame")
    print(f"position [mm]    {xyz}")
    print(f"quaternion       {wxyz}  (q1..q4 = w, x, y, z, as in a RAPID robtarget)")
    print(f"manipulability   {manipulability(robot, q):.6f}")
    frame = "" if args.frame == "tcp" else " --frame flange"
    print(f"inverse:         paintplan robot ik --mm {xyz} {wxyz}{frame}")
    return 0


def _ik(args: argparse.Namespace) -> int:
    if not all(math.isfinite(v) for v in [*args.pose, *(args.seed or [])]):
        raise RobotError("robot ik: every pose (and --seed) value must be a finite number")
    robot, _ = _robot(args)
    x, y, z, qw, qx, qy, qz = args.pose
    if args.mm:
        x, y, z = x * 1e-3, y * 1e-3, z * 1e-3
    norm = float(np.linalg.norm([qw, qx, qy, qz]))
    if not 0.999 < norm < 1.001:
        raise RobotError(f"quaternion must have unit norm, got |q| = {norm:.6f}")
    import pinocchio as pin

    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(qw / norm, qx / norm, qy / norm, qz / norm).toRotationMatrix()
    T[:3, 3] = [x, y, z]
    flange_T_tcp = robot.brush.flange_T_tcp if args.frame == "tcp" else np.eye(4)
    sols = ik(T, flange_T_tcp, args.seed)
    out = [np.rad2deg(s) if args.deg else s for s in sols]
    if args.json:
        print(json.dumps({"solutions": [s.tolist() for s in out]}))
        return 0 if len(sols) else 1
    if len(sols) == 0:
        print("paintplan: pose out of reach: no solution within the joint limits", file=sys.stderr)
        return 1
    for s in out:
        print(" ".join(f"{v:10.6f}" for v in s))
    return 0


def _urdf(args: argparse.Namespace) -> int:
    from robot.urdf import write_urdf

    robot, _ = _robot(args)
    write_urdf(robot, args.output)
    print(f"wrote {args.output}")
    return 0
