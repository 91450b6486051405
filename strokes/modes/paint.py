r"""``paint``: the picture itself in the cell's pots, mixed in the eye, detail where it shows.

A painter with four pots and white paper is not limited to five colours: marks laid at a
pitch finer than the eye resolves mix optically (:mod:`strokes.canvas`). The mode

1. takes the picture, lightly blurred (:attr:`PaintStyle.target_blur`, in linear light)
   at about half a millimetre a pixel, as the target, in CIELAB;
2. finds, for every colour of it, the shares of the pots and the paper whose optical mix
   looks most like it (:func:`strokes.mixing.mixture_map`: CIELAB error, the least
   luminance variation among equal mixes, at most three pots at a place);
3. paints the pots as crossing line screens (:mod:`strokes.screen`), one a pot, light
   under dark (by CIELAB lightness), the darkest at the hatch angle and the others
   45 deg on from it, each layer's coverage from the shares and the layers over it
   (:func:`strokes.mixing.layer_coverages`); the lines' width carries the tone, their
   pitch (:attr:`PaintStyle.pitch`) is fixed below the viewing scale, so no stripes show;
   tone below the brush's narrowest line is laid as short dashes scattered over every
   line (:attr:`PaintStyle.dash`), not as a line every few pitches (stripes);
4. leaves the paper where no pot is wanted: a white picture paints nothing.

Every width is one the brush paints: from its narrowest mark (``width``, default the
brush's :attr:`~strokes.brush.BrushSpec.min_width`) up to a little over the pitch; no mark
leaves the picture's rectangle by more than half the narrowest width.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage import feature

from ..canvas import to_linear, to_srgb
from ..detail import Candidate, CanvasModel, place_greedily
from ..errors import ModeError, NothingToDrawError
from ..footprint import paint_segments, sweep_pixels
from ..geometry import Placement, resample, smooth
from ..mixing import choose_pots, mixture_map
from ..palette import PAPER, hex_to_rgb, to_lab
from ..picture import Picture, resampled
from ..screen import Screen, screen_segments
from ..trace import trace_skeleton
from ..types import Stroke
from .base import ModeParams, place

__all__ = ["run", "PaintStyle"]

log = logging.getLogger(__name__)

FArray = NDArray[np.float64]
#: a pot's straight segments: centre line ends (2, 2) [px] and width [px]
Segments = list[tuple[FArray, float]]


class PaintStyle:
    """Style constants, lengths in metres."""

    #: picture pixel the mode works at (finer input is resampled to it)
    pixel = 0.5e-3
    #: sigma of the blur of the target (linear light): the picture's grain off, its edges on
    target_blur = 0.75e-3
    #: sigma of the blur of the pots' shares (see :func:`_smoothed`)
    share_blur = 0.75e-3
    #: large areas a layer paints solid get the widest press ...
    wide = True
    #: a pot is painted only where the picture's own mix gives it at least this share
    needed = 1e-3
    #: shortest stroke laid
    min_stroke = 2e-3
    #: where the layers above leave less than this bare, nothing more is painted
    hidden = 0.003
    #: ... where it covers at least this share
    wide_solid = 0.99
    #: ... this far inside the area (and the picture's border), the rest left to the screen
    wide_margin = 3e-3
    #: the screen's lines run this far into the widest press's strokes (no seam)
    wide_band = 2e-3
    detail = True
    detail_sigma = 1e-3
    detail_threshold = 5.0
    #: a detail stroke's pot has at least this share of the mix somewhere along it
    detail_needed = 0.05
    detail_length = 20e-3
    stroke_cost = 8e-3
    edge_blur = 1e-3
    edge_low = 0.04
    edge_high = 0.08
    #: the coarsest painting a stroke budget may ask for (:func:`grain`)
    coarsest = 64.0
    #: under a stroke budget the screens take at most this share of it
    screen_share = 0.9
    #: lines of the widest press stand this many widths apart (overlapping, no seams)
    wide_overlap = 0.9
    #: distance between the lines of a screen
    pitch = 3e-3
    #: a line from this coverage on is painted solid
    solid = 0.9
    #: squared coverage error per sample a stroke is worth (Potts penalty)
    segment_cost = 0.1
    #: share of a line's coverage error passed to the next line
    carry = 0.5
    #: longest segment of a screen line
    max_segment = 120e-3
    #: sample spacing along a screen line
    step = 0.5e-3
    #: tones below the narrowest line are laid as dashes this long (:mod:`strokes.screen`;
    #: 0: carried to the next line), a little over the shortest stroke plus its caps
    dash = 5e-3
    #: ... where the picture's own mix gives the pot at least this share
    dash_needed = 0.025


@dataclass(frozen=True)
class Grain:
    """How coarse a painting is: the knobs a stroke budget turns (:func:`grain`)."""

    pitch: float  #: screen pitch [m]
    segment_cost: float  #: Potts penalty of a screen segment
    max_segment: float  #: longest screen segment [m]


def screen_pitch(finest: float, widest: float) -> float:
    """The screens' pitch [m] for the narrowest mark ``finest`` and the widest press
    ``widest``: :attr:`PaintStyle.pitch`, or 2.5 narrowest marks if that is more (the
    narrowest line then covers at most 40 %, the tones below it left to line spacing), at
    most what a solid line of the widest press covers.

    Raises:
        ModeError: the narrowest mark is too wide for a screen of that pitch.
    """
    pitch = min(max(PaintStyle.pitch, 2.5 * finest), widest / 1.05)
    if finest > 0.95 * pitch:
        raise ModeError(
            f"paint width {finest * 1e3:.2f} mm is too wide for a screen of the brush's "
            f"widest press ({widest * 1e3:.2f} mm): at most {0.95 * pitch * 1e3:.2f} mm"
        )
    return pitch


def grain(coarseness: float, pitch: float, widest: float) -> Grain:
    r"""The knobs at ``coarseness`` g >= 1 (1: the default painting at screen ``pitch``):
    segments cost :math:`g^2` times as much, lines stand :math:`\sqrt g` times farther apart
    (no wider than the widest press allows for a solid line) and may run g times as long."""
    g = max(1.0, float(coarseness))
    return Grain(
        pitch=max(min(pitch * math.sqrt(g), widest / 1.05), pitch),
        segment_cost=PaintStyle.segment_cost * g * g,
        max_segment=min(PaintStyle.max_segment * g, 0.25),
    )


def _working_copy(picture: Picture, params: ModeParams) -> Picture:
    """The picture resampled so that a pixel is about :attr:`PaintStyle.pixel` on the
    canvas: finer pictures are averaged down (the brush paints no finer), coarser ones
    resampled up (the canvas model needs pixels finer than the narrowest mark)."""
    scale = place(picture.box, params).scale  # canvas metres per picture pixel
    factor = scale / PaintStyle.pixel
    if 0.8 <= factor <= 1.25:
        return picture
    return resampled(picture, factor)


def finest_width(params: ModeParams) -> float:
    """The narrowest mark the mode paints [m]: ``width``, else the brush's narrowest.

    Raises:
        ModeError: a width the brush cannot paint, or one too wide for a screen
            (:func:`screen_pitch`).
    """
    spec = params.brush_spec
    finest = spec.min_width if params.width is None else params.width
    spec.check(finest, "paint width")
    screen_pitch(finest, spec.max_width)
    return finest


def _target(picture: Picture, scale: float) -> FArray:
    """The picture blurred by :attr:`PaintStyle.target_blur` in linear light, sRGB."""
    sigma = PaintStyle.target_blur / scale
    lin = ndimage.gaussian_filter(to_linear(np.asarray(picture.rgb)), (sigma, sigma, 0))
    return to_srgb(lin)


def _angles(lightness: FArray, base: float) -> FArray:
    """Screen angle of each pot [rad, canvas frame]: the darkest at ``base``, the next at
    +90 deg, then +45 and +135 deg (crossing screens far apart in angle beat at short
    periods), then in between."""
    turns = (0.0, 90.0, 45.0, 135.0, 22.5, 112.5, 67.5, 157.5)
    out = np.empty(len(lightness))
    for n, k in enumerate(np.argsort(lightness, kind="stable")):
        out[k] = base + math.radians(turns[n % len(turns)])
    return out


def _wide_fill(
    solid: NDArray[np.bool_], angle: float, width: float, style: type[PaintStyle], scale: float
) -> list[tuple[FArray, float]]:
    """Segments of the widest press (``width`` px) over the layer's large solid areas:
    centre lines where a footprint fits inside the area painted solid."""
    solid = ndimage.binary_opening(solid, iterations=2)
    if not solid.any():
        return []
    # the picture's border counts as an edge: the screen's lines paint along it
    room = ndimage.distance_transform_edt(np.pad(solid, 1))[1:-1, 1:-1]
    inner = (room >= 0.5 * width + style.wide_margin / scale).astype(np.float64)
    if not inner.any():
        return []
    screen = Screen(
        angle=angle,
        pitch=style.wide_overlap * width,
        min_width=width,
        solid=0.5,
        solid_width=width,
        segment_cost=style.segment_cost,
        carry=0.0,
        min_length=width,
        max_length=style.max_segment / scale,
        caps=False,
    )
    return [(uv, w) for uv, w in screen_segments(inner, screen, style.step / scale) if w > 0]


def _outside(cover: FArray, segments: list[tuple[FArray, float]], overlap: float) -> FArray:
    """``cover`` with zero where the ``segments`` paint, except a band ``overlap`` px wide
    along their edge (the next screen's lines run into it, leaving no seam)."""
    h, w = cover.shape
    painted = np.zeros((h, w), dtype=bool)
    for uv, width in segments:
        rows, cols = sweep_pixels((h, w), uv + 0.5, 0.5 * width)
        painted[rows, cols] = True
    core = ndimage.distance_transform_edt(painted) > overlap
    return np.where(core, 0.0, cover)


def _ends(segments: Segments) -> tuple[FArray, FArray, FArray]:
    """Start points, end points (N, 2) and widths (N,) of straight segments."""
    a = np.array([uv[0] for uv, _ in segments]).reshape(-1, 2)
    b = np.array([uv[-1] for uv, _ in segments]).reshape(-1, 2)
    return a, b, np.array([w for _, w in segments], dtype=np.float64)


def _coverage(segments: list[tuple[FArray, float]], shape: tuple[int, int], pitch: float) -> FArray:
    """The share of the paper the ``segments`` cover, averaged over a screen pitch (the
    scale at which a screen's coverage means anything), at every pixel."""
    k = 2  # subpixels a pixel side
    painted = np.zeros((shape[0] * k, shape[1] * k, 1), dtype=np.float32)
    if segments:
        a, b, widths = _ends(segments)
        paint_segments(
            painted, (a + 0.5) * k, (b + 0.5) * k, 0.5 * widths * k, np.ones((len(widths), 1))
        )
    mean = painted[..., 0].reshape(shape[0], k, shape[1], k).mean(axis=(1, 3))
    return np.asarray(ndimage.gaussian_filter(mean, 0.5 * pitch), dtype=np.float64)


def _plan_layers(
    target_lin: FArray,
    palette_rgb: FArray,
    order: list[int],
    angles: FArray,
    finest: float,
    widest: float,
    scale: float,
    knobs: Grain,
    needed: FArray,
) -> list[Segments]:
    r"""Each pot's segments (indexed like ``order``), planned from the top layer down.

    With :math:`f` the share of the paper the layers above leave bare and :math:`s` the
    light they show, both as painted (their strokes' footprints averaged over a screen
    pitch, the scale at which a screen's coverage means anything), the layers still to plan
    must show, through that bare paper,

    .. math::
        x = \frac{t - s}{f}

    (t the target, linear light). The top one of them covers the share its pot has in the
    mix of :math:`x` over the pots left (:func:`strokes.mixing.mixture_map`), so each
    layer makes up for what those above got wrong: where they cover more than planned,
    the layers below aim lighter, and the other way round, as error diffusion passes a
    pixel's error on. A pot is painted only where the picture's own mix uses it (no
    yellow and blue where a red screen's edge came out a little short of red) and only
    where at least :attr:`PaintStyle.hidden` of the paper is still bare."""
    style = PaintStyle
    shape = target_lin.shape[:2]
    pot_lin = to_linear(palette_rgb)
    pitch = knobs.pitch / scale
    x = np.clip(target_lin, 0.0, 1.0)
    free = np.ones(shape)  # share of the paper the layers above leave bare (smoothed)
    seen = np.zeros(shape + (3,))  # light the layers above show (smoothed)
    out: list[Segments] = [[] for _ in order]
    for layer in range(len(order) - 1, -1, -1):
        k = order[layer]
        rest = [0, *order[: layer + 1]]
        part = _smoothed(mixture_map(to_srgb(x), palette_rgb[rest]), scale)
        # nothing shows where the layers above cover all; and a pot is painted only where
        # the picture's own mix has it: the layers below adjust to those above, they do
        # not bring in pots the colour does not need
        shown = (free > style.hidden) & (needed[..., k] > style.needed)
        cover = np.where(shown, np.clip(part[..., -1], 0.0, 1.0), 0.0)
        # tones below the narrowest line become dashes only where the picture's own mix
        # has the pot at least a little (not for a layer's error made up by a stray pot)
        stray = (needed[..., k] < style.dash_needed) & (cover < finest / knobs.pitch)
        cover = np.where(stray, 0.0, cover)
        segments: Segments = []
        if float(cover.max()) > 0.0:
            angle = -float(angles[k - 1])  # canvas y up, picture v down
            if style.wide:
                solid = cover >= style.wide_solid
                segments = _wide_fill(solid, angle, widest / scale, style, scale)
                if segments:
                    cover = _outside(np.where(solid, 1.0, cover), segments, style.wide_band / scale)
            screen = Screen(
                angle=angle,
                pitch=pitch,
                min_width=finest / scale,
                solid=style.solid,
                segment_cost=knobs.segment_cost,
                carry=style.carry,
                min_length=finest / scale,
                max_length=knobs.max_segment / scale,
                spill=0.4 * finest / scale,
                dash=style.dash / scale if style.dash else 0.0,
            )
            segments += screen_segments(cover, screen, style.step / scale)
        out[layer] = segments
        actual = _coverage(segments, shape, pitch)
        seen = seen + (free * actual)[..., None] * pot_lin[k]
        free = free * (1.0 - actual)
        x = np.clip((target_lin - seen) / np.maximum(free, 1e-3)[..., None], 0.0, 1.0)
    return out


def _smoothed(shares: FArray, scale: float) -> FArray:
    """Shares (H, W, K) blurred by :attr:`PaintStyle.share_blur`: where the mix switches
    between pots (two exact mixes of nearly the same colour), neighbours blend the two
    instead of switching texture from one pixel to the next (still a mix, of the blurred
    colour: the mix is linear in the shares)."""
    sigma = PaintStyle.share_blur / scale
    return np.asarray(ndimage.gaussian_filter(shares, (sigma, sigma, 0))) if sigma > 0 else shares


def _edge_candidates(
    source: FArray, scale: float, widths: list[float], needed: NDArray[np.bool_]
) -> list[Candidate]:
    """Strokes along the picture's strong edges, on their dark side: Canny edges of the
    CIELAB lightness at :attr:`PaintStyle.edge_blur`, traced, cut into pieces at most
    :attr:`PaintStyle.detail_length` long, each moved half its width to the darker side,
    in the pots the picture's mix uses along it (``needed`` (H, W, K)). Centre lines stay
    far enough inside the picture's rectangle that no mark reaches past it by more than
    0.4 of the narrowest width (``widths`` [px], the narrowest first), as the screens'."""
    style = PaintStyle
    lightness = to_lab(source)[..., 0] / 100.0
    sigma = style.edge_blur / scale
    edges = feature.canny(
        lightness, sigma=sigma, low_threshold=style.edge_low, high_threshold=style.edge_high
    )
    gv = ndimage.gaussian_filter(lightness, sigma, order=(1, 0))
    gu = ndimage.gaussian_filter(lightness, sigma, order=(0, 1))
    h, w = lightness.shape
    piece = style.detail_length / scale
    spill = 0.4 * min(widths)
    out: list[Candidate] = []
    for line in trace_skeleton(edges, spur_length=2.0):
        if len(line) < 3:
            continue
        pts = resample(smooth(line, 2), 1.0)
        count = max(1, int(math.ceil((len(pts) - 1) / piece)))
        for idx in np.array_split(np.arange(len(pts)), count):
            if len(idx) < 3:
                continue
            q = pts[idx]
            iu = np.clip(np.rint(q[:, 0]).astype(np.int64), 0, w - 1)
            iv = np.clip(np.rint(q[:, 1]).astype(np.int64), 0, h - 1)
            g = np.column_stack([gu[iv, iu], gv[iv, iu]])
            g /= np.maximum(np.hypot(g[:, 0], g[:, 1]), 1e-12)[:, None]
            length = float(np.sum(np.hypot(*np.diff(q, axis=0).T))) * scale
            cost = 1e3 * (length + style.stroke_cost)
            for width in widths:
                uv = q - g * (0.5 * width)
                inset = max(0.0, 0.5 * width - spill)
                uv[:, 0] = np.clip(uv[:, 0], -0.5 + inset, w - 0.5 - inset)
                uv[:, 1] = np.clip(uv[:, 1], -0.5 + inset, h - 0.5 - inset)
                ju = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, w - 1)
                jv = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, h - 1)
                out.append(Candidate(uv, width, cost, needed[jv, ju].any(axis=0)))
    return out


