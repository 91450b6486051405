"""RAPID for an IRC5 as an ABB programmer writes it: tooldata, wobjdata, MoveL robtargets.

``program.mod`` (module ``paintplan``) declares the brush as ``tooldata tBrush`` (TCP, mass of
brush and payload, their centre of gravity and inertia), the canvas as ``wobjdata wCanvas``
(user frame = ``base_T_canvas``, so every robtarget is in canvas millimetres and re-teaching
the canvas with three points moves the whole painting), the speeds and the paint zone, and
``main``, which calls the path procedures of ``program_001.mod``, ``program_002.mod``...
(modules of at most :attr:`ProgramOptions.max_moves` moves and
:attr:`ProgramOptions.max_bytes` bytes).

Moves, segment by segment of the plan:

* ``paint``: ``MoveL`` through the planned TCP poses (forward kinematics of the planned
  joints, canvas frame) thinned so the chords stay within :attr:`ProgramOptions.tolerance`
  of every sample; speed ``vPaint`` (the retiming's paint speed), zone ``zPaint`` inside the
  stroke, ``fine`` at touch-down and lift-off;
* ``approach``/``retreat``: ``MoveL`` straight down/up, at ``vContact`` above the paper and
  ``vPress`` below it (the paper crossing is a target of its own), ``fine`` at the end of the
  approach (touch-down);
* ``travel``/``dip``: ``MoveAbsJ`` through joint targets thinned within
  :attr:`ProgramOptions.air_tolerance`, at ``vmax`` with zone ``z1`` (timed from the
  trajectory, ``vmax\\T:=dt``, on a slowed plan: ``--speed-scale`` below 1).

The speeds ``vPaint``, ``vContact`` and ``vPress`` are the retiming's limits, lowered to
the fastest the trajectory moves the TCP over the moves using each (never faster than what
was validated).

Every robtarget carries the ``confdata`` of the planned joints (:func:`confdata`) and ``main``
switches ``ConfL\\On``/``ConfJ\\On`` so the controller keeps that branch. Target names are the
sample index (``p001234``: a robtarget of sample 1234, ``j001234``: a jointtarget), so
:mod:`planner.check.program` can check each one against the trajectory it came from.

Numbers respect RAPID's ``num`` (32-bit float, about 7 significant digits): positions in mm
with 3 decimals, quaternions with 6, joint angles in degrees with 4.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from planner.check.rapid import MAIN_MODULE, RapidMove, RapidProgram, read_program
from planner.io.decimate import chord_distance2, split_keep
from planner.io.rapid_values import EAX, jointtarget_value, num, vec
from planner.io.restart_program import pack_procs, restart_main, restart_procs, stroke_units
from planner.settings import PlanSettings
from planner.types import Trajectory
from robot import irb120
from robot.cell import Cell

if TYPE_CHECKING:
    from planner.path.restart import RestartPlan

__all__ = [
    "ProgramOptions",
    "RapidMove",
    "RapidProgram",
    "confdata",
    "quaternions",
    "tool_load",
    "canvas_tcp_poses",
    "restartable_program",
    "write_cartesian_program",
    "read_program",
    "MAIN_MODULE",
]

#: Slowest speeddata TCP speed written [m/s] (a move of no length has no speed).
MIN_SPEED = 1e-3
#: RAPID identifiers are at most 32 characters.
MAX_IDENT = 32
_EAX = EAX


@dataclass(frozen=True)
class ProgramOptions:
    """How the Cartesian program is written.

    Attributes:
        tolerance: thinning of the painted TCP path [m]: every planned sample stays within
            this of the chord between the kept robtargets around it (None: half the plan's
            tracking tolerance, so target error + chord error stay within the tolerance).
        air_tolerance: thinning of air moves [rad], distance of each joint sample to the
            joint-space chord (5e-4 rad: under 0.4 mm at the arm's reach; the plan keeps
            10 mm of clearance in the air).
        max_moves: most moves per module (the issue's bound is 5,000).
        max_bytes: most bytes per module file.
        tool, wobj: tooldata / wobjdata names.
    """

    tolerance: float | None = None
    air_tolerance: float = 5e-4
    max_moves: int = 5000
    max_bytes: int = 1_000_000
    tool: str = "tBrush"
    wobj: str = "wCanvas"


# ---------------------------------------------------------------------------------------------
# Kinematics of the targets


def canvas_tcp_poses(q: np.ndarray, cell: Cell, frames: np.ndarray | None = None) -> np.ndarray:
    """``canvas_T_tcp`` of every joint sample (N, 4, 4): DH forward kinematics (``frames``:
    the DH frames of ``q`` if at hand)."""
    from robot.kinematics import fk_batch

    dh = fk_batch(np.atleast_2d(np.asarray(q, float))) if frames is None else frames
    return np.linalg.inv(cell.base_T_canvas) @ dh[5] @ cell.brush.flange_T_tcp


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[q1, q2, q3, q4] = [w, x, y, z]`` of rotations (N, 3, 3), ``w >= 0``
    (ABB's order and sign)."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(np.asarray(R, float)).as_quat()
    wxyz = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    return np.where(wxyz[:, :1] < 0.0, -wxyz, wxyz)


def confdata(q: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
    """ABB ``confdata [cf1, cf4, cf6, cfx]`` of joint samples (N, 4) int.

    ``cf1, cf4, cf6``: quadrants ``floor(q_i / 90 deg)`` of axes 1, 4, 6 (0 is 0..90 deg, -1 is
    -90..0 deg). ``cfx`` (0..7) = 4 (wrist centre behind axis 1) + 2 (wrist centre behind the
    lower arm) + 1 (axis 5 negative): "behind axis 1" when the wrist centre lies behind the
    plane through axis 1 normal to the arm's heading ``(cos q1, sin q1, 0)``; "behind the lower
    arm" when it lies on the back side of the line from axis 2 to axis 3 in the arm plane.
    ``frames``: the DH frames of ``q`` (:func:`planner.check.validate.fk_batch`) if at hand.
    """
    from robot.kinematics import fk_batch

    # Rounded as trajectory.csv writes them, so a reader of the CSV finds the same quadrant
    # for an axis at 0 (a -1e-17 rad joint is quadrant -1, its CSV value 0).
    q = np.round(np.atleast_2d(np.asarray(q, float)), 9)
    quad = np.floor(q[:, [0, 3, 5]] / (math.pi / 2)).astype(int)
    dh = fk_batch(q) if frames is None else frames
    a2, a3, wc = dh[0][:, :3, 3], dh[1][:, :3, 3], dh[4][:, :3, 3]
    heading = np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0])])
    behind_1 = np.einsum("ij,ij->i", wc[:, :2], heading) < 0.0

    def plane(p: np.ndarray) -> np.ndarray:  # (reach along the heading, height)
        return np.column_stack([np.einsum("ij,ij->i", p[:, :2], heading), p[:, 2]])

    d, w = plane(a3) - plane(a2), plane(wc) - plane(a2)
    # In front: the wrist centre clockwise of the lower arm (forward at the calibration pose).
    behind_arm = d[:, 0] * w[:, 1] - d[:, 1] * w[:, 0] > 0.0
    cfx = 4 * behind_1 + 2 * behind_arm + (q[:, 4] < 0.0)
    return np.column_stack([quad, cfx]).astype(int)


def tool_load(cell: Cell) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], centre of gravity (flange frame) [m] and principal inertia about it
    ``(ix, iy, iz)`` [kg m^2] of brush plus payload.

    The brush is a thin rod (``m L^2 / 12`` across, at ``com_fraction L``), the payload a point
    at the TCP (as :func:`robot.model.build_model` adds them); parallel-axis theorem.
    """
    b = cell.brush
    mb, mp = b.mass, cell.payload_mass
    zb, zp = b.com_fraction * b.length, b.length
    m = mb + mp
    zc = (mb * zb + mp * zp) / m if m > 0 else zb
    across = float(b.inertia_about_com[0, 0]) + mb * (zb - zc) ** 2 + mp * (zp - zc) ** 2
    return m, np.array([0.0, 0.0, zc]), np.array([across, across, 0.0])


# ---------------------------------------------------------------------------------------------
# Declarations


_num, _vec = num, vec


def tooldata_line(cell: Cell, name: str) -> str:
    """``PERS tooldata``: TCP at the brush tip, load of brush and payload (mm, kg, kg m^2)."""
    T = cell.brush.flange_T_tcp
    rot = quaternions(T[None, :3, :3])[0]
    m, cog, inertia = tool_load(cell)
    return (
        f"PERS tooldata {name} := [TRUE,[{_vec(T[:3, 3] * 1e3, 3)},{_vec(rot, 6)}],"
        f"[{_num(max(m, 0.001), 4)},{_vec(cog * 1e3, 3)},[1,0,0,0],"
        f"{_num(inertia[0], 6)},{_num(inertia[1], 6)},{_num(inertia[2], 6)}]];"
    )


def wobjdata_line(cell: Cell, name: str) -> str:
    """``PERS wobjdata``: fixed user frame ``base_T_canvas`` (mm), object frame identity."""
    T = cell.base_T_canvas
    rot = quaternions(T[None, :3, :3])[0]
    return (
        f'PERS wobjdata {name} := [FALSE,TRUE,"",[{_vec(T[:3, 3] * 1e3, 3)},{_vec(rot, 6)}],'
        "[[0,0,0],[1,0,0,0]]];"
    )


def robtarget_value(T: np.ndarray, conf: Sequence[int], rot: np.ndarray | None = None) -> str:
    """``[[x,y,z],[q1..q4],[cf1,cf4,cf6,cfx],[9E9 x6]]`` of a pose in the wobj frame
    (``rot``: its quaternion when already known)."""
    rot = quaternions(T[None, :3, :3])[0] if rot is None else rot
    cf = ",".join(str(int(c)) for c in conf)
    return f"[{_vec(T[:3, 3] * 1e3, 3)},{_vec(rot, 6)},[{cf}],{_EAX}]"


# ---------------------------------------------------------------------------------------------
# Modules


def write_modules(folder: Path, main_text: str, parts: Sequence[str]) -> list[Path]:
    """Write ``program.mod`` and ``program_NNN.mod``; returns the paths (main first)."""
    paths = [folder / MAIN_MODULE]
    paths[0].write_text(main_text, encoding="ascii", newline="\n")
    for k, text in enumerate(parts, start=1):
        p = folder / f"program_{k:03d}.mod"
        p.write_text(text, encoding="ascii", newline="\n")
        paths.append(p)
    return paths


def restartable_program(
    folder: Path,
    moves: Sequence[tuple[str, str]],
    header: Sequence[str],
    data: Sequence[str],
    cell: Cell,
    restarts: RestartPlan,
    settings: PlanSettings,
    o: ProgramOptions,
) -> list[Path]:
    """Write ``moves`` (in order, targets named by sample) as the restartable program of
    :mod:`planner.io.restart_program`: a procedure a stroke, the restarts, ``main``."""
    begin, units = stroke_units(moves, restarts, 0)
    procs = [begin, *units, *restart_procs(restarts, o.tool, o.air_tolerance)]
    parts = pack_procs(procs, o.max_moves, o.max_bytes)
    header = [*header, f"{sum(p.moves for p in procs)} moves in {len(parts)} part modules."]
    main = restart_main(
        header,
        data,
        restarts,
        cell,
        tool=o.tool,
        wobj=o.wobj,
        hover=settings.hover_height,
        travel=settings.travel_height,
    )
    return write_modules(folder, main, parts)


# ---------------------------------------------------------------------------------------------
# The Cartesian program


def _samples_at(t: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """The sample nearest each time ``tb`` (the earlier one on a tie)."""
    k = np.clip(np.searchsorted(t, tb), 0, len(t) - 1)
    prev = np.maximum(k - 1, 0)
    return np.where((k > 0) & (np.abs(t[prev] - tb) < np.abs(t[k] - tb)), prev, k)


def thin_path(p: np.ndarray, tol: float) -> list[int]:
    """Indices into ``p`` (N, D) kept so every point lies within ``tol`` (Euclidean) of the
    chord of the kept points around it (first and last kept): TCP positions for ``MoveL``,
    joint vectors for ``MoveAbsJ`` (which interpolates the joints linearly)."""
    n = len(p)
    if n <= 2:
        return list(range(n))
    return split_keep(np.array([0]), np.array([n - 1]), chord_distance2(p), tol).tolist()


#: Samples per forward-kinematics chunk: its (6, n, 4, 4) frames stay in cache.
_CHUNK = 8192
_CARTESIAN = ("paint", "approach", "retreat")
#: Canvas-frame height [m] at or below which the tip is on (pressed into) the paper.
_PAPER = 1e-6


def _timed(speed: str, t: np.ndarray, a: int, b: int) -> str:
    """``speed\\T:=dt``: the time from sample ``a`` to ``b`` on RAPID's 0.1 ms grid (the
    differences of rounded times, so their sum never drifts)."""
    return f"{speed}\\T:={(round(t[b] * 1e4) - round(t[a] * 1e4)) / 1e4:.4f}"


def _peak(p: np.ndarray, t: np.ndarray, a: int, b: int) -> float:
    """The fastest speed [m/s] of positions ``p`` (N, 3) over the steps from sample ``a``
    to ``b`` (0 when ``b <= a``)."""
    if b <= a:
        return 0.0
    v = np.linalg.norm(np.diff(p[a : b + 1], axis=0), axis=1) / np.diff(t[a : b + 1])
    return float(np.nanmax(v, initial=0.0))


def _tcp_heights(q9: np.ndarray, cart: np.ndarray, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """The canvas-frame TCP [m] (n, 3) of the samples of the Cartesian spans ``cart``
    ((m, 2) first and last sample) from joints ``q9`` (n, 6), NaN elsewhere (never read),
    and the tip's height [m] (n,) above the painted surface (a calibrated board's, else the
    plane)."""
    from robot.kinematics import fk_batch

    inside = np.zeros(len(q9) + 1, dtype=np.int64)
    np.add.at(inside, cart[:, 0], 1)
    np.add.at(inside, cart[:, 1] + 1, -1)
    idx = np.flatnonzero(np.cumsum(inside[:-1]) > 0)
    tcp = np.full((len(q9), 3), np.nan)
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    tip = cell.brush.flange_T_tcp[:, 3]
    for c in range(0, len(idx), _CHUNK):
        k = idx[c : c + _CHUNK]
        tcp[k] = (canvas_T_base @ (fk_batch(q9[k])[5] @ tip)[..., None])[:, :3, 0]
    height = tcp[:, 2].copy()
    if not cell.surface.flat:
        height[idx] -= cell.surface.height(tcp[idx, :2])
    return tcp, height


def cartesian_moves(
    trajectory: Trajectory,
    cell: Cell,
    tolerance: float,
    o: ProgramOptions,
    timed_air: bool = False,
    peaks: dict[str, float] | None = None,
) -> list[tuple[str, str]]:
    """``(declaration, instruction)`` per move of the Cartesian program (see the module).

    Every segment is thinned at once (:func:`planner.io.decimate.split_keep`): the
    Cartesian ones on the TCP positions, the air moves on the joints; forward kinematics
    runs on the Cartesian segments' samples only, in chunks. ``timed_air``: each air move
    takes the trajectory's time from the previous target (``vmax\\T:=dt``, times on the
    0.1 ms grid so they never drift) instead of running at ``vmax``. ``peaks``, when given,
    receives per speeddata name the fastest TCP speed [m/s] of the trajectory over the
    ``MoveL`` moves using it (chords between samples over their time steps).
    """
    from robot.kinematics import fk_batch

    t = np.asarray(trajectory.t, float)
    q = np.asarray(trajectory.q, float)
    # Rounded as trajectory.csv writes them: the targets are those of the file's joints.
    q9 = np.round(q, 9)
    segs = trajectory.segments
    ta = _samples_at(t, np.array([g.t_start for g in segs], float))
    tb = _samples_at(t, np.array([g.t_end for g in segs], float))
    spans = [(g.kind, int(a), int(b)) for g, a, b in zip(segs, ta, tb, strict=True) if b > a]
    cart = np.array([(a, b) for kind, a, b in spans if kind in _CARTESIAN], int).reshape(-1, 2)
    air = np.array([(a, b) for kind, a, b in spans if kind not in _CARTESIAN], int).reshape(-1, 2)
    tcp, height = _tcp_heights(q9, cart, cell)
    # The paper crossing of every approach and retreat is a target of its own: above the
    # paper the brush lands at vContact, below it it presses into (or out of) the bristles
    # at vPress, the retiming's two speed limits.
    press_kinds = np.array(
        [kind in ("approach", "retreat") for kind, _, _ in spans if kind in _CARTESIAN]
    )
    cuts = [cart]
    for a, b in cart[press_kinds] if len(cart) else []:
        below = np.flatnonzero(height[a : b + 1] <= _PAPER) + a
        for c in {int(below[0]), int(below[-1])} if len(below) else ():
            if a < c < b:
                cuts.append(np.array([[a, c], [c, b]]))
    kept_cart = np.unique(
        np.concatenate(
            [split_keep(c[:, 0], c[:, 1], chord_distance2(tcp), tolerance) for c in cuts]
        )
    )
    kept_air = split_keep(air[:, 0], air[:, 1], chord_distance2(q), o.air_tolerance)
    # Poses, quaternions and confdata of the kept Cartesian samples only.
    dh = fk_batch(q9[kept_cart])
    poses = canvas_tcp_poses(q9[kept_cart], cell, dh)
    conf = confdata(q[kept_cart], dh)
    rots = quaternions(poses[:, :3, :3])

    tw = f"{o.tool}\\WObj:={o.wobj}"
    first = f"CONST jointtarget j{0:06d} := {jointtarget_value(q[0])};"
    out = [(first, f"MoveAbsJ j{0:06d}\\NoEOffs, v100, fine, {o.tool};")]
    last = 0  # the sample of the previous target
    for kind, a, b in spans:
        if kind not in _CARTESIAN:
            for k in kept_air[
                np.searchsorted(kept_air, a, "right") : np.searchsorted(kept_air, b, "right")
            ]:
                decl = f"CONST jointtarget j{k:06d} := {jointtarget_value(q[k])};"
                speed = _timed("vmax", t, last, int(k)) if timed_air else "vmax"
                out.append((decl, f"MoveAbsJ j{k:06d}\\NoEOffs, {speed}, z1, {o.tool};"))
                last = int(k)
            continue
        lo, hi = np.searchsorted(kept_cart, a, "right"), np.searchsorted(kept_cart, b, "right")
        for i in range(lo, hi):
            if kind == "paint":
                speed = "vPaint"
            else:  # pressed at both ends of the move: into or out of the bristles
                prev = kept_cart[i - 1] if i > 0 else a
                pressed = max(height[prev], height[kept_cart[i]]) <= _PAPER
                speed = "vPress" if pressed else "vContact"
            zone = "zPaint" if kind == "paint" else "z1"
            if i == hi - 1 and kind in ("paint", "approach"):
                zone = "fine"  # lift-off / touch-down
            name = f"p{kept_cart[i]:06d}"
            decl = f"CONST robtarget {name} := {robtarget_value(poses[i], conf[i], rots[i])};"
            out.append((decl, f"MoveL {name}, {speed}, {zone}, {tw};"))
            if peaks is not None:
                peaks[speed] = max(peaks.get(speed, 0.0), _peak(tcp, t, last, kept_cart[i]))
            last = int(kept_cart[i])
    return out


def write_cartesian_program(
    folder: str | os.PathLike[str],
    trajectory: Trajectory,
    cell: Cell,
    *,
    tracking_tolerance: float = 1e-4,
    paint_speed: float = 0.05,
    contact_speed: float = 0.1,
    press_speed: float | None = None,
    options: ProgramOptions | None = None,
    timed_air: bool = False,
    restarts: RestartPlan,
    settings: PlanSettings | None = None,
) -> list[Path]:
    """Write the Cartesian program (``program.mod`` + part modules) into ``folder``, laid
    out for restarting at any stroke (:mod:`planner.io.restart_program`).

    Args:
        tracking_tolerance: the plan's tracking tolerance [m]; the path thinning and the
            paint zone use half of it (unless ``options.tolerance`` says otherwise).
        paint_speed, contact_speed: TCP speed limits [m/s] of ``vPaint`` and ``vContact``.
        press_speed: TCP speed limit [m/s] of ``vPress`` (moves below the paper; default
            ``contact_speed``). Each is lowered to the trajectory's fastest over its moves.
        timed_air: travel and dip moves take the trajectory's times (``\\T``; a slowed
            plan, whose air moves must not run at ``vmax``) instead of ``vmax``.
        restarts: the plan's restart paths (:func:`planner.path.restart.plan_restarts`).
        settings: the plan's settings (the hover and travel heights of the restart's lifts).

    Returns the files written, ``program.mod`` first.
    """
    o = options or ProgramOptions()
    tol = o.tolerance if o.tolerance is not None else 0.5 * tracking_tolerance
    peaks: dict[str, float] = {}
    moves = cartesian_moves(trajectory, cell, tol, o, timed_air, peaks)
    press = contact_speed if press_speed is None else press_speed
    # No faster than the validated trajectory moves over the moves using each speed (a
    # short press never reaches the press speed limit), nor than the limit.
    speeds = {
        name: max(min(limit, peaks.get(name, limit)), MIN_SPEED)
        for name, limit in (("vPaint", paint_speed), ("vContact", contact_speed), ("vPress", press))
    }
    zone_mm = tol * 1e3
    data = [
        tooldata_line(cell, o.tool),
        wobjdata_line(cell, o.wobj),
        *(
            f"CONST speeddata {name} := [{_num(v * 1e3, 3)},500,5000,1000];"
            for name, v in speeds.items()
        ),
        f"CONST zonedata zPaint := [FALSE,{_num(zone_mm, 4)},{_num(1.5 * zone_mm, 4)},"
        f"{_num(1.5 * zone_mm, 4)},0.1,{_num(1.5 * zone_mm, 4)},0.1];",
    ]
    header = [
        f"paintplan.plan/1, {irb120.NAME}: {len(moves)} moves of the plan, "
        f"{trajectory.t[-1]:.3f} s planned",
        "Load program_NNN.mod too; robtargets in wCanvas (canvas frame, mm).",
    ]
    return restartable_program(
        Path(folder), moves, header, data, cell, restarts, settings or PlanSettings(), o
    )
