"""The :mod:`strokes` entry points: pictures and SVGs to a :class:`~strokes.types.Drawing`."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import safeio

from .brush import DEFAULT_BRUSH, BrushSpec
from .errors import InputError, ModeError, NothingToDrawError
from .geometry import GeometryOptions, postprocess
from .modes import LINE_MODES, RASTER_MODES, ModeParams, get_mode
from .modes.base import DEFAULT_MARGIN
from .palette import DEFAULT_POTS
from .picture import MAX_SIDE, Picture, picture_from_array, read_picture
from .svg import SvgDocument, read_svg
from .types import Drawing, normalize_color

__all__ = ["load", "vectorize", "default_mode", "metric_for", "A4_LANDSCAPE"]

log = logging.getLogger(__name__)

#: default canvas: A4 landscape (width, height) [m]
A4_LANDSCAPE = (0.297, 0.210)

_SVG_SUFFIXES = (".svg",)


def _is_svg(path: Path) -> bool:
    """An ``.svg`` name, or a file that starts as XML text (after a byte-order mark and
    white space) with ``<svg`` near its start. A picture is never taken for one: its
    binary header comes first, whatever its text chunks hold."""
    if path.suffix.lower() in _SVG_SUFFIXES:
        return True
    try:
        with safeio.open_regular(path) as handle:  # never blocks on a FIFO
            head = handle.read(1024)
    except OSError:
        return False  # the reader says why
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):  # UTF-16 text
        head = head.decode("utf-16", errors="ignore").encode("utf-8")
    head = head.removeprefix(b"\xef\xbb\xbf").lstrip().lower()
    return head.startswith(b"<") and b"<svg" in head


def default_mode(path: str | Path) -> str:
    """``svg`` for SVG files, ``sketch`` (contours plus tone) for every raster picture:
    painted from the planned trajectory it scores far above ``outline`` on photos and
    filled shapes (``benchmarks/results/fidelity.md``) and draws line art as ``outline``
    does, at a few times the painting time on photos and silhouettes."""
    return "svg" if _is_svg(Path(path)) else "sketch"


def metric_for(mode: str) -> str:
    """Similarity metric suited to a mode: ``edges`` for line modes, else ``tone``."""
    return "edges" if mode in LINE_MODES else "tone"


def vectorize(
    source: Picture | SvgDocument | NDArray[np.generic],
    mode: str,
    params: ModeParams,
    geometry: GeometryOptions,
) -> Drawing:
    """Run one mode on a decoded source, clean the strokes up, return the drawing.

    Raises:
        ModeError: the mode does not take this kind of source.
        NothingToDrawError: no stroke survives.
    """
    run = get_mode(mode)
    if params.width is not None:
        params.brush_spec.check(params.width, "width")
    if isinstance(source, np.ndarray):
        source = picture_from_array(source)
    if isinstance(source, SvgDocument) and mode != "svg":
        raise ModeError(f"mode {mode!r} needs a raster picture; use mode 'svg' for SVG input")
    if isinstance(source, Picture) and mode not in RASTER_MODES:
        raise ModeError(f"mode {mode!r} needs an SVG; raster modes are {', '.join(RASTER_MODES)}")
    if isinstance(source, Picture) and source.contrast < 2.0 / 255.0:
        raise NothingToDrawError("picture is blank (no contrast)", source.path)
    t0 = time.perf_counter()
    raw = run(source, params)
    t1 = time.perf_counter()
    strokes = postprocess(raw, geometry)
    if not strokes:
        raise NothingToDrawError(
            f"mode {mode!r} found only strokes shorter than {geometry.min_length * 1e3:.1f} mm",
            getattr(source, "path", None),
        )
    lo = params.margin
    hi = (params.canvas[0] - params.margin, params.canvas[1] - params.margin)
    if params.fit or mode != "svg":
        # guard against round-off at the margin: the placement keeps everything inside
        strokes = [
            s.with_points(np.clip(s.points, [lo, lo], hi))
            if (s.points.min() < lo or np.any(s.points > hi))
            else s
            for s in strokes
        ]
    t2 = time.perf_counter()
    log.info(
        "%s: %d raw strokes -> %d (mode %.2f s, geometry %.2f s)",
        mode,
        len(raw),
        len(strokes),
        t1 - t0,
        t2 - t1,
    )
    return Drawing(params.canvas[0], params.canvas[1], tuple(strokes))


def _check(
    canvas: tuple[float, float], margin: float, colors: int, **lengths: float | None
) -> None:
    """Raise :class:`ModeError` on a value no mode can use."""
    if colors < 1:
        raise ModeError(f"colors must be at least 1, got {colors}")
    for name, value in (
        ("margin", margin),
        *((n, lengths[n]) for n in ("step", "simplify", "merge")),
    ):
        if value is not None and value < 0:
            raise ModeError(f"{name} must not be negative, got {value}")
    for name in ("width", "spacing"):
        value = lengths[name]
        if value is not None and value <= 0:
            raise ModeError(f"{name} must be positive, got {value}")
    if 2 * margin >= min(canvas):
        raise ModeError(f"margin {margin * 1e3:.1f} mm leaves no room on the canvas")


def _read(path: Path, max_side: int) -> Picture | SvgDocument:
    if not path.exists():
        raise InputError("no such file", path)
    return read_svg(path) if _is_svg(path) else read_picture(path, max_side=max_side)


def load(
    path: str | Path,
    mode: str | None = None,
    *,
    canvas: tuple[float, float] = A4_LANDSCAPE,
    margin: float = DEFAULT_MARGIN,
    width: float | None = None,
    spacing: float | None = None,
    angle: float = math.pi / 4,
    colors: int = 4,
    threshold: float | None = None,
    fit: bool = True,
    seed: int = 0,
    step: float = 1e-3,
    simplify: float = 0.1e-3,
    merge: float = 0.5e-3,
    min_length: float = 2e-3,
    max_length: float | None = 0.25,
    max_side: int = MAX_SIDE,
    options: Mapping[str, Any] | None = None,
    palette: Sequence[str] = DEFAULT_POTS,
    brush: BrushSpec = DEFAULT_BRUSH,
) -> Drawing:
    """Read a picture (PNG, JPEG, BMP, TIFF) or an SVG and turn it into brush strokes.

    All lengths are in metres and angles in radians.

    Args:
        path: input file.
        mode: ``outline``, ``centerline``, ``hatch``, ``sketch``, ``paint`` or ``svg``;
            ``None`` picks ``svg`` for SVG files and ``sketch`` otherwise.
        canvas: (width, height) of the canvas [m].
        margin: free border kept on every side [m].
        width: brush width [m]; ``None`` is 2 mm (SVG: its own stroke widths; paint: the
            finest of the brush's widths, from its widest press down).
        spacing: hatch spacing of the lightest tone's line family [m]; ``None`` follows
            the line width (see :mod:`strokes.modes.hatch`).
        angle: hatch angle from canvas +x, counter-clockwise [rad].
        colors: at most this many pots of ``palette`` for ``paint``.
        threshold: ink grey level in (0, 1) for line modes; ``None`` is Otsu's.
        fit: fit the source into the margins (``False`` keeps an SVG's physical size).
        seed: random seed.
        step: resampling spacing along strokes [m]; 0 keeps the simplified vertices.
        simplify: Ramer-Douglas-Peucker tolerance [m].
        merge: join strokes whose ends are closer than this [m].
        min_length: drop strokes shorter than this [m].
        max_length: split strokes longer than this, the paint of one dip [m]; ``None``
            never splits.
        max_side: longest side of the raster working copy [px].
        options: mode-specific extras (``outline``: ``method``; ``paint``: ``widths``;
            ``hatch``: ``fill``, ``length``, a line length budget [m]).
        palette: the pots' paint colours "#rrggbb" (the paper is implied).
        brush: the widths the brush can paint; no stroke gets another.

    Raises:
        InputError: unreadable, unsafe, too large or blank input.
        ModeError: unknown mode, a mode that does not take this kind of file, a bad value.
    """
    path = Path(path)
    mode = default_mode(path) if mode is None else mode
    get_mode(mode)
    source = _read(path, max_side)
    _check(
        canvas,
        margin,
        colors,
        width=width,
        spacing=spacing,
        step=step,
        simplify=simplify,
        merge=merge,
    )
    if not palette:
        raise ModeError("the palette needs at least one pot colour")
    params = ModeParams(
        canvas=(float(canvas[0]), float(canvas[1])),
        margin=margin,
        width=width,
        spacing=spacing,
        angle=angle,
        colors=colors,
        threshold=threshold,
        fit=fit,
        seed=seed,
        options=tuple(sorted((options or {}).items())),
        palette=tuple(normalize_color(c) for c in palette),
        brush_spec=brush,
    )
    geometry = GeometryOptions(
        merge_tolerance=merge,
        simplify_tolerance=simplify,
        step=step,
        min_length=min_length,
        max_length=max_length,
    )
    return vectorize(source, mode, params, geometry)
