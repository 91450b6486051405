"""Writing a calibrated cell file: the base file with the fitted tables set, all else kept.

The base file (``--config``, or the bundled default cell file) is edited with tomlkit,
which keeps every other key, the comments and the layout; the new text must load as a
cell (``robot.cell_file.cell_from_dict``, the reach check included) before it is written,
atomically (temporary file and rename), so a refused calibration leaves the file as it was.
"""

from __future__ import annotations

import datetime
import tomllib
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit
from scipy.spatial.transform import Rotation

from planner.calibrate.errors import CalibrationError
from planner.job import file_hash
from robot.calibration import CalibrationRecord
from robot.cell import Cell
from robot.cell_file import cell_from_dict, default_cell_toml, read_cell_file
from robot.errors import ConfigError
from strokes.io import atomic_write_bytes

#: Decimals the pose is written with: 0.1 um of origin, 1e-6 deg of rotation (5 nm at the
#: far corner of an A4 canvas), far below any touch; the file stays readable.
ORIGIN_DECIMALS = 7
ANGLE_DECIMALS = 6


def read_base(config: Path | None) -> tuple[str, Cell]:
    """The base cell file's text (the bundled default cell file when ``config`` is None)
    and its cell (without the reach check: the calibration moves the canvas).

    Raises:
        ConfigError: unreadable or not a cell file, or a bad key.
    """
    if config is None:
        text = default_cell_toml()
        return text, cell_from_dict(tomllib.loads(text), check_reach=False)
    text, data = read_cell_file(config)
    return text, cell_from_dict(data, check_reach=False)


def record(kind: str, source: Path, figures: Mapping[str, float | int | str]) -> CalibrationRecord:
    """The provenance of a calibration from ``source``: its name, sha256, now (UTC)."""
    date = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return CalibrationRecord(kind, source.name, file_hash(source), date, tuple(figures.items()))


def pose_keys(base_T_canvas: np.ndarray) -> dict[str, list[float]]:
    """``canvas.origin`` [m] and ``canvas.rpy_deg`` (fixed-axis x, y, z) [deg] of a pose."""
    with warnings.catch_warnings():  # gimbal lock: scipy still returns an exact triple
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(base_T_canvas[:3, :3]).as_euler("xyz", degrees=True)
    return {
        "origin": [round(float(v), ORIGIN_DECIMALS) for v in base_T_canvas[:3, 3]],
        "rpy_deg": [round(float(v), ANGLE_DECIMALS) for v in rpy],
    }


def _set(table: Any, key: str, value: Any) -> None:
    """``table[key] = value``, keeping the comment on the line of the old value."""
    new = tomlkit.item(value)
    if key in table:
        old = table.item(key) if hasattr(table, "item") else None
        if old is not None and old.trivia.comment:
            new.trivia.comment_ws = old.trivia.comment_ws or "  "
            new.trivia.comment = old.trivia.comment
    table[key] = new


def _table(doc: Any, key: str, super_table: bool = False) -> Any:
    """``doc[key]`` as a table, added (at the end) when missing."""
    if key not in doc:
        doc[key] = tomlkit.table(is_super_table=super_table)
    return doc[key]


def updated_text(
    base_text: str,
    set_keys: Mapping[str, Mapping[str, Any]],
    replace_tables: Mapping[str, tuple[str, Mapping[str, Any]] | None],
    record_: CalibrationRecord,
) -> str:
    """``base_text`` with the keys ``set_keys[table][key]`` set, the tables
    ``replace_tables[name]`` replaced by ``(comment, contents)`` (or removed for None), and
    ``[calibration.<kind>]`` replaced by ``record_``; every other key and comment kept."""
    doc = tomlkit.parse(base_text)
    for name, keys in set_keys.items():
        table = doc if name == "" else _table(doc, name)
        for key, value in keys.items():
            _set(table, key, value)
    for name, content in replace_tables.items():
        if name in doc:
            del doc[name]
        if content is not None:
            comment, values = content
            t = tomlkit.table()
            t.add(tomlkit.comment(comment))
            for key, value in values.items():
                t[key] = value
            doc[name] = t
    calibration = _table(doc, "calibration", super_table=True)
    if record_.kind in calibration:
        del calibration[record_.kind]
    t = tomlkit.table()
    for key, value in record_.to_dict().items():
        t[key] = value
    calibration[record_.kind] = t
    return tomlkit.dumps(doc)


def commit(out: Path, text: str, config: Path | None, force: bool) -> Cell:
    """Check that ``text`` loads as a cell (reach check included) and write it to ``out``
    atomically; returns the cell as loaded. ``out`` may be the base file ``config``
    (updated in place); another existing file only with ``force``.

    Raises:
        CalibrationError: the calibrated cell does not load (the canvas out of reach, say),
            or ``out`` exists and may not be replaced; ``out`` is then untouched.
    """
    try:
        cell = cell_from_dict(tomllib.loads(text))
    except ConfigError as exc:
        raise CalibrationError(f"the calibrated cell is not usable: {exc}") from None
    same = config is not None and out.exists() and out.resolve() == config.resolve()
    if out.is_dir():
        raise CalibrationError(f"{out}: is a directory, expected a cell file (.toml)")
    if out.exists() and not same and not force:
        raise CalibrationError(
            f"{out}: exists (use --force to replace it, or give it as --config to update it)"
        )
    if not out.parent.exists():
        raise CalibrationError(f"{out.parent}: no such folder")
    try:
        atomic_write_bytes(out, text.encode("utf-8"))
    except OSError as exc:
        raise CalibrationError(f"{out}: cannot write ({exc.strerror})") from None
    return cell
