"""Read SVG files safely into coloured polylines (via :mod:`svgelements`).

Safety: the file is read into memory (size-capped) and first parsed by :mod:`defusedxml`
(expat, so every encoding the XML declares or its byte-order mark implies: UTF-8, UTF-16,
Latin-1...), which refuses any entity declaration (so no entity expansion, internal or
external) and any external reference; a plain ``<!DOCTYPE svg PUBLIC ...>`` without an
internal subset is accepted (its DTD is never fetched). Only then does :mod:`svgelements`
parse it, from memory; it never fetches references.

Geometry comes out in SVG user units of the outermost viewport at 96 px per inch, i.e.
:data:`METRES_PER_PX` metres each, y down, with every nested transform, the viewBox and
physical units (mm, cm, in, pt) applied.
"""

from __future__ import annotations

import io
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .errors import InputError, NothingToDrawError

__all__ = [
    "SvgPath",
    "SvgDocument",
    "read_svg",
    "parse_svg",
    "METRES_PER_PX",
    "MAX_SVG_BYTES",
    "MAX_SVG_SHAPES",
]

log = logging.getLogger(__name__)

#: CSS pixel [m]: svgelements resolves physical units at 96 px per inch, converting
#: mm with its rounded 0.0393701 in/mm; using the same factor keeps mm exact
METRES_PER_PX = 1e-3 / (96.0 * 0.0393701)
#: largest SVG file read [bytes]
MAX_SVG_BYTES = 20_000_000
#: most shapes (path, line, polyline, polygon, rect, circle, ellipse) an SVG may hold: far
#: more give more strokes than a plan supports (planner.settings.MAX_STROKES), so they are
#: refused before parsing
MAX_SVG_SHAPES = 20_000
_SHAPES = frozenset({"path", "line", "polyline", "polygon", "rect", "circle", "ellipse"})


def _check_safe(data: bytes, source: str | Path | None) -> None:
    """Refuse entity declarations, external references and too many shapes, in any encoding.

    Raises:
        InputError: an unsafe construct, or XML that does not parse.
    """
    from xml.etree.ElementTree import ParseError

    import defusedxml.ElementTree as safe_et
    from defusedxml import DefusedXmlException

    try:
        root = safe_et.fromstring(
            data, forbid_dtd=False, forbid_entities=True, forbid_external=True
        )
    except DefusedXmlException as error:
        raise InputError(
            f"SVG declares entities or external references, refused for safety ({error})",
            source,
        ) from None
    except (ParseError, ValueError, LookupError) as error:  # LookupError: unknown encoding
        raise InputError(f"cannot parse SVG: {error}", source) from None
    shapes = sum(
        1 for e in root.iter() if isinstance(e.tag, str) and e.tag.rpartition("}")[2] in _SHAPES
    )
    if shapes > MAX_SVG_SHAPES:
        raise InputError(
            f"SVG too large: {shapes} shapes (at most {MAX_SVG_SHAPES}; join paths or simplify)",
            source,
        )


@dataclass(frozen=True, eq=False)
class SvgPath:
    """One drawable subpath.

    Attributes:
        points: (N, 2) vertices in user units (px), y down.
        color: "#rrggbb" of the stroke (or of the fill for unstroked shapes).
        width: stroke width in user units, ``None`` when the shape has no stroke.
    """

    points: NDArray[np.float64]
    color: str
    width: float | None


@dataclass(frozen=True, eq=False)
class SvgDocument:
    """Drawable content of an SVG file.

    Attributes:
        paths: subpaths in document order.
        size: (width, height) of the viewport in px, if the SVG gives it.
        path: file read, if any.
    """

    paths: tuple[SvgPath, ...]
    size: tuple[float, float] | None
    path: Path | None = None

    @property
    def box(self) -> tuple[float, float, float, float]:
        """Bounding box (u0, v0, u1, v1) of all vertices [px]."""
        pts = np.concatenate([p.points for p in self.paths])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _color(value: object) -> str | None:
    """'#rrggbb' of an svgelements Color, None for none/transparent."""
    if value is None or getattr(value, "value", None) is None:
        return None
    if getattr(value, "alpha", 255) == 0:
        return None
    hexrgb = getattr(value, "hexrgb", None)
    return str(hexrgb).lower() if hexrgb else None


def _visible(element: object) -> bool:
    """False for visibility hidden/collapse or zero opacity."""
    values = getattr(element, "values", {}) or {}
    if str(values.get("visibility", "visible")).strip().lower() in ("hidden", "collapse"):
        return False
    try:
        return float(values.get("opacity", 1.0)) > 0.0
    except (TypeError, ValueError):
        return True


