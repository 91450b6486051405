"""A photo of the painted canvas registered to the canvas frame: corners, warp, light.

* :func:`find_corners`: the sheet is the largest bright quadrilateral on a darker background
  (Otsu's threshold of the blurred grey image, the largest outer contour, reduced to four
  vertices by :func:`cv2.approxPolyDP`); each side is then refitted as a line through the
  contour points along it (away from the corners) and the corners are the intersections of
  adjacent lines (sub-pixel: the contour's pixel steps average out along a side).
* :func:`canvas_homography`: the 3x3 projective map from photo pixels to the canvas raster
  (``u = x k - 1/2``, ``v = (H - y) k - 1/2`` at ``k`` px/m: pixel centres at integers, as
  OpenCV samples them), from the four corners in the order top-left, top-right,
  bottom-right, bottom-left of the canvas as the painter sees it (``(0, H), (W, H), (W, 0),
  (0, 0)`` in canvas metres).
* :func:`warp`: the photo resampled onto the canvas raster (bilinear).
* :func:`flatten_light`: lighting and white balance from the paper: in linear RGB each
  channel of the warped photo is divided by a smooth field (a quadratic in ``u, v``, least
  squares over the pixels that should be bare paper, refitted twice without those darker
  than it by more than three robust deviations, e.g. a smudge on the margin), so the
  paper becomes white (1, 1, 1) everywhere: a colour cast is a per-channel gain (von Kries)
  and uneven light a slow field, both divided out.

Raises :class:`PhotoError` (a bad input: exit 2) when no sheet is found.
"""

from __future__ import annotations

import numpy as np

from planner.errors import PlannerError

__all__ = [
    "PhotoError",
    "find_corners",
    "canvas_homography",
    "warp",
    "flatten_light",
    "srgb_to_linear",
    "linear_to_srgb",
    "registration_error",
]

#: Longest side [px] the photo is searched for the sheet at (the corners are refined on it).
DETECT_SIDE = 1600
#: Smallest share of the photo the sheet may cover.
MIN_SHEET_AREA = 0.05


class PhotoError(PlannerError):
    """The photo cannot be used: no sheet found, not this painting, unreadable."""


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear light (IEC 61966-2-1)."""
    c = np.clip(c, 0.0, 1.0)
    out: np.ndarray = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return out


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """Linear light in [0, 1] to sRGB-encoded values."""
    c = np.clip(c, 0.0, 1.0)
    out: np.ndarray = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return out


def _line(points: np.ndarray) -> np.ndarray:
    """The line ``a x + b y = c`` (unit normal) fitted to ``points`` (n, 2): total least
    squares (the direction of largest spread)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[1]
    return np.array([normal[0], normal[1], float(normal @ centre)])


def _meet(l1: np.ndarray, l2: np.ndarray) -> np.ndarray:
    A = np.array([l1[:2], l2[:2]])
    return np.linalg.solve(A, np.array([l1[2], l2[2]]))


def _order(quad: np.ndarray) -> np.ndarray:
    """Four points clockwise on the image (y down) from the one nearest the top-left."""
    c = quad.mean(axis=0)
    angle = np.arctan2(quad[:, 1] - c[1], quad[:, 0] - c[0])
    quad = quad[np.argsort(angle)]  # clockwise on screen (y down)
    start = int(np.argmin(quad.sum(axis=1)))
    return np.roll(quad, -start, axis=0)


