"""Plots are written atomically, decode as PNGs of the requested size, and are not blank."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmarks.micro.retime import plan_from_strokes, robot_for
from planner.retime import retime
from planner.types import SegmentTiming, Trajectory
from planner.view.plots import (
    MAX_PLOT_POINTS,
    PAINT_SHADE,
    _envelope,
    paint_spans,
    plot_arm_3d,
    plot_joints,
)
from robot.cell import default_cell, easel_cell


@pytest.fixture(scope="module")
def timed() -> tuple[Trajectory, object, object]:
    cell = default_cell()
    robot = robot_for(cell)
    plan = plan_from_strokes(robot, cell, [np.array([[0.08, 0.06], [0.12, 0.09]])])
    return retime(plan, robot), robot, cell


def _check_png(path: Path, size: tuple[int, int]) -> None:
    assert path.stat().st_size > 10_000
    with Image.open(path) as im:
        im.load()
        assert im.format == "PNG"
        assert im.size == size
        pixels = np.asarray(im.convert("L"), dtype=float)
    assert pixels.std() > 5.0  # something is drawn
    assert not list(path.parent.glob(".*.tmp"))  # no temporary left behind


def test_plot_joints(tmp_path: Path, timed: tuple) -> None:
    traj, robot, _ = timed
    out = plot_joints(traj, tmp_path / "joints.png", robot)
    assert out == tmp_path / "joints.png"
    _check_png(out, (1500, 1500))
    # overwriting an existing file is atomic and keeps a valid image
    plot_joints(traj, out, dpi=50, figsize=(12.0, 10.0))
    _check_png(out, (600, 500))


def test_plot_joints_long_trajectory_is_enveloped(tmp_path: Path) -> None:
    n = 3 * MAX_PLOT_POINTS
    t = np.arange(n) * 0.004
    q = 0.5 * np.sin(np.outer(t, np.arange(1, 7)) * 0.1)
    traj = Trajectory(
        t=t,
        q=q,
        qd=np.gradient(q, t, axis=0),
        qdd=np.zeros_like(q),
        tau=np.zeros_like(q),
        stroke=np.full(n, -1),
        segments=(
            SegmentTiming("travel", None, 0.0, t[n // 2]),
            SegmentTiming("paint", 0, t[n // 2], t[-1]),
        ),
    )
    _check_png(plot_joints(traj, tmp_path / "long.png", dpi=60), (900, 900))


def test_paint_segments_are_shaded(tmp_path: Path) -> None:
    n = 3 * MAX_PLOT_POINTS
    t = np.arange(n) * 0.004
    q = np.zeros((n, 6))
    paint = [
        SegmentTiming("paint", k, t[a], t[a + 400]) for k, a in enumerate(range(0, n - 400, 2000))
    ]
    traj = Trajectory(t, q, q, q, q, np.full(n, -1), tuple(paint))
    out = plot_joints(traj, tmp_path / "shaded.png", dpi=50)
    rgb = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    # The shade blended on white at alpha 0.35.
    shade = np.array([int(PAINT_SHADE[i : i + 2], 16) for i in (1, 3, 5)], dtype=float)
    blended = 255.0 + 0.35 * (shade - 255.0)
    share = np.mean(np.all(np.abs(rgb - blended) <= 3.0, axis=-1))
    assert share > 0.05  # paint is 20 % of the time axis of each of the 18 panels
    spans = paint_spans(traj, merge=0.0)
    assert len(spans) == len(paint)
    assert len(paint_spans(traj, merge=10.0)) == 1  # 8 s gaps merged


def test_envelope_keeps_every_buckets_extremes() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(10_007) * 0.004
    y = rng.normal(size=(10_007, 2))
    tt, yy = _envelope(t, y, 1000)
    assert len(tt) <= 1000 and np.all(np.diff(tt) >= 0)
    size = -(-len(t) // 500)
    for b in range(0, len(t), size):
        lo, hi = y[b : b + size].min(0), y[b : b + size].max(0)
        k = 2 * (b // size)
        np.testing.assert_array_equal(yy[k], lo)
        np.testing.assert_array_equal(yy[k + 1], hi)
    assert len(_envelope(t[:10], y[:10], 1000)[1]) == 10  # a short series: every sample


def test_plot_arm_3d(tmp_path: Path, timed: tuple) -> None:
    traj, robot, cell = timed
    qs = [traj.q[0], traj.q[len(traj) // 2], traj.q[-1]]
    _check_png(plot_arm_3d(robot, cell, qs, tmp_path / "arm.png"), (800, 800))
    easel = easel_cell()
    _check_png(plot_arm_3d(robot, easel, [traj.q[0]], tmp_path / "easel.png", dpi=50), (400, 400))


def test_no_plotting_import_at_module_level() -> None:
    code = "import sys, planner.view.plots; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
