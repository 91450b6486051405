"""``trajectory.csv`` and ``trajectory.npz``: the timed samples, and their readers.

* ``trajectory.csv``: header ``t,q1..q6,qd1..qd6,qdd1..qdd6,tau1..tau6,stroke``, one row per
  sample, SI, fixed point with :data:`CSV_DECIMALS` (deterministic: the same input gives the
  same bytes); ``stroke`` is an integer.
* ``trajectory.npz``: arrays ``t, q, qd, qdd, tau, stroke``, exact float64 (``stroke``
  int64), ``t`` and ``stroke`` deflated (:data:`NPZ_DEFLATED`), zip entries with a fixed
  date so the bytes are deterministic.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np

import safeio
from planner.errors import PlanFormatError
from planner.io.limits import MAX_CSV_BYTES
from planner.types import Trajectory

__all__ = [
    "CSV_COLUMNS",
    "CSV_DECIMALS",
    "check_trajectory",
    "NPZ_DEFLATED",
    "format_fixed",
    "write_trajectory_csv",
    "read_trajectory_csv",
    "write_trajectory_npz",
    "read_trajectory_npz",
]

CSV_COLUMNS: tuple[str, ...] = (
    ("t",)
    + tuple(f"q{i}" for i in range(1, 7))
    + tuple(f"qd{i}" for i in range(1, 7))
    + tuple(f"qdd{i}" for i in range(1, 7))
    + tuple(f"tau{i}" for i in range(1, 7))
    + ("stroke",)
)
_ARRAYS = ("t", "q", "qd", "qdd", "tau", "stroke")
#: Zip entry date of trajectory.npz (zip's epoch), so the bytes never depend on the clock.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def check_trajectory(tr: Trajectory) -> None:
    """Raise ValueError unless every array has one row per sample (q, qd, qdd, tau: 6 wide)."""
    n = len(tr.t)
    for name in ("q", "qd", "qdd", "tau"):
        if np.shape(getattr(tr, name)) != (n, 6):
            raise ValueError(
                f"trajectory.{name} must be ({n}, 6), got {np.shape(getattr(tr, name))}"
            )
    if np.shape(tr.stroke) != (n,):
        raise ValueError(f"trajectory.stroke must be ({n},), got {np.shape(tr.stroke)}")


#: Decimals written per CSV column group: t 1e-9 s, q 1e-9 rad, qd 1e-9 rad/s,
#: qdd 1e-6 rad/s^2, tau 1e-6 N m (far below what a controller or the checks resolve: the
#: period check allows 1e-6 s, the torque model check 1 % of the limit).
CSV_DECIMALS = {"t": 9, "q": 9, "qd": 9, "qdd": 6, "tau": 6}


def write_trajectory_csv(path: str | os.PathLike[str], trajectory: Trajectory) -> None:
    """Write ``trajectory.csv``: header row, then ``t, q1..6, qd1..6, qdd1..6, tau1..6, stroke``
    in fixed point with :data:`CSV_DECIMALS` decimals (:func:`format_fixed`)."""
    check_trajectory(trajectory)
    cols = [np.asarray(getattr(trajectory, name)) for name in ("t", "q", "qd", "qdd", "tau")]
    stroke = np.asarray(trajectory.stroke)
    with open(path, "wb") as f:
        f.write((",".join(CSV_COLUMNS) + "\n").encode("ascii"))
        for c in range(0, len(stroke), _CSV_CHUNK):  # block by block: no copy of all rows
            block = np.column_stack(
                [a[c : c + _CSV_CHUNK] for a in cols] + [stroke[c : c + _CSV_CHUNK]]
            ).astype(float)
            f.write(format_fixed(block, _CSV_DIGITS))


#: Decimals of each CSV column (0: an integer, no decimal point).
_CSV_DIGITS = np.array(
    [
        CSV_DECIMALS[name]
        for name in ("t", "q", "qd", "qdd", "tau")
        for _ in range(1 if name == "t" else 6)
    ]
    + [0]
)
#: Rows formatted at a time: their byte planes stay in cache.
_CSV_CHUNK = 2048
#: Largest ``|x| * 10**digits`` formatted through int64 (beyond: the ``%`` fallback).
_INT_LIMIT = 2.0**62


def format_fixed(data: np.ndarray, digits: np.ndarray) -> bytes:
    """CSV rows of ``data`` (N, C): column ``j`` in fixed point with ``digits[j]`` decimals
    (as ``"%.{d}f"``; ``d = 0``: an integer), comma-separated, one line per row.

    Vectorised: each value is rounded to an integer count of ``10**-d`` (``rint(x * 10**d)``,
    half to even; it can differ from the exact decimal rounding ``%`` does in the last digit
    when ``x * 10**d`` is within a few ulp of a half, both are within ``0.5 * 10**-d`` of
    ``x`` up to that ulp), its characters laid out one byte plane per place (sign and
    integer digits right-aligned to the widest, ".", the decimals, the separator), the
    unused places (zero bytes) dropped. ``-0`` is written ``0``. A block with a value that is
    not finite or too large for int64 goes through ``%`` formatting instead (same text).
    """
    x = np.asarray(data, dtype=float)
    d = np.asarray(digits, dtype=np.int64)
    m, ncol = x.shape
    if m == 0:
        return b""
    scaled = np.rint(x * 10.0**d)
    if not np.all(np.isfinite(scaled)) or np.max(np.abs(scaled)) >= _INT_LIMIT:
        row = ",".join(f"%.{k}f" for k in d) + "\n"
        return "".join(row % tuple(r) for r in x.tolist()).encode("ascii")
    v = scaled.astype(np.int64)
    neg = (v < 0).reshape(-1)
    np.abs(v, out=v)
    places = int(d.max())
    p = 10**d
    ip = (v // p).reshape(-1)
    frac = ((v % p) * 10 ** (places - d)).astype(np.int32).reshape(-1)  # < 1e9, left-aligned
    n = m * ncol
    w = len(str(int(ip.max()))) + 1  # integer places, one more for the sign
    planes = np.empty((w + places + 2, n), dtype=np.uint8)  # a zero byte: a dropped place
    planes[: w - 1] = 0
    digit = np.empty(n, dtype=np.int64)
    np.divmod(ip, 10, out=(ip, digit))
    np.add(digit, 48, out=planes[w - 1], casting="unsafe")  # the units digit, always there
    sign_at = np.full(n, w - 2)
    for k in range(1, w - 1):  # higher digits while the number has them
        has = ip > 0
        np.divmod(ip, 10, out=(ip, digit))
        digit += 48
        np.multiply(digit, has, out=planes[w - 1 - k], casting="unsafe")
        sign_at -= has
    at = np.flatnonzero(neg)
    planes[sign_at[at], at] = ord("-")
    planes[w] = ord(".")
    digit32 = np.empty(n, dtype=np.int32)
    for j in range(places - 1, -1, -1):
        np.divmod(frac, 10, out=(frac, digit32))
        np.add(digit32, 48, out=planes[w + 1 + j], casting="unsafe")
    for k in np.unique(d[d < places]):  # columns with fewer decimals: blank the rest
        start = w + 1 + k if k else w  # (no decimal point for an integer)
        planes[start : w + 1 + places].reshape(-1, m, ncol)[:, :, d == k] = 0
    planes[-1] = ord(",")
    planes[-1, ncol - 1 :: ncol] = ord("\n")
    flat = planes.T.reshape(-1)
    out: bytes = flat[flat != 0].tobytes()
    return out


def read_trajectory_csv(path: str | os.PathLike[str]) -> Trajectory:
    """Read ``trajectory.csv`` back (segments empty: they live in plan.json).

    Raises:
        PlanFormatError: missing file, wrong header, ragged or non-numeric rows, or a
            non-integer stroke column.
    """
    p = Path(path)
    try:
        text = safeio.read_text(p, MAX_CSV_BYTES, "trajectory.csv", encoding="ascii")
    except FileNotFoundError:
        raise PlanFormatError(f"{p}: missing trajectory file") from None
    except safeio.RefusedFileError as exc:
        raise PlanFormatError(f"{p}: {exc.strerror}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFormatError(f"{p}: cannot read ({exc})") from None
    lines = text.splitlines()
    if not lines:
        raise PlanFormatError(f"{p}: empty file (expected a header row)")
    header = tuple(c.strip() for c in lines[0].split(","))
    if header != CSV_COLUMNS:
        raise PlanFormatError(f"{p}: header must be {','.join(CSV_COLUMNS)}, got {lines[0]!r}")
    body = [ln for ln in lines[1:] if ln.strip()]
    if not body:
        raise PlanFormatError(f"{p}: no samples")
    ncol = len(CSV_COLUMNS)
    try:
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", ndmin=2, dtype=float)
    except ValueError as exc:
        # Find the first offending line for the message.
        for k, ln in enumerate(body, start=2):
            cells = ln.split(",")
            if len(cells) != ncol:
                raise PlanFormatError(
                    f"{p}:{k}: expected {ncol} columns, got {len(cells)}"
                ) from None
            try:
                [float(c) for c in cells]
            except ValueError:
                raise PlanFormatError(f"{p}:{k}: not a number in {ln[:80]!r}") from None
        raise PlanFormatError(f"{p}: malformed ({exc})") from None
    if data.shape[1] != ncol:
        raise PlanFormatError(f"{p}: expected {ncol} columns, got {data.shape[1]}")
    stroke_f = data[:, -1]
    stroke = np.rint(stroke_f).astype(int) if np.all(np.isfinite(stroke_f)) else None
    if stroke is None or not np.array_equal(stroke, stroke_f):
        bad = int(np.flatnonzero(~np.isfinite(stroke_f) | (np.rint(stroke_f) != stroke_f))[0])
        raise PlanFormatError(f"{p}:{bad + 2}: stroke must be an integer, got {stroke_f[bad]!r}")
    return Trajectory(
        t=data[:, 0].copy(),
        q=data[:, 1:7].copy(),
        qd=data[:, 7:13].copy(),
        qdd=data[:, 13:19].copy(),
        tau=data[:, 19:25].copy(),
        stroke=stroke,
        segments=(),
    )


#: Arrays of trajectory.npz that are deflated: the time grid and the stroke column shrink
#: well and fast. The joint arrays (float64 noise in the low bytes) barely shrink for much
#: CPU (benchmarks/micro/export.py), so they are stored.
NPZ_DEFLATED = ("t", "stroke")


def write_trajectory_npz(path: str | os.PathLike[str], trajectory: Trajectory) -> None:
    """Write ``trajectory.npz``: ``.npy`` entries (:data:`NPZ_DEFLATED` deflated at level 1,
    the others stored), fixed zip dates; :func:`numpy.load` reads it."""
    check_trajectory(trajectory)
    with zipfile.ZipFile(path, "w") as zf:
        for name in _ARRAYS:
            a = np.asarray(getattr(trajectory, name))
            a = np.ascontiguousarray(a, dtype=np.int64 if name == "stroke" else np.float64)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.external_attr = 0o644 << 16
            if name in NPZ_DEFLATED:  # small: through a buffer, deflated at level 1
                info.compress_type = zipfile.ZIP_DEFLATED
                buf = io.BytesIO()
                np.lib.format.write_array(buf, a, allow_pickle=False)
                zf.writestr(info, buf.getvalue(), compresslevel=1)
                continue
            info.file_size = a.nbytes + 128  # a hint (zip64 past 2 GB); the header is <= 128
            with zf.open(info, "w") as f:  # stored, streamed: no in-memory copy of the array
                np.lib.format.write_array(f, a, allow_pickle=False)


def read_trajectory_npz(path: str | os.PathLike[str]) -> Trajectory:
    """Read ``trajectory.npz`` back (segments empty)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: np.array(z[name]) for name in _ARRAYS}
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise PlanFormatError(f"{path}: cannot read trajectory arrays ({exc})") from None
    return Trajectory(segments=(), **arrays)
