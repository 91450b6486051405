"""The validator's own reading of the canvas surface: heights above the canvas plane.

A calibrated cell carries the painted surface as a polynomial height map (plan.json's
``cell.surface``: ``degree``, ``coefficients`` in the planner's monomial order, ``bounds``).
The checker evaluates it its own way, sharing no code with the planner: the coefficients
are laid into a matrix ``C[i, j]`` of ``u^i v^j`` and summed by
:func:`numpy.polynomial.polynomial.polyval2d`,

.. math:: h(x, y) = \\sum_{i, j} C_{ij}\\, u^i v^j, \\quad
          u = \\operatorname{clip}\\Big(\\frac{2x - x_0 - x_1}{x_1 - x_0}, -1, 1\\Big), \\quad
          v = \\operatorname{clip}\\Big(\\frac{2y - y_0 - y_1}{y_1 - y_0}, -1, 1\\Big)

(the surface held level beyond its bounds). Without a ``surface`` the canvas is the plane.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as P

__all__ = ["MAX_SURFACE_HEIGHT", "SurfaceMap"]

#: Largest ``|h|`` the checker accepts on a surface [m]: the cell loader's own bound (a
#: board bowed more than 10 mm is re-laid, not calibrated); beyond it plan.json is malformed.
MAX_SURFACE_HEIGHT = 0.010
_MAX_DEGREE = 3


@dataclass(frozen=True)
class SurfaceMap:
    """Heights of the painted surface above the canvas plane [m], along the canvas normal.

    Attributes:
        coefficients: ``C[i, j]`` [m] of ``u^i v^j`` ((d+1, d+1)); None: the flat plane.
        bounds: ``(x0, x1, y0, y1)`` [m], the canvas rectangle the polynomial holds.
    """

    coefficients: np.ndarray | None = None
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @property
    def flat(self) -> bool:
        """True for the plane itself."""
        return self.coefficients is None

    @classmethod
    def from_table(cls, table: Mapping[str, Any] | None) -> SurfaceMap:
        """The surface of a ``cell.surface`` table (``{"degree", "coefficients", "bounds"}``,
        coefficients ordered by total degree, then falling power of ``u``); None: flat.

        Raises:
            ValueError: a degree outside 0..3, a coefficient count not matching it, a
                number that is not finite, bounds that are not a rectangle, or heights
                beyond :data:`MAX_SURFACE_HEIGHT` over the bounds.
        """
        if table is None:
            return cls()
        degree = table["degree"]
        if isinstance(degree, bool) or not isinstance(degree, int):
            raise ValueError(f"surface degree: expected an integer, got {degree!r}")
        if not 0 <= degree <= _MAX_DEGREE:
            raise ValueError(f"surface degree must be 0..{_MAX_DEGREE}, got {degree}")
        coefficients = [float(c) for c in table["coefficients"]]
        bounds = tuple(float(b) for b in table["bounds"])
        terms = (degree + 1) * (degree + 2) // 2
        if len(coefficients) != terms:
            raise ValueError(
                f"a degree-{degree} surface has {terms} coefficients, got {len(coefficients)}"
            )
        if not all(math.isfinite(c) for c in (*coefficients, *bounds)) or len(bounds) != 4:
            raise ValueError(f"surface coefficients and bounds must be 4 finite numbers: {bounds}")
        x0, x1, y0, y1 = bounds
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"surface bounds must be a rectangle x0 < x1, y0 < y1: {bounds}")
        C = np.zeros((degree + 1, degree + 1))
        k = 0
        for total in range(degree + 1):
            for j in range(total + 1):  # u^(total - j) v^j
                C[total - j, j] = coefficients[k]
                k += 1
        surface = cls(C, (x0, x1, y0, y1))
        highest = float(np.abs(surface.height(_corners_and_grid(surface.bounds))).max())
        if highest > MAX_SURFACE_HEIGHT:
            raise ValueError(
                f"surface reaches {highest * 1e3:.1f} mm from the canvas plane "
                f"(at most {MAX_SURFACE_HEIGHT * 1e3:.0f} mm)"
            )
        return surface

    @classmethod
    def from_coefficients(
        cls, degree: int, coefficients: Sequence[float], bounds: Sequence[float]
    ) -> SurfaceMap:
        """:meth:`from_table` of the three numbers' lists (a flat surface when empty)."""
        if not len(coefficients):
            return cls()
        return cls.from_table(
            {"degree": degree, "coefficients": list(coefficients), "bounds": list(bounds)}
        )

    def height(self, xy: np.ndarray) -> np.ndarray:
        """``h`` at canvas points ``xy`` (n, 2) [m] -> (n,) [m]; zeros when flat."""
        p = np.atleast_2d(np.asarray(xy, dtype=float))
        if self.coefficients is None:
            return np.zeros(len(p))
        x0, x1, y0, y1 = self.bounds
        u = np.clip((2.0 * p[:, 0] - x0 - x1) / (x1 - x0), -1.0, 1.0)
        v = np.clip((2.0 * p[:, 1] - y0 - y1) / (y1 - y0), -1.0, 1.0)
        return np.asarray(P.polyval2d(u, v, self.coefficients), dtype=float)


def _corners_and_grid(bounds: tuple[float, float, float, float], n: int = 21) -> np.ndarray:
    """An ``n`` x ``n`` grid over ``bounds`` (edges included) (n*n, 2) [m]."""
    x0, x1, y0, y1 = bounds
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    return np.column_stack([gx.ravel(), gy.ravel()])
