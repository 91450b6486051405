"""``paintplan batch --scheduler``: planning on a Dask cluster that shares nothing with us.

Design: the input's bytes go to the worker and the plan folder's files come back; this
process (the client) is the only one that reads the user's inputs or writes the output
folder. So the scheduler and the workers need paintplan installed (the same version:
checked when connecting) and nothing else: no shared file system, no same working
directory, no same user. What it costs: each plan folder travels back over the network
(about 8 MB per minute of painting) and is held in memory once on the worker and once here
while it is written. The other
design, a file system mounted at the same paths everywhere, would have to be checked on
every worker and leaves temporaries of killed workers where another host cannot tell
they are stale (``planner.io.export.remove_stale_temporaries`` trusts only its own host).

* :func:`connect`: the scheduler address checked (``tcp://``, ``tls://``..., never the
  dashboard's ``http://``), reached within :data:`CONNECT_TIMEOUT` (a closed port fails at
  once), then up to ``wait_workers`` seconds for a worker (saying so, with the count), and
  every worker's paintplan version compared with ours; :class:`ClusterError` otherwise.
* :func:`read_input`: an input's bytes, read here (a regular file of at most
  :data:`MAX_SHIPPED_INPUT` bytes).
* :func:`plan_shipped`: on the worker, the input planned in a temporary folder; returns the
  status record (paths in it the user's, not the worker's) and the plan folder's files.
* :func:`write_shipped`: the files written into the plan folder here, atomically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import stat
import tempfile
from collections.abc import Callable, Iterator
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.errors import PlannerError

if TYPE_CHECKING:
    from planner.job import PlanJob

#: A batch item (``planner.batch.BatchItem``: ``input``, ``out``; a dataclass), not imported:
#: ``planner.batch`` imports this module.
Item = Any

__all__ = [
    "CONNECT_TIMEOUT",
    "MAX_SHIPPED_INPUT",
    "ClusterError",
    "connect",
    "read_input",
    "plan_shipped",
    "write_shipped",
]

#: Seconds to reach the scheduler (a refused connection fails at once).
CONNECT_TIMEOUT = 10.0
#: Largest input shipped to a worker [bytes] (a 50 Mpixel picture as PNG is ~150 MB).
MAX_SHIPPED_INPUT = 256 * 2**20

Notify = Callable[[str], None]


class ClusterError(PlannerError):
    """The Dask cluster cannot plan: a malformed or unreachable scheduler address, no
    worker within the wait, a worker without (the same) paintplan, the scheduler lost."""


def _version() -> str:
    """This installation's paintplan version (what every worker must run)."""
    try:
        return metadata.version("paintplan")
    except metadata.PackageNotFoundError:  # a source tree on sys.path
        return "unknown"


def _check_address(address: str) -> tuple[str, str]:
    """``(scheme, host:port)`` of a scheduler address; raises ClusterError when it is not
    one a Dask client connects to (``http://`` is the dashboard's)."""
    from distributed.comm.registry import backends

    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in backends:
        hint = " (http:// is the dashboard's address)" if scheme in ("http", "https") else ""
        raise ClusterError(
            f"scheduler {address!r}: not a Dask scheduler address{hint}; "
            f"use e.g. tcp://HOST:8786 (schemes: {', '.join(sorted(backends))})"
        )
    host, colon, port = rest.rpartition(":")
    if scheme in ("tcp", "tls") and not (colon and host and port.isdigit()):
        raise ClusterError(f"scheduler {address!r}: expected {scheme}://HOST:PORT")
    return scheme, rest


def _reachable(address: str, scheme: str, rest: str) -> None:
    """Fail at once (not after Dask's 30 s of retries) when nothing listens there."""
    if scheme not in ("tcp", "tls"):
        return
    host, _, port = rest.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {address} ({reason})") from None


