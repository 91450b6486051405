"""The restart logic of the RAPID programs: a procedure a stroke, a persistent progress counter.

Both programs (Cartesian, :mod:`planner.io.rapid_program`; joint-timed,
:mod:`planner.io.rapid`) are laid out for restarting, as an ABB programmer lays out a long
job:

* ``PERS num nStroke`` (``program.mod``) is the first stroke not yet painted to its end. It
  is set to ``i + 1`` right after the ``fine`` lift-off target of stroke ``i``'s last paint
  move (program execution waits at a ``fine`` point until the arm is there, so it never
  counts a stroke the arm has not finished). A persistent variable keeps its value through
  an emergency stop, a power cut and a "PP to Main".
* ``pp_s<i>`` (``program_NNN.mod``) holds stroke ``i``'s moves: from its approach (the join
  sample, :func:`planner.path.restart.join_samples`) through its paint, lift-off and the air
  moves and dips up to the next stroke's approach; ``pp_begin`` the moves before the first.
* ``main``: ``pp_begin`` when ``nStroke = 0``, else ``pp_restart``; then
  ``FOR i FROM nStroke TO n - 1 STEP 1 DO CallByVar "pp_s", i; ENDFOR`` (``CallByVar`` calls
  ``pp_s`` followed by the number; ``STEP 1``: RAPID counts down when FROM exceeds TO).
  With ``nStroke`` past the last stroke it paints nothing and says so (run ``new_canvas``,
  which sets it to 0, on a fresh canvas).
* ``pp_restart``: lifts the brush straight off the paper (along the canvas normal, to the
  hover height) or out of a pot (up, to the travel height) when it stopped there, moves to
  the rest pose ``jRest`` (the plan's first sample), then ``CallByVar "pp_r", nStroke``:
  ``pp_r<i>`` dips (``pp_dip<p>``: rinse first when the brush may carry another paint, then
  the pot of stroke ``i``'s colour) and takes the way to stroke ``i``'s join
  (``pp_w<sample>``), all ``MoveAbsJ`` at ``v100`` to ``fine`` points (the joint-linear path
  :mod:`planner.check.restart` checks). The loop then paints stroke ``i`` again from its
  start (:mod:`planner.path.restart` says why) and goes on.

After an emergency stop the program pointer stays on the interrupted move: Start goes on
from there (the IRC5 first regains the path). "PP to Main" and Start restarts at
``nStroke`` with a fresh dip instead (README, docs/resume.md).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.io.decimate import chord_distance2, split_keep
from planner.io.rapid_values import jointtarget_value
from robot.cell import Cell

if TYPE_CHECKING:
    from planner.path.restart import RestartPlan

__all__ = [
    "COUNTER",
    "UNIT",
    "RESTART",
    "Proc",
    "stroke_units",
    "restart_procs",
    "restart_main",
    "pack_procs",
]

#: The persistent progress counter, the stroke procedures' and the restarts' name prefixes.
COUNTER, UNIT, RESTART = "nStroke", "pp_s", "pp_r"
#: Speed of every restart move (untimed, to ``fine`` points): the IRC5's v100.
RESTART_SPEED = "v100"
_RE_SAMPLE = re.compile(r"^Move\w+\s+[pj](\d+)\b")


@dataclass
class Proc:
    """A procedure to write: its name and body lines, each with the declaration of the
    target it moves to (None for other statements)."""

    name: str
    body: list[tuple[str | None, str]] = field(default_factory=list)

    @property
    def moves(self) -> int:
        return sum(1 for _, line in self.body if line.startswith("Move"))


def sample_of(instr: str) -> int:
    """The trajectory sample a move instruction's target names (``p001234``: 1234)."""
    m = _RE_SAMPLE.match(instr)
    if m is None:
        raise ValueError(f"not a move to a sample target: {instr!r}")
    return int(m.group(1))


def stroke_units(
    moves: Sequence[tuple[str, str]], plan: RestartPlan, n_samples: int
) -> tuple[Proc, list[Proc]]:
    """``pp_begin`` and one ``pp_s<i>`` a stroke from the program's moves (in order, their
    targets named by sample): stroke ``i``'s procedure holds the moves to samples in
    ``(joins[i], joins[i + 1]]`` (the last one's up to the end) and the counter update after
    its lift-off.

    Raises:
        ValueError: a lift-off sample is not a ``fine`` target of its stroke's procedure.
    """
    joins = np.asarray(plan.joins, dtype=np.int64)
    n = len(joins)
    begin = Proc("pp_begin")
    units = [Proc(f"{UNIT}{i}") for i in range(n)]
    for decl, instr in moves:
        k = sample_of(instr)
        u = int(np.searchsorted(joins, k, "left")) - 1
        (begin if u < 0 else units[u]).body.append((decl, instr))
        if u >= 0 and k == plan.lift_offs[u]:
            if not instr.split(",")[2].strip() == "fine":
                raise ValueError(f"stroke {u}: its lift-off move is not a fine point: {instr}")
            units[u].body.append((None, f"{COUNTER} := {u + 1};"))
    for i, unit in enumerate(units):
        if plan.lift_offs[i] < 0:  # never painted: nothing to wait for
            unit.body.insert(0, (None, f"{COUNTER} := {i + 1};"))
        elif not any(line == f"{COUNTER} := {i + 1};" for _, line in unit.body):
            raise ValueError(f"stroke {i}: no move to its lift-off sample {plan.lift_offs[i]}")
    del n_samples
    return begin, units


