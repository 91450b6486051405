"""Touch-up strokes: the parts of the plan's own strokes that lie over the defects.

Every pixel of the intended painting that is paint belongs to one stroke, the one on top
there (:attr:`planner.touchup.compare.Intended.owner`), whose pot colour it shows. So a
defect on paint is repaired by painting that stroke again over it, and only there: each
stroke is followed along its polyline (every quarter millimetre) and a point is kept where
its footprint disc repairs enough (the defective pixels the stroke is on top of: at least
``cover`` of those it is on top of, :data:`GAIN` of the disc and :data:`MIN_PIXELS`) and
harms little (right paint
of another colour, or paper, more than a pixel from a defect, at most :data:`HARM` of the
disc: nothing is painted over paint that is already right; over right paint of its own
colour it changes nothing).
Runs of kept points grow by up to a quarter width at each end while the footprint still
reaches a defect, are joined across gaps under a stroke width where it reaches one all the
way, and runs shorter than ``min_length`` are lengthened to it along the stroke (centred);
each run becomes a stroke of the original's width, pot colour and layer. The pieces keep
the plan's order, which is its layering (paint mode paints light layers under dark ones),
so where two pieces overlap the one on top of the intended painting is painted last: light
under dark where it must.

What no piece covers (a sliver of a wide stroke left showing between later ones, where the
stroke's own width would spill over right paint) is painted along the sliver's skeleton
(:func:`strokes.trace.trace_skeleton`), as wide as the sliver and at least the brush's
narrowest mark, in the colour intended there, under the same harm bound.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from planner.touchup.compare import Intended
from strokes.types import Drawing, Stroke

__all__ = ["touchup_strokes"]

#: Spacing of the points a stroke is followed at [m].
STEP = 2.5e-4
#: Fewest defective pixels a footprint must repair.
MIN_PIXELS = 6
#: Largest share of a footprint that may be right paint of another colour (or paper).
HARM = 0.1
#: Least share of a footprint it must repair (a wide stroke touching a defect with its rim
#: leaves it to the sliver pass).
GAIN = 0.1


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
    stroke: Stroke, crop: tuple[np.ndarray, np.ndarray, np.ndarray], intended: Intended,
    window: tuple[int, int], cover: float, min_length: float, height: float,
) -> list[Stroke]:  # fmt: skip
    """The pieces of one stroke; ``crop``: the raster around it (at ``window`` = (row0,
    col0)) of where it is on top, where the painting is defective, where it is right in
    another colour (harmed if painted over)."""
    mine, bad, other = crop
    k = intended.px_per_m
    radius = 0.5 * stroke.width * k
    area = _disc_sums(np.ones_like(mine), radius)
    seen, hit, harm = (_disc_sums(m, radius) for m in (mine, mine & bad, other))
    xy, s = _densify(np.asarray(stroke.points, float), STEP)
    rows, cols = mine.shape
    col = np.clip(np.round(xy[:, 0] * k - 0.5).astype(int) - window[1], 0, cols - 1)
    row = np.clip(np.round((height - xy[:, 1]) * k - 0.5).astype(int) - window[0], 0, rows - 1)
    a, v, h, x = area[row, col], seen[row, col], hit[row, col], harm[row, col]
    keep = (h >= np.maximum(np.maximum(cover * v, GAIN * a), MIN_PIXELS)) & (x <= HARM * a)
    touch = (h >= 1) & (x <= HARM * a)  # the footprint still reaches a defect, harmlessly
    reach = max(int(0.25 * stroke.width / STEP), 1)
    grown = keep.copy()
    for a0, b0 in _runs(keep):
        # Up to a quarter width on while the footprint still reaches the defect: the round
        # cap of the last kept point covers the defect reaching to it, not what lies beyond.
        i0, i1 = a0, b0
        while i0 > 0 and a0 - i0 < reach and touch[i0 - 1]:
            i0 -= 1
        while i1 < len(keep) - 1 and i1 - b0 < reach and touch[i1 + 1]:
            i1 += 1
        grown[i0 : i1 + 1] = True
    # Runs closer than a stroke width are joined where the footprint reaches a defect all
    # the way (a brush lifted and landed again costs more than that gap).
    gap = max(int(stroke.width / STEP), 1)
    joined: list[list[int]] = []
    for a0, b0 in _runs(grown):
        if joined and a0 - joined[-1][1] <= gap and touch[joined[-1][1] : a0].all():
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


def _rim(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one pixel: the comparison pixel a footprint may spill over a
    defect's edge by (the blur and registration the comparison forgives)."""
    from scipy import ndimage

    return np.asarray(ndimage.binary_dilation(mask, structure=np.ones((3, 3), bool)))


