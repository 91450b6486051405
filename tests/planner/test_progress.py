"""Progress a user can read (issue 23, section 6): each stage counts on its own and ends at
100 %, the plan stage counts the strokes forked runs plan while the parent waits, and the
CLI's display gives each stage its own bar. Each test failed on the code before the fix
(the plan stage stalled at the parent's share, later stages showed ``0/<strokes>``)."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import time
from pathlib import Path

import pytest
from rich.progress import Progress

from planner.cli.common import StageBars, progress_bar
from planner.job import PlanJob
from planner.path import runs as plan_mod
from planner.path.plan import Planner
from planner.pipeline import run
from planner.settings import PlanSettings
from robot.cell import default_cell
from tests.planner.cli.test_cli_plan import small_strokes
from tests.planner.path.test_plan_pool import PAINT_LOAD, _drawing

Call = tuple[str, int, int | None]


def _stages(calls: list[Call]) -> dict[str, list[tuple[int, int | None]]]:
    out: dict[str, list[tuple[int, int | None]]] = {}
    for stage, done, total in calls:
        out.setdefault(stage, []).append((done, total))
    return out


def test_every_stage_counts_on_its_own_to_its_end(tmp_path: Path) -> None:
    calls: list[Call] = []
    job = PlanJob(small_strokes(tmp_path / "s.json"), tmp_path / "out", default_cell())
    run(job, lambda *c: calls.append(c))
    stages = _stages(calls)
    assert list(stages) == ["strokes", "plan", "retime", "validate", "export"]
    order = [s for s, _, _ in calls]
    for name, seen in stages.items():
        assert seen[0] == (0, None), (name, seen)  # starts, size unknown
        done, total = seen[-1]
        assert total is not None and done == total >= 1, (name, seen)  # ends at 100 %
        first, last = order.index(name), len(order) - 1 - order[::-1].index(name)
        assert set(order[first : last + 1]) == {name}  # one stage at a time
    assert stages["plan"][-1] == (2, 2)  # its own count: the strokes
    assert all(total in (None, 1) for _, total in stages["retime"] + stages["export"])


def test_the_plan_stage_counts_the_strokes_of_forked_runs_while_it_waits(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(plan_mod, "POOL_MIN_STROKES", 6)
    monkeypatch.setattr(plan_mod, "PROGRESS_INTERVAL", 0.05)
    slow = Planner._plan_stroke

    def plan_stroke(self: Planner, *args: object) -> object:
        if multiprocessing.parent_process() is not None:  # the forked runs only
            time.sleep(0.08)
        return slow(self, *args)  # type: ignore[arg-type]

    events: list[tuple[str, int]] = []  # ("report", count) and ("wait", 0), in order
    waited = concurrent.futures.wait

    def wait(*args: object, **kw: object) -> object:
        events.append(("wait", 0))
        return waited(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(Planner, "_plan_stroke", plan_stroke)
    monkeypatch.setattr(plan_mod, "wait", wait, raising=False)
    planner = Planner(default_cell(), PlanSettings(workers=2, paint_load=PAINT_LOAD))
    planner.plan(_drawing(), lambda done, total: events.append(("report", done)))
    counts = [k for e, k in events if e == "report"]
    assert counts == sorted(counts) and counts[-1] == len(_drawing().strokes)
    assert planner.joins and planner.joins[0][1] is not None  # the run joined
    # The parent's own share: what it had counted when it began to wait for the run.
    waits = [i for i, (e, _) in enumerate(events) if e == "wait"]
    assert waits, "the parent never waited with a timeout"
    share = max([k for e, k in events[: waits[0]] if e == "report"], default=0)
    during = [k for e, k in events[waits[0] : waits[-1]] if e == "report"]
    assert during and max(during) > share, events  # the run's strokes, counted while it ran


def test_the_display_gives_each_stage_its_own_bar() -> None:
    bars = Progress(disable=True)
    update = StageBars(bars)
    update("plan", 0, None)
    update("plan", 328, 560)
    update("retime", 0, None)
    plan, retime = bars.tasks
    assert (plan.completed, plan.total) == (560, 560)  # the stage ended: filled
    assert retime.total is None and retime.completed == 0  # its own, of unknown size
    update("retime", 1, 1)
    assert bars.tasks[1].finished
    update("validate", 0, None)
    update.close()
    assert all(t.finished for t in bars.tasks)
    with progress_bar(quiet=True) as stages:
        assert isinstance(stages, StageBars)