def _thin(path: np.ndarray, tol: float) -> list[int]:
    """Rows of ``path`` (m, 6) kept as ``MoveAbsJ`` targets after the first (the pose the
    arm is at): every dropped row within ``tol`` of the joint-space chord."""
    if len(path) < 2:
        return []
    keep = split_keep(np.array([0]), np.array([len(path) - 1]), chord_distance2(path), tol)
    return [int(k) for k in keep[1:]]


def _joint_line(name: str, q: np.ndarray, tool: str) -> tuple[str, str]:
    return (
        f"CONST jointtarget {name} := {jointtarget_value(q)};",
        f"MoveAbsJ {name}\\NoEOffs, {RESTART_SPEED}, fine, {tool};",
    )


def restart_procs(plan: RestartPlan, tool: str, air_tolerance: float) -> list[Proc]:
    """``pp_r<i>`` for every stroke, the ways ``pp_w<join>`` and the dips ``pp_dip<p>`` they
    call (joint paths thinned within ``air_tolerance`` [rad] of their chords)."""
    procs: list[Proc] = []
    for pot, path in sorted(plan.dips.items()):
        p = Proc(f"pp_dip{pot}")
        kept = _thin(path, air_tolerance)
        p.body = [_joint_line(f"jd{pot}_{m}", path[k], tool) for m, k in enumerate(kept)]
        procs.append(p)
    ways: dict[int, Proc] = {}
    for i, r in enumerate(plan.restarts):
        p = Proc(f"{RESTART}{i}")
        if r is None:
            p.body.append((None, "! nothing is left to paint from here"))
        else:
            if r.stroke != i:
                p.body.append((None, f"{COUNTER} := {r.stroke};"))
            p.body += [(None, f"pp_dip{pot};") for pot in r.pots]
            if r.join not in ways:
                w = Proc(f"pp_w{r.join}")
                w.body = [
                    _joint_line(f"jw{r.join}_{m}", r.path[k], tool)
                    for m, k in enumerate(_thin(r.path, air_tolerance))
                ]
                ways[r.join] = w
            p.body.append((None, f"pp_w{r.join};"))
        procs.append(p)
    return procs + list(ways.values())


def _lifts(cell: Cell, wobj: str, tool: str, hover: float, travel: float) -> list[str]:
    """``pp_restart``'s straight lifts: off the paper along the canvas normal to ``hover``
    [m] (the brush over the canvas, 20 mm around it included), out of a pot straight up to
    ``travel`` above its rim."""

    def mm(x: float) -> str:
        return f"{x * 1e3:.3f}".rstrip("0").rstrip(".")

    def minus(v: str, x: float) -> str:  # "v - x" without a "- -" (RAPID's unary minus)
        return f"{v} - {mm(x)}" if x >= 0 else f"{v} + {mm(-x)}"

    w, h, m = cell.canvas.width, cell.canvas.height, 0.02
    lines = [
        f"pStop := CRobT(\\Tool:={tool} \\WObj:={wobj});",
        f"IF pStop.trans.x > {mm(-m)} AND pStop.trans.x < {mm(w + m)} AND pStop.trans.y > "
        f"{mm(-m)} AND pStop.trans.y < {mm(h + m)} AND pStop.trans.z < {mm(hover)} THEN",
        f"  MoveL Offs(pStop, 0, 0, {mm(hover)} - pStop.trans.z), {RESTART_SPEED}, fine, "
        f"{tool}\\WObj:={wobj};",
        "ENDIF",
    ]
    for pot in cell.pots:
        x, y, _ = pot.rim_center
        top = pot.rim_center[2] + travel
        lines += [
            f"pStop := CRobT(\\Tool:={tool} \\WObj:=wobj0);",
            f"IF Abs({minus('pStop.trans.x', x)}) < {mm(pot.radius)} AND "
            f"Abs({minus('pStop.trans.y', y)}) < {mm(pot.radius)} AND "
            f"pStop.trans.z < {mm(top)} THEN",
            f"  MoveL Offs(pStop, 0, 0, {mm(top)} - pStop.trans.z), {RESTART_SPEED}, fine, "
            f"{tool}\\WObj:=wobj0;",
            "ENDIF",
        ]
    return lines