def connect(address: str, wait_workers: float = 60.0, notify: Notify | None = None) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address`` with at least one worker.

    ``notify(message)`` hears what it waits for (connecting, workers). Raises
    :class:`ClusterError` (see the module docstring); nothing is left open on failure.
    """
    from distributed import Client

    say = notify or (lambda message: None)
    scheme, rest = _check_address(address)
    say(f"connecting to the Dask scheduler at {address}")
    _reachable(address, scheme, rest)
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot connect to the Dask scheduler at {address} ({exc})") from None
    try:
        n = len(client.scheduler_info()["workers"])
        if n == 0:
            say(f"waiting for Dask workers at {address}: 0 connected (up to {wait_workers:g} s)")
            try:
                client.wait_for_workers(1, timeout=wait_workers)
            except TimeoutError:
                raise ClusterError(
                    f"the Dask scheduler at {address} has no workers after {wait_workers:g} s "
                    f"(start `dask worker {address}` where paintplan is installed)"
                ) from None
        _check_workers(client, address)
        say(f"planning on {len(client.scheduler_info()['workers'])} Dask workers at {address}")
    except BaseException:
        client.close()
        raise
    return client


def _check_workers(client: Any, address: str) -> None:
    """The scheduler (it unpickles the tasks) and every connected worker run this
    paintplan version."""
    versions: dict[str, str] = {}
    for where, call in (("scheduler", client.run_on_scheduler), ("workers", client.run)):
        try:
            got = call(_version)
        except Exception as exc:  # unpickling fails where paintplan is not installed
            raise ClusterError(
                f"the Dask {where} at {address} cannot run paintplan ({type(exc).__name__}: "
                f"{exc}); install paintplan on the scheduler and every worker"
            ) from None
        versions.update({"scheduler": got} if where == "scheduler" else got)
    mine = _version()
    other = {w: v for w, v in versions.items() if v != mine}
    if other:
        worker, version = sorted(other.items())[0]
        raise ClusterError(
            f"Dask {worker} runs paintplan {version}, this client {mine}: "
            "install the same version on the scheduler and every worker"
        )


def read_input(path: Path, limit: int = MAX_SHIPPED_INPUT) -> bytes:
    """The bytes of the input ``path`` (a regular file of at most ``limit`` bytes).

    Raises:
        strokes.InputError: missing, not a regular file, or too large.
    """
    from strokes import InputError

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        if stat.S_ISDIR(mode):
            raise InputError(f"{path}: is a directory, expected a picture, SVG or strokes.json")
        raise InputError(f"{path}: not a regular file")
    with os.fdopen(fd, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise InputError(f"{path}: larger than {limit // 2**20} MB, the most a batch ships")
    return data


def _relabel(record: dict[str, Any], tmp: str, item: Item, src: Path, out: Path) -> None:
    """The worker's temporary paths in ``record``'s texts replaced by the user's."""
    pairs = ((str(out), item.out), (str(src), item.input), (tmp, "."))
    for key in ("error", "traceback", "warnings"):
        value = record.get(key)
        if isinstance(value, str):
            for a, b in pairs:
                value = value.replace(a, b)
            record[key] = value
        elif isinstance(value, list):
            for a, b in pairs:
                value = [str(v).replace(a, b) for v in value]
            record[key] = value
    record["input"], record["out"] = item.input, item.out


def plan_shipped(
    plan_one: Callable[[Item, PlanJob], dict[str, Any]],
    item: Item,
    template: PlanJob,
    data: bytes,
) -> dict[str, Any]:
    """On a worker: ``plan_one`` (:func:`planner.batch.plan_one`) of the input ``data``
    (named like ``item.input``) in a temporary folder. Returns ``{"record": status record,
    "files": {name: bytes}}`` (no files unless a plan folder was written); never raises,
    as ``plan_one``."""
    with tempfile.TemporaryDirectory(prefix="paintplan-batch-") as tmp:
        src = Path(tmp) / (Path(item.input).name or "input")
        src.write_bytes(data)
        out = Path(tmp) / "plan"
        record = plan_one(dataclasses.replace(item, input=str(src), out=str(out)), template)
        files = {p.name: p.read_bytes() for p in sorted(out.iterdir())} if out.is_dir() else {}
    _relabel(record, tmp, item, src, out)
    return {"record": record, "files": files}


def write_shipped(out: Path, files: dict[str, bytes]) -> None:
    """Write a plan folder's ``files`` into ``out`` atomically (replacing only a plan
    folder, as ``plan --force`` does).

    Raises:
        OutputExistsError: ``out`` holds something other than a plan folder.
        ValueError: a file name that is not a plain name.
    """
    from planner.io.export import atomic_folder
    from planner.pipeline import check_output

    check_output(out, True)
    with atomic_folder(out, force=True) as tmp:
        for name, data in files.items():
            if Path(name).name != name or name in ("", ".", ".."):
                raise ValueError(f"plan folder file name {name!r} is not a plain name")
            (tmp / name).write_bytes(data)


@contextlib.contextmanager
def client_of(address: str, wait_workers: float, notify: Notify | None) -> Iterator[Any]:
    """:func:`connect`, closed when the block ends."""
    client = connect(address, wait_workers, notify)
    try:
        yield client
    finally:
        client.close()
