"""``replay.html``: one self-contained page that plays a plan in 3D in any browser, offline.

Python does the kinematics: the poses (3x4, base frame) of ``link_1`` .. ``link_6`` and the
``flange`` are computed at adaptively decimated samples (linear interpolation in time keeps
every capsule end point and the TCP within :attr:`ReplayOptions.pose_tolerance` of the true
motion) and embedded as base64 little-endian float32 arrays, with the TCP path on the canvas
where ``stroke >= 0`` (same decimation, tighter tolerance), the strokes, the segments and the
cell. The page's script only interpolates and draws (Canvas 2D, its own perspective
projection, depth-sorted capsules, faces and cylinders): no library, no network.

The embedded document (format :data:`REPLAY_FORMAT`) sits in
``<script type="application/json" id="paintplan-data">``; :func:`read_replay_data` and
:func:`decode_array` read it back. The page exposes ``window.paintplanReplay`` (``ready``,
``strokeCount``, ``duration``, ``seek(t)``, ``play()``, ``pause()``, ``time``,
``paintedStrokes()``, ``currentSegment()``, ``errors``).
"""

from __future__ import annotations

import base64
import functools
import html
import json
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import PlanFormatError
from planner.io.cell import cell_to_dict
from planner.io.decimate import lerp_distance2, split_keep
from planner.io.jsonfile import plain
from planner.types import Trajectory
from robot import irb120
from robot.cell import Cell
from robot.lagrangian import dh_T_link_frames
from strokes.io import atomic_write_bytes
from strokes.types import Drawing

__all__ = [
    "REPLAY_FORMAT",
    "FRAME_NAMES",
    "ReplayOptions",
    "replay_frames",
    "replay_data",
    "render_replay",
    "write_replay",
    "write_replay_arrays",
    "replay_writer",
    "read_replay_data",
    "decode_array",
]

REPLAY_FORMAT = "paintplan.replay/1"
#: The moving frames whose poses are embedded, in this order.
FRAME_NAMES: tuple[str, ...] = (
    "link_1",
    "link_2",
    "link_3",
    "link_4",
    "link_5",
    "link_6",
    "flange",
)
_DATA_ID = "paintplan-data"
#: The page's package data files (planner/view/data/replay.*).
_PAGE_FILES = ("html", "css", "js")
#: Decimals of the floats embedded as JSON (1 um, far below what the page can show).
_DIGITS = 6


@dataclass(frozen=True)
class ReplayOptions:
    """How densely the motion is embedded.

    Attributes:
        pose_tolerance: largest deviation [m] of any capsule end point or the TCP between
            the true motion and the page's linear interpolation of the embedded poses.
        max_pose_gap: most time between two embedded poses [s].
        paint_tolerance: the same for the painted TCP path on the canvas [m].
        max_paint_gap: most time between two embedded points of the painted path [s].
    """

    pose_tolerance: float = 0.5e-3
    max_pose_gap: float = 0.25
    paint_tolerance: float = 0.05e-3
    max_paint_gap: float = 0.25


# ---------------------------------------------------------------------------------------------
# Kinematics and decimation


def replay_frames(q: np.ndarray) -> np.ndarray:
    """Poses ``base_T_frame`` of :data:`FRAME_NAMES` at every sample: (N, 7, 4, 4).

    ``link_i`` (the ROS-I link frames the capsules are given in) is DH frame ``i`` times the
    fixed ``dh_i_T_link_i``; ``flange`` is DH frame 6 (as in :func:`robot.kinematics.fk_batch`).
    """
    from robot.kinematics import fk_batch

    dh = fk_batch(np.atleast_2d(np.asarray(q, float)))  # (6, N, 4, 4)
    dh_T_link = dh_T_link_frames()
    links = [dh[i] @ dh_T_link[i] for i in range(6)]
    return np.stack([*links, dh[5]], axis=1)


def _capsules(cell: Cell) -> list[dict[str, Any]]:
    """The drawn bodies: frame index (-1 = base), radius, end points in that frame, role."""
    out: list[dict[str, Any]] = []
    base = irb120.LINK_CAPSULES["base"]
    out.append({"name": "base", "frame": -1, "radius": base.radius, "p0": base.p0, "p1": base.p1})
    for i, name in enumerate(FRAME_NAMES[:5]):
        c = irb120.LINK_CAPSULES[name]
        out.append({"name": name, "frame": i, "radius": c.radius, "p0": c.p0, "p1": c.p1})
    out.append(
        {
            "name": "link_6",
            "frame": 5,
            "radius": irb120.FLANGE_DISC_RADIUS,
            "p0": (-irb120.FLANGE_DISC_THICKNESS, 0.0, 0.0),
            "p1": (0.0, 0.0, 0.0),
        }
    )
    b = cell.brush
    neck = max(b.length - b.bristle_length, 0.0)
    out.append(
        {"name": "brush", "frame": 6, "radius": b.radius, "p0": (0, 0, 0), "p1": (0, 0, neck)}
    )
    out.append(
        {
            "name": "bristles",
            "frame": 6,
            "radius": min(b.radius * 0.5, 0.006),
            "p0": (0, 0, neck),
            "p1": (0, 0, b.length),
        }
    )
    return out