@dataclass(frozen=True)
class _Setup:
    """What every painting of one picture shares (see :func:`run`)."""

    placement: Placement
    source: FArray  # the working picture, sRGB (H, W, 3)
    target_lin: FArray  # the target, linear light
    colours: list[str]  # the paper, then the pots
    palette_rgb: FArray
    order: list[int]  # palette indices, painted first to last
    angles: FArray
    finest: float
    widest: float
    pitch: float  # the default screen pitch [m]
    can_paint: tuple[float, ...]  # detail widths the brush paints [m]
    needed: FArray  # the shares of the target's own mix (H, W, K), smoothed


def _setup(picture: Picture, params: ModeParams) -> _Setup:
    finest = finest_width(params)
    picture = _working_copy(picture, params)
    placement = place(picture.box, params)
    source = np.asarray(picture.rgb, dtype=np.float64)
    pots = choose_pots(source, params.palette, params.colors)
    colours = [PAPER, *pots]
    palette_rgb = hex_to_rgb(colours)
    lightness = to_lab(palette_rgb)[:, 0]
    detail = tuple(w for w in (finest, 2 * finest) if params.brush_spec.can_paint(w))
    target = _target(picture, placement.scale)
    return _Setup(
        placement=placement,
        source=source,
        target_lin=to_linear(target),
        colours=colours,
        palette_rgb=palette_rgb,
        order=sorted(range(1, len(colours)), key=lambda k: -lightness[k]),  # light under dark
        angles=_angles(lightness[1:], params.angle),
        finest=finest,
        widest=params.brush_spec.max_width,
        pitch=screen_pitch(finest, params.brush_spec.max_width),
        can_paint=detail or (finest,),
        needed=_smoothed(mixture_map(target, palette_rgb), placement.scale),
    )


