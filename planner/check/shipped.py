"""The plan folder's other files checked against the trajectory the checks validated.

``trajectory.csv`` is what every check reads; the folder also ships files that a
controller or a tool reads instead of it, and a hand-edited one must fail the check as a
hand-edited CSV does:

* ``trajectory.npz`` (what ``paintplan stream`` sends): the arrays ``t, q, qd, qdd, tau``
  (float64, one row per CSV sample) within half the CSV's last decimal of its values
  (:data:`CSV_DECIMALS`, the format's: 1e-9 for ``t, q, qd``, 1e-6 for ``qdd, tau``) and
  ``stroke`` (int64) equal to it; a missing or unreadable file is a violation (the exporter
  always writes it). Kind ``trajectory_npz``.
* ``egm.mod`` (the RAPID side of the stream): its one move is ``MoveAbsJ egmStart`` and
  ``egmStart`` is the first sample (within :data:`JOINT_TOLERANCE`); ``\\SampleRate`` is the
  trajectory's period [ms]; ``\\CondTime`` lasts the trajectory. Kind ``program``.
* ``replay.html`` (what the user watches before running the arm), when present (``paintplan
  view`` writes a missing one): its duration and sample count are the trajectory's, each
  embedded time is a sample's, the embedded link and flange poses are the checker's forward
  kinematics of those samples and the painted path the TCP of them (within
  :data:`REPLAY_TOLERANCE`, the float32 the page stores). Kind ``replay``.

The arrays are read with this module's own reader (zip headers checked before any array is
loaded, no pickles), never through :mod:`planner.io`.
"""

from __future__ import annotations

import base64
import json
import math
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.check.fk import fk_batch
from planner.check.report import Violation
from planner.check.scene import ValidationScene
from planner.types import Trajectory
from robot.lagrangian import dh_T_link_frames

__all__ = [
    "CSV_DECIMALS",
    "JOINT_TOLERANCE",
    "REPLAY_TOLERANCE",
    "Shipped",
    "check_shipped",
    "read_npz",
]

#: The CSV's decimals per column group (the plan folder format): the npz may differ from
#: the CSV by half the last decimal.
CSV_DECIMALS = {"t": 9, "q": 9, "qd": 9, "qdd": 6, "tau": 6}
#: egm.mod's start pose vs the first sample [rad]: degrees with 4 decimals (9e-7 rad).
JOINT_TOLERANCE = 2e-6
#: replay.html's float32 poses and painted path vs this package's FK [m] (float32 keeps
#: 6e-8 m at 1 m; its rotation entries 6e-8).
REPLAY_TOLERANCE = 1e-5
_ARRAYS = ("t", "q", "qd", "qdd", "tau", "stroke")
_HEADERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}
_NUM = r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"


@dataclass(frozen=True)
class Shipped:
    """What :func:`check_shipped` found: its violations and the npz's trajectory (None when
    unreadable), the arrays a stream sends once they are checked."""

    violations: list[Violation]
    npz: Trajectory | None


def _v(kind: str, where: str, value: float = 1.0, limit: float = 0.0, k: int = -1,
       t: float = math.nan, detail: str = "") -> Violation:  # fmt: skip
    return Violation(kind, t, k, where, float(value), float(limit), detail=detail)


def read_npz(path: Path, n: int) -> tuple[dict[str, np.ndarray] | None, str]:
    """The arrays of ``trajectory.npz`` when each is a plain ``.npy`` of ``n`` rows (float64
    (n,) ``t``, (n, 6) ``q, qd, qdd, tau``; int64 (n,) ``stroke``), else (None, why). The
    ``.npy`` headers are read before the data, so a wrong shape is never loaded."""
    want = {name: ((n,) if name in ("t", "stroke") else (n, 6)) for name in _ARRAYS}
    arrays: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            names = sorted(zf.namelist())
            if names != sorted(f"{a}.npy" for a in _ARRAYS):
                return None, f"entries {names}, expected {', '.join(_ARRAYS)} (.npy)"
            for name in _ARRAYS:
                with zf.open(f"{name}.npy") as f:
                    version = np.lib.format.read_magic(f)
                    if version not in _HEADERS:
                        return None, f"{name}: .npy format {version} (expected 1.0 or 2.0)"
                    shape, fortran, dtype = _HEADERS[version](f)
                    kind = np.dtype(np.int64 if name == "stroke" else np.float64)
                    if tuple(shape) != want[name] or dtype != kind or fortran:
                        return None, f"{name}: {dtype} {tuple(shape)}, expected {kind} {want[name]}"
                    size = kind.itemsize * math.prod(shape)
                    raw = f.read(size + 1)
                if len(raw) != size:
                    return None, f"{name}: {len(raw)} bytes of data, expected {size}"
                arrays[name] = np.frombuffer(raw, dtype=kind).reshape(shape).copy()
    except FileNotFoundError:
        return None, "missing (the exporter always writes it)"
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        return None, f"unreadable ({exc})"
    return arrays, ""


