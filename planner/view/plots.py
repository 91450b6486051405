"""Plots of a timed trajectory (the thesis' scope plots) and 3-D views of the arm in its cell.

matplotlib is imported inside the functions and drives a figure on its Agg canvas directly
(no pyplot, no global backend state). Files are written atomically: a temporary file in the
same folder, then ``os.replace`` (:func:`strokes.io.atomic_write_bytes`).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.types import Trajectory
from robot import irb120
from robot.cell import Cell
from robot.kinematics import fk_all
from robot.model import RobotModel
from strokes.io import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_arm_3d", "plot_joints"]

#: Most points drawn per curve; longer series are reduced to a min/max envelope per bucket
#: (a scope's peak-detect mode), so limit violations stay visible. 3,000 buckets are still
#: about 7 per pixel column of a panel of the default 1500-pixel-wide figure, so the line
#: looks the same as with every sample.
MAX_PLOT_POINTS = 6000
PAINT_SHADE = "#ffd54f"


def _new_figure(figsize: tuple[float, float], dpi: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically (temp file in the same folder)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)
    return atomic_write_bytes(Path(path), buf.getvalue())


def _envelope(t: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Min/max per bucket of ``y`` (N, k) when N > max_points, else the data itself: each
    bucket becomes two points at its middle time, its minimum then its maximum."""
    n = len(t)
    if n <= max_points:
        return t, y
    size = -(-n // (max_points // 2))
    starts = np.arange(0, n, size)
    ends = np.minimum(starts + size - 1, n - 1)
    tt = np.repeat((t[starts] + t[ends]) / 2, 2)
    lo, hi = np.minimum.reduceat(y, starts, axis=0), np.maximum.reduceat(y, starts, axis=0)
    yy = np.stack([lo, hi], axis=1).reshape(2 * len(starts), -1)
    return tt, yy


def paint_spans(traj: Trajectory, merge: float = 0.0) -> np.ndarray:
    """``[t_start, t_end]`` rows (k, 2) of the paint segments, sorted, overlapping ones and
    those less than ``merge`` [s] apart joined."""
    spans = sorted((s.t_start, s.t_end) for s in traj.segments if s.kind == "paint")
    out: list[list[float]] = []
    for a, b in spans:
        if out and a - out[-1][1] <= merge:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return np.array(out, dtype=float).reshape(-1, 2)


def plot_joints(
    traj: Trajectory,
    path: str | Path,
    robot: RobotModel | None = None,
    dpi: float = 100.0,
    figsize: tuple[float, float] = (15.0, 15.0),
) -> Path:
    """Joint position [deg], velocity [deg/s] and torque [N m] over time, one row per joint
    (6 x 3 panels), limits as dashed lines, paint segments shaded. Writes ``path`` (PNG).

    Torque limits come from ``robot`` (its model) when given, else ``irb120.TORQUE_LIMITS``.
    The image is ``figsize * dpi`` pixels.
    """
    fig = _new_figure(figsize, dpi)
    axes = fig.subplots(6, 3, sharex=True, squeeze=False)
    tau_lim = np.asarray(robot.model.effortLimit) if robot is not None else irb120.TORQUE_LIMITS
    deg = 180.0 / np.pi
    columns: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = [
        ("position [deg]", traj.q * deg, irb120.POSITION_LIMITS[:, 0] * deg,
         irb120.POSITION_LIMITS[:, 1] * deg),
        ("velocity [deg/s]", traj.qd * deg, -irb120.VELOCITY_LIMITS * deg,
         irb120.VELOCITY_LIMITS * deg),
        ("torque [N m]", traj.tau, -tau_lim, tau_lim),
    ]  # fmt: skip
    # The shading: one rectangle per paint segment, segments closer than a tenth of a pixel
    # merged (a fill_between over the samples made ~2,000 polygons per panel out of masked
    # arrays: seconds for a 20-minute plan).
    px = float(traj.duration) / max(figsize[0] * dpi / 3.0, 1.0)  # seconds per pixel
    spans = paint_spans(traj, merge=0.1 * px)
    for c, (label, data, lo, hi) in enumerate(columns):
        t_plot, y_plot = _envelope(traj.t, data, MAX_PLOT_POINTS)
        for j in range(6):
            ax = axes[j, c]
            if len(spans):
                ax.broken_barh(
                    [(a, b - a) for a, b in spans],
                    (0.0, 1.0),
                    transform=ax.get_xaxis_transform(),
                    facecolor=PAINT_SHADE,
                    alpha=0.35,
                    linewidth=0,
                )
            ax.plot(t_plot, y_plot[:, j], color="C0", linewidth=0.8)
            for limit in (lo[j], hi[j]):
                ax.axhline(limit, color="C3", linestyle="--", linewidth=0.8)
            span = hi[j] - lo[j]
            if c == 0:
                # Position ranges are wide: zoom on the motion (limits shown when near) and
                # print the range.
                y0, y1 = float(np.min(data[:, j])), float(np.max(data[:, j]))
                margin = 0.1 * max(y1 - y0, 0.02 * span)
                ax.set_ylim(
                    max(lo[j] - 0.05 * span, y0 - margin), min(hi[j] + 0.05 * span, y1 + margin)
                )
                ax.text(
                    0.01, 0.03, f"limits {lo[j]:.0f} .. {hi[j]:.0f}", transform=ax.transAxes,
                    fontsize="x-small", color="C3",
                )  # fmt: skip
            else:
                ax.set_ylim(lo[j] - 0.1 * span / 2, hi[j] + 0.1 * span / 2)
            ax.grid(True, linewidth=0.3)
            if j == 0:
                ax.set_title(label)
            if c == 0:
                ax.set_ylabel(f"joint {j + 1}")
        axes[5, c].set_xlabel("t [s]")
    fig.suptitle(
        f"{len(traj)} samples, {traj.duration:.2f} s (paint segments shaded, limits dashed)"
    )
    # Fixed margins in inches (the fonts are in points, so they fit any figure size) instead
    # of tight_layout, which draws the whole figure once more only to measure it.
    w, h = figsize
    fig.subplots_adjust(
        left=0.8 / w, right=1.0 - 0.15 / w, bottom=0.55 / h, top=1.0 - 0.7 / h,
        wspace=0.75 / ((w - 0.95) / 3), hspace=0.25 / ((h - 1.25) / 6),
    )  # fmt: skip
    return _save(fig, path)


def _transform(T: np.ndarray, p: Sequence[float] | np.ndarray) -> np.ndarray:
    return T[:3, :3] @ np.asarray(p, dtype=float) + T[:3, 3]


def plot_arm_3d(
    robot: RobotModel,
    cell: Cell,
    q_list: Sequence[np.ndarray],
    path: str | Path,
    dpi: float = 100.0,
    figsize: tuple[float, float] = (8.0, 8.0),
    elev: float = 25.0,
    azim: float = -60.0,
) -> Path:
    """3-D view of the arm at each configuration in ``q_list`` [rad]: link-frame origins as
    a stick figure, collision capsules as thick translucent lines, the brush, and the cell's
    canvas, table top and pots. Writes ``path`` (PNG, ``figsize * dpi`` pixels)."""
    fig = _new_figure(figsize, dpi)
    ax: Any = fig.add_subplot(projection="3d")
    names = list(irb120.LINK_NAMES)
    frames = [*robot.link_ids, robot.flange_id, robot.tcp_id]
    pts_all: list[np.ndarray] = []
    for k, q in enumerate(q_list):
        color = f"C{k % 10}"
        poses = fk_all(robot, np.asarray(q, dtype=float), frames)
        origins = np.array([T[:3, 3] for T in poses])
        ax.plot(*origins.T, "-o", color=color, markersize=3, linewidth=1.5, label=f"q[{k}]")
        for name, cap in irb120.LINK_CAPSULES.items():
            T = poses[names.index(name)]
            seg = np.array([_transform(T, cap.p0), _transform(T, cap.p1)])
            # linewidth in points ~ capsule diameter at this figure scale (visual only)
            ax.plot(
                *seg.T, color=color, alpha=0.25, linewidth=cap.radius * 120, solid_capstyle="round"
            )
        b0, b1 = cell.brush.capsule_segment
        flange = poses[-2]
        brush = np.array([_transform(flange, b0), poses[-1][:3, 3]])
        ax.plot(*brush.T, color="k", linewidth=2.0)
        ax.plot(*_transform(flange, b1)[:, None], ".", color="k")
        pts_all.append(origins)
    # canvas
    c = cell.canvas
    corners = np.array([[0, 0, 0], [c.width, 0, 0], [c.width, c.height, 0], [0, c.height, 0]])
    canvas = np.array([_transform(c.base_T_canvas, p) for p in corners])
    ring = np.vstack([canvas, canvas[:1]])
    ax.plot(*ring.T, color="C2", linewidth=1.5)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection([canvas], facecolor="#e8f5e9", alpha=0.6))
    # table top
    tc, ts = np.asarray(cell.table.center), np.asarray(cell.table.size)
    z_top = tc[2] + ts[2] / 2
    x0, x1, y0, y1 = tc[0] - ts[0] / 2, tc[0] + ts[0] / 2, tc[1] - ts[1] / 2, tc[1] + ts[1] / 2
    table = np.array([[x0, y0, z_top], [x1, y0, z_top], [x1, y1, z_top], [x0, y1, z_top]])
    ax.add_collection3d(Poly3DCollection([table], facecolor="#d7ccc8", alpha=0.3))
    ax.plot(*np.vstack([table, table[:1]]).T, color="#8d6e63", linewidth=0.8)
    # pots
    u = np.linspace(0, 2 * np.pi, 33)
    for pot in cell.pots:
        rim = pot.rim_center
        ax.plot(rim[0] + pot.radius * np.cos(u), rim[1] + pot.radius * np.sin(u),
                np.full_like(u, rim[2]), color="0.4", linewidth=0.8)  # fmt: skip
    # equal axes around the arm and the canvas
    pts = np.vstack([*pts_all, canvas, [[0.0, 0.0, 0.0]]])
    centre = (pts.max(0) + pts.min(0)) / 2
    half = float((pts.max(0) - pts.min(0)).max()) / 2 + 0.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(z_top, centre[2] - half), max(z_top, centre[2] - half) + 2 * half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=elev, azim=azim)
    if len(q_list) > 1:
        ax.legend(loc="upper left", fontsize="small")
    ax.set_title(f"{irb120.NAME} in cell '{cell.name}'")
    return _save(fig, path)
