"""The canvas surface: its height above the canvas plane, and points placed on it.

A board is never quite flat. :class:`CanvasSurface` is the painted surface's height ``h``
above the plane of ``base_T_canvas`` along the canvas normal (canvas z), a low-order
bivariate polynomial over the canvas (``paintplan calibrate canvas`` fits it from touched
points); the default, without coefficients, is the flat plane ``h = 0``.

:func:`canvas_points` (canvas point and height above the surface to the base frame) and
:func:`heights_above` (base-frame points to their height above the surface) are the one
way the planner goes between the two; on a flat surface they compute exactly what the
plane alone gives, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Highest total degree of a surface polynomial (10 coefficients): a bowed board bends
#: smoothly, and the 9-25 points a user touches support no more with redundancy.
MAX_DEGREE = 3
#: Largest plausible ``|h|`` over the canvas [m]: a board bowed more than this is re-laid,
#: not calibrated (and a typo in a coefficient shows up here).
MAX_HEIGHT = 0.010
#: Largest plausible surface slope ``|grad h|`` [m/m] (5 deg, the planner's default tilt
#: tolerance): the brush is held along the canvas normal, so a surface steeper than that
#: would be pressed at a lean beyond what painting allows.
MAX_SLOPE = math.tan(math.radians(5.0))


def monomials(degree: int) -> list[tuple[int, int]]:
    """Exponents ``(i, j)`` of ``u^i v^j`` with ``i + j <= degree``, by total degree, then
    falling power of ``u``: 1; u, v; u^2, uv, v^2; ... (``(degree + 1)(degree + 2) / 2``)."""
    return [(total - j, j) for total in range(degree + 1) for j in range(total + 1)]


def basis(u: np.ndarray, v: np.ndarray, degree: int) -> np.ndarray:
    """The design matrix ``A[k, m] = u_k^i_m v_k^j_m`` (n, terms) of :func:`monomials`."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    return np.column_stack([u**i * v**j for i, j in monomials(degree)])


