"""Planning in forked runs joined where the states meet gives the serial plan, bit for bit."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from planner.path import runs as plan_mod
from planner.path.plan import Planner
from planner.path.runs import workers_for
from planner.path.state import paint_loads
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import default_cell
from strokes.types import Drawing, Stroke

#: Short strokes in two colours, a small paint load: dips, rinses and colour changes fall
#: inside the runs and at their joins.
N_STROKES = 24
PAINT_LOAD = 0.05


def _drawing() -> Drawing:
    rng = np.random.default_rng(7)
    strokes = []
    for k in range(N_STROKES):
        x, y = 0.04 + 0.22 * rng.random(), 0.04 + 0.13 * rng.random()
        a = rng.uniform(0.0, np.pi)
        d = 0.012 * np.array([np.cos(a), np.sin(a)])
        color = "#d62728" if k < N_STROKES // 2 else "#1f77b4"
        strokes.append(
            Stroke(np.array([[x, y], [x, y] + d, [x, y] + 2 * d + [0.0, 0.004]]), 0.003, color)
        )
    return Drawing(0.297, 0.21, tuple(strokes))


def _plan(workers: int, monkeypatch: pytest.MonkeyPatch) -> tuple[JointPlan, Planner]:
    monkeypatch.setattr(plan_mod, "POOL_MIN_STROKES", 6)
    planner = Planner(default_cell(), PlanSettings(workers=workers, paint_load=PAINT_LOAD))
    return planner.plan(_drawing()), planner


def _assert_same(a: JointPlan, b: JointPlan) -> None:
    assert len(a.segments) == len(b.segments)
    for x, y in zip(a.segments, b.segments, strict=True):
        assert (x.kind, x.stroke) == (y.kind, y.stroke)
        assert np.array_equal(x.q, y.q) and np.array_equal(x.tcp, y.tcp)
        assert np.array_equal(x.press, y.press)
    assert a.skipped == b.skipped and a.warnings == b.warnings
    assert a.travel_length == b.travel_length


#: (stroke, (colour, load left)) before each stroke of the serial plan.
_SEEN: list[tuple[plan_mod._Stroke, tuple[str | None, float]]] = []


@pytest.fixture(scope="module")
def serial() -> JointPlan:
    planner = Planner(default_cell(), PlanSettings(workers=1, paint_load=PAINT_LOAD))
    plan_stroke = planner._plan_stroke

    def spy(st: plan_mod._State, index: int, stroke: plan_mod._Stroke) -> plan_mod._Record:
        _SEEN.append((stroke, (st.color, st.paint_left)))
        return plan_stroke(st, index, stroke)

    planner._plan_stroke = spy  # type: ignore[method-assign]
    return planner.plan(_drawing())


@pytest.mark.parametrize("workers", [2, 3])
def test_forked_runs_join_and_give_the_serial_plan(
    serial: JointPlan, workers: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    pooled, planner = _plan(workers, monkeypatch)
    # Every run met the serial state at its first chance (the guessed start was right).
    assert len(planner.joins) == workers - 1
    assert all(j == first + plan_mod.JOIN_STROKES for first, j in planner.joins)
    assert any(s.kind == "dip" for s in serial.segments)  # dips happen inside the runs
    # Blended ahead: this process's part and each run's part (the junctions here).
    assert len(planner._blocks) == workers
    _assert_same(serial, pooled)


def test_a_run_that_never_joins_is_planned_here(
    serial: JointPlan, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A wrong guess (the start turned by axis 6) whose run never meets the serial states:
    # its strokes are planned again in this process, and the plan is still the serial one.
    def wrong(
        self: Planner, strokes: object, loads: object, q: np.ndarray, stop: int
    ) -> np.ndarray:
        return q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.35 if stop else 0.0])

    monkeypatch.setattr(Planner, "guess_start", wrong)
    monkeypatch.setattr(plan_mod, "JOIN_STROKES", 1)
    pooled, planner = _plan(2, monkeypatch)
    assert len(planner.joins) == 1 and planner.joins[0][1] is None
    _assert_same(serial, pooled)


def test_paint_loads_are_the_states_the_planner_leaves(serial: JointPlan) -> None:
    strokes = [s for s, _ in _SEEN]
    assert len(strokes) == N_STROKES
    loads = paint_loads(strokes, PAINT_LOAD)
    assert loads == [load for _, load in _SEEN]
    assert sum(s.kind == "dip" for s in serial.segments) > 4  # several refills and a rinse


def _workers_in_child(_: int) -> tuple[int, int]:
    return workers_for(PlanSettings(), 1000), workers_for(PlanSettings(workers=2), 1000)


def test_serial_inside_a_child_process_unless_asked() -> None:
    assert workers_for(PlanSettings(workers=1), 10_000) == 1
    assert workers_for(PlanSettings(workers=4), 10) == 1  # too few strokes for a pool
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
        assert pool.submit(_workers_in_child, 0).result() == (1, 2)