def find_corners(rgb: np.ndarray) -> np.ndarray:
    """The sheet's four corners in photo pixels (4, 2), clockwise from the top-left of the
    photo (``rgb``: (h, w, 3) float in [0, 1]).

    Raises:
        PhotoError: no bright quadrilateral covering at least :data:`MIN_SHEET_AREA` of the
            photo, wholly inside it.
    """
    import cv2

    h, w = rgb.shape[:2]
    scale = min(1.0, DETECT_SIDE / max(h, w))
    grey = (rgb @ np.array([0.299, 0.587, 0.114]) * 255).astype(np.uint8)
    if scale < 1.0:
        grey = cv2.resize(grey, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    # The edge profiles in linear light, where a blurred step crosses half way at the edge
    # (the sRGB curve would move that crossing toward the dark side).
    lum = (srgb_to_linear(rgb) @ np.array([0.2126, 0.7152, 0.0722])).astype(np.float32) * 255
    if scale < 1.0:
        lum = cv2.resize(lum, (grey.shape[1], grey.shape[0]), interpolation=cv2.INTER_AREA)
    level = cv2.GaussianBlur(lum, (0, 0), 1.0)
    grey = cv2.GaussianBlur(grey, (5, 5), 0)
    _, mask = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise PhotoError("no sheet of paper found (nothing bright on a darker background)")
    contour = max(contours, key=cv2.contourArea)
    area = cv2.contourArea(contour) / (mask.shape[0] * mask.shape[1])
    pts = contour[:, 0, :].astype(float)
    touches = (
        pts.min() <= 1
        or pts[:, 0].max() >= mask.shape[1] - 2
        or (pts[:, 1].max() >= mask.shape[0] - 2)
    )
    if area < MIN_SHEET_AREA or touches:
        why = "touches the photo's edge" if touches else f"covers {area:.0%} of the photo"
        raise PhotoError(
            f"no whole sheet of paper found (the largest bright shape {why}; the sheet must "
            "lie wholly in the photo on a darker background)"
        )
    quad = None
    hull = cv2.convexHull(contour)
    for eps in (0.01, 0.02, 0.03, 0.05, 0.08):
        approx = cv2.approxPolyDP(hull, eps * cv2.arcLength(hull, True), True)
        if len(approx) == 4:
            quad = approx[:, 0, :].astype(float)
            break
    if quad is None or not cv2.isContourConvex(quad.astype(np.float32)):
        raise PhotoError("no sheet of paper found: the largest bright shape is not a quadrilateral")
    corners = _refine(_order(quad), pts, level)
    return (corners + 0.5) / scale - 0.5  # pixel centres at integers at both scales


#: Reach of the grey profile across the sheet's edge [px of the detection scale].
PROFILE = 5


def _edge_points(pts: np.ndarray, outward: np.ndarray, level: np.ndarray) -> np.ndarray:
    """``pts`` moved along ``outward`` (unit) to where the grey ``level`` crosses halfway
    between the paper inside and the background outside (the edge of a blurred step)."""
    from scipy import ndimage

    t = np.arange(-PROFILE, PROFILE + 0.25, 0.25)
    xy = pts[:, None, :] + t[None, :, None] * outward
    prof = ndimage.map_coordinates(level, [xy[..., 1], xy[..., 0]], order=1, mode="nearest")
    inside = np.median(prof[:, t <= -PROFILE + 1.5], axis=1)
    outside = np.median(prof[:, t >= PROFILE - 1.5], axis=1)
    half = 0.5 * (inside + outside)[:, None]
    above = prof >= half
    # The last sample at or above the half level before the profile drops below it.
    k = np.argmin(above[:, ::-1] == False, axis=1)  # noqa: E712 - first True from the end
    k = len(t) - 1 - k
    k = np.clip(k, 0, len(t) - 2)
    p0, p1 = prof[np.arange(len(pts)), k], prof[np.arange(len(pts)), k + 1]
    frac = np.clip((p0 - half[:, 0]) / np.maximum(p0 - p1, 1e-6), 0.0, 1.0)
    step = t[k] + frac * (t[1] - t[0])
    ok = (inside - outside) > 5.0  # a step worth the name (linear light, 255 = white)
    return (pts + step[:, None] * outward)[ok]


def _refine(quad: np.ndarray, pts: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Corners of the lines fitted along each side of ``quad`` to the sheet's edge: the
    contour points ``pts`` of the middle 70 % of the side (within 1.5 % of its length of
    it) moved across it to the half-way crossing of the grey ``level`` (sub-pixel, whatever
    the threshold and the blur)."""
    lines = []
    centre = quad.mean(axis=0)
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        d = b - a
        length = float(np.linalg.norm(d))
        normal = np.array([-d[1], d[0]]) / length
        if normal @ (centre - a) > 0:
            normal = -normal  # outward
        u = (pts - a) @ d / length**2
        off = np.abs((pts - a) @ normal)
        near = pts[(u > 0.15) & (u < 0.85) & (off < max(0.015 * length, 2.0))]
        edge = _edge_points(near, normal, level) if len(near) else near
        lines.append(_line(edge) if len(edge) >= 10 else _line(np.array([a, b])))
    return np.array([_meet(lines[k - 1], lines[k]) for k in range(4)])


def canvas_homography(
    corners: np.ndarray, canvas: tuple[float, float], px_per_m: float
) -> np.ndarray:
    """Photo pixels -> canvas raster pixels (3, 3) from the canvas corners in the photo
    (top-left, top-right, bottom-right, bottom-left as the painter sees the canvas)."""
    import cv2

    w, h = canvas
    k = px_per_m
    dst = np.array([[0, 0], [w * k, 0], [w * k, h * k], [0, h * k]], float) - 0.5
    H: np.ndarray = cv2.getPerspectiveTransform(
        np.asarray(corners, np.float32), dst.astype(np.float32)
    )
    return H


def warp(rgb: np.ndarray, H: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``rgb`` (float) resampled onto the canvas raster of ``shape`` (rows, cols)."""
    import cv2

    out: np.ndarray = cv2.warpPerspective(
        rgb.astype(np.float32), H, (shape[1], shape[0]), flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )  # fmt: skip
    return out.astype(float)


def _design(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones_like(u), u, v, u * u, u * v, v * v])


def flatten_light(canvas_rgb: np.ndarray, paper: np.ndarray, edge_px: int = 3) -> np.ndarray:
    """``canvas_rgb`` (sRGB float) with lighting and white balance taken out: each channel
    in linear light divided by a quadratic field fitted to the ``paper`` pixels (a boolean
    mask of where the canvas should be bare), so that the paper is white; sRGB again.

    Raises:
        PhotoError: too little bare paper to see the light by.
    """
    from scipy import ndimage

    rows, cols = paper.shape
    inner = np.zeros_like(paper)
    inner[edge_px:-edge_px, edge_px:-edge_px] = True
    use = ndimage.binary_erosion(paper, iterations=2) & inner
    if use.sum() < 200:
        raise PhotoError("too little bare paper in the photo to correct its light by")
    vv, uu = np.nonzero(use)
    scale = max(rows, cols)
    lin = srgb_to_linear(canvas_rgb)
    out = np.empty_like(lin)
    V, U = np.mgrid[0:rows, 0:cols]
    full = _design(U.ravel() / scale, V.ravel() / scale)
    for c in range(3):
        y = lin[vv, uu, c]
        keep = np.ones(len(y), bool)
        A = _design(uu / scale, vv / scale)
        for _ in range(3):
            coef, *_ = np.linalg.lstsq(A[keep], y[keep], rcond=None)
            r = y - A @ coef
            spread = 1.4826 * float(np.median(np.abs(r[keep]))) + 1e-6
            keep = r > -3.0 * spread
        field = (full @ coef).reshape(rows, cols)
        out[..., c] = lin[..., c] / np.maximum(field, 1e-3)
    return linear_to_srgb(out)


def registration_error(
    H_est: np.ndarray, H_true: np.ndarray, canvas: tuple[float, float], px_per_m: float
) -> float:
    """Largest distance [m] over the canvas (a 21 x 21 grid of points) between a canvas
    point and where ``H_est`` (photo -> canvas raster) puts its true photo position
    (``H_true``: canvas raster -> photo)."""
    w, h = canvas
    x, y = np.meshgrid(np.linspace(0, w, 21), np.linspace(0, h, 21))
    u, v = x.ravel() * px_per_m - 0.5, (h - y.ravel()) * px_per_m - 0.5
    uv = np.column_stack([u, v, np.ones(x.size)])
    photo = uv @ H_true.T
    back = (photo / photo[:, 2:]) @ H_est.T
    back /= back[:, 2:]
    return float(np.max(np.linalg.norm(back[:, :2] - uv[:, :2], axis=1)) / px_per_m)
