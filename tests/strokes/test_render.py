from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import strokes
from strokes import Drawing, Stroke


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
