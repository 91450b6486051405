"""Reading the files a user hands paintplan: regular files only, never more than a limit.

Every input the tool reads (pictures, SVGs, strokes.json, plan.json, trajectory.csv, cell
files) goes through :func:`open_regular` or :func:`read_bytes`, so that none of them can be
an input that never ends or never answers: a FIFO (opened without blocking, then refused),
a device such as ``/dev/zero``, a socket, or a symlink to one of them. A regular file is
read up to its limit and no further (a file that grows while it is read, or a ``/proc``
file that claims size 0, stops there too).

:func:`parse_json` and :func:`parse_toml` turn what Python's parsers raise on hostile
documents (nesting deeper than the interpreter's recursion limit, integers of more than
``sys.get_int_max_str_digits()`` digits) into :class:`DocumentError`, a ``ValueError``
with a message a user can act on.

This package imports none of the project's others: ``strokes``, ``robot`` and ``planner``
each wrap its errors into their own.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tomllib
from typing import Any, BinaryIO

__all__ = [
    "RefusedFileError",
    "DocumentError",
    "open_regular",
    "check_regular",
    "read_bytes",
    "read_text",
    "parse_json",
    "parse_toml",
    "kind_of",
    "check_output_file",
    "read_error",
]

Pathish = str | os.PathLike[str]


class RefusedFileError(OSError):
    """A file that is not read: not a regular file, or larger than the reader's limit.

    An ``OSError`` (``filename`` the path, ``strerror`` the reason), so that a caller's
    ``except OSError`` reports it as it reports any unreadable file.
    """

    def __init__(self, path: Pathish, reason: str, code: int = errno.EINVAL) -> None:
        super().__init__(code, reason, os.fspath(path))


class DocumentError(ValueError):
    """A JSON or TOML document that cannot be parsed; the message says why."""


_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def kind_of(mode: int) -> str:
    """What a non-regular ``st_mode`` is, in words ("a FIFO (named pipe)", ...)."""
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _refusal(path: Pathish, mode: int) -> RefusedFileError:
    link = ""
    if os.path.islink(path):
        link = f" (a symlink to {os.path.realpath(path)})"
    return RefusedFileError(path, f"is {kind_of(mode)}{link}, not a regular file")


def check_regular(path: Pathish) -> os.stat_result:
    """``os.stat(path)`` (symlinks followed) when it is a regular file.

    Raises:
        FileNotFoundError: no such file.
        RefusedFileError: a directory, FIFO, device or socket (or a symlink to one).
    """
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise _refusal(path, st.st_mode)
    return st


def open_regular(path: Pathish, limit: int | None = None, what: str = "file") -> BinaryIO:
    """Open a regular file for binary reading; never blocks, never opens a device.

    The path is checked before it is opened (a device is never opened: opening some has
    effects) and the opened descriptor again (the path may have changed meanwhile); a FIFO
    is opened non-blocking, so the check answers at once.

    Args:
        limit: largest size [bytes] accepted (from ``st_size``); None: any.
        what: the kind of file, for the message ("SVG", "cell file").

    Raises:
        FileNotFoundError, PermissionError, ...: as ``open`` raises them.
        RefusedFileError: not a regular file, or larger than ``limit``.
    """
    check_regular(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _refusal(path, st.st_mode)
        if limit is not None and st.st_size > limit:
            raise _too_large(path, st.st_size, limit, what)
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _too_large(path: Pathish, size: int | None, limit: int, what: str) -> RefusedFileError:
    have = f"{size:,} bytes" if size is not None else f"more than {limit:,} bytes"
    return RefusedFileError(path, f"{what} too large: {have} (at most {limit:,})", errno.EFBIG)


def read_bytes(path: Pathish, limit: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (see :func:`open_regular`).

    Raises:
        RefusedFileError: not a regular file, or more than ``limit`` bytes (by its size,
            or by what it yields: a file that grows or a ``/proc`` file).
        OSError: cannot be opened or read.
    """
    with open_regular(path, limit, what) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise _too_large(path, None, limit, what)
    return data


def read_text(path: Pathish, limit: int, what: str = "file", encoding: str = "utf-8") -> str:
    """:func:`read_bytes` decoded (``UnicodeDecodeError`` when it is not ``encoding``)."""
    return read_bytes(path, limit, what).decode(encoding)


def parse_json(data: str | bytes) -> Any:
    """``json.loads(data)``; hostile documents raise :class:`DocumentError`.

    Raises:
        DocumentError: not JSON (the decoder's message), nested deeper than the parser
            can follow, or an integer of more digits than Python converts.
    """
    try:
        return json.loads(data)
    except RecursionError:
        raise DocumentError("not valid JSON: nested too deeply") from None
    except UnicodeDecodeError as exc:
        raise DocumentError(f"not valid JSON: not UTF-8 text ({exc.reason})") from None
    except json.JSONDecodeError as exc:
        raise DocumentError(f"not valid JSON: {exc}") from None
    except ValueError as exc:  # an integer beyond sys.get_int_max_str_digits()
        raise DocumentError(f"not valid JSON: {_number_message(exc)}") from None


def parse_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads(text)``; hostile documents raise :class:`DocumentError`.

    Raises:
        DocumentError: not TOML (the decoder's message), nested too deeply, or an integer
            of more digits than Python converts.
    """
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise DocumentError("invalid TOML: nested too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        raise DocumentError(f"invalid TOML: {exc}") from None
    except ValueError as exc:
        raise DocumentError(f"invalid TOML: {_number_message(exc)}") from None


def _number_message(exc: ValueError) -> str:
    text = str(exc)
    if "digits" in text:
        return "a number with more digits than any measurement has"
    return text


def check_output_file(path: Pathish) -> None:
    """Refuse to write ``path`` unless it is missing or a regular file (a symlink to one).

    A writer that replaces its target (write a temporary, rename it over) would otherwise
    replace a device node, a FIFO or a socket with a file: ``-o /dev/null`` as root would
    replace the system's.

    Raises:
        RefusedFileError: ``path`` exists and is not a regular file.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISREG(st.st_mode):
        err = _refusal(path, st.st_mode)
        raise RefusedFileError(path, f"{err.strerror}: paintplan writes only regular files")


def read_error(exc: OSError) -> str:
    """The reason a file could not be read, in words (no path): a refusal's own reason,
    else ``cannot read: <strerror>``."""
    if isinstance(exc, RefusedFileError):
        return str(exc.strerror)
    return f"cannot read: {exc.strerror or exc}"
