"""The exported programs checked against the trajectory they came from.

A plan folder's RAPID (``program.mod`` and its part modules, Cartesian or joint-timed) is
parsed back and every target is checked against the trajectory sample its name gives
(``p001234``/``j001234``: sample 1234), with this package's own forward kinematics:

* robtarget position (canvas frame = the ``wobjdata`` user frame) within
  :data:`TARGET_TOLERANCE` of the TCP of the sample, orientation within
  :data:`ANGLE_TOLERANCE`; a painting target (``stroke >= 0``) also within the tracking
  tolerance of its stroke in the canvas plane;
* confdata: ``cf1, cf4, cf6`` equal the quadrants ``floor(q / 90 deg)`` of axes 1, 4, 6 of the
  sample, and the lowest bit of ``cfx`` is the sign of axis 5;
* jointtarget within :data:`JOINT_TOLERANCE` of the sample's joints;
* the ``tooldata`` TCP and load and the ``wobjdata`` user frame equal plan.json's tool,
  cell and canvas; every module within 5,000 moves and 1 MB; ``egm.mod`` present;
* the restart logic (:mod:`planner.check.restart`): every stroke a restart point, the dip
  before each restart in the stroke's colour, the ``nStroke`` update after each stroke,
  every restart move clear;
* timing: a timed move's ``\\T`` is the trajectory's time between its sample and the
  previous move's (within :data:`TIME_TOLERANCE`: times on RAPID's 0.1 ms grid); the TCP
  speed of each ``speeddata`` a ``MoveL`` uses is no faster than the fastest the trajectory
  moves its TCP over the moves using it (within :data:`SPEED_TOLERANCE`): a program
  never runs faster than what was validated.

A hand-edited target fails with a violation of kind ``program`` naming the module and target.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from planner.check.fk import fk_batch
from planner.check.geometry import point_polyline_distance
from planner.check.rapid import read_program
from planner.check.report import Violation
from planner.check.restart import check_restart
from planner.check.scene import ValidationScene

__all__ = ["check_program", "TARGET_TOLERANCE", "ANGLE_TOLERANCE", "JOINT_TOLERANCE"]

#: robtarget vs FK of its sample [m]: positions are written in mm with 3 decimals (0.5 um).
TARGET_TOLERANCE = 1e-5
#: robtarget orientation vs FK [rad]: quaternions with 6 decimals (about 2e-6 rad).
ANGLE_TOLERANCE = 1e-4
#: jointtarget vs its sample [rad]: degrees with 4 decimals (5e-5 deg = 9e-7 rad).
JOINT_TOLERANCE = 2e-6
#: Joint angles this close to a quadrant boundary (in quadrants, 1e-6: 1.6e-6 rad) may carry
#: either quadrant.
QUADRANT_SLACK = 1e-6
MAX_MOVES, MAX_BYTES = 5000, 1_000_000
#: A ``\\T`` move time vs the trajectory's [s]: both ends rounded to 0.1 ms.
TIME_TOLERANCE = 1.5e-4
#: A MoveL speeddata's TCP speed vs the trajectory's fastest over its moves: relative,
#: absolute [m/s] (speeds written in mm/s with 3 decimals; the samples' finite differences).
SPEED_TOLERANCE = (0.02, 2e-3)


def _conf_ok(conf: tuple[int, ...], q: np.ndarray) -> bool:
    """``cf1, cf4, cf6`` are the quadrants of axes 1, 4, 6 (either one within
    :data:`QUADRANT_SLACK` of a boundary) and ``cfx``'s lowest bit is axis 5 negative."""
    x = q[[0, 3, 5]] / (math.pi / 2)
    lo, hi = np.floor(x - QUADRANT_SLACK), np.floor(x + QUADRANT_SLACK)
    c = np.array(conf[:3])
    axis5 = abs(q[4]) <= QUADRANT_SLACK or (conf[3] & 1) == (q[4] < 0)
    return bool(np.all((c == lo) | (c == hi)) and axis5)


def _v(kind: str, t: float, k: int, where: str, value: float, limit: float) -> Violation:
    return Violation(kind, t, k, where, float(value), float(limit))


