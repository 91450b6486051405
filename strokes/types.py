"""Immutable stroke data: :class:`Stroke` and :class:`Drawing`.

All coordinates are in the canvas frame: origin at the canvas' bottom-left corner, x to
the right, y up, in metres. Arrays are copied on the way in and made read-only.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import safeio

from .errors import FormatError

__all__ = ["FORMAT", "Stroke", "Drawing", "normalize_color"]

#: format tag of ``strokes.json``
FORMAT = "paintplan.strokes/1"

_HEX = re.compile(r"^#[0-9a-f]{6}$")


def normalize_color(color: str) -> str:
    """Return ``color`` as lower-case ``"#rrggbb"``; accepts ``"#rgb"`` too.

    Raises:
        ValueError: anything else.
    """
    text = color.strip().lower()
    if re.fullmatch(r"#[0-9a-f]{3}", text):
        text = "#" + "".join(c * 2 for c in text[1:])
    if not _HEX.match(text):
        raise ValueError(f"colour {color!r} is not '#rrggbb'")
    return text


def _readonly_points(points: ArrayLike) -> NDArray[np.float64]:
    array = np.array(points, dtype=np.float64, copy=True)
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 2:
        raise ValueError(f"stroke points must have shape (N>=2, 2), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError("stroke points must be finite")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Stroke:
    """One brush stroke: a polyline painted with one brush and one colour.

    Attributes:
        points: (N, 2) vertices in the canvas frame [m], read-only, N >= 2.
        width: brush width, i.e. the diameter of the footprint [m].
        color: paint colour ``"#rrggbb"``.
        layer: colour layer; layers are painted in increasing order.
    """

    points: NDArray[np.float64]
    width: float
    color: str = "#000000"
    layer: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _readonly_points(self.points))
        width = float(self.width)
        if not (math.isfinite(width) and width > 0.0):
            raise ValueError(f"stroke width must be positive, got {self.width!r}")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "color", normalize_color(self.color))
        if int(self.layer) != self.layer or self.layer < 0:
            raise ValueError(f"stroke layer must be a non-negative integer, got {self.layer!r}")
        object.__setattr__(self, "layer", int(self.layer))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stroke):
            return NotImplemented
        return (
            self.width == other.width
            and self.color == other.color
            and self.layer == other.layer
            and np.array_equal(self.points, other.points)
        )

    def __hash__(self) -> int:
        return hash((self.width, self.color, self.layer, self.points.tobytes()))

    @property
    def length(self) -> float:
        r"""Polyline length :math:`\sum_i \|p_{i+1} - p_i\|` [m]."""
        return float(np.sum(np.hypot(*np.diff(self.points, axis=0).T)))

    @property
    def start(self) -> NDArray[np.float64]:
        """First vertex [m]."""
        return self.points[0]

    @property
    def end(self) -> NDArray[np.float64]:
        """Last vertex [m]."""
        return self.points[-1]

    @property
    def closed(self) -> bool:
        """True when the last vertex repeats the first (within 1 um)."""
        return bool(np.hypot(*(self.points[-1] - self.points[0])) < 1e-6)

    def reversed(self) -> Stroke:
        """The same stroke painted the other way."""
        return Stroke(self.points[::-1], self.width, self.color, self.layer)

    def with_points(self, points: ArrayLike) -> Stroke:
        """A copy with other vertices and the same brush, colour and layer."""
        return Stroke(np.asarray(points), self.width, self.color, self.layer)

    def to_dict(self, index: int) -> dict[str, Any]:
        """The ``strokes.json`` entry of this stroke at position ``index``."""
        return {
            "index": index,
            "points": [[float(x), float(y)] for x, y in self.points],
            "width": self.width,
            "color": self.color,
            "layer": self.layer,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Stroke:
        """Build a stroke from a ``strokes.json`` entry."""
        return cls(
            np.asarray(data["points"], dtype=np.float64),
            float(data["width"]),
            str(data.get("color", "#000000")),
            int(data.get("layer", 0)),
        )


def _default_palette(strokes: Sequence[Stroke]) -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for stroke in sorted(strokes, key=lambda s: s.layer):
        seen.setdefault(stroke.color, None)
    return tuple(seen)


@dataclass(frozen=True, eq=False)
class Drawing:
    """Strokes on a canvas, in painting order.

    Attributes:
        width: canvas width along canvas x [m].
        height: canvas height along canvas y [m].
        strokes: strokes in painting order; a stroke's position is its ``index``.
        palette: colours used, in layer order (derived from the strokes when empty).
    """

    width: float
    height: float
    strokes: tuple[Stroke, ...] = ()
    palette: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        width, height = float(self.width), float(self.height)
        if not (width > 0 and height > 0 and math.isfinite(width) and math.isfinite(height)):
            raise ValueError(f"canvas size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        strokes = tuple(self.strokes)
        for stroke in strokes:
            if not isinstance(stroke, Stroke):
                raise TypeError(f"Drawing.strokes must hold Stroke, got {type(stroke).__name__}")
        object.__setattr__(self, "strokes", strokes)
        palette = tuple(normalize_color(c) for c in self.palette)
        used = _default_palette(strokes)
        missing = [c for c in used if c not in palette]
        object.__setattr__(self, "palette", palette + tuple(missing))

    def __len__(self) -> int:
        return len(self.strokes)

    def __iter__(self) -> Iterator[Stroke]:
        return iter(self.strokes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Drawing):
            return NotImplemented
        return (self.width, self.height, self.palette) == (
            other.width,
            other.height,
            other.palette,
        ) and self.strokes == other.strokes

    __hash__ = None  # type: ignore[assignment]

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) of the canvas [m]."""
        return (self.width, self.height)

    @property
    def layers(self) -> tuple[int, ...]:
        """Distinct layers in increasing order."""
        return tuple(sorted({s.layer for s in self.strokes}))

    def with_strokes(self, strokes: Iterable[Stroke]) -> Drawing:
        """A copy on the same canvas with other strokes (palette kept, then extended)."""
        return Drawing(self.width, self.height, tuple(strokes), self.palette)

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of all vertices [m]; raises on an empty drawing."""
        if not self.strokes:
            raise ValueError("an empty drawing has no bounds")
        points = np.concatenate([s.points for s in self.strokes])
        lo, hi = points.min(axis=0), points.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def paint_length(self) -> float:
        """Total length of brush-down motion [m]."""
        return float(sum(s.length for s in self.strokes))

    def travel_length(self, start: ArrayLike | None = None) -> float:
        r"""Pen-up travel :math:`\sum_k \|a_{k+1} - b_k\|` between consecutive strokes [m].

        ``a_k`` and ``b_k`` are the first and last vertex of stroke ``k``. When ``start``
        (x, y) is given, the travel from it to the first stroke is included.
        """
        if not self.strokes:
            return 0.0
        a = np.array([s.points[0] for s in self.strokes])
        b = np.array([s.points[-1] for s in self.strokes])
        total = float(np.sum(np.hypot(*(a[1:] - b[:-1]).T)))
        if start is not None:
            total += float(np.hypot(*(a[0] - np.asarray(start, dtype=float))))
        return total

    def to_dict(self) -> dict[str, Any]:
        """The ``paintplan.strokes/1`` document as plain Python data."""
        return {
            "format": FORMAT,
            "canvas": {"width": self.width, "height": self.height},
            "palette": list(self.palette),
            "strokes": [s.to_dict(i) for i, s in enumerate(self.strokes)],
        }

    def to_json(self, indent: int | None = None) -> str:
        """Serialise to ``strokes.json`` text (format ``paintplan.strokes/1``)."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any) -> Drawing:
        """Build a drawing from ``paintplan.strokes/1`` data (as from :meth:`to_dict`).

        Strokes are put in the order of their ``index``. Top-level ``width``/``height`` are
        accepted in place of the ``canvas`` object.

        Raises:
            FormatError: wrong format tag, missing or malformed fields.
        """
        if not isinstance(data, dict):
            raise FormatError("strokes document must be a JSON object")
        if data.get("format") != FORMAT:
            raise FormatError(f"format must be {FORMAT!r}, got {data.get('format')!r}")
        try:
            canvas = data.get("canvas", data)
            width, height = float(canvas["width"]), float(canvas["height"])
            entries = data["strokes"]
            if not isinstance(entries, list):
                raise FormatError("'strokes' must be a list")
            indexed = []
            for position, entry in enumerate(entries):
                index = int(entry.get("index", position))
                indexed.append((index, Stroke.from_dict(entry)))
            indices = [i for i, _ in indexed]
            if len(set(indices)) != len(indices):
                raise FormatError("stroke indices must be unique")
            indexed.sort(key=lambda item: item[0])
            return cls(width, height, tuple(s for _, s in indexed), tuple(data.get("palette", ())))
        except FormatError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            # AttributeError: a stroke or palette entry of the wrong JSON type (null, 1, [])
            raise FormatError(f"malformed strokes document: {error}") from error

    @classmethod
    def from_json(cls, text: str | bytes) -> Drawing:
        """Parse ``strokes.json`` text.

        Raises:
            FormatError: not JSON or not ``paintplan.strokes/1``.
        """
        try:
            data = safeio.parse_json(text)
        except safeio.DocumentError as error:
            raise FormatError(str(error)) from None
        return cls.from_dict(data)
