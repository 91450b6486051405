"""The plan folder as a whole: written to a temporary sibling and renamed into place when
whole (:func:`atomic_folder`), the temporaries of killed runs cleaned up
(:func:`remove_stale_temporaries`); the writers of its files are
:mod:`planner.io.export`'s."""

from __future__ import annotations

import contextlib
import errno
import glob
import logging
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_folder", "clear", "remove_stale_temporaries"]

log = logging.getLogger("planner.io.export")


@contextlib.contextmanager
def atomic_folder(out: Path, force: bool = False) -> Iterator[Path]:
    """A temporary sibling folder of ``out``, renamed to ``out`` when the block ends well.

    On any error the temporary folder is removed and ``out`` is untouched. With ``force`` an
    existing ``out`` is renamed away, the new one renamed in, the old one deleted. Without
    ``force`` the final rename decides atomically (see :func:`_replace_dir`). Temporaries of
    killed runs are cleaned up first (:func:`remove_stale_temporaries`).

    Raises:
        FileExistsError: ``out`` exists, is not empty and ``force`` is False.
    """
    if out.exists() and not force and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"{out}: exists and is not empty (use force to replace it)")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(out)
        tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix(out), suffix=".tmp", dir=out.parent))
    except OSError as exc:
        raise _named(exc, out) from None
    try:
        yield tmp
        os.chmod(tmp, 0o755)  # mkdtemp makes it 0700
        _replace_dir(tmp, out, force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _named(exc: OSError, out: Path) -> OSError:
    """``exc`` named after the user's folder ``out``, never after our temporary."""
    return OSError(exc.errno, f"cannot write the plan folder ({exc.strerror})", str(out))


def _temp_prefix(out: Path) -> str:
    """Hidden sibling names of our temporaries: ``.NAME.paintplan-HOST-PID.`` (then random);
    the host, so that a shared file system never judges another machine's process ids."""
    return f".{out.name}.paintplan-{_host()}-{os.getpid()}."


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname()) or "host"


def remove_stale_temporaries(out: Path) -> list[Path]:
    """Delete the temporaries of ``out`` left by killed runs (their process is gone).

    Only our own are touched: named by :func:`_temp_prefix`, ending ``.tmp`` or ``.old``,
    made on this host by a process id that no longer runs. An ``.old`` folder is the
    previous plan of a ``force`` replacement killed between its two renames: when ``out`` is
    missing it is put back, not deleted.
    """
    ours = f".{out.name}.paintplan-{_host()}-"
    pattern = re.compile(rf"{re.escape(ours)}(\d+)\.[^/]*\.(tmp|old)")
    removed = []
    for path in out.parent.glob(f"{glob.escape(ours)}*"):
        m = pattern.fullmatch(path.name)
        if m is None or not path.is_dir() or _alive(int(m.group(1))):
            continue
        if m.group(2) == "old" and not out.exists():
            os.rename(path, out)
            log.warning("put back %s, the plan a killed run was replacing", out)
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
        log.info("removed %s, left by a run that was killed", path)
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _replace_dir(new: Path, out: Path, force: bool) -> None:
    """Rename ``new`` to ``out``; with ``force`` an existing ``out`` is renamed away first.

    Without ``force`` the rename itself decides (atomically): renaming a folder onto a
    non-empty one fails, so a concurrent run that finished first keeps its plan.
    """
    if not force or not out.exists():
        try:
            os.rename(new, out)
        except OSError as exc:
            if exc.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
                from planner.errors import OutputExistsError

                raise OutputExistsError(
                    out, "exists and is not empty", replaceable=out.is_dir()
                ) from None
            raise _named(exc, out) from None
        return
    old = Path(tempfile.mkdtemp(prefix=_temp_prefix(out), suffix=".old", dir=out.parent))
    old.rmdir()
    try:
        os.rename(out, old)
    except OSError as exc:
        raise _named(exc, out) from None
    try:
        os.rename(new, out)
    except BaseException:
        os.rename(old, out)  # put the old plan back
        raise
    shutil.rmtree(old, ignore_errors=True)


def clear(folder: Path) -> None:
    """Delete everything in ``folder`` (not the folder)."""
    for path in folder.iterdir():
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