def _check_data(prog: Any, plan: Mapping[str, Any], scene: ValidationScene) -> list[Violation]:
    """tooldata and wobjdata against the trusted scene (TCP, canvas) and plan.json (mass)."""
    out: list[Violation] = []
    nums = lambda s: [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?", s)]  # noqa: E731
    tool = [v for k, v in prog.data.items() if k.startswith("t") and v.startswith("[TRUE")]
    if not tool:
        return [_v("program", math.nan, -1, "program.mod: no tooldata", 1.0, 0.0)]
    tv = nums(tool[0])  # tframe (7), mass, cog (3), aom (4), inertia (3)
    tcp = scene.flange_T_tcp[:3, 3]
    err = float(np.linalg.norm(np.array(tv[0:3]) * 1e-3 - tcp))
    if err > TARGET_TOLERANCE:
        out.append(_v("program", math.nan, -1, "program.mod: tooldata TCP", err, TARGET_TOLERANCE))
    cell = plan["cell"]
    mass = float(cell["brush"]["mass"]) + float(cell["payload_mass"])
    if abs(tv[7] - mass) > 1e-3:
        out.append(_v("program", math.nan, -1, "program.mod: tooldata mass", tv[7], mass))
    wobj = [v for k, v in prog.data.items() if v.startswith("[FALSE,TRUE")]
    if wobj:
        uf = np.array(nums(wobj[0].split('"', 2)[2])[0:3]) * 1e-3
        err = float(np.linalg.norm(uf - scene.base_T_canvas[:3, 3]))
        if err > TARGET_TOLERANCE:
            where = "program.mod: wobjdata user frame"
            out.append(_v("program", math.nan, -1, where, err, TARGET_TOLERANCE))
    return out


def _check_moves(
    prog: Any, plan: Mapping[str, Any], scene: ValidationScene, t: np.ndarray, q: np.ndarray,
    stroke: np.ndarray, tolerance: float,
) -> list[Violation]:  # fmt: skip
    """Every target against its sample (FK with the trusted tool, in the trusted canvas)."""
    out: list[Violation] = []
    n = len(t)
    base_T_canvas, flange_T_tcp = scene.base_T_canvas, scene.flange_T_tcp
    strokes = {int(s["index"]): np.asarray(s["points"], float) for s in plan["strokes"]}
    samples = sorted({m.sample for m in prog.moves if m.sample is not None and m.sample < n})
    tcp = {}
    if samples:
        poses = np.linalg.inv(base_T_canvas) @ fk_batch(q[samples])[5] @ flange_T_tcp
        tcp = dict(zip(samples, poses, strict=True))
    for m in prog.moves:
        where = f"{m.module}:{m.name}"
        k = m.sample
        if k is None or k >= n:
            out.append(_v("program", math.nan, -1, f"{where} (no such sample)", 1.0, 0.0))
            continue
        if m.q is not None:
            err = float(np.max(np.abs(m.q - q[k])))
            if err > JOINT_TOLERANCE:
                out.append(_v("program", t[k], k, where, err, JOINT_TOLERANCE))
            continue
        T = tcp[k]
        err = float(np.linalg.norm(m.pose[:3, 3] - T[:3, 3]))
        cos = (np.trace(m.pose[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        ang = float(np.arccos(np.clip(cos, -1.0, 1.0)))
        if err > TARGET_TOLERANCE or ang > ANGLE_TOLERANCE:
            out.append(_v("program", t[k], k, f"{where} pose", max(err, ang), TARGET_TOLERANCE))
        if stroke[k] >= 0 and int(stroke[k]) in strokes:
            d = float(point_polyline_distance(m.pose[:2, 3][None], strokes[int(stroke[k])])[0])
            if d > tolerance:
                out.append(_v("program", t[k], k, f"{where} off stroke {stroke[k]}", d, tolerance))
        conf: tuple[int, ...] = tuple(m.conf or ())
        if len(conf) != 4 or not _conf_ok(conf, q[k]):
            out.append(_v("program", t[k], k, f"{where} confdata {list(conf)}", 1.0, 0.0))
    return out


def _check_timing(prog: Any, t: np.ndarray) -> list[Violation]:
    """Each timed move's ``\\T`` against the trajectory's time from the previous move."""
    out: list[Violation] = []
    n = len(t)
    prev: int | None = None
    for m in prog.moves:
        k = m.sample
        if k is None or k >= n:
            prev = None
            continue
        if m.move_time is not None and prev is not None:
            want = float(t[k] - t[prev])
            if not abs(m.move_time - want) <= TIME_TOLERANCE:
                where = f"{m.module}:{m.name} \\T"
                out.append(_v("program", t[k], k, where, m.move_time, want))
        prev = k
    return out


def _tcp_speed(q: np.ndarray, t: np.ndarray, flange_T_tcp: np.ndarray) -> np.ndarray:
    """TCP speed [m/s] over each sample step (N - 1,): chord over time, this package's FK."""
    p = (fk_batch(q)[5] @ flange_T_tcp)[:, :3, 3]
    dt = np.maximum(np.diff(t), 1e-12)
    out: np.ndarray = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    return out


def _check_speeds(
    prog: Any, scene: ValidationScene, t: np.ndarray, q: np.ndarray
) -> list[Violation]:
    """Each speeddata a MoveL uses against the trajectory's fastest TCP over those moves."""
    n = len(t)
    spans: dict[str, list[tuple[int, int]]] = {}
    prev: int | None = None
    for m in prog.moves:
        k = m.sample
        if k is None or k >= n:
            prev = None
            continue
        if m.instr == "MoveL" and prev is not None and k > prev:
            spans.setdefault(m.speed, []).append((prev, k))
        prev = k
    if not spans:
        return []
    idx = sorted({i for pairs in spans.values() for a, b in pairs for i in range(a, b + 1)})
    fast = np.zeros(n)
    sel = np.asarray(idx)
    step = _tcp_speed(q[sel], t[sel], scene.flange_T_tcp)
    adjacent = np.diff(sel) == 1
    fast[sel[:-1][adjacent]] = step[adjacent]  # speed over step i -> i + 1
    out: list[Violation] = []
    rel, absolute = SPEED_TOLERANCE
    for name, pairs in spans.items():
        value = prog.data.get(name)
        nums = re.findall(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?", value or "")
        if not nums:
            out.append(_v("program", math.nan, -1, f"program.mod: speeddata {name}", 1.0, 0.0))
            continue
        v_tcp = float(nums[0]) * 1e-3
        top = max(float(fast[a:b].max(initial=0.0)) for a, b in pairs)
        if v_tcp > top * (1 + rel) + absolute:
            where = f"program.mod: speeddata {name} TCP speed [m/s]"
            out.append(_v("program", math.nan, -1, where, v_tcp, top))
    return out


def check_program(
    plan_dir: str | os.PathLike[str],
    plan: Mapping[str, Any],
    scene: ValidationScene,
    t: np.ndarray,
    q: np.ndarray,
    stroke: np.ndarray,
    tracking_tolerance: float,
) -> list[Violation]:
    """Violations (kind ``program``) of the RAPID program in ``plan_dir`` against the
    trajectory ``t, q, stroke``, in the trusted ``scene`` (its canvas and tool, not
    plan.json's copies); the strokes come from ``plan``. A plan folder without its
    ``program.mod`` is a violation: the exporter always writes one.
    """
    d = Path(plan_dir)
    if not (d / "program.mod").is_file():
        return [_v("program", math.nan, -1, "program.mod missing", 1.0, 0.0)]
    try:
        prog = read_program(d)
    except (ValueError, KeyError, IndexError) as exc:
        return [_v("program", math.nan, -1, f"unreadable program: {exc}", 1.0, 0.0)]
    out = _check_data(prog, plan, scene) if any(m.pose is not None for m in prog.moves) else []
    out += _check_moves(prog, plan, scene, np.asarray(t), np.asarray(q), np.asarray(stroke),
                        tracking_tolerance)  # fmt: skip
    out += _check_timing(prog, np.asarray(t))
    out += _check_speeds(prog, scene, np.asarray(t), np.asarray(q))
    out += check_restart(prog, plan, scene, np.asarray(t), np.asarray(q))
    for name, text in prog.modules.items():
        moves = len(re.findall(r"^\s*Move\w+\s", text, flags=re.M))
        size = len(text.encode("ascii"))
        if moves > MAX_MOVES or size > MAX_BYTES:
            out.append(_v("program", math.nan, -1, f"{name}: {moves} moves", size, MAX_BYTES))
    if not (d / "egm.mod").is_file():
        out.append(_v("program", math.nan, -1, "egm.mod missing", 1.0, 0.0))
    return out
