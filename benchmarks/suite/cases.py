"""The plan-quality suite's cases: bundled pictures of each kind and generated stress cases.

A :class:`Case` makes its :class:`~strokes.types.Drawing` (in painting order) in a temporary
folder, names the cell it is planned in, the picture it is scored against (None for SVGs
and generated drawings) and whether every stroke is expected to be painted in full
(``expect_complete``; False for cases built to have unpaintable parts, whose success is
"every stroke painted or reported, validator ok").

Cases are kept small (tens to a few hundred strokes) so that the full suite runs in minutes
on two cores; ``quick`` marks the subset of ``python -m benchmarks --quick``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

import strokes
from planner.pipeline import StrokeOptions, demo_input, load_drawing
from planner.settings import PlanSettings
from robot.cell import Box, Canvas, Cell, default_cell, easel_cell
from strokes.types import Drawing, Stroke

__all__ = ["Case", "CASES", "QUICK", "case_by_name", "hatch_drawing", "long_strokes_drawing"]


@dataclass(frozen=True)
class Case:
    """One benchmark problem.

    Attributes:
        name: short identifier (``--case NAME``).
        kind: what it exercises ("line art", "svg", "photo", "text", "paint", "stress").
        make: builds ``(drawing, picture)`` in a scratch folder; ``picture`` is the raster
            the painting is scored against, or None (SVG, generated).
        cell: the cell it is planned in.
        metric: similarity metric for the picture ("edges" or "tone").
        expect_complete: every stroke painted in full (False: skipped parts are expected).
        quick: part of the ``--quick`` subset.
        plan: planner settings (defaults unless a case needs otherwise).
    """

    name: str
    kind: str
    make: Callable[[Path], tuple[Drawing, Path | None]]
    cell: Cell = field(default_factory=default_cell)
    metric: str = "edges"
    expect_complete: bool = True
    quick: bool = False
    plan: PlanSettings = field(default_factory=PlanSettings)
    margin: float = StrokeOptions().margin


def _data(name: str) -> Path:
    return demo_input().with_name(name)


def _picture_case(
    source: Callable[[Path], Path], opts: StrokeOptions, cell: Cell | None = None
) -> Callable[[Path], tuple[Drawing, Path | None]]:
    def make(folder: Path) -> tuple[Drawing, Path | None]:
        path = source(folder)
        drawing = load_drawing(path, cell or default_cell(), opts)
        return drawing, (None if path.suffix.lower() == ".svg" else path)

    return make


def _bundled(name: str) -> Callable[[Path], Path]:
    return lambda folder: _data(name)


def _skimage(name: str, side: int, grey: bool = False) -> Callable[[Path], Path]:
    """A scikit-image sample picture downscaled to ``side`` px (long side), as a PNG."""

    def write(folder: Path) -> Path:
        from skimage import data

        image = Image.fromarray(getattr(data, name)())
        if grey:
            image = image.convert("L")
        scale = side / max(image.size)
        size = (max(int(image.width * scale), 1), max(int(image.height * scale), 1))
        path = folder / f"{name}_{side}.png"
        image.resize(size, Image.Resampling.LANCZOS).save(path)
        return path

    return write


def _text(message: str) -> Callable[[Path], Path]:
    """``message`` in PIL's default bitmap font, scaled up 8x (crisp centerlines), as a PNG."""

    def write(folder: Path) -> Path:
        font = ImageFont.load_default()
        box = ImageDraw.Draw(Image.new("L", (1, 1))).textbbox((0, 0), message, font=font)
        small = Image.new("L", (int(box[2]) + 4, int(box[3]) + 4), 255)
        ImageDraw.Draw(small).text((2, 2), message, fill=0, font=font)
        big = small.resize((small.width * 8, small.height * 8), Image.Resampling.NEAREST)
        path = folder / "text.png"
        big.save(path)
        return path

    return write


def hatch_drawing(
    lines: int,
    spacing: float = 0.002,
    length: float = 0.12,
    canvas: tuple[float, float] = (0.297, 0.21),
    width: float = 0.002,
    vertices: int = 2,
) -> Drawing:
    """``lines`` parallel horizontal hatch lines ``spacing`` apart (boustrophedon, so the
    order is already good), centred on the canvas; ``vertices`` points per line."""
    w, h = canvas
    x0, x1 = 0.5 * (w - length), 0.5 * (w + length)
    rows = max(int(math.floor((h - 0.02) / spacing)), 1)
    out = []
    for k in range(lines):
        col, row = divmod(k, rows)
        y = 0.01 + row * spacing + (col % 2) * 0.5 * spacing
        xs = np.linspace(x0, x1, vertices)
        if k % 2:
            xs = xs[::-1]
        out.append(Stroke(np.column_stack([xs, np.full(vertices, y)]), width))
    return Drawing(w, h, tuple(out))


