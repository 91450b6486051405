"""Runs of strokes planned in parallel, joined into the serial plan.

Several processes (``PlanSettings.workers``): the drawing is cut into runs of strokes of
about equal work (waypoints), and each run but the first is planned in a forked process
from a guessed state: the configuration a stroke starts from is only known once the
previous stroke is planned, but a stroke's plan depends on nothing else (the paint load
before each stroke follows from the colours and lengths alone,
:func:`planner.path.state.paint_loads`). Each forked run starts :data:`JOIN_STROKES`
strokes before its own part; this process plans the first run, then goes on stroke by
stroke until its state after a stroke (configuration, paint load, colour) is bit-equal to
the forked run's after the same stroke, and takes the run's strokes from there. From equal
states the two computations are the same, so the plan is the serial plan (tested); where a
run never meets the serial state, its strokes are planned here (the serial cost, never a
different plan).
"""

from __future__ import annotations

import logging
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, wait
from typing import Any

import numpy as np

from planner.path.state import _Record, _same_state, _State, _Stroke, paint_loads
from planner.settings import PlanSettings
from planner.types import PathSegment
from planner.workers import worker_count

__all__ = ["JOIN_STROKES", "POOL_MIN_STROKES", "SEED_SHARE", "plan_strokes", "workers_for"]

log = logging.getLogger("planner.path.plan")

#: Fewest strokes for which plan() uses several processes (a fork costs about as much as
#: planning a few strokes, and each forked run plans :data:`JOIN_STROKES` strokes twice).
POOL_MIN_STROKES = 64
#: Strokes a forked run plans before its own part, from a guessed start, so that its state
#: can meet the serial one before its part begins.
JOIN_STROKES = 4
#: Share of a stroke's planning time spent choosing its start (measured on the painting
#: benchmarks); balances the runs, whose guesses cost that much per stroke.
SEED_SHARE = 0.17


def workers_for(settings: PlanSettings, n_strokes: int) -> int:
    """Processes :meth:`planner.path.plan.Planner.plan` uses:
    :func:`planner.workers.worker_count` of ``settings.workers``, one per
    :data:`POOL_MIN_STROKES` strokes."""
    return worker_count(settings.workers, n_strokes, POOL_MIN_STROKES, POOL_MIN_STROKES)


#: What a forked run plans: (planner, strokes, paint loads, configuration before stroke 0);
#: set only while a pool runs (fork start: the children inherit it, nothing is pickled).
_RUN: tuple[Any, list[_Stroke], list[tuple[str | None, float]], np.ndarray] | None = None


#: Strokes each forked run has planned (shared memory, one slot a run, by the run's first
#: stroke), so the parent's progress counts them while it waits; set only while a pool runs.
_PLANNED: tuple[Any, dict[int, int]] | None = None

#: Seconds between progress reports while the parent waits for a forked run.
PROGRESS_INTERVAL = 0.25


class _StrokeCount:
    """The plan stage's ``progress(done, total)``: strokes planned in this process and,
    while forked runs work, theirs past this process's count (an estimate until they join:
    a run that does not join is planned again here, so the count waits, never goes back)."""

    def __init__(self, progress: Callable[[int, int], None] | None, n: int) -> None:
        self.progress, self.n, self.shown = progress, n, 0
        self.runs: list[tuple[int, int, int]] = []
        self.planned: Any = None  # strokes each run planned (shared memory, one slot a run)

    def share(self, runs: list[tuple[int, int, int]], ctx: Any) -> Any:
        """The shared counters of ``runs`` (first, own, stop), for forked runs to write."""
        self.runs = runs
        self.planned = ctx.Array("i", len(runs), lock=False)
        return self.planned

    def tell(self, done: int) -> None:
        """Report ``done`` strokes planned here plus the runs' past them."""
        count = done
        if self.planned is not None:
            count += sum(
                max(0, min(first + self.planned[i], stop) - max(own, done))
                for i, (first, own, stop) in enumerate(self.runs)
            )
        if self.progress is not None and count > self.shown:
            self.shown = count
            self.progress(min(count, self.n), self.n)


#: A stretch ``segments[start:end]`` of the plan already blended: (start, end, blended).
_Block = tuple[int, int, list[PathSegment]]


def _plan_run(
    bounds: tuple[int, int, int],
) -> tuple[list[_Record], _Block | None, dict[str, float], int]:
    """In a forked process: plan strokes ``bounds[0]:bounds[2]`` from the guessed start.

    Returns a record per stroke (fewer if planning stopped with an error: the parent plans
    the rest itself); the blend of the run's own part (strokes ``bounds[1]:``) between its
    first and its last lift-off, with those cuts relative to the part's first segment
    (:func:`_lift_off_cuts`; valid if the run joins where its part starts); the stage
    times spent and the QP steps taken.
    """
    assert _RUN is not None, "only in a process forked by plan_strokes"
    planner, strokes, loads, q0 = _RUN
    lo, own, hi = bounds
    before = dict(planner.timings)
    steps = planner.tracker.steps
    color, left = loads[lo]
    st = _State(q=planner.guess_start(strokes, loads, q0, lo), paint_left=left, color=color)
    records: list[_Record] = []
    tail: _Block | None = None
    try:
        for k in range(lo, hi):
            records.append(planner._plan_stroke(st, k, strokes[k]))
            if _PLANNED is not None:
                _PLANNED[0][_PLANNED[1][lo]] = len(records)
        segs = [g for rec in records[own - lo :] for g in rec.segments]
        cuts = _lift_off_cuts(segs, 0)
        if cuts is not None:
            tail = (*cuts, planner._blend(segs[cuts[0] : cuts[1]]))
    except Exception as exc:  # the parent plans these strokes again and raises there
        log.debug("forked run %d-%d stopped at stroke %d: %s", lo, hi, lo + len(records), exc)
    spent = {k: planner.timings[k] - before.get(k, 0.0) for k in planner.timings}
    return records, tail, spent, planner.tracker.steps - steps


