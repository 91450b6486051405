"""The restart logic of an exported RAPID program, read back and checked.

The program (written by :mod:`planner.io.restart_program`) keeps its progress in
``PERS num nStroke`` and restarts at it; this module reads that logic from the files
(:func:`planner.check.rapid.read_program`'s procedures) and checks, against the samples and
plan.json's strokes, segments and pots, with this package's own kinematics and geometry:

* ``main``: ``nStroke`` is a ``PERS num``; ``main`` runs the begin procedure when it is 0,
  ``pp_restart`` otherwise, then ``FOR i FROM nStroke TO n - 1 STEP 1`` the stroke
  procedures (``n`` the plan's strokes), and refuses an ``nStroke`` outside ``0..n-1``;
* every stroke ``i`` is a restart point: ``pp_s<i>`` exists and holds exactly the moves to
  the samples after its join ``R_i`` (the first sample of its first approach; a stroke never
  painted: the next one's) up to the next stroke's; its one assignment ``nStroke := i + 1``
  follows the ``fine`` move to its lift-off (the last sample of its last paint segment);
* ``pp_restart`` lifts only along ``Offs(.., 0, 0, dz)``, then moves to ``jRest`` (the first
  sample) and calls ``pp_r`` with ``nStroke``;
* ``pp_r<i>`` (expanded) may set ``nStroke := j`` for an earlier ``j`` only; its moves end at
  the joints of the target the run from the start reaches right before ``pp_s<j>``'s first
  move; the last pot it dips into (the tip below the rim, inside the radius) holds the
  colour nearest to stroke ``j``'s (RGB, as the planner's pot choice);
* every restart move (``MoveAbsJ`` to a ``fine`` point: the joint-linear path from the
  previous target, sampled every :data:`RESOLUTION` rad) keeps the joint limits and the
  clearance of every checked pair (:func:`planner.check.geometry.clearances`), and its tip
  stays above the paper over the canvas.

What happens before ``jRest`` (the straight lifts from wherever the arm stopped) depends on
the stop and cannot be checked here: the operator watches that way (docs/resume.md).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from planner.check.fk import fk_batch
from planner.check.geometry import clearances
from planner.check.rapid import RapidMove, RapidProgram, Statement
from planner.check.report import Violation
from planner.check.scene import ValidationScene

__all__ = ["check_restart", "RESOLUTION", "JOINT_TOLERANCE"]

#: Largest joint step [rad] between the checked samples of a restart move.
RESOLUTION = 0.01
#: A restart target vs the sample it must reach [rad] (degrees with 4 decimals).
JOINT_TOLERANCE = 2e-6
_COUNTER = "nStroke"


def _v(where: str, detail: str, value: float = math.nan, limit: float = math.nan) -> Violation:
    return Violation("program", math.nan, -1, where, value, limit, detail=detail)


def _nearest(t: np.ndarray, time: float) -> int:
    """The sample nearest ``time`` (the earlier one on a tie)."""
    k = int(np.clip(np.searchsorted(t, time), 0, len(t) - 1))
    return k - 1 if k > 0 and abs(t[k - 1] - time) < abs(t[k] - time) else k


def stroke_marks(plan: Mapping[str, Any], t: np.ndarray) -> tuple[list[int], list[int]]:
    """Per stroke of plan.json: its join sample and its lift-off sample (-1: not painted)."""
    n = len(plan["strokes"])
    first: dict[int, float] = {}
    last: dict[int, float] = {}
    for g in plan["segments"]:
        s = g["stroke"]
        if s is None:
            continue
        if g["kind"] == "approach":
            first.setdefault(int(s), float(g["t_start"]))
        elif g["kind"] == "paint":
            last[int(s)] = float(g["t_end"])
    joins = [len(t) - 1] * (n + 1)
    for i in range(n - 1, -1, -1):
        joins[i] = _nearest(t, first[i]) if i in first else joins[i + 1]
    lifts = [_nearest(t, last[i]) if i in last else -1 for i in range(n)]
    return joins[:n], lifts


def _check_main(prog: RapidProgram, n: int) -> list[Violation]:
    main = re.sub(r"\s+", " ", prog.main)
    out = []
    if not re.search(r"\bPERS\s+num\s+nStroke\s*:=", prog.modules.get("program.mod", "")):
        out.append(_v("program.mod", "no PERS num nStroke: the program cannot restart"))
    want = [
        (rf"IF nStroke < 0 OR nStroke >= {n} THEN .*?RETURN; ENDIF", "refuses no nStroke"),
        (r"IF nStroke = 0 THEN \w+; ELSE .*?pp_restart; ENDIF", "does not restart"),
    ]
    for pattern, what in want:
        if not re.search(pattern, main):
            out.append(_v("program.mod main", f"{what} ({pattern!r} not found)"))
    if prog.units != n:
        detail = f"loops over {prog.units} stroke procedures, the plan has {n} strokes"
        out.append(_v("program.mod main", detail))
    return out


def _moves(statements: Sequence[Statement]) -> list[RapidMove]:
    return [st.move for st in statements if st.move is not None]


def _check_units(
    prog: RapidProgram, n: int, joins: Sequence[int], lifts: Sequence[int], n_samples: int
) -> tuple[list[Violation], list[int | None]]:
    """Every stroke's procedure; returns the violations and, per stroke, the sample the run
    from the start is at right before its procedure's first move (None: it has no move)."""
    out: list[Violation] = []
    before: list[int | None] = [None] * n
    previous: int | None = None
    begin = [m.sample for m in _moves(prog.expand("pp_begin"))] if "pp_begin" in prog.procs else []
    previous = begin[-1] if begin else None
    for i in range(n):
        name = f"{prog.unit_prefix or 'pp_s'}{i}"
        if name not in prog.procs:
            out.append(_v(name, f"stroke {i} is not reachable as a restart point"))
            continue
        run = prog.expand(name)
        moves = [st for st in run if st.move is not None]
        hi = joins[i + 1] if i + 1 < n else n_samples - 1
        stray = [
            m.move.name for m in moves if m.move and not joins[i] < (m.move.sample or -1) <= hi
        ]
        if stray:
            out.append(_v(name, f"moves to {stray[0]}: not between stroke {i}'s join and the next"))
        sets = [(k, st) for k, st in enumerate(run) if st.kind == "assign" and st.name == _COUNTER]
        ok = len(sets) == 1 and sets[0][1].value == str(i + 1)
        if ok and lifts[i] >= 0:
            prior = [st.move for st in run[: sets[0][0]] if st.move is not None]
            ok = bool(prior) and prior[-1].sample == lifts[i] and prior[-1].zone == "fine"
        if not ok:
            detail = f"nStroke := {i + 1} must follow, once, the fine move to the lift-off"
            out.append(_v(name, f"{detail} (sample {lifts[i]})"))
        before[i] = previous if moves else None
        if moves:
            previous = moves[-1].move.sample if moves[-1].move else previous
    return out, before


