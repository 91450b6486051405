"""Known answers for paintings that mix pots and paper in the eye (issue 24): the canvas
model, the mixing solve, the line screens, the detail strokes and the paint mode."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import strokes
from strokes.brush import BrushSpec
from strokes.canvas import mix, to_linear, to_srgb, viewed
from strokes.detail import Candidate, CanvasModel, place_greedily
from strokes.errors import ModeError, NothingToDrawError
from strokes.footprint import paint_segments
from strokes.geometry import GeometryOptions, fit_placement
from strokes.mixing import layer_coverages, mixtures
from strokes.modes import paint
from strokes.modes.base import ModeParams
from strokes.palette import DEFAULT_POTS, PAPER, delta_e, hex_to_rgb, to_lab
from strokes.picture import picture_from_array
from strokes.render import render
from strokes.screen import Screen, screen_segments
from strokes.types import Drawing, Stroke

K = 4000.0  # render resolution [px/m]: 0.25 mm pixels
PALETTE = hex_to_rgb([PAPER, *DEFAULT_POTS])


def _dE(a: np.ndarray, b: np.ndarray) -> float:
    return float(delta_e(to_lab(np.asarray(a)), to_lab(np.asarray(b))))


# -- the canvas model -----------------------------------------------------------------


@pytest.mark.parametrize(("a", "b"), [("#000000", "#ffffff"), ("#d62728", "#ffbf00")])
def test_a_stripe_pattern_looks_like_the_mean_of_its_two_colours(a: str, b: str) -> None:
    """Stripes of two colours, 1 mm each, rendered and seen at the viewing scale: the mean
    colour of the two in linear light (the optical mix), within dE 1, and not the mean of
    their sRGB values (black and white: L* 76, not 53)."""
    lines = tuple(
        Stroke([[0.005 + 2e-3 * i, 0.005], [0.005 + 2e-3 * i, 0.095]], 1e-3, a) for i in range(45)
    )
    ground = Stroke([[0.004, 0.05], [0.097, 0.05]], 0.1, b)
    image = np.asarray(render(Drawing(0.1, 0.1, (ground, *lines)), K, supersample=4)) / 255.0
    seen = viewed(image, 2e-3 * K)[120:280, 120:280].mean(axis=(0, 1))
    want = mix(np.array([0.5, 0.5]), hex_to_rgb([a, b]))
    assert _dE(seen, want) < 1.0
    srgb_mean = hex_to_rgb([a, b]).mean(axis=0)
    if a == "#000000":
        assert _dE(seen, srgb_mean) > 10.0


def test_a_supersampled_rendering_averages_light() -> None:
    """A black line half a pixel wide on white, supersampled: its pixels show the linear
    mix (sRGB 0.735), not the sRGB mean (0.5)."""
    y = 0.01 - 20.5 / 4000.0  # the middle of pixel row 20
    d = Drawing(0.01, 0.01, (Stroke([[0.0, y], [0.01, y]], 0.125e-3),))
    image = np.asarray(render(d, 4000.0, supersample=8), dtype=float) / 255.0
    row = image[:, 20, 0]
    grey = row[row < 0.99]
    assert len(grey) == 1 and grey[0] == pytest.approx(float(to_srgb(0.5)), abs=0.01)


# -- mixing ---------------------------------------------------------------------------


def test_mixtures_reproduce_colours_inside_the_gamut() -> None:
    rng = np.random.default_rng(0)
    shares = rng.dirichlet(np.ones(5) * 0.7, size=200)
    shares[:, 1:][np.argsort(shares[:, 1:], axis=1) == 0] = 0.0  # at most three pots
    shares /= shares.sum(axis=1, keepdims=True)
    colours = mix(shares, PALETTE)
    found = mixtures(colours, PALETTE)
    assert np.allclose(found.sum(axis=1), 1.0) and (found >= 0).all()
    errors = delta_e(to_lab(mix(found, PALETTE)), to_lab(colours))
    # exact mixes within mixing.EXACT (first-order CIELAB) of the best are equally good
    assert float(np.max(errors)) < 2.0 and float(np.mean(errors)) < 0.6
    # a pot's own colour is that pot, the paper the paper
    own = mixtures(PALETTE, PALETTE)
    assert np.allclose(own, np.eye(5), atol=1e-9)


def test_layer_coverages_show_the_shares() -> None:
    """Crossing layers covering c_j independently show a_j = c_j prod (1 - c_above)."""
    shares = np.array([[0.2, 0.3, 0.1, 0.4, 0.0]])
    order = [3, 2, 1]  # bottom to top: pot 3, then 2, then 1
    cover = layer_coverages(shares, order)[:, 0]
    top, mid, bottom = cover[2], cover[1], cover[0]
    assert top == pytest.approx(0.3)
    assert mid * (1 - top) == pytest.approx(0.1)
    assert bottom * (1 - mid) * (1 - top) == pytest.approx(0.4)


# -- line screens ---------------------------------------------------------------------


@pytest.mark.parametrize("share", [0.15, 0.4, 0.62, 0.95])
def test_a_screen_covers_its_coverage(share: float) -> None:
    """A flat field of coverage c painted by one screen (3 mm pitch, 1 mm narrowest line)
    covers c of its middle within 0.03; below the narrowest line's c the lines stand
    farther apart instead."""
    field = np.full((240, 320), share)
    screen = Screen(angle=math.radians(-30), pitch=6.0, min_width=2.0, solid=0.9)
    segs = screen_segments(field, screen, step=1.0)
    canvas = np.zeros((240 * 4, 320 * 4, 1))
    a = np.array([uv[0] for uv, _ in segs])
    b = np.array([uv[-1] for uv, _ in segs])
    w = np.array([w for _, w in segs])
    paint_segments(canvas, (a + 0.5) * 4, (b + 0.5) * 4, 0.5 * w * 4, np.ones((len(w), 1)))
    middle = canvas[240:720, 320:960].mean()
    assert abs(middle - share) < 0.03, middle
    widths = {round(w, 6) for _, w in segs}
    assert min(widths) >= 2.0 - 1e-9  # never narrower than the brush paints


def _screen_canvas(share: float, screen: Screen) -> np.ndarray:
    """A flat field of coverage ``share`` (240 x 320 px) painted by ``screen``, at 2
    subpixels a pixel side."""
    segs = screen_segments(np.full((240, 320), share), screen, step=1.0)
    canvas = np.zeros((480, 640, 1))
    a = np.array([uv[0] for uv, _ in segs])
    b = np.array([uv[-1] for uv, _ in segs])
    w = np.array([w for _, w in segs])
    paint_segments(canvas, (a + 0.5) * 2, (b + 0.5) * 2, 0.5 * w * 2, np.ones((len(w), 1)))
    return canvas[..., 0]


@pytest.mark.parametrize("share", [0.05, 0.12, 0.2])
def test_a_tone_below_the_narrowest_line_shows_no_stripes(share: float) -> None:
    """Pixels of 0.5 mm: a 3 mm pitch, 1 mm narrowest line (c_min 1/3). A flat tone below
    c_min, laid as 5 mm dashes, covers its share within 0.01, and seen at the viewing
    scale (2 mm) and averaged along the lines it is flat within 0.01 (no stripes); the
    same screen without dashes paints a line every few pitches: stripes of 0.02 or more."""
    from scipy import ndimage

    angle = -30.0
    screen = Screen(angle=math.radians(angle), pitch=6.0, min_width=2.0, solid=0.9)

    def stripes(canvas: np.ndarray) -> float:
        seen = ndimage.gaussian_filter(canvas, 8.0)  # 2 mm in 0.25 mm subpixels
        along = ndimage.rotate(seen, angle, reshape=False, order=1)[140:340, 170:470]
        return float(along.mean(axis=1).std())  # the profile across the lines

    dashed = _screen_canvas(share, dataclasses.replace(screen, dash=10.0))
    assert abs(dashed[120:360, 160:480].mean() - share) < 0.01
    assert stripes(dashed) < 0.01 < 0.02 < stripes(_screen_canvas(share, screen))


def test_no_screen_mark_leaves_the_picture_by_more_than_its_spill() -> None:
    field = np.ones((100, 150))
    screen = Screen(angle=0.7, pitch=6.0, min_width=2.0, spill=0.8)
    for uv, width in screen_segments(field, screen, step=0.5):
        r = 0.5 * width
        assert uv[:, 0].min() - r >= -0.5 - 0.8 - 1e-9
        assert uv[:, 1].min() - r >= -0.5 - 0.8 - 1e-9
        assert uv[:, 0].max() + r <= 149.5 + 0.8 + 1e-9
        assert uv[:, 1].max() + r <= 99.5 + 0.8 + 1e-9


# -- detail strokes -------------------------------------------------------------------


def _canvas() -> CanvasModel:
    rng = np.random.default_rng(1)
    from scipy import ndimage

    target = ndimage.gaussian_filter(rng.uniform(0, 1, (40, 50, 3)), (2, 2, 0))
    canvas = CanvasModel(target, 2.0)
    canvas.paint_segments(
        np.array([[5.0, 5.0]]), np.array([[30.0, 20.0]]), np.array([3.0]), np.array([[0.2] * 3])
    )
    canvas.refresh()
    return canvas


@pytest.mark.parametrize("uv", [[[10.0, 30.0], [25.0, 12.0], [40, 15]], [[1.0, 1.0], [1, 25]]])
def test_canvas_gains_are_the_error_decrease(uv: list[list[float]]) -> None:
    """The gain of every colour equals the error before minus after painting the stroke
    and refreshing (here and at the canvas border); the bound is above it; applying the
    stroke updates the view and residual as a full refresh does."""
    canvas = _canvas()
    colours = np.array([[0, 0, 0], [1, 0, 0], [0.3, 0.3, 0.9]], float)
    line = np.asarray(uv)
    fp = canvas.footprint(line, 2.5)
    gains = canvas.gains(fp, colours)
    bound = canvas.bound(fp, colours)
    before = canvas.error()
    for colour, gain, top in zip(colours, gains, bound, strict=True):
        other = CanvasModel(canvas.target, canvas.sigma)
        other.fine = canvas.fine.copy()
        other.paint(line, 2.5, colour)
        other.refresh()
        assert gain == pytest.approx(before - other.error(), rel=1e-9, abs=1e-6)
        assert top >= gain - 1e-9
    canvas.apply(fp, colours[0])
    view, pull = canvas.view.copy(), canvas.pull.copy()
    canvas.refresh()
    assert np.allclose(view, canvas.view, atol=1e-12)
    assert np.allclose(pull, canvas.pull, atol=1e-9)


def test_greedy_placement_lays_the_stroke_the_picture_has() -> None:
    """On white paper with a dark bar in the target, of a bar candidate and a candidate
    elsewhere, only the bar is laid, in black; then nothing more pays."""
    target = np.ones((40, 60, 3))
    target[18:22, 10:50] = 0.0
    from scipy import ndimage

    canvas = CanvasModel(ndimage.gaussian_filter(target, (2, 2, 0)), 2.0)
    bar = Candidate(np.array([[11.0, 19.5], [48.0, 19.5]]), 4.0, 45.0)
    stray = Candidate(np.array([[11.0, 5.0], [48.0, 5.0]]), 4.0, 45.0)
    colours = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    laid = place_greedily(canvas, [stray, bar], colours, threshold=1.0)
    assert [(c is bar, k) for c, k in laid] == [(True, 0)]


# -- the paint mode -------------------------------------------------------------------


def _patch(colour: np.ndarray) -> np.ndarray:
    rgb = np.ones((120, 160, 3))
    rgb[10:110, 10:150] = colour
    return rgb


def _inside(d: Drawing, image: np.ndarray) -> np.ndarray:
    """The rendered patch less a 12 px (19 mm) band along its edge."""
    placement = fit_placement((-0.5, -0.5, 159.5, 119.5), d.size, 0.01)
    (x0, y0), (x1, y1) = placement.to_canvas(np.array([[22.0, 22.0], [137.0, 97.0]]))
    return image[int((d.height - y0) * K) : int((d.height - y1) * K), int(x0 * K) : int(x1 * K)]


@pytest.mark.parametrize(("a", "b"), [("#d62728", "#ffbf00"), ("#000000", "#1f77b4")])
def test_a_colour_halfway_between_two_pots_is_painted_with_both(a: str, b: str) -> None:
    """The colour the canvas model mixes from a and b half and half, as a flat patch: the
    model predicts those shares, the painting shows each within 10 % of them, only those
    two pots are used, and the patch's rendered mean colour is within dE 3 of it."""
    two = hex_to_rgb([a, b])
    half = mix(np.array([0.5, 0.5]), two)
    predicted = mixtures(half[None], PALETTE)[0]
    ia, ib = 1 + DEFAULT_POTS.index(a), 1 + DEFAULT_POTS.index(b)
    assert predicted[ia] == pytest.approx(0.5, abs=0.01)
    assert predicted[ib] == pytest.approx(0.5, abs=0.01)
    d = strokes.vectorize(_patch(half), "paint", ModeParams(), GeometryOptions())
    assert {s.color for s in d} == {a, b}
    patch = _inside(d, np.asarray(render(d, K)) / 255.0)
    for index in (ia, ib):
        share = np.mean(np.all(np.abs(patch - PALETTE[index]) < 1.5 / 255, axis=-1))
        assert share == pytest.approx(predicted[index], rel=0.10)
    assert _dE(to_srgb(to_linear(patch).mean(axis=(0, 1))), half) < 3.0


