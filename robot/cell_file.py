"""Reading cell files: TOML into a :class:`robot.cell.Cell`, errors that name the key.

A file overrides the fields of a preset (``preset = "table"`` by default); a loaded cell is
checked for reach (:func:`robot.reach.check_cell_reachable`) unless asked not to.
"""

from __future__ import annotations

import logging
import math
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import safeio
from robot.calibration_file import parse_brush_model, parse_calibration, parse_surface
from robot.cell import PRESETS, Box, Canvas, Cell, Pot
from robot.errors import ConfigError
from robot.reach import check_cell_reachable
from robot.tool import Brush

log = logging.getLogger(__name__)

#: largest cell file read [bytes] (the bundled one, every key explained, is 2 kB)
MAX_CELL_BYTES = 1_000_000


def _check_keys(section: str, data: dict[str, Any], allowed: set[str]) -> None:
    for key in data:
        if key not in allowed:
            raise ConfigError(
                f"{section}.{key}" if section else key,
                f"unknown key (allowed: {', '.join(sorted(allowed))})",
            )


def _number(key: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"expected a number, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(key, f"must be positive, got {value!r}")
    return float(value)


def _vec3(key: str, value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(key, f"expected a list of 3 numbers, got {value!r}")
    x, y, z = (_number(f"{key}[{i}]", v) for i, v in enumerate(value))
    return (x, y, z)


def _parse_dataclass(section: str, cls: type, data: Any, base: Any) -> Any:
    """Override the fields of ``base`` (a frozen dataclass) from a TOML table."""
    if not isinstance(data, dict):
        raise ConfigError(section, f"expected a table, got {data!r}")
    names = {f.name for f in fields(cls)}
    _check_keys(section, data, names)
    updates: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in data:
            continue
        key = f"{section}.{f.name}"
        value = data[f.name]
        current = getattr(base, f.name)
        if (
            isinstance(current, tuple)
            and len(current) == 3
            and all(isinstance(c, float | int) for c in current)
        ):
            updates[f.name] = _vec3(key, value)
        elif isinstance(current, float | int) and not isinstance(current, bool):
            positive = f.name in {
                "width",
                "height",
                "radius",
                "length",
                "board_thickness",
            }
            updates[f.name] = _number(key, value, positive=positive)
        elif isinstance(current, str):
            if not isinstance(value, str):
                raise ConfigError(key, f"expected a string, got {value!r}")
            updates[f.name] = value
        else:  # pragma: no cover - every field kind is handled above
            raise ConfigError(key, "cannot be set from TOML")
    return replace(base, **updates)


def _parse_box(key: str, data: Any, default: Box | None = None) -> Box:
    base = default or Box("obstacle", (0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    box = _parse_dataclass(key, Box, data, base)
    if any(s <= 0 for s in box.size):
        raise ConfigError(f"{key}.size", f"every size must be positive, got {list(box.size)}")
    return box


def _parse_color(key: str, value: str) -> str:
    v = value.lower()
    if v == "rinse":
        return v
    if len(v) != 7 or v[0] != "#" or any(c not in "0123456789abcdef" for c in v[1:]):
        raise ConfigError(key, f"expected '#rrggbb' or 'rinse', got {value!r}")
    return v


#: Top-level keys of a cell file.
CELL_KEYS = {
    "preset", "name", "canvas", "table", "pots", "obstacles", "brush", "payload_mass",
    "clearance",
}  # fmt: skip
#: Top-level tables ``paintplan calibrate`` writes (robot.calibration).
CALIBRATION_KEYS = {"surface", "brush_model", "calibration"}


def _parse_pots(data: Any) -> tuple[Pot, ...]:
    if not isinstance(data, list):
        raise ConfigError("pots", "expected an array of tables ([[pots]])")
    pots = []
    for i, p in enumerate(data):
        key = f"pots[{i}]"
        if not isinstance(p, dict) or "color" not in p or "base" not in p:
            raise ConfigError(key, "each pot needs 'color' and 'base'")
        pot = _parse_dataclass(key, Pot, p, Pot("#000000", (0.0, 0.0, 0.0)))
        pots.append(replace(pot, color=_parse_color(f"{key}.color", pot.color)))
    return tuple(pots)


def _parse_obstacles(data: Any) -> tuple[Box, ...]:
    if not isinstance(data, list):
        raise ConfigError("obstacles", "expected an array of tables ([[obstacles]])")
    return tuple(_parse_box(f"obstacles[{i}]", o) for i, o in enumerate(data))


def _preset(name: Any) -> Cell:
    if name not in PRESETS:
        raise ConfigError("preset", f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return PRESETS[name]()


def cell_from_dict(data: dict[str, Any], check_reach: bool = True) -> Cell:
    """Build a :class:`Cell` from a parsed TOML document; errors name the key at fault.

    The document's keys override the fields of its ``preset`` (default "table"); a preset
    with overrides and no ``name`` of its own is named ``"<preset>-custom"``. With
    ``check_reach`` the result must pass :func:`robot.reach.check_cell_reachable`.
    """
    _check_keys("", data, CELL_KEYS | CALIBRATION_KEYS)
    cell = _preset(data.get("preset", "table"))
    updates: dict[str, Any] = {}
    if "name" in data:
        if not isinstance(data["name"], str):
            raise ConfigError("name", f"expected a string, got {data['name']!r}")
        updates["name"] = data["name"]
    if "canvas" in data:
        updates["canvas"] = _parse_dataclass("canvas", Canvas, data["canvas"], cell.canvas)
    if "table" in data:
        table = data["table"]
        table = {"name": "table", **table} if isinstance(table, dict) else table
        updates["table"] = _parse_box("table", table, cell.table)
    if "brush" in data:
        updates["brush"] = _parse_dataclass("brush", Brush, data["brush"], cell.brush)
    for key in ("payload_mass", "clearance"):
        if key in data:
            updates[key] = _number(key, data[key])
            if updates[key] < 0:
                raise ConfigError(key, f"must not be negative, got {data[key]!r}")
    if "pots" in data:
        updates["pots"] = _parse_pots(data["pots"])
    if "obstacles" in data:
        updates["obstacles"] = _parse_obstacles(data["obstacles"])
    updates.update(_calibrated(data, updates.get("canvas", cell.canvas)))
    cell = replace(cell, **updates)
    # A preset changed is another cell: a preset's name is kept for the preset itself, so
    # that `paintplan check` holds a plan named after a preset to that preset's scene (and a
    # batch resume, which compares the cells' contents, sees a changed cell).
    if cell.name in PRESETS and cell != PRESETS[cell.name]():
        if "name" in updates:
            log.warning(
                "cell %r differs from the built-in preset of that name: planned as %r",
                cell.name,
                f"{cell.name}-custom",
            )
        cell = replace(cell, name=f"{cell.name}-custom")
    if check_reach:
        check_cell_reachable(cell)
    return cell


def _calibrated(data: dict[str, Any], canvas: Canvas) -> dict[str, Any]:
    """The cell fields of the calibration tables in ``data`` (:data:`CALIBRATION_KEYS`)."""
    out: dict[str, Any] = {}
    if "surface" in data:
        out["surface"] = parse_surface(data["surface"], canvas.width, canvas.height)
    if "brush_model" in data:
        out["brush_model"] = parse_brush_model(data["brush_model"])
    if "calibration" in data:
        out["calibration"] = parse_calibration(data["calibration"])
    return out


def read_cell_file(path: Path) -> tuple[str, dict[str, Any]]:
    """A cell file's text and its TOML table, read as every input is (a regular file of at
    most ``MAX_CELL_BYTES``, UTF-8, TOML within ``safeio``'s nesting and number limits).

    Raises:
        ConfigError: naming the file and what is wrong with it.
    """
    try:
        text = safeio.read_text(path, MAX_CELL_BYTES, "cell file")
    except safeio.RefusedFileError as exc:
        raise ConfigError(str(path), str(exc.strerror)) from None
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read cell file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(str(path), "not a UTF-8 text file (a cell file is TOML)") from None
    try:
        return text, safeio.parse_toml(text)
    except safeio.DocumentError as exc:
        raise ConfigError(str(path), str(exc)) from None


def load_cell(
    path: str | Path | None = None, preset: str | None = None, check_reach: bool = True
) -> Cell:
    """Load a cell from a TOML file (or the named preset / built-in default when ``None``)."""
    if path is None:
        return _preset(preset or "table")
    p = Path(path)
    _, data = read_cell_file(p)
    if preset is not None:
        named = data.setdefault("preset", preset)
        if named != preset:  # one would be silently ignored
            raise ConfigError(
                "preset", f"{p} names preset {named!r}, {preset!r} asked for: give one or the other"
            )
    return cell_from_dict(data, check_reach=check_reach)


def default_cell_toml() -> str:
    """The bundled example cell file (the default cell, written out)."""
    return resources.files("robot").joinpath("data/cell.toml").read_text(encoding="utf-8")
