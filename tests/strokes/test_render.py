import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import strokes
from strokes import Drawing, Stroke
from strokes.canvas import to_linear


def test_render_footprint_and_y_up() -> None:
    # a 2 mm wide red stroke near the canvas bottom, 10 px per mm
    d = Drawing(0.1, 0.05, (Stroke([[0.02, 0.01], [0.08, 0.01]], 0.002, "#ff0000"),))
    image = np.asarray(strokes.render(d, px_per_m=10_000))
    assert image.shape == (500, 1000, 3)
    row = 500 - 100  # y = 10 mm from the bottom
    assert tuple(image[row, 500]) == (255, 0, 0)
    assert tuple(image[row - 8, 500]) == (255, 0, 0)  # within the 1 mm radius
    assert tuple(image[row - 13, 500]) == (255, 255, 255)
    assert tuple(image[row, 200 - 8]) == (255, 0, 0)  # round cap
    assert tuple(image[50, 500]) == (255, 255, 255)  # the top stays paper


def test_save_png(tmp_path: Path) -> None:
    d = Drawing(0.1, 0.05, (Stroke([[0.02, 0.01], [0.08, 0.04]], 0.001),))
    path = strokes.save_png(d, tmp_path / "p.png", px_per_m=2000)
    assert Image.open(path).size == (200, 100)


def test_place_picture_matches_placement(square_outline: Path) -> None:
    pic = strokes.read_picture(square_outline)
    placed = strokes.place_picture(pic, (0.297, 0.21), 0.01, px_per_m=1000)
    assert placed.shape == (210, 297, 3)
    d = strokes.load(square_outline, "centerline")
    x0, y0, x1, y1 = d.bounds()
    dark = np.argwhere(placed[:, :, 0] < 0.5)
    # rows are from the top: canvas y = H - row
    assert dark[:, 1].min() / 1000 == pytest.approx(x0, abs=2e-3)
    assert (210 - dark[:, 0].min()) / 1000 == pytest.approx(y1, abs=2e-3)


def test_tone_similarity_prefers_the_right_hatch(grey_ramp: np.ndarray) -> None:
    params = strokes.ModeParams(width=1e-3, spacing=2e-3)
    d = strokes.vectorize(grey_ramp, "hatch", params, strokes.GeometryOptions())
    right = strokes.similarity(d, grey_ramp, metric="tone").score
    wrong = strokes.similarity(d, grey_ramp[:, ::-1], metric="tone").score
    assert right > wrong + 0.15


def test_similarity_metric_checked(square_outline: Path) -> None:
    d = strokes.load(square_outline)
    with pytest.raises(strokes.ModeError):
        strokes.similarity(d, square_outline, metric="vibes")


def _capsule_width(ink: np.ndarray, length_px: float) -> float:
    """Width w [px] of a painted capsule from its area: A = L w + pi w^2 / 4 (``ink``: the
    covered fraction of each pixel)."""
    area = float(np.sum(ink))
    return (-length_px + math.sqrt(length_px**2 + math.pi * area)) / (math.pi / 2)


@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0])
def test_render_paints_the_stroke_width_at_any_angle(angle: float) -> None:
    """A 2 mm stroke at 0.5 mm pixels is 2 mm wide (PIL's lines were 1.8 mm at 30-45 deg,
    leaving gaps between touching hatch lines). Supersampled, so that the covered area is
    not quantised to the pixel lattice (at 45 deg, rows of pixel centres are 0.35 px
    apart across the line)."""
    a = math.radians(angle)
    centre = np.array([0.05, 0.04])
    half = 0.03 * np.array([math.cos(a), math.sin(a)])
    d = Drawing(0.1, 0.08, (Stroke(np.array([centre - half, centre + half]), 0.002),))
    image = np.asarray(strokes.render(d, px_per_m=2000, supersample=4), dtype=float)
    ink = 1.0 - to_linear(image[:, :, 0] / 255)  # averaged in linear light: 1 - coverage
    assert _capsule_width(ink, 0.06 * 2000) / 2000 == pytest.approx(0.002, rel=0.02)


def test_touching_parallel_strokes_leave_no_gap() -> None:
    """Diagonal 2 mm lines 2 mm apart cover the band between the outer ones solid."""
    n = np.array([-1.0, 1.0]) / math.sqrt(2)
    lines = tuple(
        Stroke(np.array([[0.02, 0.02], [0.08, 0.08]]) + k * 0.002 * n, 0.002) for k in range(-5, 6)
    )
    ink = np.asarray(strokes.render(Drawing(0.1, 0.1, lines), px_per_m=2000))[:, :, 0] < 128
    rows, cols = np.mgrid[0:200, 0:200]
    x, y = (cols + 0.5) / 2000, 0.1 - (rows + 0.5) / 2000
    band = (np.abs(x - y) / math.sqrt(2) < 0.0105) & (np.abs(x + y - 0.1) < 0.05)
    assert ink[band].all()


def test_trajectory_painting_has_the_stroke_width() -> None:
    """One known 2 mm stroke, planned and timed on the default cell: the preview's painting
    of the trajectory and the stroke's rendering are both 2 mm wide and cover the same
    pixels (the preview once painted 2.5 mm: PIL's ellipse box is inclusive)."""
    from planner.path.plan import plan_drawing
    from planner.retime import retime
    from planner.settings import BrushModel
    from planner.view.preview import painted_image
    from robot.cell import default_cell
    from robot.model import RobotModel

    cell = default_cell()
    w, h = cell.canvas.width, cell.canvas.height
    start, end = np.array([0.4 * w, 0.4 * h]), np.array([0.4 * w + 0.05, 0.4 * h + 0.0289])
    drawing = Drawing(w, h, (Stroke(np.array([start, end]), 0.002),))
    trajectory = retime(plan_drawing(drawing, cell), RobotModel.for_cell(cell))
    length_px = float(np.linalg.norm(end - start)) * 2000
    painted = np.asarray(painted_image(trajectory, drawing, cell, BrushModel()))[:, :, 0] < 128
    rendered = np.asarray(strokes.render(drawing, px_per_m=2000))[:, :, 0] < 128
    assert _capsule_width(painted, length_px) / 2000 == pytest.approx(0.002, rel=0.03)
    assert _capsule_width(rendered, length_px) / 2000 == pytest.approx(0.002, rel=0.03)
    assert (painted ^ rendered).sum() <= 0.03 * rendered.sum()
