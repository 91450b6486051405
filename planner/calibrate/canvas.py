r"""The canvas from touched points: its pose ``base_T_canvas`` and its surface height map.

Each point is a canvas point ``c_k = (x_k, y_k)`` (canvas frame) and the TCP position
``p_k`` (base frame) read off the teach pendant with the brush tip touching it. The model is

.. math:: p_k = R\,(x_k,\ y_k,\ h(x_k, y_k))^T + t + \varepsilon_k

with ``base_T_canvas = (R, t)`` rigid and ``h`` the surface height (zero without a surface).
The pose is the least-squares rigid fit (Kabsch: the SVD solution of scipy's
``Rotation.align_vectors`` on the centred point sets); with three points it is the exact
frame through them, the same as ABB's 3-point user frame (origin, along x, along y) when
the data are exact, but with the error shared by the three points instead of all put on
the third, and with residuals that show a mistyped point. With :data:`MIN_SURFACE_POINTS`
or more points spread over the canvas, ``h`` is a bivariate polynomial
(:class:`robot.surface.CanvasSurface`) fitted by least squares together with the pose.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import safeio
from planner.calibrate.errors import CalibrationError
from robot import irb120
from robot.surface import MAX_DEGREE, CanvasSurface, basis, monomials

#: Columns of a points file, in mm.
COLUMNS = ("canvas_x_mm", "canvas_y_mm", "base_x_mm", "base_y_mm", "base_z_mm")
#: Largest points file read [bytes] and most rows: far more than anyone touches.
MAX_FILE_BYTES = 1_000_000
MAX_POINTS = 10_000
#: Fewest points for a surface height map: a 3 x 3 grid (a quadratic with 3 points spare).
MIN_SURFACE_POINTS = 9
#: Least share of the canvas width and height the points must span for a surface (the
#: polynomial is not carried far beyond the points that fix it).
MIN_SURFACE_SPAN = 2.0 / 3.0
#: Largest condition number of the surface's design matrix (monomials of u, v in [-1, 1]):
#: above it the points do not pin the coefficients and noise is amplified.
MAX_CONDITION = 1e3
#: Spare points a surface degree needs beyond its coefficient count (so that residuals
#: show a bad point rather than being fitted by it).
SPARE_POINTS = 3


@dataclass(frozen=True)
class CanvasTolerances:
    """What counts as a canvas (lengths [m]).

    Attributes:
        in_plane: largest distance of a touched point from its canvas point along the
            canvas (1 mm: a careful touch by eye is within ~0.3 mm, a mistyped digit or a
            wrong point is off by millimetres).
        normal: largest distance along the canvas normal from the fitted plane or surface
            (0.3 mm: at the default brush's 1 mm of width per mm of press depth, a third
            of the thinnest mark; the pendant's touch is within ~0.1 mm).
        min_spread: least RMS distance of the canvas points across their best line
            (20 mm): from closer to a line, 0.05 mm of touch error tilts the canvas by more
            than 0.15 deg about it.
        scale: largest relative difference between the touched and the canvas distances
            before the points are called the wrong units (10 %).
    """

    in_plane: float = 1e-3
    normal: float = 3e-4
    min_spread: float = 0.02
    scale: float = 0.10


@dataclass(frozen=True)
class CanvasPoints:
    """Touched points: canvas ``xy`` (n, 2) [m], TCP positions ``base`` (n, 3) [m] and
    the file line of each (for messages)."""

    xy: np.ndarray
    base: np.ndarray
    lines: tuple[int, ...]

    def __len__(self) -> int:
        return len(self.xy)


@dataclass(frozen=True)
class CanvasFit:
    """A fitted canvas.

    Attributes:
        base_T_canvas: the pose (4x4) [m].
        surface: the height map (flat without one).
        residuals: (n, 3) each touched point minus its fitted surface point, in the canvas
            frame [m]: x, y along the canvas, z along its normal.
        lines: file lines of the points; ``xy``: their canvas points (n, 2) [m].
        notes: what the user should know (no surface and why, three points unchecked).
        evaluations: residual evaluations of the joint pose and surface fit (1: none).
        condition: condition number of the surface's design matrix (None: no surface).
    """

    base_T_canvas: np.ndarray
    surface: CanvasSurface
    residuals: np.ndarray
    lines: tuple[int, ...]
    xy: np.ndarray
    notes: tuple[str, ...] = ()
    evaluations: int = 1
    condition: float | None = None

    @property
    def in_plane(self) -> np.ndarray:
        """Each point's residual along the canvas [m] (n,)."""
        return np.linalg.norm(self.residuals[:, :2], axis=1)

    @property
    def normal(self) -> np.ndarray:
        """Each point's residual along the canvas normal [m] (n,), signed."""
        return self.residuals[:, 2]

    @property
    def rms(self) -> float:
        """RMS of the residuals' lengths [m]."""
        return float(np.sqrt(np.mean(np.sum(self.residuals**2, axis=1))))


def read_points(path: Path) -> CanvasPoints:
    """Read a points file (CSV, header :data:`COLUMNS` in any order, mm; blank lines and
    lines starting with ``#`` ignored).

    Raises:
        CalibrationError: unreadable, too large, a missing or unknown column, a value that
            is not a finite number, fewer than three or more than :data:`MAX_POINTS` rows.
    """
    try:
        text = safeio.read_bytes(path, MAX_FILE_BYTES, "points file").decode("utf-8-sig")
    except safeio.RefusedFileError as exc:
        raise CalibrationError(f"{path}: {exc.strerror}") from None
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise CalibrationError(f"{path}: not a UTF-8 text file (expected CSV)") from None
    rows = [
        (n, line)
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        raise CalibrationError(f"{path}: empty (expected the header {','.join(COLUMNS)})")
    header_line, header = rows[0][0], next(csv.reader(io.StringIO(rows[0][1])))
    names = [h.strip().lower() for h in header]
    missing = [c for c in COLUMNS if c not in names]
    unknown = [h for h in names if h not in COLUMNS]
    if missing or unknown or len(names) != len(COLUMNS):
        what = f"missing {', '.join(missing)}" if missing else f"unknown {', '.join(unknown)}"
        if not (missing or unknown):
            what = "a column repeated"
        raise CalibrationError(
            f"{path}: line {header_line}: header must be {','.join(COLUMNS)} ({what})"
        )
    order = [names.index(c) for c in COLUMNS]
    values, lines = [], []
    for n, line in rows[1:]:
        cells = next(csv.reader(io.StringIO(line)))
        if len(cells) != len(COLUMNS):
            raise CalibrationError(
                f"{path}: line {n}: {len(cells)} values, expected {len(COLUMNS)}"
            )
        row = []
        for name, i in zip(COLUMNS, order, strict=True):
            try:
                v = float(cells[i])
            except ValueError:
                raise CalibrationError(
                    f"{path}: line {n}: {name} {cells[i].strip()!r} is not a number"
                ) from None
            if not math.isfinite(v) or abs(v) > 1e5:
                raise CalibrationError(
                    f"{path}: line {n}: {name} {cells[i].strip()} is not a length in mm"
                )
            row.append(v * 1e-3)
        values.append(row)
        lines.append(n)
        if len(values) > MAX_POINTS:
            raise CalibrationError(f"{path}: more than {MAX_POINTS:,} points")
    if len(values) < 3:
        raise CalibrationError(
            f"{path}: {len(values)} points; at least three are needed (origin, along x, along y)"
        )
    a = np.array(values)
    return CanvasPoints(a[:, :2], a[:, 2:], tuple(lines))


def rigid_fit(local: np.ndarray, base: np.ndarray) -> np.ndarray:
    """The rigid ``base_T_local`` (4x4) minimising ``sum |R l_k + t - p_k|^2`` over points
    ``local`` (n, 3) and ``base`` (n, 3): Kabsch on the centred sets, ``t`` from the
    centroids."""
    lc, bc = local.mean(axis=0), base.mean(axis=0)
    R, _ = Rotation.align_vectors(base - bc, local - lc)
    T = np.eye(4)
    T[:3, :3] = R.as_matrix()
    T[:3, 3] = bc - T[:3, :3] @ lc
    return T


@dataclass(frozen=True)
class DegreeChoice:
    """The surface degree chosen for a set of points.

    Attributes:
        degree: 1 (the plane: no surface) or 2..:data:`~robot.surface.MAX_DEGREE`.
        condition: the condition number of its design matrix.
        loo: leave-one-out RMS height error [m] of each admissible degree.
    """

    degree: int
    condition: float
    loo: dict[int, float]


def surface_degree(
    xy: np.ndarray, heights: np.ndarray, bounds: tuple[float, float, float, float]
) -> DegreeChoice:
    """The degree whose polynomial best predicts each point's height left out of the fit.

    Admissible: degrees 1..:data:`~robot.surface.MAX_DEGREE` with at least
    :data:`SPARE_POINTS` points beyond their coefficient count and a design matrix ``A``
    (monomials of ``u, v`` in [-1, 1]) of condition at most :data:`MAX_CONDITION`. Of
    those, the least leave-one-out error, ``sqrt(mean((e_k / (1 - H_kk))^2))`` with ``e``
    the least-squares residuals of ``heights`` [m] and ``H = A (A^T A)^-1 A^T`` (the PRESS
    statistic: exact for a linear fit, no refits). Degree 1 is the plane (no surface).
    """
    u, v = _uv(xy, bounds)
    loo: dict[int, float] = {}
    conds: dict[int, float] = {}
    for degree in range(1, MAX_DEGREE + 1):
        if len(xy) < len(monomials(degree)) + SPARE_POINTS:
            continue
        A = basis(u, v, degree)
        cond = float(np.linalg.cond(A))
        if cond > MAX_CONDITION:
            continue
        Q, _ = np.linalg.qr(A)
        lever = np.sum(Q**2, axis=1)
        e = heights - Q @ (Q.T @ heights)
        loo[degree] = float(np.sqrt(np.mean((e / (1.0 - lever)) ** 2)))
        conds[degree] = cond
    best = min(loo, key=lambda d: (loo[d], d))
    return DegreeChoice(best, conds[best], loo)


def _uv(xy: np.ndarray, bounds: tuple[float, float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    x0, x1, y0, y1 = bounds
    return (2 * xy[:, 0] - x0 - x1) / (x1 - x0), (2 * xy[:, 1] - y0 - y1) / (y1 - y0)


def _spread(xy: np.ndarray) -> float:
    """RMS distance of ``xy`` (n, 2) across its best-fitting line [m]."""
    s = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
    return float(s[-1] / math.sqrt(len(xy)))


def _residuals(T: np.ndarray, xy: np.ndarray, z: np.ndarray, base: np.ndarray) -> np.ndarray:
    local = (base - T[:3, 3]) @ T[:3, :3]
    return local - np.column_stack([xy, z])


def fit_canvas(
    points: CanvasPoints,
    width: float,
    height: float,
    tolerances: CanvasTolerances | None = None,
    surface: bool = True,
) -> CanvasFit:
    """Fit ``base_T_canvas`` (and, from :data:`MIN_SURFACE_POINTS` points spread over the
    ``width`` x ``height`` [m] canvas, its surface unless ``surface`` is False) to
    ``points``.

    Raises:
        CalibrationError: distances that do not match (wrong units), collinear points, a
            mirrored canvas (facing away from the robot), or a point farther from the fit
            than ``tolerances`` allow; the message names the worst point's file line.
    """
    tol = tolerances or CanvasTolerances()
    xy, base = points.xy, points.base
    flat = np.column_stack([xy, np.zeros(len(xy))])
    ratio = float(
        np.linalg.norm(base - base.mean(axis=0)) / np.linalg.norm(flat - flat.mean(axis=0))
    )
    if abs(ratio - 1.0) > tol.scale:
        raise CalibrationError(
            f"the touched points lie {ratio:.3g} times as far apart as their canvas points: "
            "both must be in mm (canvas_*_mm on the canvas, base_*_mm from the pendant)"
        )
    spread = _spread(xy)
    if spread < tol.min_spread:
        raise CalibrationError(
            f"the canvas points are (nearly) collinear: {spread * 1e3:.1f} mm RMS across "
            f"their line (at least {tol.min_spread * 1e3:.0f} mm): touch points spread over "
            "both directions of the canvas"
        )
    notes: list[str] = []
    bounds = (
        min(0.0, float(xy[:, 0].min())),
        max(width, float(xy[:, 0].max())),
        min(0.0, float(xy[:, 1].min())),
        max(height, float(xy[:, 1].max())),
    )
    T = rigid_fit(np.column_stack([xy, np.zeros(len(xy))]), base)
    z = np.zeros(len(xy))
    heights = _residuals(T, xy, z, base)[:, 2]
    choice = _surface_degree_for(xy, heights, (width, height), bounds, notes) if surface else None
    fitted = CanvasSurface()
    evaluations = 1
    if choice is not None:
        T, coef, evaluations = _joint_fit(xy, base, bounds, choice.degree, T)
        full = centred_terms(choice.degree) @ coef
        z = basis(*_uv(xy, bounds), choice.degree) @ full
        fitted = CanvasSurface(choice.degree, tuple(float(c) for c in full), bounds)
    if len(points) == 3:
        notes.append(
            "three points: the frame passes through them exactly and nothing checks them; "
            "touch a fourth (or nine spread over the board for its surface) to check"
        )
    _check_facing(T)
    res = _residuals(T, xy, z, base)
    condition = choice.condition if choice else None
    fit = CanvasFit(T, fitted, res, points.lines, xy, tuple(notes), evaluations, condition)
    _check_residuals(fit, points, tol, choice is not None)
    return fit


def centred_terms(degree: int) -> np.ndarray:
    r"""The map (all monomials, those of degree 2 and up) from the coefficients ``c`` of the
    monomials of degree 2 and up, each less its projection on ``1, u, v`` over the square
    ``[-1, 1]^2``, to the coefficients of every monomial (:func:`robot.surface.monomials`).

    With ``E[u^k] = 1 / (k + 1)`` for even ``k`` (0 for odd) on the square, ``u^i v^j``
    less :math:`E[u^i]E[v^j] + 3E[u^{i+1}]E[v^j]\,u + 3E[u^i]E[v^{j+1}]\,v` has zero mean
    and no tilt over the bounds, so the fitted plane is the surface's mean plane.
    """

    def moment(k: int) -> float:
        return 0.0 if k % 2 else 1.0 / (k + 1)

    terms = monomials(degree)
    M = np.zeros((len(terms), len(terms) - 3))
    for col, (i, j) in enumerate(terms[3:]):
        M[3 + col, col] = 1.0
        M[0, col] = -moment(i) * moment(j)
        M[1, col] = -3.0 * moment(i + 1) * moment(j)
        M[2, col] = -3.0 * moment(i) * moment(j + 1)
    return M


def _joint_fit(
    xy: np.ndarray,
    base: np.ndarray,
    bounds: tuple[float, float, float, float],
    degree: int,
    T0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Pose and surface together: ``min sum |R (x, y, h(x, y)) + t - p|^2`` over the
    rotation (a rotation vector about ``T0``'s), ``t`` and the coefficients of
    :func:`centred_terms` (the pose carries the surface's mean offset and tilt, which
    leaves the problem one solution), by Levenberg-Marquardt (scipy ``least_squares``)
    from ``T0`` and the surface fitted to its residual heights. Returns the pose, the
    coefficients and the residual evaluations."""
    A = basis(*_uv(xy, bounds), degree) @ centred_terms(degree)
    R0 = T0[:3, :3]
    coef0 = np.linalg.lstsq(A, ((base - T0[:3, 3]) @ R0)[:, 2], rcond=None)[0]

    def pose(p: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_rotvec(p[:3]).as_matrix() @ R0
        T[:3, 3] = p[3:6]
        return T

    def residual(p: np.ndarray) -> np.ndarray:
        T = pose(p)
        local = np.column_stack([xy, A @ p[6:]])
        return (local @ T[:3, :3].T + T[:3, 3] - base).ravel()

    x0 = np.concatenate([np.zeros(3), T0[:3, 3], coef0])
    sol = least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return pose(sol.x), sol.x[6:], int(sol.nfev)


def _surface_degree_for(
    xy: np.ndarray,
    heights: np.ndarray,
    size: tuple[float, float],
    bounds: tuple[float, float, float, float],
    notes: list[str],
) -> DegreeChoice | None:
    """The surface degree the points and their ``heights`` above the fitted plane [m]
    support; None (with a note saying why) for the plane."""
    if len(xy) < MIN_SURFACE_POINTS:
        return None
    span_x = float(np.ptp(xy[:, 0])) / size[0]
    span_y = float(np.ptp(xy[:, 1])) / size[1]
    if min(span_x, span_y) < MIN_SURFACE_SPAN:
        notes.append(
            f"no surface fitted: the points span {span_x:.0%} of the canvas width and "
            f"{span_y:.0%} of its height (at least {MIN_SURFACE_SPAN:.0%} of each)"
        )
        return None
    choice = surface_degree(xy, heights, bounds)
    if choice.degree == 1:
        others = ", ".join(f"degree {d} {e * 1e3:.3f} mm" for d, e in choice.loo.items() if d > 1)
        notes.append(
            "no surface fitted: the board is flat within the touch noise (a left-out point's "
            f"height is predicted within {choice.loo[1] * 1e3:.3f} mm RMS by the plane"
            + (f", {others})" if others else "; no curved surface is pinned by these points)")
        )
        return None
    return choice


def _check_facing(base_T_canvas: np.ndarray) -> None:
    """Refuse a canvas whose painted side (canvas +z) faces away from the robot's shoulder:
    the points were labelled mirrored (x and y swapped, or one of them reversed), which
    a rigid fit to flat points turns into the board seen from behind."""
    shoulder = np.array([0.0, 0.0, irb120.DH_D[0]])
    if float((shoulder - base_T_canvas[:3, 3]) @ base_T_canvas[:3, 2]) <= 0.0:
        raise CalibrationError(
            "the points describe a canvas facing away from the robot (seen from behind): "
            "canvas x must run to the painter's right and y up, as the painter sees the "
            "canvas (are the x and y columns swapped, or one reversed?)"
        )


def _check_residuals(
    fit: CanvasFit, points: CanvasPoints, tol: CanvasTolerances, has_surface: bool
) -> None:
    """Refuse a fit with a point beyond the tolerances, naming the worst one's file line."""
    plane = fit.in_plane / tol.in_plane
    normal = np.abs(fit.normal) / tol.normal
    k = int(np.argmax(np.maximum(plane, normal)))
    if max(plane[k], normal[k]) <= 1.0:
        return
    x, y = points.xy[k] * 1e3
    where = f"line {fit.lines[k]} (canvas {x:.1f}, {y:.1f} mm)"
    if plane[k] >= normal[k]:
        raise CalibrationError(
            f"point on {where} is {fit.in_plane[k] * 1e3:.2f} mm off the fitted canvas "
            f"along it (tolerance {tol.in_plane * 1e3:g} mm): a mistyped or mis-touched point?"
        )
    hint = (
        "a mistyped or mis-touched point?"
        if has_surface
        else "the board is not flat: touch nine or more points spread over it to fit its surface"
    )
    raise CalibrationError(
        f"point on {where} is {fit.normal[k] * 1e3:+.2f} mm off the fitted "
        f"{'surface' if has_surface else 'plane'} along the canvas normal "
        f"(tolerance {tol.normal * 1e3:g} mm): {hint}"
    )