@dataclass(frozen=True)
class CanvasSurface:
    r"""Height of the painted surface above the canvas plane [m], along the canvas normal.

    .. math:: h(x, y) = \sum_m c_m\, u^{i_m} v^{j_m}, \quad
              u = \frac{2x - x_0 - x_1}{x_1 - x_0}, \quad v = \frac{2y - y_0 - y_1}{y_1 - y_0}

    with ``(x, y)`` clamped to ``bounds`` (so ``u, v`` in [-1, 1]: the surface is held
    level beyond the area it was fitted on) and the exponents of :func:`monomials`.

    Attributes:
        degree: total degree of the polynomial, at most :data:`MAX_DEGREE`.
        coefficients: ``c_m`` [m], one per monomial; empty: the flat plane ``h = 0``.
        bounds: ``(x0, x1, y0, y1)`` [m], the canvas-frame rectangle the polynomial holds.

    Raises:
        ValueError: a degree out of range, a coefficient count not matching it, or bounds
            that are not a finite rectangle (the cell loader reports these by key first).
    """

    degree: int = 0
    coefficients: tuple[float, ...] = ()
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.coefficients:
            return
        if not 0 <= self.degree <= MAX_DEGREE:
            raise ValueError(f"surface degree must be 0..{MAX_DEGREE}, got {self.degree}")
        if len(self.coefficients) != len(monomials(self.degree)):
            raise ValueError(
                f"a degree-{self.degree} surface has {len(monomials(self.degree))} "
                f"coefficients, got {len(self.coefficients)}"
            )
        x0, x1, y0, y1 = self.bounds
        if not (all(math.isfinite(b) for b in self.bounds) and x1 > x0 and y1 > y0):
            raise ValueError(f"surface bounds must be a rectangle x0 < x1, y0 < y1: {self.bounds}")

    @property
    def flat(self) -> bool:
        """True for the plane itself (no coefficients)."""
        return not self.coefficients

    def _uv(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Clamped normalised coordinates ``u, v`` of ``xy`` (n, 2) and where the clamp held
        them (True inside the bounds)."""
        p = np.atleast_2d(np.asarray(xy, dtype=float))
        x0, x1, y0, y1 = self.bounds
        u = (2.0 * p[:, 0] - x0 - x1) / (x1 - x0)
        v = (2.0 * p[:, 1] - y0 - y1) / (y1 - y0)
        return np.clip(u, -1.0, 1.0), np.clip(v, -1.0, 1.0), np.abs(u) <= 1.0, np.abs(v) <= 1.0

    def height(self, xy: np.ndarray) -> np.ndarray:
        """``h`` at canvas points ``xy`` (n, 2) [m] -> (n,) [m]; zeros when flat."""
        p = np.atleast_2d(np.asarray(xy, dtype=float))
        if self.flat:
            return np.zeros(len(p))
        u, v, _, _ = self._uv(p)
        return basis(u, v, self.degree) @ np.asarray(self.coefficients)

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        """``(dh/dx, dh/dy)`` at ``xy`` (n, 2) [m/m] -> (n, 2); zero across a clamped edge."""
        p = np.atleast_2d(np.asarray(xy, dtype=float))
        out = np.zeros((len(p), 2))
        if self.flat:
            return out
        u, v, inside_u, inside_v = self._uv(p)
        c = np.asarray(self.coefficients)
        du = np.zeros(len(p))
        dv = np.zeros(len(p))
        for cm, (i, j) in zip(c, monomials(self.degree), strict=True):
            if i:
                du += cm * i * u ** (i - 1) * v**j
            if j:
                dv += cm * j * u**i * v ** (j - 1)
        x0, x1, y0, y1 = self.bounds
        out[:, 0] = np.where(inside_u, du * 2.0 / (x1 - x0), 0.0)
        out[:, 1] = np.where(inside_v, dv * 2.0 / (y1 - y0), 0.0)
        return out

    def normal(self, xy: np.ndarray) -> np.ndarray:
        """Unit surface normals at ``xy`` (n, 2) in the canvas frame (n, 3), toward the brush:
        ``(-dh/dx, -dh/dy, 1) / |.|``."""
        g = self.gradient(xy)
        n = np.column_stack([-g, np.ones(len(g))])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def extremes(self, samples: int = 41) -> tuple[float, float]:
        """``(max |h| [m], max |grad h| [m/m])`` on a ``samples`` x ``samples`` grid of the
        bounds (edges included); ``(0, 0)`` when flat."""
        if self.flat:
            return 0.0, 0.0
        x0, x1, y0, y1 = self.bounds
        gx, gy = np.meshgrid(np.linspace(x0, x1, samples), np.linspace(y0, y1, samples))
        xy = np.column_stack([gx.ravel(), gy.ravel()])
        slope = np.linalg.norm(self.gradient(xy), axis=1)
        return float(np.abs(self.height(xy)).max()), float(slope.max())


def canvas_points(
    base_T_canvas: np.ndarray, surface: CanvasSurface, xy: np.ndarray, z: float | np.ndarray
) -> np.ndarray:
    """Base-frame points (n, 3) [m] at ``z`` [m] above the surface (along the canvas normal)
    over the canvas points ``xy`` (n, 2) [m]: ``base_T_canvas (x, y, h(x, y) + z)``.

    The press direction and the tool axis stay the canvas normal: a calibrated surface
    moves the points along it, nothing else (``h`` is added only when the surface is not
    flat, so a flat canvas gives the plane's points bit for bit).
    """
    xy = np.atleast_2d(xy)
    zz = np.broadcast_to(z, len(xy))
    if not surface.flat:
        zz = zz + surface.height(xy)
    local = np.column_stack([xy, zz])
    return local @ base_T_canvas[:3, :3].T + base_T_canvas[:3, 3]


def heights_above(
    base_T_canvas: np.ndarray, surface: CanvasSurface, points: np.ndarray
) -> np.ndarray:
    """Height [m] of base-frame ``points`` (n, 3) above the surface, along the canvas
    normal: canvas z minus ``h`` at the point's canvas (x, y). On a flat surface exactly
    ``(p - o) . n``, the plane's height."""
    p = np.asarray(points, dtype=float)
    if surface.flat:
        return (p - base_T_canvas[:3, 3]) @ base_T_canvas[:3, 2]
    local = (p - base_T_canvas[:3, 3]) @ base_T_canvas[:3, :3]
    return local[..., 2] - surface.height(np.reshape(local[..., :2], (-1, 2))).reshape(
        local.shape[:-1]
    )
