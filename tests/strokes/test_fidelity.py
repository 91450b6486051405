"""Known answers for the paintings: pots only, brush widths only, tone as coverage, smooth
outlines (issue 12)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

import strokes
from strokes.brush import DEFAULT_BRUSH, BrushSpec
from strokes.canvas import to_linear
from strokes.errors import ModeError, NothingToDrawError
from strokes.geometry import GeometryOptions, corners, direction_changes, fit_curve, fit_placement
from strokes.mixing import choose_pots, suggest_pots
from strokes.modes.base import ModeParams
from strokes.modes.hatch import HALF_TONE_BAND, PAPER_DARKNESS, SOLID_TONE
from strokes.palette import (
    DEFAULT_POTS,
    delta_e,
    parse_palette,
    posterize,
    to_lab,
)
from strokes.render import render

K = 4000.0  # render resolution [px/m]


def _disc(size: int = 200, radius: float = 80.0) -> np.ndarray:
    yy, xx = np.mgrid[:size, :size]
    img = np.ones((size, size))
    img[(yy - size / 2 + 0.5) ** 2 + (xx - size / 2 + 0.5) ** 2 < radius**2] = 0.0
    return img


def _canvas_radius(shape: tuple[int, int], size: int, height: float) -> np.ndarray:
    """Distance [m] of every render pixel centre from the disc's centre, via the placement."""
    placement = fit_placement((-0.5, -0.5, size - 0.5, size - 0.5), (0.297, height), 0.01)
    vv, uu = np.mgrid[: shape[0], : shape[1]]
    xy = np.column_stack([((uu + 0.5) / K).ravel(), (height - (vv + 0.5) / K).ravel()])
    src = placement.to_source(xy).reshape(shape[0], shape[1], 2)
    return (
        np.hypot(src[..., 0] - (size / 2 - 0.5), src[..., 1] - (size / 2 - 0.5)) * placement.scale
    )


# -- palette --------------------------------------------------------------------------


def test_one_pot_colour_gives_strokes_of_that_pot_only() -> None:
    rgb = np.ones((120, 160, 3))
    rgb[20:100, 30:130] = [0xD6 / 255, 0x27 / 255, 0x28 / 255]  # the red pot exactly
    d = strokes.vectorize(rgb, "paint", ModeParams(), GeometryOptions())
    assert {s.color for s in d} == {"#d62728"}
    assert d.layers == (0,)


def test_posterize_uses_perceptual_distance() -> None:
    # a pale grey wall is nearer the paper than any saturated pot; a dark brown nearer black
    # or red than blue or yellow; CIEDE2000 of identical colours is zero
    rgb = np.array([[[0.85, 0.85, 0.85], [0.35, 0.2, 0.1], [0.1, 0.45, 0.7]]])
    labels = posterize(rgb, DEFAULT_POTS, smooth=0, clean=False)[0]
    assert labels[0] == 0
    assert DEFAULT_POTS[labels[1] - 1] in ("#000000", "#d62728")
    assert DEFAULT_POTS[labels[2] - 1] == "#1f77b4"
    lab = to_lab(np.array([0.3, 0.5, 0.7]))
    assert float(delta_e(lab, lab)) == pytest.approx(0.0, abs=1e-9)


def test_choose_and_suggest_pots() -> None:
    rgb = np.ones((60, 90, 3))
    rgb[:, :30] = [0.1, 0.1, 0.8]
    rgb[:, 30:60] = [0.9, 0.75, 0.0]
    assert choose_pots(rgb, DEFAULT_POTS, 2) == ("#1f77b4", "#ffbf00")
    suggested = suggest_pots(rgb, 2)
    lab = to_lab(strokes.palette.hex_to_rgb(suggested))
    want = to_lab(np.array([[0.1, 0.1, 0.8], [0.9, 0.75, 0.0]]))
    # each true colour has a suggestion within a small CIEDE2000 (k-means in CIELAB)
    assert all(min(float(delta_e(w, s)) for s in lab) < 2.0 for w in want)