def _frame_points(frames: np.ndarray, capsules: Sequence[Mapping[str, Any]]) -> np.ndarray:
    """The same points (N, K, 3) from poses of :data:`FRAME_NAMES` (N, 7, 4, 4), as the page
    computes them (the check of :func:`_tracked_points`)."""
    pts = []
    for c in capsules:
        f = int(c["frame"])
        if f < 0:
            continue
        R, p = frames[:, f, :3, :3], frames[:, f, :3, 3]
        for end in ("p0", "p1"):
            pts.append(R @ np.asarray(c[end], float) + p)
    return np.stack(pts, axis=1)


def _tracked_points(
    dh: np.ndarray, capsules: Sequence[Mapping[str, Any]], unique: bool = False
) -> np.ndarray:
    """Base-frame positions (N, K, 3) of every moving capsule end point (TCP included), from
    the DH frames ``dh`` (6, N, 4, 4): each point is first put in its DH frame (link ``i``
    is DH frame ``i`` times ``dh_i_T_link_i``, the flange is DH frame 6), so no (N, 7, 4, 4)
    array of link poses is built for every sample. ``unique``: each point once (capsules
    that meet share an end point), grouped by frame."""
    dh_T_link = dh_T_link_frames()
    local: list[tuple[int, tuple[float, ...]]] = []
    for c in capsules:
        f = int(c["frame"])
        if f < 0:
            continue
        M = dh_T_link[f] if f < 6 else np.eye(4)
        for end in ("p0", "p1"):
            p = M[:3, :3] @ np.asarray(c[end], float) + M[:3, 3]
            local.append((min(f, 5), tuple(p)))
    if unique:
        local = sorted({(f, tuple(np.round(p, 12))) for f, p in local})
    out = np.empty((dh.shape[1], len(local), 3))
    for f in sorted({f for f, _ in local}):  # one product per frame for all its points
        cols = [k for k, (g, _) in enumerate(local) if g == f]
        P = np.array([local[k][1] for k in cols]).T  # (3, k)
        out[:, cols] = (dh[f][:, :3, :3] @ P).transpose(0, 2, 1) + dh[f][:, None, :3, 3]
    return out


#: Samples per forward-kinematics chunk: its (6, n, 4, 4) frames stay in cache.
_CHUNK = 8192