def test_a_flat_patch_of_a_pots_own_colour_uses_only_that_pot() -> None:
    d = strokes.vectorize(
        _patch(hex_to_rgb(["#1f77b4"])[0]), "paint", ModeParams(), GeometryOptions()
    )
    assert {s.color for s in d} == {"#1f77b4"}
    assert d.layers == (0,)
    # the widest press fills its middle
    assert max(s.width for s in d) == pytest.approx(ModeParams().brush_spec.max_width)


def test_a_white_picture_paints_nothing() -> None:
    white = picture_from_array(np.ones((80, 100, 3)))
    with pytest.raises(NothingToDrawError):
        paint.run(white, ModeParams())
    # nor does the paper's own colour with a speck of grain
    grain = np.ones((80, 100, 3))
    grain[40, 50] = 0.99
    with pytest.raises(NothingToDrawError):
        strokes.vectorize(grain, "paint", ModeParams(), GeometryOptions())


def test_no_stroke_leaves_the_picture_by_more_than_half_the_finest_width() -> None:
    """A picture dark up to its border, all pots: every mark stays within half the
    narrowest width of the picture's rectangle on the canvas."""
    rng = np.random.default_rng(4)
    from scipy import ndimage

    rgb = ndimage.gaussian_filter(rng.uniform(0, 0.6, (90, 140, 3)), (3, 3, 0))
    params = ModeParams()
    d = strokes.vectorize(rgb, "paint", params, GeometryOptions())
    placement = fit_placement((-0.5, -0.5, 139.5, 89.5), d.size, params.margin)
    (x0, y0), (x1, y1) = placement.to_canvas(np.array([[-0.5, 89.5], [139.5, -0.5]]))
    finest = params.brush_spec.min_width
    out = 0.0
    for s in d:
        r = 0.5 * s.width
        p = s.points
        out = max(out, x0 - (p[:, 0] - r).min(), (p[:, 0] + r).max() - x1)
        out = max(out, y0 - (p[:, 1] - r).min(), (p[:, 1] + r).max() - y1)
    assert out <= 0.5 * finest + 1e-9, out