def restart_main(
    header: Sequence[str],
    data: Sequence[str],
    plan: RestartPlan,
    cell: Cell,
    *,
    tool: str,
    wobj: str,
    hover: float,
    travel: float,
) -> str:
    """``program.mod``: the data, ``nStroke``, ``jRest``, ``main``, ``pp_restart`` and
    ``new_canvas`` (see the module docstring)."""
    n = len(plan.joins)
    lines = ["MODULE paintplan", *[f"  ! {h}" for h in header]]
    lines += [
        f"  ! {COUNTER}: the first stroke not painted to its end (0 to {n - 1}; {n}: done).",
        "  ! After a stop, PP to Main and Start: it lifts the brush clear, goes to jRest,",
        "  ! dips and paints stroke nStroke again from its start. New canvas: new_canvas.",
        *[f"  {d}" for d in data],
        f"  PERS num {COUNTER} := 0;",
        f"  CONST jointtarget jRest := {jointtarget_value(plan.rest)};",
        "",
        "  PROC main()",
        "    ConfJ\\On;",
        "    ConfL\\On;",
        f"    IF {COUNTER} < 0 OR {COUNTER} >= {n} THEN",
        f'      TPWrite "paintplan: nothing to paint, nStroke = "\\Num:={COUNTER};',
        '      TPWrite "paintplan: on a new canvas run new_canvas first";',
        "      RETURN;",
        "    ENDIF",
        f"    IF {COUNTER} = 0 THEN",
        "      pp_begin;",
        "    ELSE",
        f'      TPWrite "paintplan: restart at stroke "\\Num:={COUNTER};',
        "      pp_restart;",
        "    ENDIF",
        f"    FOR i FROM {COUNTER} TO {n - 1} STEP 1 DO",
        f'      CallByVar "{UNIT}", i;',
        "    ENDFOR",
        "  ENDPROC",
        "",
        "  PROC pp_restart()",
        "    VAR robtarget pStop;",
        *[f"    {line}" for line in _lifts(cell, wobj, tool, hover, travel)],
        f"    MoveAbsJ jRest\\NoEOffs, {RESTART_SPEED}, fine, {tool};",
        f'    CallByVar "{RESTART}", {COUNTER};',
        "  ENDPROC",
        "",
        "  PROC new_canvas()",
        f"    {COUNTER} := 0;",
        "  ENDPROC",
        "ENDMODULE",
        "",
    ]
    return "\n".join(lines)


def _module(k: int, procs: Sequence[Proc]) -> str:
    decls = [d for p in procs for d, _ in p.body if d is not None]
    lines = [f"MODULE pp_part_{k:03d}", f"  ! paintplan: {sum(p.moves for p in procs)} moves"]
    lines += [f"  {d}" for d in decls]
    for p in procs:
        lines += ["", f"  PROC {p.name}()", *[f"    {line}" for _, line in p.body], "  ENDPROC"]
    return "\n".join([*lines, "ENDMODULE", ""])


def _size(p: Proc) -> int:
    return sum(len(d or "") + len(line) + 8 for d, line in p.body) + len(p.name) + 40


def _split(p: Proc, max_moves: int, max_bytes: int) -> list[Proc]:
    """``p`` as chunk procedures ``<name>_<k>`` within the bounds and ``p`` calling them."""
    chunks: list[Proc] = []
    for item in p.body:
        last = chunks[-1] if chunks else None
        grow = item[1].startswith("Move")
        if last is None or (grow and last.moves >= max_moves) or _size(last) + 200 > max_bytes:
            last = Proc(f"{p.name}_{len(chunks) + 1}")
            chunks.append(last)
        last.body.append(item)
    return [*chunks, Proc(p.name, [(None, f"{c.name};") for c in chunks])]


def pack_procs(procs: Sequence[Proc], max_moves: int, max_bytes: int) -> list[str]:
    """Module texts holding ``procs`` in order, each within ``max_moves`` moves and
    ``max_bytes`` bytes (a procedure larger than that is split into chunk procedures)."""
    overhead = 200
    out: list[str] = []
    group: list[Proc] = []
    size, moves = overhead, 0
    for proc in procs:
        pieces = [proc]
        if proc.moves > max_moves or _size(proc) + overhead > max_bytes:
            pieces = _split(proc, max_moves, max_bytes)
        for piece in pieces:
            cost = _size(piece)
            if group and (moves + piece.moves > max_moves or size + cost > max_bytes):
                out.append(_module(len(out) + 1, group))
                group, size, moves = [], overhead, 0
            group.append(piece)
            size += cost
            moves += piece.moves
    if group:
        out.append(_module(len(out) + 1, group))
    for text in out:
        assert len(text.encode("ascii")) <= max_bytes, "module size estimate is off"
    return out