def _decimated_poses(
    t: np.ndarray,
    q: np.ndarray,
    capsules: Sequence[Mapping[str, Any]],
    cell: Cell,
    marks: Sequence[int],
    tol: float,
    max_gap: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_decimate` of the tracked points of every sample (``marks`` kept) and the
    canvas-frame TCP (N, 3) of every sample.

    Block by block of about :data:`_CHUNK` samples cut at the marks (the intervals between
    marks are independent): forward kinematics, points and their thinning stay in cache,
    and no (N, K, 3) array of all points is ever made (its first touch alone would cost
    more than the thinning).
    """
    from robot.kinematics import fk_batch

    n = len(t)
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    tcp_in_flange = cell.brush.flange_T_tcp[:3, 3]
    bounds = np.array(sorted({0, n - 1, *(int(m) for m in marks if 0 <= m < n)}))
    if len(bounds) == 1:  # a single sample: one block of it
        bounds = np.array([0, 0])
    tcp = np.empty((n, 3))
    keep = [bounds[:1]]
    i = 0
    while i < len(bounds) - 1:
        # The block: from bounds[i] to the farthest bound within _CHUNK samples (one at least).
        j = max(int(np.searchsorted(bounds, bounds[i] + _CHUNK, side="right")) - 1, i + 1)
        s, e = int(bounds[i]), int(bounds[j])
        dh = fk_batch(q[s : e + 1])
        flange_tcp = dh[5][:, :3, :3] @ tcp_in_flange + dh[5][:, :3, 3]
        tcp[s : e + 1] = flange_tcp @ canvas_T_base[:3, :3].T + canvas_T_base[:3, 3]
        pts = _tracked_points(dh, capsules, unique=True)
        local = (bounds[i : j + 1] - s).tolist()
        keep.append(s + _decimate(t[s : e + 1], pts, tol, max_gap, local))
        i = j
    return np.unique(np.concatenate(keep)), tcp


def _decimate(
    t: np.ndarray, pts: np.ndarray, tol: float, max_gap: float, marks: Sequence[int] = ()
) -> np.ndarray:
    """Indices of samples to keep so that linear interpolation in time between kept samples
    stays within ``tol`` of every point ``pts`` (N, K, 3), gaps at most ``max_gap`` [s].

    ``marks`` (and the first and last samples) are always kept. Douglas-Peucker on all the
    intervals between marks at once (:func:`planner.io.decimate.split_keep`).
    """
    n = len(t)
    if n <= 2:
        return np.arange(n)
    bounds = np.array(sorted({0, n - 1, *(int(m) for m in marks if 0 <= m < n)}))
    return split_keep(
        bounds[:-1],
        bounds[1:],
        lerp_distance2(t, pts),
        tol,
        too_long=lambda a, b: t[b] - t[a] > max_gap,
    )


def _paint_runs(stroke: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs ``[start, end)`` of equal ``stroke >= 0``, as (start, end, stroke)."""
    s = np.asarray(stroke).astype(int)
    if len(s) == 0:
        return []
    cuts = np.flatnonzero(np.diff(s) != 0) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [len(s)]])
    return [(int(a), int(b), int(s[a])) for a, b in zip(starts, ends, strict=True) if s[a] >= 0]


# ---------------------------------------------------------------------------------------------
# The embedded document


def _b64(a: np.ndarray, dtype: str = "<f4") -> dict[str, Any]:
    arr = np.ascontiguousarray(np.asarray(a).astype(dtype))
    return {
        "dtype": "i4" if dtype == "<i4" else "f4",
        "shape": list(arr.shape),
        "b64": base64.b64encode(arr.tobytes()).decode("ascii"),
    }


def decode_array(entry: Mapping[str, Any]) -> np.ndarray:
    """An array embedded by :func:`replay_data` (``dtype``, ``shape``, ``b64``) as numpy."""
    dtype = {"f4": "<f4", "i4": "<i4"}[str(entry["dtype"])]
    raw = base64.b64decode(str(entry["b64"]))
    return np.frombuffer(raw, dtype=dtype).reshape([int(k) for k in entry["shape"]])


def _cell_dict(cell: Cell) -> dict[str, Any]:
    """plan.json's cell section, with the canvas pose and size the page draws from."""
    d = cell_to_dict(cell)
    c = cell.canvas
    d["canvas"].update(base_T_canvas=cell.base_T_canvas, width=c.width, height=c.height)
    out: dict[str, Any] = plain(d, _DIGITS)
    return out


def replay_data(
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    *,
    title: str = "",
    options: ReplayOptions | None = None,
) -> dict[str, Any]:
    """The document embedded in ``replay.html`` (format :data:`REPLAY_FORMAT`).

    Keys: ``format``, ``title``, ``duration``, ``frames`` (:data:`FRAME_NAMES`), ``poses``
    (``t`` (n,) and ``m`` (n, 7, 3, 4) float32: rows 0..2 of each ``base_T_frame``),
    ``capsules`` (frame index, radius, end points in the frame), ``paint`` (``t`` (m,),
    ``xy`` (m, 2) canvas-frame TCP, ``runs`` [[start, end, stroke]] into them), ``strokes``
    (points (k, 2) float32, width, color, layer), ``segments`` [[kind, stroke or -1,
    t_start, t_end]] and ``cell``.
    """
    o = options or ReplayOptions()
    t = np.asarray(trajectory.t, float)
    q = np.asarray(trajectory.q, float)
    stroke = np.asarray(trajectory.stroke).astype(int)
    if len(t) == 0:
        raise ValueError("replay of an empty trajectory")
    capsules = _capsules(cell)
    runs = _paint_runs(stroke)
    marks = sorted({k for a, b, _ in runs for k in (a, b - 1)})
    keep, tcp = _decimated_poses(t, q, capsules, cell, marks, o.pose_tolerance, o.max_pose_gap)
    frames = replay_frames(q[keep])  # the embedded poses only

    # The TCP on the canvas while painting: every run at once, its ends kept.
    flat = tcp.copy()
    flat[:, 2] = 0.0
    ra = np.array([a for a, _, _ in runs], dtype=int)
    rb = np.array([b for _, b, _ in runs], dtype=int)
    pidx = (
        split_keep(ra, rb - 1, lerp_distance2(t, flat[:, None, :]), o.paint_tolerance,
                   too_long=lambda a, b: t[b] - t[a] > o.max_paint_gap)
        if runs else np.zeros(0, dtype=int)
    )  # fmt: skip
    lo, hi = np.searchsorted(pidx, ra), np.searchsorted(pidx, rb)
    paint_runs = [[int(x), int(y), s] for x, y, (_, _, s) in zip(lo, hi, runs, strict=True)]

    segments = [
        [g.kind, -1 if g.stroke is None else int(g.stroke), round(g.t_start, 6), round(g.t_end, 6)]
        for g in trajectory.segments
    ]
    return {
        "format": REPLAY_FORMAT,
        "title": title,
        "duration": float(t[-1]),
        "samples": len(t),
        "frames": list(FRAME_NAMES),
        "poses": {"t": _b64(t[keep]), "m": _b64(frames[:, :, :3, :])},
        "capsules": plain(capsules, _DIGITS),
        "paint": {"t": _b64(t[pidx]), "xy": _b64(tcp[pidx, :2]), "runs": paint_runs},
        "strokes": [
            {
                "points": _b64(s.points),
                "width": round(s.width, 6),
                "color": s.color,
                "layer": s.layer,
            }
            for s in drawing.strokes
        ],
        "segments": segments,
        "cell": _cell_dict(cell),
    }


# ---------------------------------------------------------------------------------------------
# HTML


@functools.cache
def _template() -> str:
    """The page template: ``data/replay.html`` with ``replay.css`` and ``replay.js`` inlined."""
    files = resources.files("planner.view").joinpath("data")
    text = {n: files.joinpath(f"replay.{n}").read_text(encoding="utf-8") for n in _PAGE_FILES}
    return (
        text["html"]
        .replace("__PAINTPLAN_CSS__", text["css"])
        .replace("__PAINTPLAN_JS__", text["js"])
    )


def render_replay(data: Mapping[str, Any]) -> str:
    """The page: the template with ``data`` embedded as JSON (``</`` escaped)."""
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    title = html.escape(str(data.get("title") or "plan"))
    return _template().replace("__PAINTPLAN_TITLE__", title).replace("__PAINTPLAN_DATA__", payload)


def write_replay_arrays(
    path: str | os.PathLike[str],
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    *,
    title: str = "",
    options: ReplayOptions | None = None,
) -> Path:
    """Write ``replay.html`` for an in-memory plan (atomically); returns its path."""
    p = Path(path)
    data = replay_data(trajectory, drawing, cell, title=title, options=options)
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(p, render_replay(data).encode("utf-8"))
    return p


def replay_writer(
    trajectory: Trajectory, drawing: Drawing, cell: Cell, *, title: str = ""
) -> Callable[[Path], None]:
    """A ``writer(path)`` for :func:`planner.io.export.write_plan_folder`'s ``extra_files``."""

    def write(path: Path) -> None:
        write_replay_arrays(path, trajectory, drawing, cell, title=title)

    return write


def write_replay(
    plan_dir: str | os.PathLike[str],
    path: str | os.PathLike[str] | None = None,
    *,
    options: ReplayOptions | None = None,
) -> Path:
    """Write ``replay.html`` for a plan folder (default: ``PLAN_DIR/replay.html``).

    Reads plan.json (cell, strokes, segments) and trajectory.npz when present, else
    trajectory.csv.

    Raises:
        PlanFormatError: the folder or one of its files is missing or malformed.
    """
    from planner.io.cell import cell_from_plan
    from planner.io.export import read_plan_folder
    from planner.io.plan import drawing_from_plan, read_plan_json, segments_from_plan
    from planner.io.trajectory import read_trajectory_npz

    d = Path(plan_dir)
    if (d / "trajectory.npz").is_file():
        plan = read_plan_json(d / "plan.json")
        trajectory = replace(
            read_trajectory_npz(d / "trajectory.npz"), segments=segments_from_plan(plan)
        )
    else:
        plan, trajectory = read_plan_folder(d)
    name = d.resolve().name
    source = plan.get("settings", {}).get("input")
    title = f"{name} ({source})" if source else name
    out = Path(path) if path is not None else d / "replay.html"
    return write_replay_arrays(
        out,
        trajectory,
        drawing_from_plan(plan),
        cell_from_plan(plan),
        title=title,
        options=options,
    )


def read_replay_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The document embedded in a ``replay.html`` (arrays still encoded; see
    :func:`decode_array`)."""
    text = Path(path).read_text(encoding="utf-8")
    m = re.search(
        rf'<script type="application/json" id="{_DATA_ID}">(.*?)</script>', text, flags=re.S
    )
    if m is None:
        raise PlanFormatError(f"{path}: no embedded replay data")
    data: dict[str, Any] = json.loads(m.group(1))
    if data.get("format") != REPLAY_FORMAT:
        raise PlanFormatError(f"{path}: format must be {REPLAY_FORMAT!r}")
    return data
