"""Joint-timed RAPID (``--rapid joint``): the timed trajectory as ``MoveAbsJ ... \\T`` moves.

Decimated twice: within :attr:`RapidOptions.tolerance` of the linear-in-time interpolation,
and so that no move is shorter than :attr:`RapidOptions.min_move_time` (a controller does not
follow 4 ms moves). Same files as the Cartesian program (:mod:`planner.io.rapid_program`):
``program.mod`` with the data and ``main``, part modules of bounded size.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from planner.io.plan import PLAN_FORMAT
from planner.io.rapid_program import (
    ProgramOptions,
    jointtarget_value,
    read_program,
    restartable_program,
    tooldata_line,
    wobjdata_line,
)
from planner.io.trajectory import check_trajectory
from planner.settings import PlanSettings
from planner.types import Trajectory
from robot.cell import Cell

if TYPE_CHECKING:
    from planner.path.restart import RestartPlan

__all__ = ["RapidOptions", "rapid_targets", "write_rapid", "read_rapid"]


@dataclass(frozen=True)
class RapidOptions:
    """How :func:`write_rapid` turns samples into moves.

    Attributes:
        tolerance: decimation tolerance [rad]: a sample is dropped only when every joint of
            it lies within this of the linear-in-time interpolation between the kept targets
            around it (5e-5 rad: 0.03 mm at the IRB120's 0.58 m reach).
        min_move_time: shortest ``\\T`` move [s]. 0.05 s: several cycles of the IRC5's path
            planner (a move shorter than the look-ahead cannot be blended, and the controller
            slows down or raises corner-path warnings); at the paint speed of 50 mm/s it is
            2.5 mm of stroke, and the tolerance test still bounds the deviation wherever the
            path is smooth enough for it.
        max_span: most samples merged into one move.
        zone: zone between targets ("z0"); ``fine`` at segment ends and the last move.
        approach_speed: speeddata of the untimed first move to the start pose.
        program: module size bounds and the tooldata name.
    """

    tolerance: float = 5e-5
    min_move_time: float = 0.05
    max_span: int = 250
    zone: str = "z0"
    approach_speed: str = "v100"
    program: ProgramOptions = ProgramOptions()


def _time_key(t: float) -> int:
    """Times on the RAPID grid of 0.1 ms, as integers (no float drift in the sums)."""
    return int(round(t * 1e4))


def _marks(trajectory: Trajectory, t: np.ndarray) -> tuple[list[int], set[int]]:
    """Samples always kept (ends, stroke changes, segment ends) and the ``fine`` ones."""
    n = len(t)
    stroke = np.asarray(trajectory.stroke)
    change = np.flatnonzero(np.diff(stroke) != 0)
    mandatory = {0, n - 1, *(change + 1).tolist(), *change.tolist()}
    fine_idx = {n - 1}
    for g in trajectory.segments:
        for tb in (g.t_start, g.t_end):
            k = int(np.clip(np.searchsorted(t, tb), 0, n - 1))
            if k > 0 and abs(t[k - 1] - tb) < abs(t[k] - tb):
                k -= 1
            mandatory.add(k)
            fine_idx.add(k)
    return sorted(mandatory), fine_idx


def _farthest(ok: Callable[[int], bool], lo: int, hi: int) -> int:
    """The largest ``b`` in ``[lo, hi]`` with ``ok(b)``, given ``ok(lo)`` (exponential, then
    binary search: ``ok`` is taken as monotone)."""
    good, step = lo, 1
    while good + step <= hi and ok(good + step):
        good, step = good + step, step * 2
    bad = min(good + step, hi + 1)
    while bad - good > 1:
        mid = (good + bad) // 2
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good


def rapid_targets(
    trajectory: Trajectory, options: RapidOptions | None = None, protect: Sequence[int] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """The samples kept as RAPID targets, and which of them are ``fine`` points.

    Mandatory: the first and last samples, each segment's start/end sample and every change
    of the ``stroke`` column. Between them, greedily, the farthest sample ``b`` after the last
    kept ``a`` such that every sample between deviates by at most ``tolerance`` from
    ``q_a + (t - t_a) / (t_b - t_a) (q_b - q_a)`` on every joint, but never closer than
    ``min_move_time`` (when even that move breaks the tolerance it is kept: the bound wins).
    Then a mandatory target less than ``min_move_time`` after the previous kept one is
    dropped; the last sample and the ``protect`` ones (the restart's joins and lift-offs,
    which must be targets) replace their predecessor instead, or stay beside it when that
    one is protected too (a move shorter than ``min_move_time``).

    Returns:
        ``(kept, fine)``: sample indices (ascending) and a boolean mask over them.
    """
    o = options or RapidOptions()
    t = np.asarray(trajectory.t, float)
    q = np.asarray(trajectory.q, float)
    n = len(t)
    marks, fine_idx = _marks(trajectory, t)

    def fits(a: int, b: int) -> bool:
        if b - a < 2:
            return True
        u = (t[a + 1 : b] - t[a]) / (t[b] - t[a])
        lin = q[a] + u[:, None] * (q[b] - q[a])
        return bool(np.all(np.abs(q[a + 1 : b] - lin) <= o.tolerance))

    kept = [marks[0]]
    for a, end in zip(marks[:-1], marks[1:], strict=True):
        while a < end:
            # The shortest move allowed, then as far as the tolerance lets it go.
            lo = min(int(np.searchsorted(t, t[a] + o.min_move_time - 1e-9)), end)
            top = min(end, max(a + o.max_span, lo))
            b = _farthest(functools.partial(fits, a), lo, top) if fits(a, lo) else lo
            kept.append(b)
            a = b
    out: list[int] = []
    min_key = max(_time_key(o.min_move_time), 1)
    keep = {n - 1, *(int(k) for k in protect)}
    for k in kept:
        if out and _time_key(t[k]) - _time_key(t[out[-1]]) < min_key:
            if k in keep and out[-1] != 0 and out[-1] not in keep:
                out[-1] = k  # a pose kept whatever it costs; its too-close predecessor goes
            elif k in keep:
                out.append(k)  # both must stay: a short move
            continue
        out.append(k)
    arr = np.array(out, dtype=int)
    return arr, np.isin(arr, sorted(fine_idx))


def write_rapid(
    folder: str | os.PathLike[str],
    trajectory: Trajectory,
    cell: Cell,
    options: RapidOptions | None = None,
    *,
    restarts: RestartPlan,
    settings: PlanSettings | None = None,
) -> np.ndarray:
    """Write ``program.mod`` and its part modules replaying the trajectory with ``MoveAbsJ``,
    laid out for restarting at any stroke (:mod:`planner.io.restart_program`; ``restarts``
    and ``settings`` as for :func:`planner.io.rapid_program.write_cartesian_program`).

    * targets: :func:`rapid_targets`; ``CONST jointtarget j001234`` (sample 1234), degrees
      with 4 decimals (RAPID ``num`` precision), external axes ``9E9``;
    * timing: ``MoveAbsJ j, v1000 \\T:=dt, zone, tBrush`` takes ``dt`` [s] = the time from the
      previous target, differences of times rounded to 0.1 ms so the sum never drifts; the
      first move (to the start pose) is untimed at ``approach_speed``;
    * zones: ``fine`` at segment ends and the last target, ``options.zone`` elsewhere.

    Returns the kept sample indices.
    """
    o = options or RapidOptions()
    p = o.program
    check_trajectory(trajectory)
    protect = [k for k in (*restarts.joins, *restarts.lift_offs) if k >= 0]
    kept, fine = rapid_targets(trajectory, o, protect)
    t = np.asarray(trajectory.t, float)
    q = np.asarray(trajectory.q, float)
    keys = [_time_key(t[k]) for k in kept]
    moves = []
    for m, k in enumerate(kept):
        decl = f"CONST jointtarget j{k:06d} := {jointtarget_value(q[k])};"
        if m == 0:
            instr = f"MoveAbsJ j{k:06d}\\NoEOffs, {o.approach_speed}, fine, {p.tool};"
        else:
            dt = (keys[m] - keys[m - 1]) / 1e4
            zone = "fine" if fine[m] else o.zone
            instr = f"MoveAbsJ j{k:06d}\\NoEOffs, v1000\\T:={dt:.4f}, {zone}, {p.tool};"
        moves.append((decl, instr))
    header = [
        f"{PLAN_FORMAT}: {len(kept)} targets of {len(t)} samples, {t[-1]:.4f} s, "
        f"decimation {o.tolerance:g} rad, moves >= {o.min_move_time:g} s",
        "Joint values in degrees; \\T move times in seconds. Load program_NNN.mod too.",
    ]
    data = [tooldata_line(cell, p.tool), wobjdata_line(cell, p.wobj)]  # wobj: restart's lift
    plan = settings or PlanSettings()
    restartable_program(Path(folder), moves, header, data, cell, restarts, plan, p)
    return kept


def read_rapid(folder: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """The joint targets of a joint-timed program: ``(times, q)``.

    Times [s] are 0 at the first target, then the running sum of the ``\\T`` times; joint
    values (n, 6) [rad], in the order ``main`` calls them. ``folder`` may also name its
    ``program.mod``.
    """
    d = Path(folder)
    prog = read_program(d.parent if d.is_file() else d)
    moves = [m for m in prog.moves if m.q is not None]
    times = np.array([m.time for m in moves], dtype=float)
    return times, np.array([m.q for m in moves]).reshape(len(moves), 6)