def _rgb(color: str) -> np.ndarray:
    return np.array([int(color[k : k + 2], 16) for k in (1, 3, 5)], float)


def _right_pots(plan: Mapping[str, Any], color: str) -> set[int]:
    """The paint pots whose colour is nearest (RGB) to ``color``."""
    pots = [(k, p["color"]) for k, p in enumerate(plan["cell"]["pots"]) if p["color"] != "rinse"]
    if not pots:
        return set()
    d = {k: float(np.linalg.norm(_rgb(c) - _rgb(color))) for k, c in pots}
    best = min(d.values())
    return {k for k, v in d.items() if v <= best + 1e-9}


class _Paths:
    """The joint-linear moves of the restarts, each checked once (by its two targets)."""

    def __init__(self, scene: ValidationScene) -> None:
        self.scene = scene
        self.pending: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
        self.bad: dict[tuple[str, str], str] = {}
        pots = [s for s in scene.shapes if s.kind == "cylinder" and s.name.startswith("pot_")]
        self.pots = {int(s.name[4:]): s for s in pots}

    def add(self, a: tuple[str, np.ndarray], b: tuple[str, np.ndarray]) -> None:
        self.pending.setdefault((a[0], b[0]), (a[1], b[1]))

    def dipped(self, q: np.ndarray) -> list[int]:
        """The pots the tip is in (below the rim, inside the radius) at targets ``q``."""
        tip = (fk_batch(q)[5] @ self.scene.flange_T_tcp)[:, :3, 3]
        out: list[int] = []
        for p in tip:
            for k, s in self.pots.items():
                c, (r, h, _) = s.base_T_shape[:3, 3], s.size
                if np.linalg.norm(p[:2] - c[:2]) < r and p[2] < c[2] + h / 2:
                    if not out or out[-1] != k:
                        out.append(k)
        return out

    def run(self) -> dict[tuple[str, str], str]:
        """Check every pending move; the problems by move."""
        keys = list(self.pending)
        if not keys:
            return self.bad
        chunks, owner = [], []
        for m, key in enumerate(keys):
            qa, qb = self.pending[key]
            steps = max(int(math.ceil(float(np.abs(qb - qa).max()) / RESOLUTION)), 1)
            u = np.linspace(0.0, 1.0, steps + 1)[:, None]
            chunks.append(qa + u * (qb - qa))
            owner.append(np.full(steps + 1, m))
        q, who = np.vstack(chunks), np.concatenate(owner)
        lim = self.scene.limits.position
        off = np.maximum(lim[:, 0] - q, q - lim[:, 1]).max(axis=1)
        frames = fk_batch(q)
        self._flag(keys, who, off > 1e-6, lambda k: f"outside joint limits by {off[k]:.3g} rad")
        names, dists = clearances(frames, self.scene, self.scene.clearance)
        for (a, b), d in zip(names, dists, strict=True):
            near = d < self.scene.clearance
            self._flag(
                keys, who, near, lambda k, a=a, b=b, d=d: f"{a}/{b} {d[k] * 1e3:.2f} mm apart"
            )
        base_T_tcp = frames[5] @ self.scene.flange_T_tcp
        Rc, oc = self.scene.base_T_canvas[:3, :3], self.scene.base_T_canvas[:3, 3]
        p = (base_T_tcp[:, :3, 3] - oc) @ Rc
        w, h = self.scene.canvas_size
        over = (p[:, 0] >= 0) & (p[:, 0] <= w) & (p[:, 1] >= 0) & (p[:, 1] <= h)
        self._flag(keys, who, over & (p[:, 2] <= 0.0), lambda k: "the brush touches the paper")
        self.pending.clear()
        return self.bad

    def _flag(
        self, keys: list[tuple[str, str]], who: np.ndarray, bad: np.ndarray, why: Any
    ) -> None:
        for k in np.flatnonzero(bad):
            self.bad.setdefault(keys[int(who[k])], why(int(k)))