def _check_npz(d: Path, csv: Trajectory) -> tuple[list[Violation], Trajectory | None]:
    """``trajectory.npz`` against the CSV's samples (see the module docstring)."""
    t = np.asarray(csv.t, float)
    arrays, why = read_npz(d / "trajectory.npz", len(t))
    if arrays is None:
        return [_v("trajectory_npz", "trajectory.npz", detail=why)], None
    out: list[Violation] = []
    for name in _ARRAYS[:-1]:
        mine = np.asarray(getattr(csv, name), float).reshape(len(t), -1)
        theirs = arrays[name].reshape(len(t), -1)
        tol = 0.5 * 10.0 ** -CSV_DECIMALS[name] * (1 + 1e-6) + 1e-15 * np.abs(mine)
        with np.errstate(invalid="ignore"):
            err = np.abs(theirs - mine)
            bad = ~(err <= tol)
        for j in np.flatnonzero(bad.any(axis=0)):
            k = int(np.flatnonzero(bad[:, j])[0])
            col = name if name == "t" else f"{name}{j + 1}"
            why = f"{int(bad[:, j].sum())} samples differ from trajectory.csv"
            out.append(_v("trajectory_npz", f"trajectory.npz {col}", err[k, j], tol[k, j],
                          k, float(t[k]), why))  # fmt: skip
    stroke = np.asarray(csv.stroke)
    if not np.array_equal(arrays["stroke"], stroke):
        k = int(np.flatnonzero(arrays["stroke"] != stroke)[0])
        out.append(_v("trajectory_npz", "trajectory.npz stroke", arrays["stroke"][k], stroke[k],
                      k, float(t[k]), "differs from trajectory.csv"))  # fmt: skip
    npz = Trajectory(arrays["t"], arrays["q"], arrays["qd"], arrays["qdd"], arrays["tau"],
                     arrays["stroke"], ())  # fmt: skip
    return out, npz


def _check_egm(d: Path, csv: Trajectory) -> list[Violation]:
    """``egm.mod`` against the samples (its absence is :mod:`.program`'s violation)."""
    path = d / "egm.mod"
    if not path.is_file():
        return []
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        return [_v("program", "egm.mod", detail=f"unreadable ({exc})")]
    text = re.sub(r"!.*", "", text)  # RAPID comments
    out: list[Violation] = []
    t, q = np.asarray(csv.t, float), np.asarray(csv.q, float)
    start = re.search(
        rf"\bjointtarget\s+egmStart\s*:=\s*\[\[((?:\s*{_NUM}\s*,){{5}}\s*{_NUM}\s*)\]", text
    )
    if start is None:
        out.append(_v("program", "egm.mod egmStart", detail="no jointtarget egmStart"))
    else:
        q0 = np.radians([float(x) for x in start.group(1).split(",")])
        err = np.abs(q0 - q[0])
        if not err.max() <= JOINT_TOLERANCE:
            j = int(np.argmax(err))
            out.append(_v("program", f"egm.mod egmStart joint_{j + 1}", err[j], JOINT_TOLERANCE,
                          0, float(t[0]), "not the trajectory's first sample"))  # fmt: skip
    moves = re.findall(r"\b(Move\w+|Search\w+|Trigg\w+)\s+([^,;\\\s]+)", text)
    wrong = [f"{m} {target}" for m, target in moves if (m, target) != ("MoveAbsJ", "egmStart")]
    if wrong or not moves:
        why = f"moves {', '.join(wrong)}" if wrong else "no MoveAbsJ egmStart"
        out.append(_v("program", "egm.mod moves", detail=f"{why}: the only move is to egmStart"))
    for word in ("EGMSetupUC", "EGMActJoint", "EGMRunJoint"):
        if not re.search(rf"\b{word}\b", text):
            out.append(_v("program", f"egm.mod {word}", detail="missing"))
    period_ms = (t[1] - t[0]) * 1e3 if len(t) > 1 else 4.0
    rate = re.search(rf"\\SampleRate\s*:=\s*({_NUM})", text)
    if rate is None or abs(float(rate.group(1)) - period_ms) > 1e-6:
        got = float(rate.group(1)) if rate else math.nan
        out.append(_v("program", "egm.mod SampleRate [ms]", got, period_ms,
                      detail="not the trajectory's period"))  # fmt: skip
    cond = re.search(rf"\\CondTime\s*:=\s*({_NUM})", text)
    if cond is None or not float(cond.group(1)) >= t[-1]:
        got = float(cond.group(1)) if cond else math.nan
        out.append(_v("program", "egm.mod CondTime [s]", got, float(t[-1]),
                      detail="ends EGM before the trajectory does"))  # fmt: skip
    return out