def _footprints(
    pieces: Sequence[Stroke], shape: tuple[int, int], k: float, height: float
) -> np.ndarray:
    """The pixels the strokes' footprints cover (the renderer's sweep)."""
    from strokes.footprint import sweep_pixels

    out = np.zeros(shape, bool)
    for st in pieces:
        pts = np.asarray(st.points)
        uv = np.column_stack([pts[:, 0] * k, (height - pts[:, 1]) * k])
        rows, cols = sweep_pixels(shape, uv, 0.5 * st.width * k)
        out[rows, cols] = True
    return out


def _leftovers(
    drawing: Drawing, intended: Intended, defect: np.ndarray, covered: np.ndarray,
    min_width: float, min_length: float,
) -> list[tuple[int, Stroke]]:  # fmt: skip
    """Strokes along the skeleton of the defects no piece covers (slivers a stroke's own
    width would spill over right paint), each as wide as the sliver (twice the distance to
    its outside, at least ``min_width``) in the colour intended there; ``(stroke on top,
    stroke)`` pairs."""
    from scipy import ndimage
    from skimage.morphology import skeletonize

    from strokes.trace import trace_skeleton

    k, h = intended.px_per_m, drawing.height
    owner = intended.owner
    out: list[tuple[int, Stroke]] = []
    left = defect & ~covered & (owner >= 0)
    colors = sorted({drawing.strokes[int(i)].color for i in np.unique(owner[left])})
    for color in colors:
        rgb = np.array([int(color[j : j + 2], 16) for j in (1, 3, 5)])
        same = np.all(intended.rgb == rgb, axis=2)
        need = left & same
        labels, n = ndimage.label(need)
        if not n:
            continue
        sizes = np.bincount(labels.ravel())
        need &= sizes[labels] >= MIN_PIXELS * 2
        dist = ndimage.distance_transform_edt(need)
        other = ~same & ~_rim(defect)
        for line in trace_skeleton(skeletonize(need), spur_length=2.0):
            u, v = line[:, 0].astype(int), line[:, 1].astype(int)
            # dist is to the nearest pixel centre outside: the half width is 1/2 px less
            width = max(float(np.median(2.0 * dist[v, u] - 1.0)) / k, min_width)
            pts = np.column_stack([(line[:, 0] + 0.5) / k, h - (line[:, 1] + 0.5) / k])
            if float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) < min_length:
                mid, axis = pts.mean(axis=0), pts[-1] - pts[0]
                axis = (
                    axis / n_ if (n_ := float(np.linalg.norm(axis))) > 0 else np.array([1.0, 0.0])
                )
                pts = np.array([mid - axis * min_length / 2, mid + axis * min_length / 2])
            st = Stroke(pts, width, color, 0)
            foot = _footprints([st], owner.shape, k, h)
            if (foot & other).sum() > HARM * foot.sum() or not (foot & need).any():
                continue
            top = np.bincount(owner[foot & need]).argmax()
            out.append((int(top), replace(st, layer=drawing.strokes[int(top)].layer)))
    return out


def touchup_strokes(
    drawing: Drawing,
    intended: Intended,
    defect: np.ndarray,
    *,
    cover: float = 0.5,
    min_length: float = 1.5e-3,
    min_width: float = 1e-3,
) -> tuple[Drawing, list[int]]:
    """The touch-up drawing over ``defect`` (module docstring) and, per touch-up stroke,
    the index of the plan's stroke it repaints (the one on top there)."""
    owner = intended.owner
    k = intended.px_per_m
    counts = np.bincount(owner[defect & (owner >= 0)], minlength=len(drawing.strokes))
    found: list[tuple[int, Stroke]] = []
    for i in np.flatnonzero(counts):
        stroke = drawing.strokes[int(i)]
        pts = np.asarray(stroke.points, float)
        pad = int(np.ceil(stroke.width * k)) + 3
        c0 = max(int(np.floor(pts[:, 0].min() * k)) - pad, 0)
        c1 = min(int(np.ceil(pts[:, 0].max() * k)) + pad, owner.shape[1])
        r0 = max(int(np.floor((drawing.height - pts[:, 1].max()) * k)) - pad, 0)
        r1 = min(int(np.ceil((drawing.height - pts[:, 1].min()) * k)) + pad, owner.shape[0])
        rgb = np.array([int(stroke.color[j : j + 2], 16) for j in (1, 3, 5)])
        same = np.all(intended.rgb[r0:r1, c0:c1] == rgb, axis=2)
        bad = defect[r0:r1, c0:c1]
        crop = (owner[r0:r1, c0:c1] == i, bad, ~same & ~_rim(bad))
        window = (r0, c0)
        got = _pieces_of(stroke, crop, intended, window, cover, min_length, drawing.height)
        found += [(int(i), g) for g in got]
    shape = (int(owner.shape[0]), int(owner.shape[1]))
    covered = _footprints([g for _, g in found], shape, k, drawing.height)
    found += _leftovers(drawing, intended, defect, covered, min_width, min_length)
    found.sort(key=lambda pair: pair[0])  # the plan's order: its layering (stable)
    pieces = tuple(g for _, g in found)
    return Drawing(drawing.width, drawing.height, pieces, drawing.palette), [i for i, _ in found]
