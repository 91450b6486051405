"""Touch-up strokes: the parts of the plan's own strokes that lie over the defects.

Every pixel of the intended painting that is paint belongs to one stroke, the one on top
there (:attr:`planner.touchup.compare.Intended.owner`), whose pot colour it shows. So a
defect on paint is repaired by painting that stroke again over it, and only there: each
stroke is followed along its polyline (every quarter millimetre) and a point is kept where
the stroke's footprint disc, over the pixels the stroke shows on top, is defective for at
least ``cover`` of them (and the stroke shows on top over at least a tenth of the disc).
Runs of kept points closer than a stroke width are joined, runs shorter than ``min_length``
are lengthened to it along the stroke (centred), and each run becomes a stroke of the
original's width, pot colour and layer. The pieces keep the plan's order, which is its
layering (paint mode paints light layers under dark ones), so where two pieces overlap the
one on top of the intended painting is painted last: light under dark where it must.
"""

from __future__ import annotations

import numpy as np

from planner.touchup.compare import Intended
from strokes.types import Drawing, Stroke

__all__ = ["touchup_strokes"]

#: Spacing of the points a stroke is followed at [m].
STEP = 2.5e-4


def _densify(points: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` along the polyline and their arc lengths."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.linspace(0.0, arc[-1], max(int(np.ceil(arc[-1] / step)), 1) + 1)
    xy = np.column_stack([np.interp(s, arc, points[:, 0]), np.interp(s, arc, points[:, 1])])
    return xy, s


def _disc_sums(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """For every pixel, how many pixels of ``mask`` lie in the disc of ``radius_px`` around it."""
    import cv2

    r = max(int(np.ceil(radius_px)), 1)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = ((xx * xx + yy * yy) <= radius_px * radius_px + 1e-9).astype(np.float32)
    out: np.ndarray = cv2.filter2D(
        mask.astype(np.float32), -1, disc, borderType=cv2.BORDER_CONSTANT
    )
    return out


def _runs(keep: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` index of every run of True."""
    idx = np.flatnonzero(keep)
    if not len(idx):
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[cuts + 1]]
    ends = np.r_[idx[cuts], idx[-1]]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _pieces_of(
    stroke: Stroke, visible: np.ndarray, bad: np.ndarray, intended: Intended, window: tuple,
    cover: float, min_length: float, height: float,
) -> list[Stroke]:  # fmt: skip
    """The pieces of one stroke (``visible``/``bad``: its crop of the raster at ``window``
    = (row0, col0))."""
    k = intended.px_per_m
    radius = 0.5 * stroke.width * k
    area = _disc_sums(np.ones_like(visible), radius)
    seen, hit = _disc_sums(visible, radius), _disc_sums(visible & bad, radius)
    xy, s = _densify(np.asarray(stroke.points, float), STEP)
    col = np.clip(np.round(xy[:, 0] * k - 0.5).astype(int) - window[1], 0, visible.shape[1] - 1)
    row = np.clip(
        np.round((height - xy[:, 1]) * k - 0.5).astype(int) - window[0], 0, visible.shape[0] - 1
    )
    a, v, h = area[row, col], seen[row, col], hit[row, col]
    keep = (v >= 0.1 * a) & (h >= cover * np.maximum(v, 1.0))
    # Join runs closer than a stroke width.
    gap = max(int(stroke.width / STEP), 1)
    runs = _runs(keep)
    joined: list[list[int]] = []
    for a0, b0 in runs:
        if joined and a0 - joined[-1][1] <= gap:
            joined[-1][1] = b0
        else:
            joined.append([a0, b0])
    out = []
    for a0, b0 in joined:
        lo, hi = float(s[a0]), float(s[b0])
        if hi - lo < min_length:  # too short to paint: lengthened along the stroke, centred
            mid = 0.5 * (lo + hi)
            lo, hi = max(mid - min_length / 2, 0.0), min(mid + min_length / 2, float(s[-1]))
        sel = (s >= lo - 1e-12) & (s <= hi + 1e-12)
        pts = xy[sel]
        if len(pts) < 2:
            continue
        # Every fourth point (1 mm) is plenty for the planner's waypoints; ends kept.
        pick = np.unique(np.r_[np.arange(0, len(pts), 4), len(pts) - 1])
        out.append(Stroke(pts[pick], stroke.width, stroke.color, stroke.layer))
    return out


def touchup_strokes(
    drawing: Drawing,
    intended: Intended,
    defect: np.ndarray,
    *,
    cover: float = 0.3,
    min_length: float = 1.5e-3,
) -> tuple[Drawing, list[int]]:
    """The touch-up drawing over ``defect`` (module docstring) and, per touch-up stroke,
    the index of the plan's stroke it is a part of."""
    owner = intended.owner
    k = intended.px_per_m
    counts = np.bincount(owner[defect & (owner >= 0)], minlength=len(drawing.strokes))
    pieces: list[Stroke] = []
    source: list[int] = []
    for i in np.flatnonzero(counts):
        stroke = drawing.strokes[int(i)]
        pts = np.asarray(stroke.points, float)
        pad = int(np.ceil(stroke.width * k)) + 3
        c0 = max(int(np.floor(pts[:, 0].min() * k)) - pad, 0)
        c1 = min(int(np.ceil(pts[:, 0].max() * k)) + pad, owner.shape[1])
        r0 = max(int(np.floor((drawing.height - pts[:, 1].max()) * k)) - pad, 0)
        r1 = min(int(np.ceil((drawing.height - pts[:, 1].min()) * k)) + pad, owner.shape[0])
        visible = owner[r0:r1, c0:c1] == i
        bad = defect[r0:r1, c0:c1]
        got = _pieces_of(
            stroke, visible, bad, intended, (r0, c0), cover, min_length, drawing.height
        )
        pieces += got
        source += [int(i)] * len(got)
    return Drawing(drawing.width, drawing.height, tuple(pieces), drawing.palette), source
