"""Read and write ``strokes.json`` files; writes are atomic."""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import safeio

from .errors import FormatError, InputError
from .types import Drawing

__all__ = [
    "read_strokes_json",
    "write_strokes_json",
    "atomic_write_bytes",
    "MAX_STROKES_JSON_BYTES",
]

#: largest strokes.json read [bytes]: ten times the 10,000 strokes of 250 points a plan takes
MAX_STROKES_JSON_BYTES = 200_000_000

log = logging.getLogger(__name__)


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _umask_mode()


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and
    :func:`os.replace`, so that readers never see a partial file.

    Raises:
        safeio.RefusedFileError: ``path`` exists and is not a regular file (a device node,
            a FIFO: never replaced).
        OSError: cannot be written; named after ``path``, never after the temporary.
    """
    target = Path(path)
    safeio.check_output_file(target)
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or "."
        )
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(target)) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes it 0600; give the usual umask mode
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(target)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def write_strokes_json(drawing: Drawing, path: str | Path, indent: int | None = None) -> Path:
    """Write ``drawing`` as ``paintplan.strokes/1`` to ``path`` atomically."""
    target = atomic_write_bytes(path, drawing.to_json(indent=indent).encode("utf-8"))
    log.info("wrote %d strokes to %s", len(drawing), target)
    return target


def read_strokes_json(path: str | Path) -> Drawing:
    """Read a ``paintplan.strokes/1`` file.

    Raises:
        InputError: the file cannot be read.
        FormatError: it is not a valid strokes document.
    """
    try:
        data = safeio.read_bytes(path, MAX_STROKES_JSON_BYTES, "strokes.json")
    except OSError as error:
        raise InputError(safeio.read_error(error), path) from error
    try:
        return Drawing.from_json(data)
    except FormatError as error:
        raise FormatError(str(error), path) from error
