"""Reading the calibration tables of a cell file: ``[surface]``, ``[brush_model]`` and
``[calibration]`` (see :mod:`robot.calibration`), each checked like every key of the file,
errors naming the key (:class:`robot.errors.ConfigError`)."""

from __future__ import annotations

import math
from typing import Any

from robot.calibration import KINDS, BrushWidthModel, CalibrationRecord
from robot.errors import ConfigError
from robot.surface import MAX_DEGREE, MAX_HEIGHT, MAX_SLOPE, CanvasSurface, monomials

#: Plausible ranges of a mark width model (beyond them a file holds a typo, not a brush):
#: tip width and deepest press up to 20 mm [m], widening 0..10 mm per mm of depth.
MAX_TIP_WIDTH = 0.020
MAX_PRESS_DEPTH = 0.020
MAX_WIDTH_SLOPE = 10.0


def _check_keys(key: str, data: dict[str, Any], allowed: set[str]) -> None:
    for k in data:
        if k not in allowed:
            raise ConfigError(f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _table(key: str, data: Any) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ConfigError(key, f"expected a table, got {data!r}")
    return data


def _number(key: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"expected a number, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(key, f"must be within {lo:g}..{hi:g}, got {value!r}")
    return float(value)


def _numbers(key: str, value: Any, count: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or (count is not None and len(value) != count):
        n = f"{count} " if count is not None else ""
        raise ConfigError(key, f"expected a list of {n}numbers, got {value!r}")
    return tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(value))


def parse_surface(data: Any, width: float, height: float) -> CanvasSurface:
    """The ``[surface]`` table as a :class:`CanvasSurface` over a ``width`` x ``height`` [m]
    canvas: its bounds must cover the canvas (within 1 mm), ``|h| <=``
    :data:`~robot.surface.MAX_HEIGHT` and the slope at most
    :data:`~robot.surface.MAX_SLOPE` over them.

    Raises:
        ConfigError: naming the key at fault.
    """
    d = _table("surface", data)
    _check_keys("surface", d, {"degree", "coefficients", "bounds"})
    for k in ("degree", "coefficients", "bounds"):
        if k not in d:
            raise ConfigError(
                f"surface.{k}", "missing (a surface needs degree, coefficients, bounds)"
            )
    degree = d["degree"]
    if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= MAX_DEGREE:
        raise ConfigError("surface.degree", f"expected an integer 1..{MAX_DEGREE}, got {degree!r}")
    coefficients = _numbers("surface.coefficients", d["coefficients"], len(monomials(degree)))
    x0, x1, y0, y1 = _numbers("surface.bounds", d["bounds"], 4)
    if not (x1 > x0 and y1 > y0):
        raise ConfigError(
            "surface.bounds",
            f"expected [x0, x1, y0, y1] with x0 < x1, y0 < y1, got {d['bounds']!r}",
        )
    slack = 1e-3
    if x0 > slack or y0 > slack or x1 < width - slack or y1 < height - slack:
        raise ConfigError(
            "surface.bounds",
            f"[{x0:g}, {x1:g}, {y0:g}, {y1:g}] m does not cover the canvas "
            f"(0..{width:g} x 0..{height:g} m): calibrate the canvas again",
        )
    surface = CanvasSurface(degree, coefficients, (x0, x1, y0, y1))
    h, slope = surface.extremes()
    if h > MAX_HEIGHT:
        raise ConfigError(
            "surface.coefficients",
            f"the surface reaches {h * 1e3:.1f} mm from the canvas plane "
            f"(at most {MAX_HEIGHT * 1e3:g} mm)",
        )
    if slope > MAX_SLOPE:
        raise ConfigError(
            "surface.coefficients",
            f"the surface slopes {math.degrees(math.atan(slope)):.1f} deg "
            f"(at most {math.degrees(math.atan(MAX_SLOPE)):g} deg)",
        )
    return surface


def parse_brush_model(data: Any) -> BrushWidthModel:
    """The ``[brush_model]`` table (all three keys) as a :class:`BrushWidthModel`.

    Raises:
        ConfigError: naming the key at fault.
    """
    d = _table("brush_model", data)
    keys = ("tip_width", "slope", "max_depth")
    _check_keys("brush_model", d, set(keys))
    missing = [k for k in keys if k not in d]
    if missing:
        raise ConfigError(
            f"brush_model.{missing[0]}", "missing (needs tip_width, slope, max_depth)"
        )
    tip = _number("brush_model.tip_width", d["tip_width"], 0.0, MAX_TIP_WIDTH)
    slope = _number("brush_model.slope", d["slope"], 0.0, MAX_WIDTH_SLOPE)
    depth = _number("brush_model.max_depth", d["max_depth"], 0.0, MAX_PRESS_DEPTH)
    if tip <= 0.0 or depth <= 0.0:
        key = "tip_width" if tip <= 0.0 else "max_depth"
        raise ConfigError(f"brush_model.{key}", "must be positive")
    return BrushWidthModel(tip, slope, depth)


def parse_calibration(data: Any) -> tuple[CalibrationRecord, ...]:
    """The ``[calibration]`` table (sub-tables ``canvas``, ``brush``) as records.

    Raises:
        ConfigError: naming the key at fault.
    """
    d = _table("calibration", data)
    _check_keys("calibration", d, set(KINDS))
    records = []
    for kind in KINDS:
        if kind not in d:
            continue
        key = f"calibration.{kind}"
        t = _table(key, d[kind])
        for k in ("source", "sha256", "date"):
            if not isinstance(t.get(k), str):
                raise ConfigError(f"{key}.{k}", f"expected a string, got {t.get(k)!r}")
        sha = t["sha256"]
        if len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha):
            raise ConfigError(f"{key}.sha256", f"expected 64 hex digits, got {sha!r}")
        figures: list[tuple[str, float | int | str]] = []
        for k, v in t.items():
            if k in ("source", "sha256", "date"):
                continue
            if isinstance(v, str):
                figures.append((k, v))
            elif isinstance(v, int) and not isinstance(v, bool):
                figures.append((k, v))
            else:
                figures.append((k, _number(f"{key}.{k}", v)))
        records.append(CalibrationRecord(kind, t["source"], sha, t["date"], tuple(figures)))
    return tuple(records)
