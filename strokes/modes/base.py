"""What every stroke mode receives and returns.

A mode is a function ``run(source, params) -> list[Stroke]`` that turns a decoded
source (a :class:`~strokes.picture.Picture` or an :class:`~strokes.svg.SvgDocument`)
into raw strokes already placed in canvas metres. :func:`strokes.geometry.postprocess`
cleans them up afterwards, identically for every mode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..brush import DEFAULT_BRUSH, BrushSpec
from ..geometry import Placement, fit_curve, fit_placement
from ..palette import DEFAULT_POTS, hex_to_rgb, to_lab
from ..types import Stroke

__all__ = ["ModeParams", "Mode", "DEFAULT_WIDTH", "DEFAULT_MARGIN", "place", "to_strokes"]

#: brush width used when none is given [m]
DEFAULT_WIDTH = 2e-3
#: canvas margin used when none is given [m]
DEFAULT_MARGIN = 10e-3


@dataclass(frozen=True)
class ModeParams:
    """Parameters shared by the modes; lengths in metres, angles in radians.

    Attributes:
        canvas: (width, height) of the canvas [m].
        margin: free border on every side [m].
        width: brush width [m]; ``None`` is the mode's default (SVG: its own widths).
        spacing: hatch line spacing at full darkness [m]; ``None`` is twice the width.
        angle: hatch angle from canvas +x, counter-clockwise [rad].
        colors: number of paint colours K (``paint`` mode).
        threshold: grey level in (0, 1) below which a pixel is ink; ``None`` is Otsu's.
        fit: scale the source to fill the canvas; ``False`` keeps an SVG's physical size.
        seed: random seed (``paint`` mode).
        options: mode-specific extras, e.g. ``{"method": "canny"}`` for ``outline``.
        palette: the paints there are ("#rrggbb" pot colours; the paper is implied).
        brush_spec: the widths the brush can paint.
    """

    canvas: tuple[float, float] = (0.297, 0.210)
    margin: float = DEFAULT_MARGIN
    width: float | None = None
    spacing: float | None = None
    angle: float = np.pi / 4
    colors: int = 4
    threshold: float | None = None
    fit: bool = True
    seed: int = 0
    options: tuple[tuple[str, Any], ...] = ()
    palette: tuple[str, ...] = DEFAULT_POTS
    brush_spec: BrushSpec = DEFAULT_BRUSH

    @property
    def brush(self) -> float:
        """Brush width [m], the default when not given."""
        return self.brush_spec.clamp(DEFAULT_WIDTH) if self.width is None else self.width

    @property
    def ink(self) -> str:
        """The darkest pot (lowest CIELAB lightness): the colour of line and hatch modes."""
        lightness = to_lab(hex_to_rgb(self.palette))[:, 0]
        return self.palette[int(np.argmin(lightness))]

    def option(self, name: str, default: Any) -> Any:
        """A mode-specific option, or ``default``."""
        return dict(self.options).get(name, default)


Mode = Callable[[Any, ModeParams], list[Stroke]]


def place(box: tuple[float, float, float, float], params: ModeParams) -> Placement:
    """Fit a source box onto the canvas within the margins (see :func:`fit_placement`)."""
    return fit_placement(box, params.canvas, params.margin)


#: RMS tolerance of the curve fit of traced lines [picture px]. On scikit-image's horse
#: outline (edges traced on the blurred grey), direction changes > 8 deg per 100 mm and
#: mean distance to potrace's curve: 0.35 px 8.4 / 0.14 mm, 0.4 px 7.9 / 0.16 mm,
#: 0.45 px 6.9 / 0.17 mm, 0.5 px 6.7 / 0.19 mm; a circle of 40 px comes out 0.35 px RMS
#: from its radius at 0.45 (0.41 at 0.5)
FIT_TOLERANCE = 0.45


def to_strokes(
    polylines: list[NDArray[np.float64]],
    placement: Placement,
    width: float,
    color: str = "#000000",
    layer: int = 0,
    smoothing: int = 0,
) -> list[Stroke]:
    """Fit pixel polylines with smooth curves (:func:`strokes.geometry.fit_curve`, within
    :data:`FIT_TOLERANCE`, corners kept) unless ``smoothing`` is 0, map them to the canvas and
    wrap them as strokes."""
    out = []
    for uv in polylines:
        if len(uv) < 2:
            continue
        pts = placement.to_canvas(fit_curve(uv, FIT_TOLERANCE) if smoothing else uv)
        if np.ptp(pts, axis=0).max() <= 0:
            continue
        out.append(Stroke(pts, width, color, layer))
    return out
