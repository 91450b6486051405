r"""Line screens: a coverage field painted as parallel lines whose width carries the tone.

A screen is a family of parallel lines a pitch :math:`p` apart, the amplitude-modulated
line screen of print and of the engraver: where a line is :math:`w` wide it covers
:math:`c = w / p` of the paper, so the tone changes the width, never the spacing, and the
pattern repeats every :math:`p` whatever the tone (at :math:`p \le 2.5 \sigma` of the
viewing scale it does not show, :mod:`strokes.canvas`). Screens of several pots at
different angles cross; a mark covers what lies under it.

A stroke has one width, so along each line the wanted coverage :math:`d(t)` (sampled every
``step`` px) is cut into segments of constant coverage by an exact dynamic programme (the
Potts model, Mumford-Shah in 1-D): it minimises

.. math::
    \sum_{\text{segments } s} \Big( \lambda + \sum_{t \in s} (d_t - v_s)^2 \Big)

with :math:`\lambda` the cost of a segment (a stroke) and :math:`v_s` the segment's
coverage: its mean, snapped to what the brush paints (0; :math:`c_{min} = w_{min} / p`, the
narrowest mark; or solid, a width a little over the pitch, from ``solid``). The error
left on a line, :math:`d_t - v_t`, is passed on to the next line (error diffusion across
lines, weight ``carry``), so a tone below :math:`c_{min}` becomes a line every other pitch
and a mean is kept over neighbouring lines; or, with ``dash``, scattered dashes of
:math:`c_{min}` on every line (:func:`_dashed`), which show no stripes at the viewing scale.

Segments end half their width short of where their tone ends (the round cap covers the
rest), and a segment's centre line keeps :math:`\max(0, w/2 - s)` inside the picture's
rectangle, so no mark spills past the picture by more than ``spill`` = s.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from .kernels import logged

__all__ = ["Screen", "screen_segments", "Segment"]

FArray = NDArray[np.float64]

#: a segment: its centre line's two ends (2, 2) as (u, v) px and its width [px]
Segment = tuple[FArray, float]


@dataclass(frozen=True)
class Screen:
    """One pot's line screen over a picture, lengths in picture pixels.

    Attributes:
        angle: direction of the lines, from +u toward +v [rad] (picture frame, v down).
        pitch: distance between neighbouring line centres [px].
        min_width: narrowest line the brush paints [px]; thinner tones are left out or
            carried to the next line.
        solid: coverage from which a segment is painted solid ...
        solid_width: ... this wide (a little over the pitch, so neighbours overlap) [px].
        segment_cost: :math:`\\lambda`, the squared coverage error per sample a segment
            is worth (larger: fewer, longer strokes).
        carry: share of a line's coverage error passed on to the next line.
        min_length: shortest segment [px]; max_length: longest [px].
        spill: how far a mark may reach past the picture's rectangle [px].
        caps: shorten free segment ends by half their width (False: the coverage field
            already marks where centre lines may go).
        dash: length of a dash [px] for tones below the narrowest line (see
            :func:`_dashed`); 0: those tones are carried to the next line.
    """

    angle: float
    pitch: float
    min_width: float
    solid: float = 0.9
    solid_width: float = 0.0
    segment_cost: float = 0.1
    carry: float = 0.5
    min_length: float = 2.0
    max_length: float = 120.0
    spill: float = 0.0
    caps: bool = True
    dash: float = 0.0

    @property
    def widest(self) -> float:
        """Width of a solid segment [px]."""
        return self.solid_width or 1.05 * self.pitch


def _lines(shape: tuple[int, int], screen: Screen, step: float) -> tuple[FArray, FArray]:
    """Sample points (u, v), each (lines, samples), of the screen's lines over the picture
    (lines every pitch across it, samples every ``step`` along them); rows that miss the
    picture are dropped."""
    h, w = shape
    d = np.array([math.cos(screen.angle), math.sin(screen.angle)])
    n = np.array([-d[1], d[0]])
    centre = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    half = 0.5 * math.hypot(w, h) + 1.0
    count = int(math.ceil(half / screen.pitch))
    offsets = (np.arange(-count, count + 1) + 0.5) * screen.pitch
    t = np.arange(-half, half + step, step)
    u = centre[0] + offsets[:, None] * n[0] + t[None, :] * d[0]
    v = centre[1] + offsets[:, None] * n[1] + t[None, :] * d[1]
    hit = _inside(u, v, shape, 0.0).any(axis=1)
    return u[hit], v[hit]


def _inside(u: FArray, v: FArray, shape: tuple[int, int], inset: float) -> NDArray[np.bool_]:
    h, w = shape
    lo = -0.5 + inset
    return (u >= lo) & (u <= w - 0.5 - inset) & (v >= lo) & (v <= h - 0.5 - inset)


def screen_segments(coverage: FArray, screen: Screen, step: float = 1.0) -> list[Segment]:
    """The segments of one screen painting ``coverage`` (H, W), the share of the paper
    the pot should cover at each pixel, in [0, 1]."""
    shape = (int(coverage.shape[0]), int(coverage.shape[1]))
    u, v = _lines(shape, screen, step)
    if u.size == 0:
        return []
    inside = _inside(u, v, shape, 0.0)
    want = ndimage.map_coordinates(
        np.asarray(coverage, np.float64), [v.ravel(), u.ravel()], order=1, mode="nearest"
    ).reshape(u.shape)
    want = np.where(inside, np.clip(want, 0.0, 1.0), 0.0)
    if screen.dash > 0:
        want = _dashed(want, screen, step)
    levels = _kernel()(
        want,
        inside,
        screen.min_width / screen.pitch,
        screen.solid,
        screen.segment_cost,
        max(1, int(round(screen.min_length / step))),
        max(2, int(round(screen.max_length / step))),
        screen.carry,
    )
    return _segments(u, v, levels, screen, step, shape)


#: the phase step from one line's dashes to the next's (the golden ratio's fraction: no
#: two nearby lines' dashes line up, so they form no stripes across the lines)
_PHASE_STEP = 0.5 * (math.sqrt(5.0) - 1.0)
#: the lowest tone laid as dashes, a share of c_min
_DASH_FLOOR = 0.1


def _dashed(want: FArray, screen: Screen, step: float) -> FArray:
    r"""``want`` (lines, samples ``step`` px apart) with the tones below the narrowest
    line's coverage :math:`c_{min}` (and from a tenth of it) laid as dashes of it: at duty
    :math:`q = k d / c_{min} < 1` a line is on where
    :math:`\operatorname{frac}(\Phi_t + i \phi) < q`, with
    :math:`\Phi_t = \sum_{t' \le t} q_{t'} / D` (D: the dash in samples), so dashes are
    D samples long and stand D / q apart, and line i's dashes are shifted by the golden
    ratio's fraction :math:`\phi` from line i-1's. :math:`k` is the share of a dash's D
    samples its mark misses (its centre line is :math:`D - 1 - 2c` samples, c the caps,
    plus two round caps): the mean coverage is kept. A low tone so becomes scattered
    dashes on every line instead of a whole line every few pitches (stripes at the
    viewing scale)."""
    width = screen.min_width
    cmin = width / screen.pitch
    dash = screen.dash / step
    cap = int(round(0.5 * width / step)) if screen.caps else 0
    mark = max(dash - 1 - 2 * cap, 0.0) * step * width + 0.25 * math.pi * width * width
    gain = dash * step * width / mark
    # above c_min / k a line is on or off, below a tenth of c_min a speck would show: both
    # as before, the error carried to the next line
    low = (want * gain < cmin) & (want * gain >= _DASH_FLOOR * cmin)
    duty = np.where(low, want * gain / cmin, 1.0)
    phase = np.cumsum(duty, axis=1) / dash + (np.arange(want.shape[0]) * _PHASE_STEP)[:, None]
    on = np.mod(phase, 1.0) < duty
    return np.where(low, np.where(on, cmin, 0.0), want)


def _segments(
    u: FArray, v: FArray, levels: FArray, screen: Screen, step: float, shape: tuple[int, int]
) -> list[Segment]:
    """Runs of equal coverage along each line as segments: width from the coverage, ends
    half a width short of a free end, the centre kept inside the picture (see module)."""
    out: list[Segment] = []
    cuts = np.diff(levels, axis=1) != 0
    for i in range(levels.shape[0]):
        q = levels[i]
        change = np.flatnonzero(cuts[i]) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(q)]]) - 1
        for a, b in zip(starts, ends, strict=True):
            if q[a] <= 0:
                continue
            width = screen.widest if q[a] >= 1.0 else q[a] * screen.pitch
            room = _inside(u[i, a : b + 1], v[i, a : b + 1], shape, _inset(width, screen))
            idx = np.flatnonzero(room)
            if idx.size == 0:
                continue
            lo, hi = a + int(idx[0]), a + int(idx[-1])
            cap = int(round(0.5 * width / step)) if screen.caps else 0
            if lo == a and (a == 0 or q[a - 1] <= 0):
                lo += cap
            if hi == b and (b == len(q) - 1 or q[b + 1] <= 0):
                hi -= cap
            if hi <= lo:  # shorter than its caps: a dot at the middle
                lo = hi = (a + int(idx[0]) + a + int(idx[-1])) // 2
            out.append((np.array([[u[i, lo], v[i, lo]], [u[i, hi], v[i, hi]]]), float(width)))
    return out


def _inset(width: float, screen: Screen) -> float:
    """How far inside the picture's rectangle a centre line of ``width`` stays [px]."""
    return max(0.0, 0.5 * width - screen.spill)


