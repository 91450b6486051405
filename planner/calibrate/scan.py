r"""Measuring a photo or scan of the brush test sheet (:mod:`planner.calibrate.sheet`).

1. Darkness: ``d = 1 - I / B`` with ``B`` the paper's brightness (a grey closing of the
   smoothed picture, wider than any mark), so uneven light cancels.
2. Registration: the four crosses are the least solid dark components (scikit-image
   ``label`` / ``regionprops`` of Otsu's threshold); which is which follows from the key
   dash beside the origin's cross. Their centres fix the projective map canvas -> picture
   (scikit-image ``ProjectiveTransform``): perspective, slant, scale, rotation.
3. Widths: each test stroke is sampled through that map in cross-sections over the middle
   of its length (clear of its round caps and of its landing and lift-off); a section's
   width is its ink, :math:`\int (d(s) - d_{paper})\,ds / (d_{ink} - d_{paper})`, which a
   blur leaves unchanged (it spreads ink, it does not remove it). The stroke's width is
   the median over its sections; their spread, the ink's offset from the stroke's line and
   ink beside it tell a smudged stroke, too little ink a missing one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.filters import gaussian, threshold_otsu
from skimage.measure import label, regionprops
from skimage.transform import ProjectiveTransform

from planner.calibrate.errors import CalibrationError
from planner.calibrate.sheet import BrushSheet

#: Longest side of the working copy of a scan [px] (about 0.13 mm a pixel over A4).
WORK_SIDE = 2400
#: Coarsest sheet resolution measured [m/px]: a 1 mm mark must span several pixels.
MAX_PIXEL = 0.25e-3
#: Share of a stroke's length measured, centred (the rest: round caps, landing, lift-off).
MIDDLE = 0.6
#: Cross-sections a stroke and their sample step across it [m].
SECTIONS = 41
ACROSS_STEP = 0.05e-3
#: Paper margin sampled either side of the widest expected mark [m], and the outer band of
#: a section that gives its paper level [m].
BESIDE = 0.004
PAPER_BAND = 0.0015
#: A stroke is "not found" with less ink than this share of the crosses' at its core, and
#: "smudged" when its sections' widths spread (10th to 90th percentile) more than
#: SMUDGE_SPREAD of its width (and SMUDGE_FLOOR), its ink lies more than OFF_LINE off its
#: line, or the paper beside it is darker than BESIDE_INK of the ink.
FAINT = 0.35
SMUDGE_SPREAD = 0.25
SMUDGE_FLOOR = 0.3e-3
OFF_LINE = 0.8e-3
BESIDE_INK = 0.15
#: Crosses are the least solid components; one with solidity above this is a stroke or a
#: blot (a painted cross of 3 mm arms is about 0.6).
CROSS_SOLIDITY = 0.8
#: Least darkness of the crosses' ink (paper 0, black 1): below it the "marks" are noise.
MIN_CONTRAST = 0.2


@dataclass(frozen=True)
class StrokeWidth:
    """A test stroke as measured.

    Attributes:
        index: its position in the sheet's strokes; ``depth``: its press depth [m].
        width: median width of its sections [m] (None when not found).
        spread: 10th to 90th percentile of its sections' widths [m].
        problem: why it cannot be used ("not found", "smudged: ..."), None when it can.
    """

    index: int
    depth: float
    width: float | None
    spread: float
    problem: str | None = None


@dataclass(frozen=True)
class SheetScan:
    """A measured sheet.

    Attributes:
        strokes: every test stroke, measured or with its problem.
        pixel: the sheet's mean resolution in the picture [m/px].
        key_error: distance of the key dash from where the crosses put it [m] (a check of
            the registration: large when the sheet is bent or a cross misplaced).
        canvas_to_image: the projective map, canvas [mm] -> picture (column, row) [px].
    """

    strokes: tuple[StrokeWidth, ...]
    pixel: float
    key_error: float
    canvas_to_image: ProjectiveTransform


def darkness(grey: np.ndarray, widest: float) -> np.ndarray:
    """``1 - I / B`` of a grey picture (values in [0, 1], 1 white): ``B`` the paper's
    brightness, a grey closing wider than ``widest`` [px] (every mark) of the picture
    smoothed by a pixel (a closing keeps the edges of what is wider: the sheet's, the
    table's); at most 1, and around 0 on paper (noise either side)."""
    smooth = gaussian(np.asarray(grey, dtype=float), sigma=1.0)
    size = max(int(np.ceil(2.5 * widest)) | 1, 3)
    paper = ndimage.grey_closing(smooth, size=(size, size))
    # Not clipped at 0: the paper's noise must average out, not be rectified into ink.
    return np.minimum(1.0 - smooth / np.maximum(paper, 1e-3), 1.0)


def _crosses(dark: np.ndarray) -> tuple[np.ndarray, list, float]:
    """The four crosses' centres (4, 2) as (column, row) in cyclic order, the other
    components, and the crosses' ink level (median darkness inside them)."""
    mask = dark > threshold_otsu(dark)
    labels = label(mask)
    h, w = mask.shape
    regions = [
        r
        for r in regionprops(labels)
        if r.area >= 0.00002 * mask.size
        and r.bbox[2] - r.bbox[0] < 0.25 * h
        and r.bbox[3] - r.bbox[1] < 0.25 * w
    ]
    crosses = [r for r in regions if r.solidity < CROSS_SOLIDITY and _squarish(r)]
    if len(crosses) > 4:  # the largest four (noise makes small ragged specks)
        crosses = sorted(crosses, key=lambda r: -r.area)[:4]
    if len(crosses) < 4:
        raise CalibrationError(
            f"found {len(crosses)} of the sheet's 4 registration crosses in the scan: "
            "photograph the whole sheet, flat and evenly lit"
        )
    inside = np.concatenate([dark[labels == r.label] for r in crosses])
    ink = float(np.median(inside))
    areas = [r.area for r in crosses]
    if ink < MIN_CONTRAST or max(areas) > 4 * min(areas):
        raise CalibrationError(
            "found no registration crosses in the scan (no four dark marks of one size): "
            "photograph the whole sheet, flat and evenly lit"
        )
    centres = np.array([[r.centroid[1], r.centroid[0]] for r in crosses])
    mean = centres.mean(axis=0)
    order = np.argsort(np.arctan2(centres[:, 1] - mean[1], centres[:, 0] - mean[0]))
    picked = {r.label for r in crosses}
    others = [r for r in regions if r.label not in picked]
    return centres[order], others, ink


def _squarish(region: object) -> bool:
    r0, c0, r1, c1 = region.bbox  # type: ignore[attr-defined]
    aspect = (r1 - r0) / max(c1 - c0, 1)
    return 0.5 <= aspect <= 2.0


def register(dark: np.ndarray, sheet: BrushSheet) -> tuple[ProjectiveTransform, float, float]:
    """The projective map canvas [mm] -> picture (column, row) [px] from the crosses, the
    key dash's distance from its prediction [m], and the crosses' ink level.

    Raises:
        CalibrationError: crosses or key not found.
    """
    centres, others, ink = _crosses(dark)
    marks = sheet.marks * 1e3
    key = sheet.key * 1e3
    spots = np.array([[r.centroid[1], r.centroid[0]] for r in others]).reshape(-1, 2)
    best: tuple[float, ProjectiveTransform] | None = None
    for step in (1, -1):
        for start in range(4):
            picked = centres[[(start + step * k) % 4 for k in range(4)]]
            tf = ProjectiveTransform.from_estimate(marks, picked)
            if not tf or not len(spots):
                continue
            scale = float(np.linalg.norm(tf(marks[1:2]) - tf(marks[0:1])))
            miss = float(np.linalg.norm(spots - tf(key[None])[0], axis=1).min()) / scale
            if best is None or miss < best[0]:
                best = (miss, tf)
    if best is None or best[0] > 0.02:
        raise CalibrationError(
            "cannot tell the sheet's orientation in the scan: the short dash right of the "
            "origin's cross is missing"
        )
    tf = best[1]
    width = float(np.linalg.norm(marks[1] - marks[0]))
    return tf, best[0] * width * 1e-3, ink


def measure(grey: np.ndarray, sheet: BrushSheet, widest: float) -> SheetScan:
    """Measure every test stroke of ``sheet`` in a grey picture (values in [0, 1], 1
    white, y down), for marks at most ``widest`` [m] wide.

    Raises:
        CalibrationError: the sheet is not found, or too coarsely resolved.
    """
    h, w = grey.shape
    # Pixels a sheet metre, roughly (the sheet fills at most the picture): for the closing.
    rough = max(h, w) / max(sheet.width, sheet.height)
    dark = darkness(grey, widest * rough * 2.0)
    tf, key_error, ink = register(dark, sheet)
    corners = np.array([[0, 0], [sheet.width, 0], [sheet.width, sheet.height], [0, sheet.height]])
    quad = tf(corners * 1e3)
    d1, d2 = quad[2] - quad[0], quad[3] - quad[1]
    pixels = np.sqrt(0.5 * abs(d1[0] * d2[1] - d1[1] * d2[0]))
    pixel = float(np.sqrt(sheet.width * sheet.height) / pixels)
    if pixel > MAX_PIXEL:
        raise CalibrationError(
            f"the scan resolves the sheet at {pixel * 1e3:.2f} mm a pixel; at least "
            f"{MAX_PIXEL * 1e3:g} mm is needed (photograph it closer or scan at 150 dpi or more)"
        )
    out = tuple(_measure_stroke(dark, tf, sheet, i, widest, ink) for i in range(len(sheet.strokes)))
    return SheetScan(out, pixel, key_error, tf)


def _measure_stroke(
    dark: np.ndarray,
    tf: ProjectiveTransform,
    sheet: BrushSheet,
    index: int,
    widest: float,
    ink_crosses: float,
) -> StrokeWidth:
    s = sheet.strokes[index]
    a, b = np.asarray(s.start), np.asarray(s.end)
    length = float(np.linalg.norm(b - a))
    t = (b - a) / length
    n = np.array([-t[1], t[0]])
    along = np.linspace(0.5 - MIDDLE / 2, 0.5 + MIDDLE / 2, SECTIONS) * length
    half = widest / 2 + BESIDE
    across = np.arange(-half, half + ACROSS_STEP / 2, ACROSS_STEP)
    pts = a + along[:, None, None] * t + across[None, :, None] * n  # (sections, samples, 2)
    img = tf(pts.reshape(-1, 2) * 1e3)
    prof = ndimage.map_coordinates(dark, [img[:, 1], img[:, 0]], order=1, mode="nearest")
    prof = prof.reshape(len(along), len(across))
    band = np.abs(across) >= half - PAPER_BAND
    paper = np.median(prof[:, band], axis=1, keepdims=True)
    ink_part = prof - paper
    # The ink level: the peak of the mean section (noise averaged over the sections).
    ink = float(ink_part.mean(axis=0).max())
    if ink < FAINT * ink_crosses:
        return StrokeWidth(index, s.depth, None, 0.0, "not found (no mark where it should be)")
    widths = ink_part.sum(axis=1) * ACROSS_STEP / ink
    width = float(np.median(widths))
    lo, hi = np.percentile(widths, [10, 90])
    spread = float(hi - lo)
    mass = np.maximum(ink_part.sum(axis=1), 1e-12)
    offset = float(np.median((ink_part * across).sum(axis=1) / mass))
    problem = None
    if spread > max(SMUDGE_SPREAD * width, SMUDGE_FLOOR):
        problem = f"smudged (its width varies {lo * 1e3:.2f} to {hi * 1e3:.2f} mm along it)"
    elif abs(offset) > OFF_LINE:
        problem = f"smudged (its ink lies {offset * 1e3:+.1f} mm off its line)"
    elif float(np.median(paper)) > BESIDE_INK * ink_crosses:
        problem = "smudged (paint beside it)"
    return StrokeWidth(index, s.depth, width, spread, problem)