def _screens(setup: _Setup, knobs: Grain) -> tuple[list[Segments], list[Stroke]]:
    """The pots' screens at ``knobs``: their segments (by layer) and their strokes."""
    scale = setup.placement.scale
    order = setup.order
    layers = _plan_layers(
        setup.target_lin,
        setup.palette_rgb,
        order,
        setup.angles,
        setup.finest,
        setup.widest,
        scale,
        knobs,
        setup.needed,
    )
    out: list[Stroke] = []
    for layer, (k, segments) in enumerate(zip(order, layers, strict=True)):
        for uv, width in segments:
            uv_c = setup.placement.to_canvas(uv)
            out.append(Stroke(uv_c, width * scale, setup.colours[k], layer))
    return layers, [s for s in out if s.length >= PaintStyle.min_stroke]


def _detail(setup: _Setup, layers: list[Segments], budget: int | None) -> list[Stroke]:
    """Detail strokes laid against the canvas the screens paint (:mod:`strokes.detail`),
    over every screen; the topmost screen's own pot joins that screen's layer."""
    scale = setup.placement.scale
    order = setup.order
    pot_lin = to_linear(setup.palette_rgb[order])
    sigma = PaintStyle.detail_sigma / scale
    seen = ndimage.gaussian_filter(to_linear(setup.source), (sigma, sigma, 0))
    canvas = CanvasModel(seen, sigma)
    for colour, segments in zip(pot_lin, layers, strict=True):
        if segments:
            a, b, marks = _ends(segments)
            canvas.paint_segments(a, b, marks, np.tile(colour, (len(marks), 1)))
    canvas.refresh()
    needed = setup.needed[..., order] > PaintStyle.detail_needed
    cands = _edge_candidates(setup.source, scale, [w / scale for w in setup.can_paint], needed)
    laid = place_greedily(canvas, cands, pot_lin, PaintStyle.detail_threshold, budget)
    top = max((n for n, segments in enumerate(layers) if segments), default=-1)
    out = []
    for cand, j in laid:
        layer = j if j == top else len(order) + j
        uv = setup.placement.to_canvas(cand.uv)
        out.append(Stroke(uv, cand.width * scale, setup.colours[order[j]], layer))
    log.debug("paint: %d detail strokes of %d candidates", len(laid), len(cands))
    return [s for s in out if s.length >= PaintStyle.min_stroke]


