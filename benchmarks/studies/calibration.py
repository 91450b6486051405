"""``python -m benchmarks.studies.calibration [--quick]``: the calibration's figures, from data made
with known answers.

* canvas pose: points touched on a known pose with 0.05 mm of noise (pendant readings and
  touches), the pose error of the fit (origin [mm], rotation [deg]); three points exactly;
* bowed board: a board bowed +-3 mm touched at a grid of points with noise, the demo
  picture planned and retimed on the calibrated cell, and the press depth of every painting
  sample measured by forward kinematics (``robot.kinematics``) against the TRUE surface,
  beside the same plan on the flat (uncalibrated) cell;
* brush: a photo of the test sheet rendered from a known width model (slanted in
  perspective, uneven light, blur, noise), the fitted model's error over the brush's depth
  range; the same with one stroke missing and one smudged (left out, and said so);
* bad data: refused in one line with exit 2, the cell file untouched.

The generators here are the tests' too (tests/planner/calibrate).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage
from scipy.spatial.transform import Rotation
from skimage.transform import ProjectiveTransform

from planner.calibrate.sheet import KEY_LENGTH, KEY_OFFSET, MARK_ARM, MARK_WIDTH, BrushSheet
from planner.settings import BrushModel

Surface = Callable[[np.ndarray], np.ndarray]

#: A pose of the default table canvas, moved and tilted a little (as a real board lies).
TRUE_RPY = (0.6, -0.4, -88.5)
TRUE_ORIGIN = (0.252, 0.146, 0.0071)
#: Noise of a touched point: the pendant's reading and the touch, per axis [m].
NOISE = 0.05e-3
#: The true brush the synthetic sheet is painted with.
TRUE_BRUSH = BrushModel(tip_width=0.0013, slope=0.75, max_depth=0.006)


def true_pose(
    rpy: tuple[float, float, float] = TRUE_RPY,
    origin: tuple[float, float, float] = TRUE_ORIGIN,
) -> np.ndarray:
    """``base_T_canvas`` (4x4) from fixed-axis ``rpy`` [deg] and ``origin`` [m]."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
    T[:3, 3] = origin
    return T


def bowed(width: float, height: float, amplitude: float = 0.003) -> Surface:
    """A board bowed along its length and twisted a little, ``|h| <= amplitude`` [m] over
    ``width`` x ``height`` [m], with a ripple (0.02 mm, 40 mm long) no polynomial of low
    degree follows: ``h = a (0.75 (2u^2 - 1) + 0.2 u v + 0.05 v^3) + ripple``."""

    def h(xy: np.ndarray) -> np.ndarray:
        u = (2 * xy[:, 0] - width) / width
        v = (2 * xy[:, 1] - height) / height
        ripple = 0.02e-3 * np.sin(2 * np.pi * xy[:, 0] / 0.04) * np.cos(2 * np.pi * xy[:, 1] / 0.04)
        return amplitude * (0.75 * (2 * u * u - 1) + 0.2 * u * v + 0.05 * v**3) + ripple

    return h


def grid(width: float, height: float, nx: int, ny: int, inset: float = 0.01) -> np.ndarray:
    """``nx`` x ``ny`` canvas points [m] spread over the canvas, ``inset`` from its edges."""
    gx, gy = np.meshgrid(
        np.linspace(inset, width - inset, nx), np.linspace(inset, height - inset, ny)
    )
    return np.column_stack([gx.ravel(), gy.ravel()])