def _restart_run(prog: RapidProgram, i: int) -> tuple[int, list[RapidMove], str | None]:
    """``pp_r<i>`` expanded: the stroke it goes on from, its moves, what is wrong with it."""
    try:
        run = prog.expand(f"pp_r{i}")
    except ValueError as exc:
        return i, [], str(exc)
    stroke = i
    for st in run:
        if st.kind == "assign" and st.name == _COUNTER:
            if not st.value.isdigit() or int(st.value) > i:
                return i, [], f"sets nStroke := {st.value}: a restart may only go back"
            stroke = int(st.value)
        elif st.kind in ("lift", "callbyvar"):
            return i, [], f"{st.text!r} in a restart's way"
    moves = _moves(run)
    wrong = [m.name for m in moves if m.q is None or m.zone != "fine" or m.instr != "MoveAbsJ"]
    if wrong:
        return stroke, moves, f"{wrong[0]} is not a MoveAbsJ to a fine point"
    return stroke, moves, None


def _check_pp_restart(prog: RapidProgram, q0: np.ndarray) -> list[Violation]:
    if "pp_restart" not in prog.procs:
        return [_v("pp_restart", "missing: the program cannot restart")]
    run = prog.procs["pp_restart"]
    acts = [st for st in run if st.kind in ("move", "lift", "call", "callbyvar")]
    out = []
    lifts = [st for st in acts if st.kind == "lift"]
    if any(not re.fullmatch(r"0\s*,\s*0\s*,.*", st.value) for st in lifts):
        out.append(_v("pp_restart", "a lift that is not straight along z"))
    rest = [st for st in acts if st.kind != "lift"]
    names = [(st.kind, st.name, st.value) for st in rest]
    if names != [("move", "jRest", ""), ("callbyvar", "pp_r", _COUNTER)]:
        out.append(_v("pp_restart", 'must lift, move to jRest, then CallByVar "pp_r", nStroke'))
    elif rest[0].move is not None and rest[0].move.q is not None:
        err = float(np.abs(rest[0].move.q - q0).max())
        if err > JOINT_TOLERANCE or rest[0].move.zone != "fine":
            out.append(_v("pp_restart jRest", "not the plan's first sample", err, JOINT_TOLERANCE))
    return out