def _sample_segment(seg: object, chord: float) -> NDArray[np.float64] | None:
    """Points along a curved segment (excluding its start) about ``chord`` apart.

    None when the segment's length is not a finite number (coordinates near the float range).
    """
    probe = np.asarray(seg.npoint(np.linspace(0.0, 1.0, 17)), dtype=np.float64)  # type: ignore[attr-defined]
    with np.errstate(over="ignore", invalid="ignore"):
        length = float(np.sum(np.hypot(*np.diff(probe, axis=0).T)))
        pieces = length / max(chord, 1e-12)
    if not math.isfinite(pieces):
        return None
    count = int(min(4000, max(8, math.ceil(pieces))))
    pts = np.asarray(seg.npoint(np.linspace(0.0, 1.0, count + 1)), dtype=np.float64)  # type: ignore[attr-defined]
    return pts[1:]


def parse_svg(data: bytes, source: str | Path | None = None) -> SvgDocument:
    """Parse SVG bytes into drawable subpaths (see the module doc for safety).

    Raises:
        InputError: unsafe or malformed SVG.
        NothingToDrawError: no drawable element.
    """
    import svgelements as se

    _check_safe(data, source)
    try:
        svg = se.SVG.parse(io.BytesIO(data), reify=True, ppi=96.0)
    except Exception as error:  # svgelements raises a wide variety on malformed XML
        raise InputError(f"cannot parse SVG: {error}", source) from error
    if not isinstance(svg, se.SVG):  # e.g. a root <svg> outside the SVG namespace
        raise InputError("not an SVG document (no <svg> root in the SVG namespace)", source)
    width = getattr(svg, "width", None)
    height = getattr(svg, "height", None)
    size = (float(width), float(height)) if width and height else None
    diag = math.hypot(*size) if size else 1000.0
    chord = diag / 2000.0
    paths: list[SvgPath] = []
    skipped = 0
    for element in svg.elements():
        if isinstance(element, se.Text | se.Image):
            skipped += 1
            continue
        if not isinstance(element, se.Shape):
            continue
        if not _visible(element):
            continue
        stroke = _color(element.stroke)
        fill = _color(element.fill)
        if isinstance(element, se.SimpleLine):
            fill = None  # a line has no inside: without a stroke it is invisible
        if stroke is None and fill is None:
            continue
        sw = float(element.implicit_stroke_width or 0.0) if stroke else 0.0
        if stroke is not None and sw <= 0.0:  # stroke-width 0 paints no stroke (SVG 1.1)
            log.warning("SVG: skipping the stroke of a %s of width 0", type(element).__name__)
            stroke = None
            if fill is None:
                continue
        color, width = (stroke, sw if sw > 0 else None) if stroke else (fill, None)
        assert color is not None
        try:
            shape = abs(se.Path(element))
        except Exception as error:
            log.warning("skipping SVG element %s: %s", type(element).__name__, error)
            continue
        for sub in shape.as_subpaths():
            pts: list[NDArray[np.float64]] = []
            for seg in sub:
                if isinstance(seg, se.Move):
                    if seg.end is not None:
                        pts = [np.array([[seg.end.x, seg.end.y]], dtype=np.float64)]
                elif isinstance(seg, se.Close | se.Line):
                    if seg.end is not None:
                        pts.append(np.array([[seg.end.x, seg.end.y]], dtype=np.float64))
                elif isinstance(seg, se.CubicBezier | se.QuadraticBezier | se.Arc):
                    sampled = _sample_segment(seg, chord)
                    if sampled is None:
                        raise InputError(
                            "SVG geometry out of range (coordinates not finite)", source
                        )
                    pts.append(sampled)
            if not pts:
                continue
            poly = np.concatenate(pts)
            if len(poly) >= 2 and np.all(np.isfinite(poly)) and np.ptp(poly, axis=0).max() > 0:
                paths.append(SvgPath(poly, color, width))
    if skipped:
        log.info("SVG: ignored %d text/image elements", skipped)
    if not paths:
        raise NothingToDrawError("SVG has nothing drawable (no stroked or filled shapes)", source)
    return SvgDocument(tuple(paths), size, None if source is None else Path(source))


def read_svg(path: str | Path) -> SvgDocument:
    """Read and parse an SVG file (size-capped; see :func:`parse_svg`)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_SVG_BYTES:
            raise InputError(f"SVG too large: {size} bytes (limit {MAX_SVG_BYTES})", path)
        data = path.read_bytes()
    except FileNotFoundError as error:
        raise InputError("no such file", path) from error
    except OSError as error:
        raise InputError(f"cannot read: {error.strerror or error}", path) from error
    return parse_svg(data, path)
