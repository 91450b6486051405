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
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element, tostring

import numpy as np
from numpy.typing import NDArray

import safeio

from .errors import InputError, NothingToDrawError
from .svg_structure import expanded_shapes, settle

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


def _check_safe(data: bytes, source: str | Path | None) -> Element:
    """Refuse entity declarations, external references and too many shapes (counted with
    every ``<use>`` expanded), in any encoding; returns the parsed tree.

    Raises:
        InputError: an unsafe construct, XML that does not parse, or too many shapes.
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
    try:
        shapes = expanded_shapes(root, MAX_SVG_SHAPES)
    except RecursionError:
        raise InputError("SVG nested too deeply", source) from None
    except ValueError as error:
        raise InputError(f"SVG {error}", source) from None
    if shapes > MAX_SVG_SHAPES:
        raise InputError(
            f"SVG too large: {shapes} shapes or more with every <use> expanded (at most "
            f"{MAX_SVG_SHAPES}; join paths or simplify)",
            source,
        )
    return root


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

    Painted as the SVG specification paints them: ``<symbol>`` only where used, one child
    of each ``<switch>`` (:mod:`strokes.svg_structure`), ``stroke-dasharray`` as its
    dashes, ``clip-path`` clipping the strokes. What cannot be painted is said once per
    kind with a count (a warning): text, images, the inside of filled shapes (painted as
    their outlines), masks and clips it cannot follow.

    Raises:
        InputError: unsafe or malformed SVG.
        NothingToDrawError: no drawable element.
    """
    import svgelements as se

    root = _check_safe(data, source)
    if settle(root):
        data = tostring(root, encoding="utf-8")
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
    unpainted: Counter[str] = Counter()
    try:
        for element, clips in _walk(svg):
            for poly, color, stroke_width in _element_paths(element, clips, chord, unpainted):
                paths.append(SvgPath(poly, color, stroke_width))
                if len(paths) > MAX_SVG_PIECES:
                    raise InputError(
                        f"SVG too large: more than {MAX_SVG_PIECES} pieces to paint (dashes "
                        "count one each; join paths or simplify)",
                        source,
                    )
    except _OutOfRange:
        raise InputError("SVG geometry out of range (coordinates not finite)", source) from None
    except RecursionError:
        raise InputError("SVG nested too deeply", source) from None
    for what, n in sorted(unpainted.items()):
        log.warning("SVG: %d %s", n, _UNPAINTED[what])
    if not paths:
        raise NothingToDrawError("SVG has nothing drawable (no stroked or filled shapes)", source)
    return SvgDocument(tuple(paths), size, None if source is None else Path(source))


#: most pieces (subpaths, dashes) one SVG paints: 20,000 shapes of a few subpaths each
MAX_SVG_PIECES = 100_000

#: what is said of each kind of content that is not painted (or not as drawn)
_UNPAINTED = {
    "text": "<text> element(s) not painted (convert text to paths)",
    "image": "<image> element(s) not painted (raster images inside an SVG)",
    "fill": "filled shape(s) painted as their outlines only (svg mode paints strokes)",
    "mask": "mask(s) ignored: the masked shapes are painted whole",
    "clip": "clip path(s) that could not be followed: the shapes are painted unclipped",
    "dash": "dash pattern(s) not understood: painted solid",
}


class _OutOfRange(Exception):
    """A curve whose length is not finite (coordinates near the float range)."""


Clips = tuple[tuple[object, object], ...]  #: (element referring to a clip path, the clip path)
Dashes = tuple[NDArray[np.float64], float]  #: dash and gap lengths, offset [user units]


def _walk(node: object, clips: Clips = ()) -> Iterator[tuple[object, Clips]]:
    """Every element of svgelements' tree with the clip paths of it and its ancestors."""
    clip = getattr(node, "clip_path", None)
    if clip is not None:
        clips = (*clips, (node, clip))
    yield node, clips
    if isinstance(node, list):
        for child in node:
            yield from _walk(child, clips)