def test_parse_palette() -> None:
    assert parse_palette("#000, #D62728") == ("#000000", "#d62728")
    with pytest.raises(ModeError):
        parse_palette("#12345")


# -- brush ----------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["outline", "centerline", "hatch", "sketch", "paint"])
def test_every_stroke_width_is_one_the_brush_can_paint(mode: str) -> None:
    spec = BrushSpec(1.5e-3, 5e-3)
    rng = np.random.default_rng(0)
    img = np.clip(rng.random((24, 32, 3)).repeat(5, 0).repeat(5, 1), 0, 1)
    img[40:80, 40:120] = 0.0
    d = strokes.vectorize(img, mode, ModeParams(brush_spec=spec), GeometryOptions())
    assert len(d) > 0
    assert all(spec.can_paint(s.width) for s in d)


def test_a_width_the_brush_cannot_make_is_refused() -> None:
    with pytest.raises(ModeError, match="outside what the brush paints"):
        strokes.vectorize(_disc(), "hatch", ModeParams(width=9e-3), GeometryOptions())


def test_brush_ladder_spans_the_range() -> None:
    assert DEFAULT_BRUSH.ladder(2e-3) == (7e-3, 3.5e-3, 2e-3)
    assert BrushSpec(1e-3, 2e-3).ladder(5e-3) == (2e-3,)  # clamped to the widest press


# -- hatch tone -----------------------------------------------------------------------


def test_black_disc_is_covered_inside_and_not_outside() -> None:
    d = strokes.vectorize(_disc(), "hatch", ModeParams(), GeometryOptions())
    ink = np.asarray(render(d, K))[:, :, 0] < 128
    r = _canvas_radius(ink.shape, 200, d.height)
    radius = 80 * fit_placement((-0.5, -0.5, 199.5, 199.5), d.size, 0.01).scale
    # a filled shape: contour half a line inside the edge plus overlapping fill lines
    # (hatch lines alone left the band along the edge bare: 95 %)
    assert ink[r < radius].mean() >= 0.98
    # nothing farther out than half a line width (plus one render pixel)
    half = 0.5 * 2e-3 + 1.0 / K
    assert not np.any(ink & (r > radius + half))


def test_filled_shape_gets_a_contour_half_a_line_inside_its_edge() -> None:
    d = strokes.vectorize(_disc(), "hatch", ModeParams(), GeometryOptions(max_length=None))
    placement = fit_placement((-0.5, -0.5, 199.5, 199.5), d.size, 0.01)
    radius = 80 * placement.scale
    centre = placement.to_canvas(np.array([[99.5, 99.5]]))[0]
    tol = 0.5 * placement.scale  # the curve fit's tolerance, half a picture pixel
    on_ring = 0.0  # length of the segments along the circle w/2 inside the edge
    for s in d.strokes:
        near = np.abs(np.linalg.norm(s.points - centre, axis=1) - (radius - 1e-3)) < tol
        both = near[1:] & near[:-1]
        on_ring += float(np.linalg.norm(np.diff(s.points, axis=0), axis=1)[both].sum())
    assert on_ring > 0.95 * 2 * math.pi * (radius - 1e-3)


def test_grey_ramp_coverage_rises_with_darkness() -> None:
    levels = np.linspace(1.0, 0.0, 8)
    img = np.repeat(levels, 40)[None, :].repeat(100, axis=0)  # 8 flat steps, 40 px each
    d = strokes.vectorize(img, "hatch", ModeParams(), GeometryOptions(max_length=None))
    ink = np.asarray(render(d, K))[:, :, 0] < 128
    placement = fit_placement((-0.5, -0.5, 319.5, 99.5), d.size, 0.01)
    x0 = int(round(placement.origin[0] * K))
    step = 40 * placement.scale * K
    top = int(round((d.height - placement.origin[1] - 100 * placement.scale) * K))
    rows = slice(top + 20, top + int(100 * placement.scale * K) - 20)
    cover = [
        ink[rows, int(x0 + (i + 0.2) * step) : int(x0 + (i + 0.8) * step)].mean()
        for i in range(len(levels))
    ]
    dark = 1 - levels
    painted = dark >= PAPER_DARKNESS
    # near-white is left to the paper; above that coverage rises with darkness
    assert np.all(np.asarray(cover)[~painted] < 0.01), cover
    assert np.all(np.diff(np.asarray(cover)[painted]) > 0), cover
    # and is close to the darkness itself (coverage = 1 - grey), the black step solid
    assert np.allclose(np.asarray(cover)[painted], dark[painted], atol=0.12), cover
    assert cover[-1] > 0.9