def check_restart(
    prog: RapidProgram,
    plan: Mapping[str, Any],
    scene: ValidationScene,
    t: np.ndarray,
    q: np.ndarray,
) -> list[Violation]:
    """Violations (kind ``program``) of the program's restart logic (module docstring)."""
    n = len(plan["strokes"])
    if n == 0:
        return []
    try:
        out = _check_main(prog, n)
        joins, lifts = stroke_marks(plan, np.asarray(t))
        found, before = _check_units(prog, n, joins, lifts, len(t))
        out += found + _check_pp_restart(prog, np.asarray(q)[0])
        out += _check_restarts(prog, plan, scene, np.asarray(q), lifts, before)
    except ValueError as exc:
        out = [_v("restart logic", f"unreadable: {exc}")]
    return out


def _check_restarts(
    prog: RapidProgram,
    plan: Mapping[str, Any],
    scene: ValidationScene,
    q: np.ndarray,
    lifts: Sequence[int],
    before: Sequence[int | None],
) -> list[Violation]:
    """Every ``pp_r<i>``: where it goes on from, its dip, its moves (each checked once)."""
    n = len(plan["strokes"])
    out: list[Violation] = []
    paths = _Paths(scene)
    uses: dict[tuple[str, str], list[int]] = {}
    for i in range(n):
        name = f"pp_r{i}"
        if name not in prog.procs:
            out.append(_v(name, f"missing: no restart at stroke {i}"))
            continue
        stroke, moves, wrong = _restart_run(prog, i)
        if wrong:
            out.append(_v(name, wrong))
            continue
        targets = [("jRest", q[0])] + [(m.name, m.q) for m in moves if m.q is not None]
        for a, b in zip(targets[:-1], targets[1:], strict=True):
            paths.add(a, b)
            uses.setdefault((a[0], b[0]), []).append(i)
        todo = [j for j in range(stroke, n) if lifts[j] >= 0]
        if not todo:
            continue  # nothing left to paint: staying at rest is all it may do
        at = next((before[j] for j in range(stroke, n) if before[j] is not None), None)
        err = math.inf if at is None else float(np.abs(targets[-1][1] - q[at]).max())
        if err > JOINT_TOLERANCE:
            detail = f"ends {err:.3g} rad from sample {at}, where stroke {stroke}'s moves begin"
            out.append(_v(name, detail, err, JOINT_TOLERANCE))
        right = _right_pots(plan, _color(plan, todo[0]))
        got = paths.dipped(np.array([m.q for m in moves])) if moves else []
        if right and (not got or got[-1] not in right):
            detail = f"dips in pots {got}, stroke {todo[0]}'s colour is in pots {sorted(right)}"
            out.append(_v(name, detail))
    for (a, b), why in paths.run().items():
        strokes = uses[(a, b)]
        out.append(_v(f"pp_r{strokes[0]}", f"the move {a} -> {b} ({len(strokes)} restarts): {why}"))
    return out


def _color(plan: Mapping[str, Any], i: int) -> str:
    entry = next(s for s in plan["strokes"] if int(s["index"]) == i)
    return str(entry.get("color", "#000000"))