def _budget(params: ModeParams) -> int | None:
    """The ``strokes`` option: most strokes the painting may have, or None.

    Raises:
        ModeError: not a whole number of at least 1.
    """
    value = params.option("strokes", None)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise ModeError(f"paint budget must be a whole number of strokes, got {value!r}")
    if value < 1:
        raise ModeError(f"paint budget must be at least 1 stroke, got {value}")
    return int(value)


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Colour strokes in the palette's pots, in canvas metres (see the module docstring).

    The mode option ``strokes`` holds the painting to at most that many strokes: the
    default painting when it fits, else the least coarse (:func:`grain`) that does, found
    by bisection on the coarseness.

    Raises:
        ModeError: a bad width or budget, or a budget below the coarsest painting's strokes.
        NothingToDrawError: nothing to paint (a paper-white picture).
    """
    budget = _budget(params)
    setup = _setup(picture, params)
    layers, out = _screens(setup, grain(1.0, setup.pitch, setup.widest))
    if budget is not None and len(out) > PaintStyle.screen_share * budget:
        layers, out = _within(setup, budget)
    room = None if budget is None else budget - len(out)
    if PaintStyle.detail and (room is None or room > 0):
        out += _detail(setup, layers, room)
    if not out:
        raise NothingToDrawError("nothing to paint (picture is paper-white)", picture.path)
    used = sorted({s.layer for s in out})
    renumber = {old: new for new, old in enumerate(used)}
    out = [dataclasses.replace(s, layer=renumber[s.layer]) for s in out]
    out.sort(key=lambda s: (s.layer, -s.width))  # painting order: layers up, wide first
    return out


def _within(setup: _Setup, budget: int) -> tuple[list[Segments], list[Stroke]]:
    """The least coarse screens (bisection on the coarseness, log scale, to 5 %) of at
    most :attr:`PaintStyle.screen_share` of ``budget`` strokes, leaving the rest to
    detail strokes.

    Raises:
        ModeError: the coarsest screens have more strokes than that.
    """
    screens = max(1, int(PaintStyle.screen_share * budget))
    lo, hi = 1.0, PaintStyle.coarsest
    best = _screens(setup, grain(hi, setup.pitch, setup.widest))
    if len(best[1]) > screens:
        raise ModeError(
            f"paint budget {budget} strokes is too small: the coarsest painting of this "
            f"picture has {len(best[1])} strokes without detail"
        )
    while hi / lo > 1.05:
        mid = math.sqrt(lo * hi)
        trial = _screens(setup, grain(mid, setup.pitch, setup.widest))
        if len(trial[1]) <= screens:
            hi, best = mid, trial
        else:
            lo = mid
    return best