def _textured_steps(width: int = 800) -> np.ndarray:
    """8 flat grey steps (darkness 0.3 .. 1.0) with a photo's fine texture: Gaussian noise
    of 0.1 grey, blurred by 1 px (at 800 px the 2 mm line is about 6 px wide, as on
    scikit-image's 512 px astronaut)."""
    height = width * 5 // 16
    levels = np.linspace(0.7, 0.0, 8)
    img = np.repeat(levels, width // 8)[None, :].repeat(height, axis=0)
    noise = ndimage.gaussian_filter(np.random.default_rng(1).standard_normal(img.shape), 1.0)
    return np.clip(img + 0.1 * noise / noise.std(), 0.0, 1.0)


def test_textured_grey_steps_are_painted_at_their_mean_tone() -> None:
    img = _textured_steps()
    height, width = img.shape
    d = strokes.vectorize(img, "hatch", ModeParams(), GeometryOptions(max_length=None))
    k = 2000.0
    # black ink on white, averaged in linear light: the light left is 1 - coverage
    painted = 1.0 - to_linear(np.asarray(render(d, k, supersample=2))[:, :, 0] / 255.0)
    placement = fit_placement((-0.5, -0.5, width - 0.5, height - 0.5), d.size, 0.01)
    x0 = placement.origin[0] * k
    step = width / 8 * placement.scale * k
    top = int(round((d.height - placement.origin[1] - height * placement.scale) * k))
    rows = slice(top + 20, top + int(height * placement.scale * k) - 20)
    error = []
    for i in range(1, 8):  # the first step, 0.3 dark, is partly below PAPER_DARKNESS
        cover = painted[rows, int(x0 + (i + 0.2) * step) : int(x0 + (i + 0.8) * step)].mean()
        dark = 1.0 - img[:, int((i + 0.2) * width / 8) : int((i + 0.8) * width / 8)].mean()
        error.append(cover - dark)
    # the painting's mean tone follows the picture's in every step (eroding the darkness by
    # w/2 before placing lines cut them at every light speck: up to 0.14 too light)
    assert np.max(np.abs(error)) <= 0.08, error
    assert abs(float(np.mean(error))) <= 0.05, error


def test_hatch_length_budget_is_met() -> None:
    img = _textured_steps(320)
    full = strokes.vectorize(img, "hatch", ModeParams(), GeometryOptions(max_length=None))
    budget = 0.7 * full.paint_length()
    params = ModeParams(options=(("length", budget),))
    held = strokes.vectorize(img, "hatch", params, GeometryOptions(max_length=None))
    assert 0.95 * budget <= held.paint_length() <= budget
    # a budget above the full length changes nothing
    loose = ModeParams(options=(("length", 2 * full.paint_length()),))
    same = strokes.vectorize(img, "hatch", loose, GeometryOptions(max_length=None))
    assert same.paint_length() == pytest.approx(full.paint_length())


def _step_cover(d: strokes.Drawing, levels: np.ndarray, width: int = 40) -> list[float]:
    """Painted share of the middle of each flat step of :func:`test_grey_ramp...`'s ramp."""
    ink = np.asarray(render(d, K))[:, :, 0] < 128
    n = len(levels) * width
    placement = fit_placement((-0.5, -0.5, n - 0.5, 99.5), d.size, 0.01)
    x0 = int(round(placement.origin[0] * K))
    step = width * placement.scale * K
    top = int(round((d.height - placement.origin[1] - 100 * placement.scale) * K))
    rows = slice(top + 20, top + int(100 * placement.scale * K) - 20)
    return [
        float(ink[rows, int(x0 + (i + 0.2) * step) : int(x0 + (i + 0.8) * step)].mean())
        for i in range(len(levels))
    ]


def test_one_family_at_the_line_width_paints_stripe_free_coverages() -> None:
    # spacing = w: one family, no cross-hatch; darkness >= SOLID_TONE solid, within
    # HALF_TONE_BAND of 1/2 every other line, the rest as before, still monotone
    levels = np.linspace(1.0, 0.0, 8)
    img = np.repeat(levels, 40)[None, :].repeat(100, axis=0)
    params = ModeParams(spacing=2e-3)
    d = strokes.vectorize(img, "hatch", params, GeometryOptions(max_length=None))
    cover = np.asarray(_step_cover(d, levels))
    dark = 1 - levels
    painted = dark >= PAPER_DARKNESS
    assert np.all(cover[~painted] < 0.01), cover
    assert np.all(np.diff(cover[painted]) > -0.02), cover
    assert np.all(cover[dark >= SOLID_TONE] > 0.97), cover
    half = np.abs(dark - 0.5) <= HALF_TONE_BAND
    assert half.sum() == 2 and np.allclose(cover[half], 0.5, atol=0.05), cover
    # every other lattice line: where the 45 deg lines cross the middle of a half step
    # they stand two widths apart (2 sqrt(2) w along the vertical)
    placement = fit_placement((-0.5, -0.5, 319.5, 99.5), d.size, 0.01)
    x = float(placement.to_canvas(np.array([[3.5 * 40 - 0.5, 50.0]]))[0, 0])
    ys = []
    for s in d:
        for (xa, ya), (xb, yb) in zip(s.points[:-1], s.points[1:], strict=True):
            if min(xa, xb) < x <= max(xa, xb):
                ys.append(ya + (yb - ya) * (x - xa) / (xb - xa))
    gaps = np.diff(np.sort(ys)) / math.sqrt(2)
    assert len(gaps) >= 3 and np.allclose(gaps, 4e-3, atol=0.1e-3), gaps


def test_budget_fill_lines_reach_the_edge_of_a_filled_shape() -> None:
    # under a length budget a black disc loses its contour; its fill lines reach the
    # edge instead (caps at most w/2 past it) and still cover it
    img = _disc()
    full = strokes.vectorize(img, "hatch", ModeParams(), GeometryOptions(max_length=None))
    budget = 0.92 * full.paint_length()
    params = ModeParams(options=(("length", budget),))
    d = strokes.vectorize(img, "hatch", params, GeometryOptions(max_length=None))
    assert 0.9 * budget <= d.paint_length() <= budget

    def bend(p: np.ndarray) -> float:  # farthest vertex from the chord [m]
        t = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
        rel = p - p[0]
        return float(np.max(np.abs(rel[:, 0] * t[1] - rel[:, 1] * t[0])))

    assert max(bend(s.points) for s in d) < 1e-6, "a contour is left"
    ink = np.asarray(render(d, K))[:, :, 0] < 128
    r = _canvas_radius(ink.shape, 200, d.height)
    radius = 80 * fit_placement((-0.5, -0.5, 199.5, 199.5), d.size, 0.01).scale
    assert ink[r < radius].mean() >= 0.97
    # the band half a line wide along the edge: 0.73 painted (0.34 when the fill lines
    # stayed w/2 inside, as beside the contour)
    assert ink[(r < radius) & (r > radius - 1e-3)].mean() >= 0.6
    assert not np.any(ink & (r > radius + 0.5 * 2e-3 + 1.0 / K))


def test_a_budget_too_small_for_one_line_is_refused() -> None:
    params = ModeParams(options=(("length", 1e-6),))
    with pytest.raises(NothingToDrawError, match="budget"):
        strokes.vectorize(_disc(), "hatch", params, GeometryOptions(max_length=None))


def test_grey_square_lines_stay_inside_its_edge() -> None:
    img = np.ones((100, 100))
    img[20:80, 20:80] = 0.4  # mid-grey: tone lines, not a filled shape
    d = strokes.vectorize(img, "hatch", ModeParams(), GeometryOptions())
    assert len(d) > 0
    placement = fit_placement((-0.5, -0.5, 99.5, 99.5), d.size, 0.01)
    src = np.concatenate([placement.to_source(s.points) for s in d])
    # line centres lie inside the square (footprints reach at most w/2 past its edge)
    assert src.min() >= 19.5 - 0.6 and src.max() <= 79.5 + 0.6


# -- smooth outlines ------------------------------------------------------------------


def test_direction_changes_counts_kinks_not_curvature() -> None:
    t = np.linspace(0, 2 * np.pi, 400)
    circle = 0.03 * np.column_stack([np.cos(t), np.sin(t)])
    assert direction_changes([circle]) == 0.0
    stair = np.array([[i // 2 + i % 2, i // 2] for i in range(60)], float) * 1e-3  # 1 mm steps
    # every vertex of the staircase turns 90 deg: about one per 1 mm, 100 per 100 mm
    assert direction_changes([stair]) == pytest.approx(100, rel=0.05)


def test_circle_traced_from_100px_has_the_direction_changes_of_a_smooth_curve(
    tmp_path: Path,
) -> None:
    yy, xx = np.mgrid[:100, :100]
    img = np.where((yy - 49.5) ** 2 + (xx - 49.5) ** 2 < 40**2, 0, 255).astype(np.uint8)
    Image.fromarray(img).save(tmp_path / "circle.png")
    d = strokes.load(tmp_path / "circle.png", "outline", max_length=None)
    assert direction_changes([s.points for s in d]) < 1.0
    # and it is the circle: within a pixel of the true radius everywhere, 0.4 px RMS
    placement = fit_placement((-0.5, -0.5, 99.5, 99.5), d.size, 0.01)
    src = np.concatenate([placement.to_source(s.points) for s in d])
    r = np.hypot(src[:, 0] - 49.5, src[:, 1] - 49.5)
    assert np.all(np.abs(r - 40.0) < 1.0)
    assert np.sqrt(np.mean((r - 40.0) ** 2)) < 0.4


def test_fit_curve_keeps_true_corners() -> None:
    # a 40 px square traced with pixel steps: four corners survive, the sides are straight
    side = np.arange(0, 40, 0.5)
    square = np.vstack(
        [
            np.column_stack([side, np.zeros_like(side)]),
            np.column_stack([np.full_like(side, 40), side]),
            np.column_stack([40 - side, np.full_like(side, 40)]),
            np.column_stack([np.zeros_like(side), 40 - side]),
            [[0.0, 0.0]],
        ]
    )
    assert len(corners(square)) == 4
    fitted = fit_curve(square)
    for cx, cy in ((0, 0), (40, 0), (40, 40), (0, 40)):
        assert np.min(np.hypot(fitted[:, 0] - cx, fitted[:, 1] - cy)) < 0.3
    # the 4 corners only (a corner's turn may be split over two 1 mm samples)
    assert direction_changes([fitted * 1e-3]) <= 8 * 100 / 160


def test_hatch_clips_within_half_a_line_width_of_a_square_edge() -> None:
    img = np.ones((100, 100))
    img[20:80, 20:80] = 0.0
    d = strokes.vectorize(img, "hatch", ModeParams(), GeometryOptions())
    placement = fit_placement((-0.5, -0.5, 99.5, 99.5), d.size, 0.01)
    src = np.concatenate([placement.to_source(s.points) for s in d])
    half_px = 0.5 * 2e-3 / placement.scale
    # stroke centres lie inside the square by at least (about) half a line width
    assert src.min() >= 19.5 + half_px - 0.6 and src.max() <= 79.5 - half_px + 0.6


def test_paint_width_is_checked_against_the_brush() -> None:
    with pytest.raises(ModeError):
        strokes.vectorize(
            np.zeros((50, 50, 3)), "paint", ModeParams(width=0.5e-3), GeometryOptions()
        )
    assert math.isclose(ModeParams(brush_spec=BrushSpec(3e-3, 7e-3)).brush, 3e-3)


# -- fidelity benchmark: the painting of the planned trajectory ------------------------


def test_benchmark_scores_the_painting_of_the_planned_trajectory(tmp_path: Path) -> None:
    """A black bar planned on the default cell: the trajectory's painting covers the bar,
    scores like the strokes' rendering, and an identical image scores SSIM 1, dE 0."""
    from benchmarks.studies.fidelity import PX_PER_M, planned_painting, tone_scores

    img = np.full((60, 90), 255, np.uint8)
    img[25:35, 10:80] = 0
    path = tmp_path / "bar.png"
    Image.fromarray(img).save(path)
    painted, figures = planned_painting(path, "hatch", {})
    assert figures["complete"] and figures["valid"]
    drawing = strokes.load(path, "hatch")
    rendered = np.asarray(render(drawing, PX_PER_M), dtype=np.float64) / 255.0
    assert painted.shape == rendered.shape
    ink_t, ink_s = painted.mean(axis=2) < 0.5, rendered.mean(axis=2) < 0.5
    assert (ink_t & ink_s).sum() >= 0.9 * ink_s.sum()  # the brush paints where the strokes are
    assert tone_scores(painted, rendered)[0] > 0.9
    assert tone_scores(rendered, rendered) == pytest.approx((1.0, 0.0), abs=1e-9)


# -- sketch: contours plus tone --------------------------------------------------------


def test_sketch_draws_the_contour_and_fills_a_black_disc() -> None:
    """The disc's outline is drawn (strokes along the edge), and outline plus hatching
    cover the disc and do not spill past half a line width."""
    d = strokes.vectorize(_disc(), "sketch", ModeParams(), GeometryOptions(max_length=None))
    placement = fit_placement((-0.5, -0.5, 199.5, 199.5), d.size, 0.01)
    radius = 80 * placement.scale
    centre = placement.to_canvas(np.array([[99.5, 99.5]]))[0]
    on_edge = [
        s
        for s in d.strokes
        if np.all(np.abs(np.linalg.norm(s.points - centre, axis=1) - radius) < 1.5e-3)
    ]
    assert sum(s.length for s in on_edge) > 0.9 * 2 * math.pi * radius, "no contour"
    assert len(d.strokes) > len(on_edge) + 10  # and the tone inside
    ink = np.asarray(render(d, K))[:, :, 0] < 128
    r = _canvas_radius(ink.shape, 200, d.height)
    assert ink[r < radius].mean() >= 0.90
    # the contour is traced on the disc shrunk by half a line width: its paint ends within
    # half a line width (+ a render pixel) of the edge (outline's own reaches 1.66 mm out)
    assert not np.any(ink & (r > radius + 0.5 * 2e-3 + 1.0 / K))


def test_sketch_hatches_only_the_darkness_the_contours_leave() -> None:
    """A flat grey square: contours and hatching together cover about its darkness, not
    darkness plus the contours' own ink."""
    img = np.ones((200, 300))
    img[40:160, 60:240] = 0.4  # darkness 0.6
    d = strokes.vectorize(img, "sketch", ModeParams(), GeometryOptions(max_length=None))
    ink = np.asarray(render(d, K))[:, :, 0] < 128
    placement = fit_placement((-0.5, -0.5, 299.5, 199.5), d.size, 0.01)
    (x0, y0), (x1, y1) = placement.to_canvas(np.array([[60.0, 40.0], [239.0, 159.0]]))
    u0, u1 = int(x0 * K), int(x1 * K)
    v0, v1 = int((d.height - y0) * K), int((d.height - y1) * K)
    assert abs(ink[v0:v1, u0:u1].mean() - 0.6) < 0.12
    assert ink[: v0 - 20].mean() < 0.01  # the paper above is left alone


def test_contour_coverage_is_the_footprint_area() -> None:
    """coverage(): one straight stroke of width w and length L paints L w + pi w^2 / 4."""
    from strokes.modes.sketch import coverage
    from strokes.picture import Picture

    grey = np.ones((100, 200))
    picture = Picture(grey[..., None].repeat(3, axis=2), grey, (200, 100))
    params = ModeParams()
    placement = fit_placement(picture.box, params.canvas, params.margin)
    line = placement.to_canvas(np.array([[40.0, 50.0], [160.0, 50.0]]))
    w = 5.0 * placement.scale
    c = coverage([strokes.Stroke(line, w)], picture, params)
    assert c.sum() == pytest.approx(120 * 5 + math.pi * 25 / 4, rel=0.03)


def test_sketch_hatching_leaves_out_the_darkness_the_contours_paint() -> None:
    """On a photo (camera, 200 px) the contours add ink; the hatching is thinned where they
    are, so sketch paints well under hatch's ink plus the contours' own."""
    from skimage import data, transform

    from strokes.modes import sketch

    img = transform.resize(data.camera() / 255.0, (200, 200), anti_aliasing=True)

    def ink(drawing: strokes.Drawing) -> float:
        return float((np.asarray(render(drawing, 2000.0))[:, :, 0] < 128).mean())

    params, geometry = ModeParams(), GeometryOptions()
    hatch_ink = ink(strokes.vectorize(img, "hatch", params, geometry))
    sketch_ink = ink(strokes.vectorize(img, "sketch", params, geometry))
    picture = strokes.Picture(img[..., None].repeat(3, axis=2), img, (200, 200))
    contours = sketch.contours(picture, params)
    contour_ink = ink(strokes.Drawing(*params.canvas, tuple(contours)))
    assert contour_ink > 0.01
    # measured: 0.25 of the contour ink; without the correction (d instead of d') 0.59
    assert sketch_ink - hatch_ink < 0.4 * contour_ink


def test_sketch_puts_a_photo_edge_line_on_the_dark_side() -> None:
    """A tone step in a photo (mid-greys: Canny contours): the contour line is moved half a
    line width towards the dark side, so its paint ends at the edge instead of w/2 past
    it onto the light side."""
    from strokes.modes import sketch

    img = np.full((150, 200), 0.7)
    img[:, :100] = 0.3  # dark left half, the step between columns 99 and 100
    picture = strokes.Picture(img[..., None].repeat(3, axis=2), img, (200, 150))
    params = ModeParams()
    placement = fit_placement(picture.box, params.canvas, params.margin)
    edge_x = placement.to_canvas(np.array([[99.5, 75.0]]))[0, 0]
    lines = [s for s in sketch.contours(picture, params) if np.ptp(s.points[:, 1]) > 0.05]
    assert lines, "no contour along the step"
    x = np.concatenate([s.points[:, 0] for s in lines])
    # Canny marks a pixel on one side of the step (1.4 mm pixels here): unshifted, the line
    # sits 0.7 mm on the light side (measured 0.1490 m vs the edge at 0.1485 m)
    assert edge_x - params.brush < np.median(x) < edge_x


def test_solid_shapes_are_thick_not_lines_a_brush_wide() -> None:
    """A black disc is a filled shape; a drawing of lines about a brush wide (their
    junctions a little deeper) is not, so sketch and hatch leave its lines alone."""
    from strokes.modes.hatch import solid_shapes

    disc = 1.0 - _disc()
    assert solid_shapes(disc, 3.0).sum() >= 0.95 * disc.sum()
    lines = np.zeros((120, 120))
    for k in range(10, 120, 20):
        lines[k : k + 4, :] = lines[:, k : k + 4] = 1.0  # a grid of 4 px lines, 2.5 px brush
    assert not solid_shapes(lines, 2.5).any()