def test_paint_widths_are_ones_the_brush_paints() -> None:
    spec = BrushSpec(1.5e-3, 4e-3)
    rgb = np.clip(np.random.default_rng(2).random((30, 40, 3)).repeat(4, 0).repeat(4, 1), 0, 1)
    d = strokes.vectorize(rgb, "paint", ModeParams(brush_spec=spec), GeometryOptions())
    assert len(d) > 0 and all(spec.can_paint(s.width) for s in d)
    assert min(s.width for s in d) == pytest.approx(1.5e-3)


def test_a_stroke_budget_is_held() -> None:
    rgb = np.clip(np.random.default_rng(5).random((30, 40, 3)).repeat(4, 0).repeat(4, 1), 0, 1)
    full = strokes.vectorize(rgb, "paint", ModeParams(), GeometryOptions(max_length=None))
    for budget in (len(full) // 3, len(full) // 2):
        params = ModeParams(options=(("strokes", budget),))
        held = paint.run(picture_from_array(rgb), params)
        assert 0.5 * budget <= len(held) <= budget
    same = paint.run(picture_from_array(rgb), ModeParams(options=(("strokes", 10**6),)))
    assert len(same) == len(paint.run(picture_from_array(rgb), ModeParams()))


@pytest.mark.parametrize("budget", [0, -3, 2.5, "many", True])
def test_a_bad_budget_is_refused(budget: object) -> None:
    with pytest.raises(ModeError, match="budget"):
        paint.run(picture_from_array(_patch(0.5)), ModeParams(options=(("strokes", budget),)))


def test_a_budget_too_small_for_the_coarsest_painting_is_refused() -> None:
    rgb = np.clip(np.random.default_rng(6).random((30, 40, 3)).repeat(4, 0).repeat(4, 1), 0, 1)
    with pytest.raises(ModeError, match="too small"):
        paint.run(picture_from_array(rgb), ModeParams(options=(("strokes", 3),)))


def test_layers_go_light_under_dark_one_pot_a_layer() -> None:
    """One pot a layer (a wash between layers), the pots' screens lighter first, then
    the detail strokes over them."""
    rgb = np.clip(np.random.default_rng(7).random((30, 40, 3)).repeat(4, 0).repeat(4, 1), 0, 1)
    d = strokes.vectorize(rgb, "paint", ModeParams(), GeometryOptions())
    colours = {layer: {s.color for s in d if s.layer == layer} for layer in d.layers}
    assert all(len(c) == 1 for c in colours.values())
    assert d.layers == tuple(range(len(d.layers)))
    firsts = list(dict.fromkeys(next(iter(colours[layer])) for layer in d.layers))
    lightness = [float(to_lab(hex_to_rgb([c]))[0, 0]) for c in firsts]
    assert lightness == sorted(lightness, reverse=True) and len(firsts) >= 3


def test_suggested_pots_mix_the_picture_better_than_its_main_colours() -> None:
    """A picture mixed in the eye from a red, a blue and the paper: its two main colours
    (k-means) are purples in between; the suggested pots are the corners they mix from,
    and mix the picture within a small error."""
    from strokes.mixing import mix_error, suggest_pots
    from strokes.palette import cluster_colours

    rng = np.random.default_rng(0)
    shares = rng.dirichlet([1.0, 1.0, 1.0], size=(40, 40))
    rgb = mix(shares, np.array([[1.0, 1.0, 1.0], [0.85, 0.1, 0.1], [0.1, 0.2, 0.8]]))
    suggested = suggest_pots(rgb, 2)
    main = cluster_colours(rgb, 2)
    pixels = rgb.reshape(-1, 3)[::5]
    err_s = float(np.mean(mix_error(pixels, hex_to_rgb([PAPER, *suggested]))))
    err_m = float(np.mean(mix_error(pixels, hex_to_rgb([PAPER, *main]))))
    assert err_s < 2.0 < 2 * err_s < err_m


def test_detail_strokes_along_an_edge_to_the_border_stay_inside_it() -> None:
    """An edge running across the picture into its border: the detail candidates along it,
    of every width, reach past the picture's rectangle by at most 0.4 of the narrowest."""
    from strokes.modes.paint import _edge_candidates

    source = np.ones((60, 80, 3))
    source[30:] = 0.05
    widths = [2.0, 8.0]  # px
    cands = _edge_candidates(source, 0.5e-3, widths, np.ones((60, 80, 2), dtype=bool))
    assert {c.width for c in cands} == set(widths)
    spill = 0.0
    for c in cands:
        lo = (c.uv - 0.5 * c.width).min(axis=0) - (-0.5)
        hi = np.array([79.5, 59.5]) - (c.uv + 0.5 * c.width).max(axis=0)
        spill = max(spill, -float(min(lo.min(), hi.min())))
    assert 0.0 < spill <= 0.4 * min(widths) + 1e-9, spill
