"""Reading an exported RAPID program back, for the checker: modules, data, moves.

The checker parses the program itself (regular expressions over RAPID's declarations and
move instructions) rather than trusting the exporter's own records, so a hand-edited
robtarget is seen as it is in the file.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: The main module of a plan folder's program (the exporter writes this name).
MAIN_MODULE = "program.mod"


@dataclass(frozen=True)
class RapidMove:
    """One move instruction: ``instr`` (MoveL/MoveAbsJ), target name, speed, zone, and the
    target's value (robtarget: pose in the wobj frame [m], confdata; jointtarget: q [rad]);
    ``time``: the sum of the ``\\T`` times [s] up to it, ``move_time`` its own (None when
    untimed)."""

    instr: str
    name: str
    speed: str
    zone: str
    module: str
    pose: np.ndarray | None = None
    conf: tuple[int, ...] | None = None
    q: np.ndarray | None = None
    time: float | None = None
    move_time: float | None = None

    @property
    def sample(self) -> int | None:
        """The trajectory sample the target was made from (its name ``p001234``)."""
        m = re.fullmatch(r"[pj](\d+)", self.name)
        return int(m.group(1)) if m else None


@dataclass(frozen=True)
class RapidProgram:
    """A program read back: its moves in execution order and the main module's data."""

    moves: list[RapidMove]
    data: dict[str, str]
    modules: dict[str, str]


_RE_DATA = re.compile(r"(?:PERS|CONST|VAR)\s+(\w+)\s+(\w+)\s*:=\s*(.*?);", re.S)
_RE_PROC = re.compile(r"PROC\s+(\w+)\(\)(.*?)ENDPROC", re.S)
_RE_MOVE = re.compile(r"(MoveL|MoveAbsJ|MoveJ)\s+(\w+)[^,]*,\s*([^,]+?)\s*,\s*(\w+)\s*,")
_RE_T = re.compile(r"\\T:=([0-9.eE+-]+)")


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?", text)]


def _pose(value: str) -> tuple[np.ndarray, tuple[int, ...]]:
    v = _numbers(value)
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, 3] = np.array(v[0:3]) * 1e-3
    w, x, y, z = v[3:7]
    T[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    return T, tuple(int(c) for c in v[7:11])


def read_program(folder: str | os.PathLike[str]) -> RapidProgram:
    """Parse ``program.mod`` and the part modules it calls (Cartesian or joint-timed).

    Raises:
        ValueError: no ``main``, a called procedure or a target is missing.
    """
    d = Path(folder)
    texts = {p.name: p.read_text(encoding="ascii") for p in sorted(d.glob("program*.mod"))}
    if MAIN_MODULE not in texts:
        raise ValueError(f"{d}: no {MAIN_MODULE}")
    data: dict[str, str] = {}
    targets: dict[str, tuple[str, str]] = {}
    procs: dict[str, tuple[str, str]] = {}
    for name, text in texts.items():
        for kind, ident, value in _RE_DATA.findall(text):
            if kind in ("robtarget", "jointtarget"):
                targets[ident] = (kind, value)
            else:
                data[ident] = value
        for proc, body in _RE_PROC.findall(text):
            procs[proc] = (name, body)
    if "main" not in procs:
        raise ValueError(f"{d}: no PROC main()")
    moves: list[RapidMove] = []
    clock = 0
    for call in re.findall(r"^\s*(\w+);", procs["main"][1], flags=re.M):
        if call not in procs:
            raise ValueError(f"{d}: main calls {call}, which no module declares")
        module, body = procs[call]
        for line in body.splitlines():
            m = _RE_MOVE.search(line)
            if m is None:
                continue
            instr, ident, speed, zone = m.groups()
            if ident not in targets:
                raise ValueError(f"{module}: target {ident} is not declared")
            kind, value = targets[ident]
            tm = _RE_T.search(line)
            kw: dict[str, Any] = {}
            if tm is not None:
                clock += int(round(float(tm.group(1)) * 1e4))
                kw["move_time"] = float(tm.group(1))
            kw["time"] = clock / 1e4
            if kind == "robtarget":
                kw["pose"], kw["conf"] = _pose(value)
            else:
                kw["q"] = np.radians(np.array(_numbers(value)[:6]))
            moves.append(RapidMove(instr, ident, speed.split("\\")[0], zone, module, **kw))
    return RapidProgram(moves, data, texts)