def _element_paths(
    element: object, clips: Clips, chord: float, unpainted: Counter[str]
) -> Iterator[tuple[NDArray[np.float64], str, float | None]]:
    """(polyline, colour, stroke width or None) of each piece ``element`` paints."""
    import svgelements as se

    if isinstance(element, se.Text):
        unpainted["text"] += 1
        return
    if isinstance(element, se.Image):
        unpainted["image"] += 1
        return
    if not isinstance(element, se.Shape) or not _visible(element):
        return
    stroke = _color(element.stroke)
    fill = _color(element.fill)
    if isinstance(element, se.SimpleLine):
        fill = None  # a line has no inside: without a stroke it is invisible
    if stroke is None and fill is None:
        return
    sw = float(element.implicit_stroke_width or 0.0) if stroke else 0.0
    if stroke is not None and sw <= 0.0:  # stroke-width 0 paints no stroke (SVG 1.1)
        log.warning("SVG: skipping the stroke of a %s of width 0", type(element).__name__)
        stroke = None
        if fill is None:
            return
    if str(element.values.get("mask", "none")).strip() not in ("", "none"):
        unpainted["mask"] += 1
    color, width = (stroke, sw if sw > 0 else None) if stroke else (fill, None)
    assert color is not None
    try:
        shape = abs(se.Path(element))
    except Exception as error:
        log.warning("skipping SVG element %s: %s", type(element).__name__, error)
        return
    if fill is not None and _encloses(shape, chord, 4 * max(sw, 1.0) ** 2):
        unpainted["fill"] += 1
    region = _clip_region(clips, chord, unpainted)
    dashes = _dashes(element, unpainted) if stroke else None
    for poly in _subpaths(shape, chord):
        for piece in _dash(poly, dashes) if dashes is not None else (poly,):
            for clipped in _clip(piece, region):
                if len(clipped) >= 2 and np.ptp(clipped, axis=0).max() > 0:
                    yield clipped, color, width


def _encloses(shape: object, chord: float, area: float) -> bool:
    """True when the subpaths of ``shape`` enclose more than ``area`` [user units^2]
    (shoelace): a fill that shows beyond the outline painted in its place."""
    total = 0.0
    for poly in _subpaths(shape, chord):
        x, y = poly[:, 0], poly[:, 1]
        total += abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2
    return total > area


def _subpaths(shape: object, chord: float) -> Iterator[NDArray[np.float64]]:
    """The polylines of a reified svgelements Path, curves sampled about ``chord`` apart."""
    import svgelements as se

    for sub in shape.as_subpaths():  # type: ignore[attr-defined]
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
                    raise _OutOfRange
                pts.append(sampled)
        if pts:
            poly = np.concatenate(pts)
            if len(poly) >= 2 and np.all(np.isfinite(poly)):
                yield poly


def _ctm(element: object) -> object:
    """The element's current transformation matrix (svgelements keeps its SVG text)."""
    import svgelements as se

    return se.Matrix(str(getattr(element, "values", {}).get("transform", "")))


def _dashes(element: object, unpainted: Counter[str]) -> Dashes | None:
    """(dash and gap lengths, offset) in the root's user units, None for a solid stroke."""
    values = getattr(element, "values", {})
    text = str(values.get("stroke-dasharray", "none")).strip()
    if text in ("", "none", "inherit"):
        return None
    try:
        lengths = [float(v.removesuffix("px")) for v in text.replace(",", " ").split()]
        offset = float(str(values.get("stroke-dashoffset", "0")).strip().removesuffix("px") or 0)
    except ValueError:  # percentages, ems: no viewport to resolve them against here
        unpainted["dash"] += 1
        return None
    if not lengths or any(not math.isfinite(v) or v < 0 for v in lengths) or sum(lengths) <= 0:
        return None  # SVG 1.1: a negative value is an error (solid); all zero is solid
    if len(lengths) % 2:
        lengths *= 2
    m = _ctm(element)
    scale = math.sqrt(abs(m.a * m.d - m.b * m.c))  # type: ignore[attr-defined]
    if not (math.isfinite(offset) and scale > 0):
        return None
    return np.asarray(lengths) * scale, offset * scale