def _lift_off_cuts(segments: Sequence[PathSegment], start: int) -> tuple[int, int] | None:
    """The first and the last retreat in ``segments[start:]`` (indices), if two differ.

    An air move that blending joins runs from a lift-off through travel legs to a
    touch-down (:func:`blend_air_moves`), and a retreat is never inside one, so blending
    the stretches between cuts before retreats gives the blend of the whole list.
    """
    idx = [i for i in range(start, len(segments)) if segments[i].kind == "retreat"]
    return (idx[0], idx[-1]) if len(idx) >= 2 else None


def _runs(strokes: list[_Stroke], workers: int) -> list[tuple[int, int, int]]:
    """The forked runs: (first stroke planned, first stroke of its own part, end), each
    starting :data:`JOIN_STROKES` before its part to meet the serial state by then."""
    # Equal loads: run i also guesses its start by seeding every stroke before it
    # (SEED_SHARE of their work), so c_{i+1} = (1 - SEED_SHARE) c_i + L with c_1 = L
    # (fractions of the waypoints), and c_workers = 1.
    n = len(strokes)
    work = np.cumsum([len(s.targets) for s in strokes])
    keep = 1.0 - SEED_SHARE
    step = SEED_SHARE / (1.0 - keep**workers)
    frac, cuts = 0.0, [0]
    for _ in range(1, workers):
        frac = keep * frac + step
        cuts.append(int(np.searchsorted(work, work[-1] * frac)) + 1)
    cuts.append(n)
    return [
        (max(cuts[i] - JOIN_STROKES, 0), cuts[i], cuts[i + 1])
        for i in range(1, workers)
        if cuts[i + 1] > cuts[i] > cuts[i - 1]
    ]


def plan_strokes(
    planner: Any,
    st: _State,
    strokes: list[_Stroke],
    progress: Callable[[int, int], None] | None,
) -> None:
    """Plan every stroke into ``st`` with ``planner`` (a :class:`planner.path.plan.Planner`):
    serially, or in runs over :func:`workers_for` processes joined where the states meet
    (module docstring); the same plan."""
    global _RUN
    n = len(strokes)
    workers = workers_for(planner.settings, n)
    planner.joins = []
    planner._blocks = []
    done = 0
    counter = _StrokeCount(progress, n)

    def tell() -> None:
        counter.tell(done)

    def serial(stop: int) -> None:
        nonlocal done
        while done < stop:
            planner._plan_stroke(st, done, strokes[done])
            done += 1
            tell()

    if workers == 1:
        serial(n)
        return
    runs = _runs(strokes, workers)
    global _PLANNED
    loads = paint_loads(strokes, planner._full_load(), planner.settings.brush_paint)
    _RUN = (planner, strokes, loads, st.q.copy())
    ctx = multiprocessing.get_context("fork")
    _PLANNED = (counter.share(runs, ctx), {r[0]: i for i, r in enumerate(runs)})
    try:
        with ProcessPoolExecutor(len(runs), mp_context=ctx) as pool:
            futures: list[Future[tuple[list[_Record], _Block | None, dict[str, float], int]]] = [
                pool.submit(_plan_run, r) for r in runs
            ]
            for (first, own, stop), fut in zip(runs, futures, strict=True):
                serial(own)
                tell()
                planner._blend_ahead(st.segments)  # while the run finishes
                while not wait([fut], timeout=PROGRESS_INTERVAL).done:
                    tell()
                records, tail, spent, steps = fut.result()
                for key, value in spent.items():
                    planner.timings[key] = planner.timings.get(key, 0.0) + value
                planner.tracker.steps += steps
                joined = None
                while done < stop:
                    # The run's state after stroke done - 1, when it planned that stroke.
                    k = done - 1 - first
                    if 0 <= k < len(records) - 1 and _same_state(st, records[k]):
                        joined = done
                        break
                    serial(done + 1)
                planner.joins.append((first, joined))
                if joined is None:
                    continue
                log.debug("forked run from stroke %d joined at stroke %d", first, joined)
                if tail is not None and joined == own:  # the stretch the run blended
                    base = len(st.segments)
                    planner._blocks.append((base + tail[0], base + tail[1], tail[2]))
                for rec in records[joined - first :]:
                    st.segments.extend(rec.segments)
                    st.skipped.extend(rec.skipped)
                    planner.notes.extend(rec.notes)
                    st.q, st.paint_left, st.color = rec.q, rec.paint_left, rec.color
                    done += 1
                    tell()
                serial(stop)  # strokes a run that stopped early did not plan
    finally:
        _RUN = _PLANNED = None
    serial(n)
