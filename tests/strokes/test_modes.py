"""Each stroke mode on small generated pictures with a known answer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy import ndimage

import strokes
from strokes import Drawing
from strokes.brush import DEFAULT_BRUSH
from strokes.geometry import GeometryOptions
from strokes.modes import ModeParams

NO_SPLIT = dict(max_length=None)


def _inside_margins(d: Drawing, margin: float) -> bool:
    x0, y0, x1, y1 = d.bounds()
    eps = 1e-9
    return (
        x0 >= margin - eps
        and y0 >= margin - eps
        and x1 <= d.width - margin + eps
        and y1 <= d.height - margin + eps
    )


def _square_canvas_corners(margin: float = 0.01) -> tuple[float, float]:
    """Canvas x-extent of pixels 40 and 160 of a 200 px picture fitted on A4."""
    scale = (0.21 - 2 * margin) / 200
    x0 = (0.297 - 200 * scale) / 2
    return x0 + (40 + 0.5) * scale, x0 + (160 + 0.5) * scale


@pytest.mark.parametrize("fixture", ["square_outline", "filled_square"])
def test_outline_square_is_one_closed_loop(fixture: str, request: pytest.FixtureRequest) -> None:
    path: Path = request.getfixturevalue(fixture)
    d = strokes.load(path, "outline", **NO_SPLIT)
    assert len(d) == 1
    s = d.strokes[0]
    assert s.closed
    side = (0.21 - 0.02) / 200 * 120
    assert s.length == pytest.approx(4 * side, rel=0.05)
    lo, hi = _square_canvas_corners()
    x0, y0, x1, y1 = d.bounds()
    assert x0 == pytest.approx(lo, abs=1.5e-3) and x1 == pytest.approx(hi, abs=1.5e-3)
    assert y1 - y0 == pytest.approx(x1 - x0, abs=1e-3)  # square stays square (aspect kept)


def test_outline_thin_line_is_not_doubled(tmp_path: Path) -> None:
    from PIL import Image, ImageDraw

    image = Image.new("L", (200, 200), 255)
    ImageDraw.Draw(image).line([20, 100, 180, 100], fill=0, width=3)
    image.save(tmp_path / "thin.png")
    d = strokes.load(tmp_path / "thin.png", "outline", **NO_SPLIT)
    assert len(d) == 1
    assert d.strokes[0].length == pytest.approx(160 * 0.19 / 200, rel=0.05)


def test_outline_canny_on_photo_like_picture(rng: np.random.Generator) -> None:
    yy, xx = np.mgrid[0:160, 0:160]
    photo = 0.5 + 0.3 * np.sin(xx / 9.0) * np.cos(yy / 13.0) + rng.normal(0, 0.02, xx.shape)
    photo[40:120, 40:120] -= 0.3
    params = ModeParams(options=(("method", "canny"),))
    d = strokes.vectorize(np.clip(photo, 0, 1), "outline", params, GeometryOptions())
    assert len(d) > 3
    assert _inside_margins(d, params.margin)


def test_centerline_of_a_thick_line_is_one_stroke(thick_line: Path) -> None:
    d = strokes.load(thick_line, "centerline", **NO_SPLIT)
    assert len(d) == 1
    s = d.strokes[0]
    scale = 0.19 / 200
    assert s.length == pytest.approx(160 * scale, rel=0.06)
    # along the middle of the line: canvas y of image row 100
    y_mid = 0.105 + (100 - 99.5) * scale * -1
    assert np.all(np.abs(s.points[:, 1] - y_mid) < 1.5 * scale)


def test_centerline_square_outline_is_one_closed_loop(square_outline: Path) -> None:
    d = strokes.load(square_outline, "centerline", **NO_SPLIT)
    assert len(d) == 1 and d.strokes[0].closed


def test_centerline_cross_has_no_spurs(tmp_path: Path) -> None:
    from PIL import Image, ImageDraw

    image = Image.new("L", (200, 200), 255)
    draw = ImageDraw.Draw(image)
    draw.line([20, 100, 180, 100], fill=0, width=5)
    draw.line([100, 20, 100, 180], fill=0, width=5)
    image.save(tmp_path / "cross.png")
    d = strokes.load(tmp_path / "cross.png", "centerline", **NO_SPLIT)
    # a plus sign is two strokes (or up to four arms), and all its ink is covered
    assert 2 <= len(d) <= 4
    assert d.paint_length() == pytest.approx(2 * 160 * 0.19 / 200, rel=0.08)


def test_hatch_density_increases_with_darkness(grey_ramp: np.ndarray) -> None:
    params = ModeParams(width=1e-3, spacing=2e-3, angle=np.pi / 2)  # vertical lines
    d = strokes.vectorize(grey_ramp, "hatch", params, GeometryOptions(max_length=None))
    x0, _, x1, _ = d.bounds()
    bins = np.linspace(0.01, 0.287, 9)
    ink = np.zeros(len(bins) - 1)
    for s in d.strokes:
        # ink length per x bin (vertical and horizontal families alike)
        pts = strokes.geometry.resample(np.asarray(s.points), 2e-4)
        idx = np.clip(np.searchsorted(bins, pts[:, 0]) - 1, 0, len(ink) - 1)
        np.add.at(ink, idx, 2e-4)
    assert np.all(np.diff(ink[1:]) > 0), ink
    assert ink[0] < 0.2 * ink[-1]
    # every segment is a hatch or a cross-hatch line (merged ends may turn a corner)
    seg = np.concatenate([np.diff(s.points, axis=0) for s in d])
    seg = seg[np.hypot(seg[:, 0], seg[:, 1]) > 0.6e-3]  # joins are at most 0.5 mm (merge)
    angles = set(np.round(np.abs(np.arctan2(seg[:, 1], seg[:, 0])), 1).tolist())
    assert angles <= {round(np.pi / 2, 1), 0.0, round(np.pi, 1)}  # hatch plus cross-hatch
    assert round(np.pi / 2, 1) in angles and (0.0 in angles or round(np.pi, 1) in angles)


def test_hatch_cross_only_in_the_dark(grey_ramp: np.ndarray) -> None:
    params = ModeParams(width=1e-3, spacing=2e-3, angle=np.pi / 2)
    d = strokes.vectorize(grey_ramp, "hatch", params, GeometryOptions(max_length=None))
    horizontal = [s for s in d if abs(s.points[0, 1] - s.points[-1, 1]) < 1e-9]
    # cross lines start where darkness passes 0.5, i.e. in the right half of the ramp
    assert horizontal and min(s.points[:, 0].min() for s in horizontal) > 0.297 / 2 - 0.01


def test_hatch_angle_is_in_canvas_frame(grey_ramp: np.ndarray) -> None:
    params = ModeParams(width=1e-3, spacing=2e-3, angle=np.deg2rad(30))
    grey = np.ones_like(grey_ramp)
    grey[20:-20, 20:-20] = 0.7
    d = strokes.vectorize(grey, "hatch", params, GeometryOptions(max_length=None))
    assert len(d) > 10
    for s in d:
        dx, dy = s.points[-1] - s.points[0]
        angle = np.rad2deg(np.arctan2(dy, dx)) % 180
        assert angle == pytest.approx(30, abs=0.5)


def test_paint_two_colours_gives_two_layers() -> None:
    rgb = np.zeros((120, 160, 3))
    rgb[:, :80] = [0.9, 0.1, 0.1]
    rgb[:, 80:] = [0.1, 0.1, 0.8]
    params = ModeParams(colors=2, width=2e-3, palette=("#e61a1a", "#1a1acc", "#ffbf00"))
    d = strokes.vectorize(rgb, "paint", params, GeometryOptions())
    # a layer a colour: the two screens, then detail strokes over them
    colours = [{s.color for s in d if s.layer == layer} for layer in d.layers]
    assert all(len(c) == 1 for c in colours) and len(d.layers) <= 4
    assert set(d.palette) == {"#e61a1a", "#1a1acc"}
    red = [s for s in d if s.color == "#e61a1a"]
    blue = [s for s in d if s.color == "#1a1acc"]
    mid = 0.297 / 2
    # strokes stay on their colour's side (within a brush radius)
    assert all(s.points[:, 0].max() < mid + s.width / 2 + 1e-3 for s in red)
    assert all(s.points[:, 0].min() > mid - s.width / 2 - 1e-3 for s in blue)
    # coarse first within each layer; the widest press fills the flat regions, the
    # finest line the edges; every width is one the brush paints
    for layer in d.layers:
        widths = [s.width for s in d if s.layer == layer]
        assert widths == sorted(widths, reverse=True)
    assert max(s.width for s in d) == DEFAULT_BRUSH.max_width
    assert all(DEFAULT_BRUSH.can_paint(s.width) for s in d)
    # the rendering looks like the picture
    assert strokes.similarity(d, rgb, metric="tone").score > 0.8


def test_paint_is_seeded() -> None:
    rng = np.random.default_rng(3)
    rgb = np.clip(rng.random((40, 40, 3)).repeat(3, 0).repeat(3, 1), 0, 1)
    a = strokes.vectorize(rgb, "paint", ModeParams(colors=3, seed=7), GeometryOptions())
    b = strokes.vectorize(rgb, "paint", ModeParams(colors=3, seed=7), GeometryOptions())
    assert a == b


@pytest.mark.parametrize("mode", ["outline", "centerline", "hatch", "sketch", "paint"])
def test_every_raster_mode_stays_inside_margins(mode: str, tmp_path: Path) -> None:
    from PIL import Image
    from skimage import data

    Image.fromarray(data.camera()[::4, ::4]).save(tmp_path / "camera.png")
    margin = 0.02
    d = strokes.load(tmp_path / "camera.png", mode, margin=margin, canvas=(0.2, 0.3))
    assert len(d) > 0
    assert _inside_margins(d, margin)
    assert d.size == (0.2, 0.3)


def test_unknown_mode(square_outline: Path) -> None:
    with pytest.raises(strokes.ModeError):
        strokes.load(square_outline, "watercolour")
    with pytest.raises(strokes.ModeError):
        strokes.load(square_outline, "svg")


def test_default_mode(square_outline: Path, tmp_path: Path) -> None:
    assert strokes.default_mode(square_outline) == "sketch"
    assert strokes.default_mode(tmp_path / "x.svg") == "svg"


def test_modes_compare_by_similarity(square_outline: Path) -> None:
    good = strokes.load(square_outline, "centerline")
    bad = good.with_strokes([s.with_points(s.points + [0.03, 0.0]) for s in good])
    s_good = strokes.similarity(good, square_outline, metric="edges")
    s_bad = strokes.similarity(bad, square_outline, metric="edges")
    assert s_good.score > 0.9
    assert s_bad.score < 0.5


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 1000),
    mode=st.sampled_from(["outline", "centerline", "hatch", "sketch", "paint"]),
    canvas=st.tuples(st.floats(0.05, 0.5), st.floats(0.05, 0.5)),
    margin_share=st.floats(0.0, 0.3),
    shape=st.tuples(st.integers(16, 90), st.integers(16, 90)),
)
# found by a random draw: a stroke of length zero came through as two identical points
@example(seed=0, mode="outline", canvas=(0.5, 0.0625), margin_share=0.0, shape=(56, 16))
def test_strokes_always_inside_margins(
    seed: int, mode: str, canvas: tuple[float, float], margin_share: float, shape: tuple[int, int]
) -> None:
    rng = np.random.default_rng(seed)
    picture = ndimage.gaussian_filter(rng.random(shape), 3.0)
    picture = (picture - picture.min()) / max(np.ptp(picture), 1e-9)
    margin = margin_share * min(canvas)
    params = ModeParams(canvas=canvas, margin=margin, width=1e-3, colors=3, seed=seed)
    try:
        d = strokes.vectorize(picture, mode, params, GeometryOptions(min_length=0.0))
    except strokes.NothingToDrawError as exc:
        # An empty result must give one of the two documented reasons (no contrast, or
        # nothing longer than min_length = 0: every stroke degenerate).
        assert "blank" in str(exc) or "shorter than 0.0 mm" in str(exc), str(exc)
        assume(False)  # an empty drawing has no stroke to check: not a passing example
    assert _inside_margins(d, margin)
    assert all(np.all(np.isfinite(s.points)) for s in d)
    # no zero-length segments: the planner divides by segment lengths
    assert all(np.hypot(*np.diff(s.points, axis=0).T).min() > 1e-9 for s in d)