def _dash(poly: NDArray[np.float64], dashes: Dashes) -> list[NDArray[np.float64]]:
    """The painted pieces of ``poly`` under a dash pattern (``pattern``, ``offset``)."""
    pattern, offset = dashes
    seg = np.hypot(*np.diff(poly, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total, period = float(s[-1]), float(pattern.sum())
    if total <= 0 or total / period > MAX_SVG_PIECES:
        return [poly] if total <= 0 else []
    edges = np.concatenate([[0.0], np.cumsum(pattern)])  # on: [edges[2k], edges[2k+1])
    start = -(offset % period)
    pieces = []
    while start < total:
        for k in range(0, len(pattern), 2):
            a, b = start + edges[k], start + edges[k + 1]
            a, b = max(a, 0.0), min(b, total)
            if b > a:
                inner = (s > a) & (s < b)
                ends = np.interp([a, b], s, np.arange(len(s)))
                pts = [_at(poly, ends[0]), *poly[inner], _at(poly, ends[1])]
                pieces.append(np.asarray(pts))
        start += period
    return pieces


def _at(poly: NDArray[np.float64], u: float) -> NDArray[np.float64]:
    """The point at fractional vertex index ``u`` of ``poly``."""
    i = min(int(u), len(poly) - 2)
    t = u - i
    return poly[i] * (1 - t) + poly[i + 1] * t


def _clip_region(clips: Clips, chord: float, unpainted: Counter[str]) -> object:
    """The intersection of the clip paths (a shapely geometry), None when unclipped."""
    if not clips:
        return None
    from shapely import Polygon, make_valid, union_all

    region = None
    for referrer, clip in clips:
        if str(getattr(clip, "values", {}).get("clipPathUnits", "")) == "objectBoundingBox":
            unpainted["clip"] += 1
            continue
        # clip shapes are reified in their own context; the clip applies in the user space
        # of the element that refers to it
        move = ~_ctm(clip) * _ctm(referrer)  # type: ignore[operator]
        parts = []
        for child in _clip_shapes(clip):
            rings = [
                Polygon(_transformed(poly, move))
                for poly in _subpaths(_reified_path(child), chord)
                if len(poly) >= 3
            ]
            if not rings:
                continue
            rule = str(getattr(child, "values", {}).get("clip-rule", "nonzero")).strip()
            shape = make_valid(rings[0])
            for ring in rings[1:]:
                ring = make_valid(ring)
                shape = shape.symmetric_difference(ring) if rule == "evenodd" else shape.union(ring)
            parts.append(shape)
        area = union_all(parts) if parts else Polygon()
        region = area if region is None else region.intersection(area)
    return region


def _clip_shapes(clip: object) -> Iterator[object]:
    import svgelements as se

    for child in clip:  # type: ignore[attr-defined]
        if isinstance(child, se.Shape):
            yield child
        elif isinstance(child, list):
            yield from _clip_shapes(child)


def _reified_path(shape: object) -> object:
    import svgelements as se

    return abs(se.Path(shape))


def _transformed(poly: NDArray[np.float64], m: object) -> NDArray[np.float64]:
    a, b, c, d, e, f = (float(getattr(m, k)) for k in "abcdef")
    return np.column_stack(
        [a * poly[:, 0] + c * poly[:, 1] + e, b * poly[:, 0] + d * poly[:, 1] + f]
    )


def _clip(poly: NDArray[np.float64], region: object) -> list[NDArray[np.float64]]:
    """The parts of ``poly`` inside ``region`` (all of it when ``region`` is None)."""
    if region is None:
        return [poly]
    from shapely import LineString

    inside = LineString(poly).intersection(region)
    lines = getattr(inside, "geoms", [inside])
    return [
        np.asarray(g.coords, dtype=np.float64)
        for g in lines
        if g.geom_type == "LineString" and len(g.coords) >= 2
    ]


def read_svg(path: str | Path) -> SvgDocument:
    """Read and parse an SVG file (size-capped; see :func:`parse_svg`)."""
    path = Path(path)
    try:
        data = safeio.read_bytes(path, MAX_SVG_BYTES, "SVG")
    except FileNotFoundError as error:
        raise InputError("no such file", path) from error
    except OSError as error:
        raise InputError(safeio.read_error(error), path) from error
    return parse_svg(data, path)