def touch(
    base_T_canvas: np.ndarray,
    xy: np.ndarray,
    surface: Surface | None = None,
    noise: float = NOISE,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """TCP positions (n, 3) [m] read with the tip touching the (true) surface at ``xy``:
    ``base_T_canvas (x, y, h(x, y))`` plus ``noise`` [m] per axis (seeded ``rng``)."""
    rng = rng or np.random.default_rng(0)
    z = np.zeros(len(xy)) if surface is None else surface(xy)
    p = np.column_stack([xy, z]) @ base_T_canvas[:3, :3].T + base_T_canvas[:3, 3]
    return p + rng.normal(0.0, noise, p.shape)


def points_csv(xy: np.ndarray, base: np.ndarray) -> str:
    """A points file (mm) of canvas points ``xy`` and TCP positions ``base`` [m]."""
    lines = ["canvas_x_mm,canvas_y_mm,base_x_mm,base_y_mm,base_z_mm"]
    for (x, y), (bx, by, bz) in zip(xy * 1e3, base * 1e3, strict=True):
        lines.append(f"{x:.3f},{y:.3f},{bx:.4f},{by:.4f},{bz:.4f}")
    return "\n".join(lines) + "\n"


def pose_error(T_fit: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(origin distance [m], rotation angle [deg]) between two poses."""
    d = float(np.linalg.norm(T_fit[:3, 3] - T_true[:3, 3]))
    a = Rotation.from_matrix(T_fit[:3, :3].T @ T_true[:3, :3]).magnitude()
    return d, math.degrees(a)


# ---------------------------------------------------------------------------------------------
# A photo of the brush test sheet


@dataclass(frozen=True)
class Photo:
    """How the synthetic photo is taken: the sheet's corners in the picture (column, row)
    [px], counter-clockwise from the canvas origin's; blur [px]; noise (grey levels 0..1);
    light falling off by ``shade`` across the picture."""

    shape: tuple[int, int] = (1700, 2300)
    corners: tuple[tuple[float, float], ...] = (
        (260.0, 1560.0), (2080.0, 1640.0), (1990.0, 170.0), (330.0, 250.0),
    )  # fmt: skip
    blur: float = 1.2
    noise: float = 0.02
    shade: float = 0.12
    paper: float = 0.9
    ink: float = 0.12


def _capsules(
    tf: ProjectiveTransform,
    shape: tuple[int, int],
    segments: list[tuple[np.ndarray, np.ndarray, float]],
    px: float,
) -> np.ndarray:
    """Coverage in [0, 1] of round-capped segments ``(a, b, width)`` (canvas [mm]) in a
    picture of ``shape`` through ``tf`` (canvas [mm] -> picture), anti-aliased over
    ``px`` [mm]: each segment over the picture window of its bounding box."""
    cov = np.zeros(shape)
    for a, b, w in segments:
        lo, hi = np.minimum(a, b) - w, np.maximum(a, b) + w
        box = tf(np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]))
        c0, r0 = np.maximum(np.floor(box.min(axis=0)).astype(int), 0)
        c1, r1 = np.minimum(np.ceil(box.max(axis=0)).astype(int) + 1, [shape[1], shape[0]])
        if c0 >= c1 or r0 >= r1:
            continue
        cols, rows = np.meshgrid(np.arange(c0, c1, dtype=float), np.arange(r0, r1, dtype=float))
        p = tf.inverse(np.column_stack([cols.ravel(), rows.ravel()]))
        ab = b - a
        t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        d = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
        c = np.clip(0.5 + (w / 2 - d) / px, 0.0, 1.0).reshape(cols.shape)
        cov[r0:r1, c0:c1] = np.maximum(cov[r0:r1, c0:c1], c)
    return cov


def render_sheet(
    sheet: BrushSheet,
    brush: BrushModel = TRUE_BRUSH,
    photo: Photo | None = None,
    missing: tuple[int, ...] = (),
    smudged: tuple[int, ...] = (),
    seed: int = 0,
) -> np.ndarray:
    """A grey photo (values in [0, 1], y down) of the sheet painted by ``brush``: every
    test stroke at ``brush``'s width for its depth (round caps), the crosses and the key;
    the strokes in ``missing`` not painted, those in ``smudged`` with a blot of paint
    dragged across their middle."""
    ph = photo or Photo()
    rng = np.random.default_rng(seed)
    h, w = ph.shape
    corners = np.array([[0, 0], [sheet.width, 0], [sheet.width, sheet.height], [0, sheet.height]])
    tf = ProjectiveTransform.from_estimate(corners * 1e3, np.array(ph.corners))
    cols, rows = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    px = float(np.sqrt(sheet.width * sheet.height) * 1e3 / np.sqrt(_area(np.array(ph.corners))))
    segs: list[tuple[np.ndarray, np.ndarray, float]] = []
    mw = MARK_WIDTH * 1e3
    for c in sheet.marks * 1e3:
        for d in ((1.0, 0.0), (0.0, 1.0)):
            arm = MARK_ARM * 1e3 * np.array(d)
            segs.append((c - arm, c + arm, mw))
    k0 = sheet.marks[0] * 1e3 + [KEY_OFFSET * 1e3, 0.0]
    segs.append((k0, k0 + [KEY_LENGTH * 1e3, 0.0], mw))
    for i, s in enumerate(sheet.strokes):
        if i in missing:
            continue
        segs.append(
            (np.array(s.start) * 1e3, np.array(s.end) * 1e3, brush.width_at_depth(s.depth) * 1e3)
        )
    for i in smudged:
        s = sheet.strokes[i]
        mid = (np.array(s.start) + np.array(s.end)) * 500.0
        segs.append((mid + [-2.0, -1.0], mid + [3.0, 6.0], 3.5))  # paint dragged off the stroke
    cov = _capsules(tf, (h, w), segs, px)
    light = 1.0 - ph.shade * (cols / w) - 0.5 * ph.shade * (rows / h)
    grey = light * (ph.paper * (1.0 - cov) + ph.ink * cov)
    mask = Image.new("1", (w, h), 0)
    ImageDraw.Draw(mask).polygon([tuple(p) for p in tf(corners * 1e3)], fill=1)
    inside = np.asarray(mask, dtype=bool)
    grey[~inside] = 0.35 * light[~inside]  # the table around the sheet
    grey = ndimage.gaussian_filter(grey, ph.blur)
    return np.clip(grey + rng.normal(0.0, ph.noise, grey.shape), 0.0, 1.0)


def _area(quad: np.ndarray) -> float:
    a, b = quad[2] - quad[0], quad[3] - quad[1]
    return 0.5 * abs(float(a[0] * b[1] - a[1] * b[0]))


def model_error(fitted: BrushModel, true: BrushModel = TRUE_BRUSH, samples: int = 61) -> float:
    """Largest ``|w_fit(d) - w_true(d)|`` [m] over the depths ``0..true.max_depth``."""
    d = np.linspace(0.0, true.max_depth, samples)
    return float(np.abs(fitted.widths_at_depths(d) - true.widths_at_depths(d)).max())


# ---------------------------------------------------------------------------------------------
# Painting a bowed board


@dataclass(frozen=True)
class DepthFigures:
    """Press depth of the painting samples against the true surface.

    Attributes:
        max_error: largest ``|depth - intended|`` over the paint segments' samples [m].
        samples: paint samples measured; ``valid``: the validator's verdict on the plan;
        exported: whether it wrote the plan folder (the figure is then from its CSV).
    """

    max_error: float
    samples: int
    valid: bool
    exported: bool


def press_depths(
    q: np.ndarray,
    t: np.ndarray,
    paint_spans: list[tuple[float, float, int]],
    widths: list[float],
    brush: BrushModel,
    base_T_canvas: np.ndarray,
    surface: Surface,
    flange_T_tcp: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth below the TRUE surface of the tip at each paint sample and the depth its
    stroke asks for [m], by forward kinematics (``robot.kinematics.fk_batch``, the DH
    product) of the joint samples ``q`` at times ``t`` inside ``paint_spans``
    ``(t_start, t_end, stroke)``."""
    from robot.kinematics import fk_batch

    pick = np.zeros(len(t), dtype=bool)
    want = np.zeros(len(t))
    for t0, t1, stroke in paint_spans:
        inside = (t >= t0) & (t <= t1)
        pick |= inside
        want[inside] = brush.depth_for_width(widths[stroke])
    tip = (fk_batch(q[pick])[5] @ flange_T_tcp)[:, :3, 3]
    local = (tip - base_T_canvas[:3, 3]) @ base_T_canvas[:3, :3]
    return surface(local[:, :2]) - local[:, 2], want[pick]


def bowed_board(
    nx: int = 4, ny: int = 4, seed: int = 0, drawing_path: Path | None = None
) -> dict[str, DepthFigures]:
    """The demo picture (or ``drawing_path``) on a board bowed +-3 mm, touched at an
    ``nx`` x ``ny`` grid with :data:`NOISE`: planned and retimed by the normal pipeline
    (``planner.pipeline.run``) on the calibrated cell and on the same cell without its
    surface (the plane alone), each sample's depth measured against the true surface."""
    from planner.calibrate import calibrate_canvas
    from planner.job import PlanJob
    from planner.pipeline import run
    from planner.settings import PlanSettings
    from robot.surface import CanvasSurface

    T = true_pose()
    width, height = 0.297, 0.210
    h = bowed(width, height)
    xy = grid(width, height, nx, ny)
    out: dict[str, DepthFigures] = {}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "points.csv").write_text(
            points_csv(xy, touch(T, xy, h, rng=np.random.default_rng(seed)))
        )
        cell = calibrate_canvas(d / "points.csv", d / "cell.toml").cell
        for name, c in (("surface", cell), ("plane", replace(cell, surface=CanvasSurface()))):
            job = PlanJob(
                drawing_path, d / name, c, plan=PlanSettings(brush=BrushModel.for_cell(c))
            )
            res = run(job)
            tr = res.trajectory
            if res.out is not None:  # measured from the exported trajectory.csv
                from planner.io.trajectory import read_trajectory_csv

                tr = replace(read_trajectory_csv(res.out / "trajectory.csv"), segments=tr.segments)
            spans = [
                (s.t_start, s.t_end, int(s.stroke))
                for s in tr.segments
                if s.kind == "paint" and s.stroke is not None
            ]
            widths = [s.width for s in res.drawing.strokes]
            depth, want = press_depths(
                tr.q, tr.t, spans, widths, res.plan.settings.brush, T, h, c.brush.flange_T_tcp
            )
            err = float(np.abs(depth - want).max())
            out[name] = DepthFigures(err, len(depth), res.report.ok, res.out is not None)
    return out


def canvas_pose_figures(trials: int = 50) -> dict[str, tuple[float, float, float, float]]:
    """Pose error over ``trials`` seeds on a flat board, (median, worst) of the origin [m]
    and of the rotation [deg]: three points without noise, then four corners, a 3 x 3 and
    a 4 x 4 grid with :data:`NOISE`."""
    from planner.calibrate.canvas import CanvasPoints, fit_canvas

    T = true_pose()
    width, height = 0.297, 0.210
    layouts = {
        "3 points exact": (np.array([[0.0, 0.0], [width, 0.0], [0.0, height]]), 0.0),
        "4 corners, 0.05 mm noise": (grid(width, height, 2, 2), NOISE),
        "3 x 3 grid, 0.05 mm noise": (grid(width, height, 3, 3), NOISE),
        "4 x 4 grid, 0.05 mm noise": (grid(width, height, 4, 4), NOISE),
    }
    out = {}
    for name, (xy, noise) in layouts.items():
        errors = []
        for seed in range(trials):
            base = touch(T, xy, noise=noise, rng=np.random.default_rng(seed))
            fit = fit_canvas(CanvasPoints(xy, base, tuple(range(len(xy)))), width, height)
            errors.append(pose_error(fit.base_T_canvas, T))
        e = np.array(errors)
        out[name] = (
            float(np.median(e[:, 0])), float(e[:, 0].max()),
            float(np.median(e[:, 1])), float(e[:, 1].max()),
        )  # fmt: skip
    return out


def brush_figures(seeds: int = 3) -> dict[str, tuple[float, str]]:
    """Worst model error [m] over ``seeds`` photos of the sheet, clean and with stroke 5
    missing and stroke 10 smudged, with what was left out."""
    from planner.calibrate.brushfit import fit_brush
    from planner.calibrate.scan import measure
    from planner.calibrate.sheet import brush_sheet

    sheet = brush_sheet(0.297, 0.210, TRUE_BRUSH.max_depth)
    widest = 1.5 * BrushModel().width_at_depth(0.006)
    out = {}
    for name, missing, smudged in (("clean", (), ()), ("5 missing, 10 smudged", (4,), (9,))):
        worst, left = 0.0, ""
        for seed in range(seeds):
            grey = render_sheet(sheet, missing=missing, smudged=smudged, seed=seed)
            fit = fit_brush(measure(grey, sheet, widest).strokes, TRUE_BRUSH.max_depth)
            worst = max(worst, model_error(fit.model))
            left = "; ".join(f"{i + 1}: {r}" for i, _, r in fit.left_out) or "none"
        out[name] = (worst, left)
    return out


def run_all(quick: bool = False) -> bool:
    """Print every figure; True when each is within its bound."""
    ok = True
    trials = 10 if quick else 50
    print(f"canvas pose, {trials} trials: origin error median / worst, rotation median / worst")
    for name, (d50, d, a50, a) in canvas_pose_figures(trials).items():
        # The bound (0.1 mm, 0.05 deg) holds from nine points; fewer are shown as they are.
        good = (d <= 1e-4 and a <= 0.05) if "grid" in name or "exact" in name else True
        ok &= good
        print(
            f"  {name:28s} {d50 * 1e3:.3g} / {d * 1e3:.3g} mm  {a50:.3g} / {a:.3g} deg"
            f"  {'' if good else 'FAILED'}"
        )
    print("bowed board +-3 mm, 4 x 4 points: press depth vs the true surface (demo picture)")
    for name, f in bowed_board().items():
        good = f.max_error <= 0.2e-3 if name == "surface" else True
        ok &= good
        source = "trajectory.csv" if f.exported else "retimed trajectory (not exported)"
        print(
            f"  {name:8s} max |depth error| {f.max_error * 1e3:6.3f} mm over {f.samples} paint "
            f"samples; validator {'ok' if f.valid else 'rejects'}; from the {source}"
        )
    print("brush model from a synthetic photo: worst |w_fit - w_true| over 0..6 mm")
    for name, (e, left) in brush_figures(1 if quick else 3).items():
        good = e <= 0.1e-3
        ok &= good
        print(f"  {name:22s} {e * 1e3:6.3f} mm  left out: {left}")
    print("bad calibration data: exit code, the one line, the cell file untouched")
    for name, (code, line, untouched) in bad_data_figures().items():
        good = code == 2 and untouched and line.startswith("paintplan: error: ")
        ok &= good
        print(f"  {name:12s} exit {code}, untouched {untouched}: {line}")
    return ok


def bad_data_figures() -> dict[str, tuple[int, str, bool]]:
    """``paintplan calibrate canvas`` on bad points, updating a cell file in place: (exit
    code, the stderr line (or lines, joined), whether the cell file is byte-identical)."""
    import contextlib
    import io

    from planner.cli.main import main as cli
    from robot.cell_file import default_cell_toml

    T = true_pose()
    width, height = 0.297, 0.210
    xy = grid(width, height, 3, 3)
    good = touch(T, xy)
    typo = good.copy()
    typo[4, 1] += 0.003
    line = xy[:, :1] @ np.array([[1.0, 0.0]])
    cases = {
        "mistyped": points_csv(xy, typo),
        "collinear": points_csv(line, touch(T, line)),
        "out of reach": points_csv(xy, touch(true_pose(origin=(1.2, 0.0, 0.0)), xy)),
        "mirrored": points_csv(xy[:, ::-1], good),
        "bowed, few": points_csv(xy[:6], touch(T, xy[:6], bowed(width, height))),
        "not a number": points_csv(xy, good).replace("10.000,", "ten,", 1),
    }
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        cell = Path(tmp) / "cell.toml"
        cell.write_text(default_cell_toml())
        before = cell.read_bytes()
        for name, content in cases.items():
            pts = Path(tmp) / "points.csv"
            pts.write_text(content)
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = cli(
                    ["calibrate", "canvas", str(pts), "-o", str(cell), "--config", str(cell)]
                )
            text = " | ".join(err.getvalue().strip().splitlines())
            out[name] = (code, text, cell.read_bytes() == before)
    return out


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - a script
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer trials")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    ok = run_all(quick=args.quick)
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0 if ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