def _replay_document(path: Path) -> dict[str, Any] | str:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"unreadable ({exc})"
    found = re.findall(
        r'<script type="application/json" id="paintplan-data">(.*?)</script>', text, flags=re.S
    )
    if len(found) != 1:
        return f"{len(found)} embedded data blocks, expected 1"
    try:
        doc = json.loads(found[0].replace("<\\/", "</"))
    except ValueError as exc:
        return f"embedded data is not JSON ({exc})"
    return doc if isinstance(doc, dict) else "embedded data is not an object"


def _f4(entry: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A float32 array the page embeds (``dtype`` f4, ``shape``, ``b64``); ``-1`` in
    ``shape``: any length. Raises ValueError/KeyError/TypeError when it is not one."""
    if entry["dtype"] != "f4":
        raise ValueError(f"dtype {entry['dtype']!r}, expected f4")
    got = tuple(int(k) for k in entry["shape"])
    if len(got) != len(shape) or any(w not in (-1, g) for w, g in zip(shape, got, strict=True)):
        raise ValueError(f"shape {got}, expected {shape}")
    raw = base64.b64decode(str(entry["b64"]), validate=True)
    return np.frombuffer(raw, dtype="<f4").reshape(got).astype(float)


def _samples_of(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The sample whose float32 time each embedded time is (-1 where none is)."""
    t32 = t.astype(np.float32).astype(float)
    k = np.clip(np.searchsorted(t32, times), 0, len(t) - 1)
    return np.where(t32[k] == times, k, -1)


def _check_replay(d: Path, csv: Trajectory, scene: ValidationScene) -> list[Violation]:
    """``replay.html`` (when present) against the samples (see the module docstring)."""
    path = d / "replay.html"
    if not path.exists():
        return []
    doc = _replay_document(path)
    if isinstance(doc, str):
        return [_v("replay", "replay.html", detail=doc)]
    t, q = np.asarray(csv.t, float), np.asarray(csv.q, float)
    out: list[Violation] = []
    try:
        if abs(float(doc["duration"]) - t[-1]) > 1e-6 or int(doc["samples"]) != len(t):
            why = f"{doc['samples']} samples, the trajectory has {len(t)}"
            out.append(_v("replay", "replay.html duration", float(doc["duration"]), t[-1],
                          detail=why))  # fmt: skip
        pt = _f4(doc["poses"]["t"], (-1,))
        m = _f4(doc["poses"]["m"], (len(pt), 7, 3, 4))
        xt = _f4(doc["paint"]["t"], (-1,))
        xy = _f4(doc["paint"]["xy"], (len(xt), 2))
    except (KeyError, TypeError, ValueError) as exc:
        return out + [_v("replay", "replay.html", detail=f"malformed embedded data ({exc!r})")]
    for what, times in (("poses", pt), ("paint", xt)):
        k = _samples_of(times, t)
        if (k < 0).any():
            i = int(np.flatnonzero(k < 0)[0])
            out.append(_v("replay", f"replay.html {what} time", times[i], math.nan,
                          detail="not a sample's time"))  # fmt: skip
    kp, kx = _samples_of(pt, t), _samples_of(xt, t)
    if (kp >= 0).all() and len(kp):
        dh = fk_batch(q[kp])
        dh_T_link = dh_T_link_frames()
        frames = np.stack([*(dh[i] @ dh_T_link[i] for i in range(6)), dh[5]], axis=1)
        err = np.abs(m - frames[:, :, :3, :]).reshape(len(kp), 7, -1).max(axis=2)
        if not err.max() <= REPLAY_TOLERANCE:
            i, f = (int(x) for x in np.unravel_index(int(np.argmax(err)), err.shape))
            name = f"link_{f + 1}" if f < 6 else "flange"
            out.append(_v("replay", f"replay.html {name} pose", err[i, f], REPLAY_TOLERANCE,
                          int(kp[i]), float(t[kp[i]]), "not the trajectory's motion"))  # fmt: skip
    if (kx >= 0).all() and len(kx):
        tcp = fk_batch(q[kx])[5] @ scene.flange_T_tcp
        Rc, oc = scene.base_T_canvas[:3, :3], scene.base_T_canvas[:3, 3]
        p = (tcp[:, :3, 3] - oc) @ Rc
        err = np.linalg.norm(xy - p[:, :2], axis=1)
        if not err.max() <= REPLAY_TOLERANCE:
            i = int(np.argmax(err))
            out.append(_v("replay", "replay.html painted path", err[i], REPLAY_TOLERANCE,
                          int(kx[i]), float(t[kx[i]]), "not the trajectory's TCP"))  # fmt: skip
    return out


def check_shipped(plan_dir: Path, csv: Trajectory, scene: ValidationScene) -> Shipped:
    """Violations of ``trajectory.npz``, ``egm.mod`` and ``replay.html`` in ``plan_dir``
    against the CSV's samples ``csv`` in the trusted ``scene``; and the npz's arrays."""
    d = Path(plan_dir)
    out, npz = _check_npz(d, csv)
    out += _check_egm(d, csv)
    out += _check_replay(d, csv, scene)
    return Shipped(out, npz)