@functools.cache
def _kernel() -> Callable[..., FArray]:
    """The compiled Potts programme over the lines of a screen (numba, cached on disk;
    imported on first use)."""
    import numba as nb

    @nb.njit(cache=True, nogil=True)
    def snap(s1: float, s2: float, n: int, cmin: float, solid: float) -> tuple[float, float]:
        """Coverage a segment paints (its mean snapped to the brush) and its squared error."""
        m = s1 / n
        if m < 0.5 * cmin:
            c = 0.0
        elif m < cmin:
            c = cmin
        elif m >= solid:
            c = 1.0
        else:
            c = m
        return c, s2 - 2.0 * c * s1 + n * c * c

    @nb.njit(cache=True, nogil=True)
    def segment_lines(want, inside, cmin, solid, cost, min_len, max_len, carry):
        n, t_count = want.shape
        out = np.zeros((n, t_count))
        mean = np.zeros(t_count)
        error = np.zeros(t_count)
        best = np.empty(t_count + 1)
        arg = np.zeros(t_count + 1, np.int64)
        s1 = np.zeros(t_count + 1)
        s2 = np.zeros(t_count + 1)
        for i in range(n):
            for t in range(t_count):
                x = max(want[i, t] + error[t], 0.0) if inside[i, t] else 0.0
                s1[t + 1] = s1[t] + x
                s2[t + 1] = s2[t] + x * x
            best[0] = 0.0
            for t in range(1, t_count + 1):
                top, at = 1e300, 0
                for a in range(t - 1, max(t - max_len, 0) - 1, -1):
                    c, e = snap(s1[t] - s1[a], s2[t] - s2[a], t - a, cmin, solid)
                    if c > 0 and t - a < min_len:
                        e += 1e6  # a stroke shorter than the brush can lay
                    e += best[a] + cost
                    if e < top:
                        top, at = e, a
                best[t] = top
                arg[t] = at
            t = t_count
            while t > 0:
                a = arg[t]
                c, _ = snap(s1[t] - s1[a], s2[t] - s2[a], t - a, cmin, solid)
                for j in range(a, t):
                    out[i, j] = c if inside[i, j] else 0.0
                    mean[j] = (s1[t] - s1[a]) / (t - a)
                t = a
            for t in range(t_count):
                if inside[i, t]:
                    # the segment's snapping (to 0, the narrowest line or solid) is a bias
                    # in one direction: all of it goes on; the ripple inside, a share
                    x = max(want[i, t] + error[t], 0.0)
                    e = (mean[t] - out[i, t]) + carry * (x - mean[t])
                    error[t] = min(max(e, -1.0), 1.0)
                else:
                    error[t] = 0.0
        return out

    return logged(segment_lines, "strokes.screen: the Potts programme")