def long_strokes_drawing(
    count: int = 4, canvas: tuple[float, float] = (0.297, 0.21), width: float = 0.002
) -> Drawing:
    """``count`` long spirals and waves (about 0.5 m each), never split for paint loads."""
    w, h = canvas
    cx, cy = 0.5 * w, 0.5 * h
    out = []
    t = np.linspace(0.0, 1.0, 400)
    for k in range(count):
        if k % 2 == 0:
            r = 0.01 + 0.07 * t
            a = 2 * np.pi * 3 * t + k
            pts = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
        else:
            x = 0.02 + (w - 0.04) * t
            pts = np.column_stack([x, cy + 0.08 * np.sin(2 * np.pi * 2.5 * t + k)])
        out.append(Stroke(pts, width))
    return Drawing(w, h, tuple(out))


def _generated(
    build: Callable[[], Drawing], order: bool = False
) -> Callable[[Path], tuple[Drawing, Path | None]]:
    def make(folder: Path) -> tuple[Drawing, Path | None]:
        drawing = build()
        if order:
            drawing, _ = strokes.order(drawing)
        return drawing, None

    return make


def boundary_cell() -> Cell:
    """The table cell with the canvas pushed 15 cm out: its far part is beyond reach."""
    return dataclasses.replace(
        default_cell(), name="boundary", canvas=Canvas(origin=(0.40, 0.1485, 0.005))
    )


def clamp_cell() -> Cell:
    """The table cell with a clamp block standing over the canvas' near edge."""
    clamp = Box("clamp", (0.30, 0.0, 0.03), (0.04, 0.06, 0.06))
    return dataclasses.replace(default_cell(), name="clamp", obstacles=(clamp,))


def _grid_drawing(canvas: tuple[float, float] = (0.297, 0.21), n: int = 9) -> Drawing:
    """Straight strokes across the whole canvas, both directions: they meet every border."""
    w, h = canvas
    out = []
    for y in np.linspace(0.015, h - 0.015, n):
        out.append(Stroke(np.array([[0.015, y], [w - 0.015, y]]), 0.002))
    for x in np.linspace(0.015, w - 0.015, n):
        out.append(Stroke(np.array([[x, 0.015], [x, h - 0.015]]), 0.002))
    return Drawing(w, h, tuple(out))


def _build_cases() -> tuple[Case, ...]:
    return (
        Case(
            "line_art",
            "line art",
            _picture_case(_bundled("demo.png"), StrokeOptions()),
            quick=True,
        ),
        Case("svg", "svg", _picture_case(_bundled("demo.svg"), StrokeOptions()), quick=True),
        Case(
            "photo",
            "photo",
            _picture_case(_skimage("camera", 160, grey=True), StrokeOptions(mode="outline")),
        ),
        Case(
            "text",
            "text",
            _picture_case(_text("paintplan IRB120"), StrokeOptions(mode="centerline")),
            quick=True,
        ),
        Case(
            "paint",
            "paint",
            _picture_case(
                _skimage("astronaut", 128), StrokeOptions(mode="paint", colors=3, width=0.005)
            ),
            metric="tone",
        ),
        Case("hatch", "stress: dense hatching", _generated(lambda: hatch_drawing(120, 0.0015))),
        Case("long", "stress: very long strokes", _generated(long_strokes_drawing), quick=True),
        Case(
            "boundary",
            "stress: canvas partly out of reach",
            _generated(_grid_drawing),
            cell=boundary_cell(),
            expect_complete=False,
            quick=True,
        ),
        Case(
            "easel",
            "stress: easel, near the wrist singularity",
            _picture_case(_bundled("demo.png"), StrokeOptions(), easel_cell()),
            cell=easel_cell(),
        ),
        Case(
            "clamp",
            "stress: obstacle over the canvas edge",
            _generated(_grid_drawing),
            cell=clamp_cell(),
            expect_complete=False,
            quick=True,
        ),
    )


CASES: tuple[Case, ...] = _build_cases()
QUICK: tuple[Case, ...] = tuple(c for c in CASES if c.quick)


def case_by_name(name: str) -> Case:
    """The case called ``name``; ValueError listing the known ones otherwise."""
    for case in CASES:
        if case.name == name:
            return case
    raise ValueError(f"unknown case {name!r} (known: {', '.join(c.name for c in CASES)})")
