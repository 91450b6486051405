"""Reading an exported RAPID program back, for the checker: modules, data, moves.

The checker parses the program itself (regular expressions over RAPID's declarations and
move instructions) rather than trusting the exporter's own records, so a hand-edited
robtarget is seen as it is in the file.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, replace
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
class Statement:
    """One statement of a procedure, as written on its line.

    ``kind``: "move" (``move``: a move to a named target), "lift" (a move to an ``Offs`` of
    a position read at run time: ``value`` the offsets), "call" (``name``), "callbyvar"
    (``CallByVar name, value``), "assign" (``name := value``) or "other".
    """

    kind: str
    text: str
    name: str = ""
    value: str = ""
    move: RapidMove | None = None


@dataclass(frozen=True)
class RapidProgram:
    """A program read back: the moves of a run from the start (``nStroke = 0``) in execution
    order, the data declared, the module texts, every procedure's statements, ``main``'s
    body, and the stroke procedures' prefix and count when ``main`` loops over them
    (``FOR i FROM nStroke TO n - 1 STEP 1 DO CallByVar "pp_s", i; ENDFOR``; else ``""``, 0)."""

    moves: list[RapidMove]
    data: dict[str, str]
    modules: dict[str, str]
    procs: dict[str, list[Statement]] = field(default_factory=dict)
    main: str = ""
    unit_prefix: str = ""
    units: int = 0

    def expand(self, proc: str, depth: int = 0) -> list[Statement]:
        """The statements ``proc`` runs, calls expanded (not ``CallByVar``).

        Raises:
            ValueError: a call to a procedure no module declares, or calls nested too deep.
        """
        if proc not in self.procs:
            raise ValueError(f"{proc} is called but no module declares it")
        if depth > 8:
            raise ValueError(f"{proc}: procedure calls nested too deep")
        out: list[Statement] = []
        for st in self.procs[proc]:
            out += self.expand(st.name, depth + 1) if st.kind == "call" else [st]
        return out


_RE_DATA = re.compile(r"(?:PERS|CONST|VAR)\s+(\w+)\s+(\w+)\s*:=\s*(.*?);", re.S)
_RE_PROC = re.compile(r"PROC\s+(\w+)\(\)(.*?)ENDPROC", re.S)
_RE_MOVE = re.compile(r"(MoveL|MoveAbsJ|MoveJ)\s+(\w+)[^,]*,\s*([^,]+?)\s*,\s*(\w+)\s*,")
_RE_LIFT = re.compile(r"Move\w+\s+Offs\(\s*\w+\s*,(.*?)\)\s*,")
_RE_T = re.compile(r"\\T:=([0-9.eE+-]+)")
_RE_CALL = re.compile(r"(\w+);")
_RE_BYVAR = re.compile(r'CallByVar\s+"(\w+)"\s*,\s*(\w+)\s*;')
_RE_ASSIGN = re.compile(r"(\w+)\s*:=\s*(.*?);")
_RE_LOOP = re.compile(
    r"FOR\s+(\w+)\s+FROM\s+nStroke\s+TO\s+(\d+)\s+STEP\s+1\s+DO\s+"
    r'CallByVar\s+"(\w+)"\s*,\s*\1\s*;\s+ENDFOR'
)
_RE_BEGIN = re.compile(r"IF\s+nStroke\s*=\s*0\s+THEN\s+(\w+)\s*;")
#: Statements that are neither calls nor moves (``ENDIF;`` is not RAPID, ``RETURN;`` is).
_KEYWORDS = {"RETURN", "EXIT", "Stop", "ENDIF", "ENDFOR", "ELSE"}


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


def _statement(line: str, module: str, targets: dict[str, tuple[str, str]]) -> Statement:
    """One line of a procedure body as a :class:`Statement`."""
    text = line.strip()
    lift = _RE_LIFT.match(text)
    if lift is not None:
        return Statement("lift", text, value=lift.group(1).strip())
    m = _RE_MOVE.match(text)
    if m is not None:
        instr, ident, speed, zone = m.groups()
        if ident not in targets:
            raise ValueError(f"{module}: target {ident} is not declared")
        kind, value = targets[ident]
        tm = _RE_T.search(text)
        kw: dict[str, Any] = {}
        if tm is not None:
            kw["move_time"] = float(tm.group(1))
        if kind == "robtarget":
            kw["pose"], kw["conf"] = _pose(value)
        else:
            kw["q"] = np.radians(np.array(_numbers(value)[:6]))
        move = RapidMove(instr, ident, speed.split("\\")[0], zone, module, **kw)
        return Statement("move", text, name=ident, move=move)
    by = _RE_BYVAR.fullmatch(text)
    if by is not None:
        return Statement("callbyvar", text, name=by.group(1), value=by.group(2))
    assign = _RE_ASSIGN.fullmatch(text)
    if assign is not None:
        return Statement("assign", text, name=assign.group(1), value=assign.group(2).strip())
    call = _RE_CALL.fullmatch(text)
    if call is not None and call.group(1) not in _KEYWORDS:
        return Statement("call", text, name=call.group(1))
    return Statement("other", text)


def read_program(folder: str | os.PathLike[str]) -> RapidProgram:
    """Parse ``program.mod`` and the part modules it calls (Cartesian or joint-timed).

    ``moves`` are those of a run from the start: ``main``'s begin procedure then every
    stroke procedure in turn when ``main`` loops over them, else ``main``'s calls in order.

    Raises:
        ValueError: no ``main``, a called procedure or a target is missing.
    """
    d = Path(folder)
    texts = {p.name: p.read_text(encoding="ascii") for p in sorted(d.glob("program*.mod"))}
    if MAIN_MODULE not in texts:
        raise ValueError(f"{d}: no {MAIN_MODULE}")
    data: dict[str, str] = {}
    targets: dict[str, tuple[str, str]] = {}
    bodies: dict[str, tuple[str, str]] = {}
    for name, text in texts.items():
        for kind, ident, value in _RE_DATA.findall(text):
            if kind in ("robtarget", "jointtarget"):
                targets[ident] = (kind, value)
            else:
                data[ident] = value
        for proc, body in _RE_PROC.findall(text):
            bodies[proc] = (name, body)
    if "main" not in bodies:
        raise ValueError(f"{d}: no PROC main()")
    procs = {
        proc: [_statement(line, module, targets) for line in body.splitlines() if line.strip()]
        for proc, (module, body) in bodies.items()
        if proc != "main"
    }
    main = bodies["main"][1]
    loop = _RE_LOOP.search(main)
    prog = RapidProgram([], data, texts, procs, main)
    if loop is not None:
        begin = _RE_BEGIN.search(main)
        units = int(loop.group(2)) + 1
        order = ([begin.group(1)] if begin else []) + [f"{loop.group(3)}{i}" for i in range(units)]
        prog = RapidProgram([], data, texts, procs, main, loop.group(3), units)
    else:
        order = [c for c in re.findall(r"^\s*(\w+);", main, flags=re.M) if c not in _KEYWORDS]
    clock = 0
    for call in order:
        try:
            run = prog.expand(call)
        except ValueError as exc:
            raise ValueError(f"{d}: main calls {call}: {exc}") from None
        for st in run:
            if st.move is None:
                continue
            if st.move.move_time is not None:
                clock += int(round(st.move.move_time * 1e4))
            prog.moves.append(replace(st.move, time=clock / 1e4))
    return prog
