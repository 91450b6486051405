"""paintplan.strokes: pictures and SVGs to brush strokes on a canvas.

Knows nothing of robots. Canvas frame: origin bottom-left, x right, y up, metres.

>>> import strokes
>>> drawing = strokes.load("house.png", mode="outline", canvas=(0.297, 0.210))
>>> ordered, report = strokes.order(drawing)
>>> strokes.io.write_strokes_json(ordered, "strokes.json")
"""

from __future__ import annotations

from . import canvas, geometry, io, mixing, modes, palette, units
from .api import A4_LANDSCAPE, default_mode, load, metric_for, vectorize
from .brush import DEFAULT_BRUSH, BrushSpec
from .errors import (
    FormatError,
    InputError,
    ModeError,
    NothingToDrawError,
    PictureTooLargeError,
    StrokesError,
    UnitsError,
)
from .geometry import GeometryOptions
from .io import read_strokes_json, write_strokes_json
from .mixing import suggest_pots
from .modes import MODES, ModeParams
from .order import OrderReport, order
from .palette import DEFAULT_POTS, PAPER, posterize
from .picture import Picture, picture_from_array, read_picture
from .render import Similarity, place_picture, render, render_png, save_png, similarity
from .svg import SvgDocument, read_svg
from .types import FORMAT, Drawing, Stroke

__all__ = [
    "A4_LANDSCAPE",
    "BrushSpec",
    "DEFAULT_BRUSH",
    "DEFAULT_POTS",
    "PAPER",
    "palette",
    "canvas",
    "mixing",
    "posterize",
    "suggest_pots",
    "FORMAT",
    "MODES",
    "Drawing",
    "FormatError",
    "GeometryOptions",
    "InputError",
    "ModeError",
    "ModeParams",
    "NothingToDrawError",
    "OrderReport",
    "Picture",
    "PictureTooLargeError",
    "Similarity",
    "Stroke",
    "StrokesError",
    "SvgDocument",
    "UnitsError",
    "default_mode",
    "geometry",
    "io",
    "load",
    "metric_for",
    "modes",
    "order",
    "picture_from_array",
    "place_picture",
    "read_picture",
    "read_strokes_json",
    "read_svg",
    "render",
    "render_png",
    "save_png",
    "similarity",
    "units",
    "vectorize",
    "write_strokes_json",
]
