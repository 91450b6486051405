"""The plan folder written while the plan validates (a forked writer): the same files as the
serial export, and nothing left behind by an invalid plan, a failed writer or a failed check."""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import planner.io.export as export
import planner.pipeline as pipeline
from planner.check import ValidationReport, ValidationScene, validate
from planner.io.export import validate_and_write_plan_folder, write_plan_folder
from planner.pipeline import PlanJob, Status, run
from planner.workers import can_fork
from robot.cell import default_cell
from strokes.types import Stroke
from tests.planner.check.test_validate import Case, make_case
from tests.planner.cli.test_cli_plan import small_strokes

pytestmark = pytest.mark.skipif(not can_fork(), reason="needs fork and 2 cores")


@pytest.fixture(scope="module")
def case() -> Case:
    return make_case()


@pytest.fixture(scope="module")
def good(case: Case) -> ValidationReport:
    return validate(case.trajectory, case.drawing, case.scene)


@pytest.fixture(scope="module")
def bad(case: Case) -> ValidationReport:
    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    drawing = case.drawing.with_strokes([*case.drawing.strokes, extra])
    q = case.trajectory.q.copy()
    q[200:, 4] += 0.05
    report = validate(replace(case.trajectory, q=q), drawing, ValidationScene.from_cell(case.cell))
    assert not report.ok
    return report


def _pid_file(path: Path) -> None:
    path.write_text(str(os.getpid()))


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_parallel_folder_equals_serial(case: Case, good: ValidationReport, tmp_path: Path) -> None:
    kw: dict[str, Any] = {"metrics": {"planning_time": 1.5}, "settings": {"plan": {}}}
    serial = write_plan_folder(
        tmp_path / "serial", case.trajectory, case.drawing, case.cell, report=good, **kw
    )
    out, report = validate_and_write_plan_folder(
        tmp_path / "parallel",
        case.trajectory,
        case.drawing,
        case.cell,
        validate=lambda: good,
        parallel=True,
        extra_files=[("pid.txt", _pid_file)],
        **kw,
    )
    assert out == tmp_path / "parallel" and report is good
    files = _files(out)
    assert int(files.pop("pid.txt")) != os.getpid()  # written by the forked child
    assert files == _files(serial)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["parallel", "serial"]


def test_invalid_plan_leaves_nothing_half_written(
    case: Case, bad: ValidationReport, tmp_path: Path
) -> None:
    """The child has begun writing (a half file in the temporary folder) when the report
    says invalid: the child is stopped and the temporary folder removed."""
    started = tmp_path / "started"

    def slow(path: Path) -> None:
        path.write_bytes(b"half")
        started.touch()
        time.sleep(60)

    def check() -> ValidationReport:
        while not started.exists():
            time.sleep(0.01)
        started.unlink()
        return bad

    out, report = validate_and_write_plan_folder(
        tmp_path / "plan",
        case.trajectory,
        case.drawing,
        case.cell,
        validate=check,
        parallel=True,
        extra_files=[("slow.png", slow)],
    )
    assert out is None and report is bad
    assert list(tmp_path.iterdir()) == []


def test_failed_validation_raises_and_leaves_nothing(case: Case, tmp_path: Path) -> None:
    def check() -> ValidationReport:
        raise RuntimeError("validator crashed")

    with pytest.raises(RuntimeError, match="validator crashed"):
        validate_and_write_plan_folder(
            tmp_path / "plan", case.trajectory, case.drawing, case.cell, validate=check,
            parallel=True,
        )  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_a_writer_error_is_raised_here(case: Case, good: ValidationReport, tmp_path: Path) -> None:
    def broken(path: Path) -> None:
        path.write_bytes(b"half a png")
        raise RuntimeError("renderer crashed")

    with pytest.raises(RuntimeError, match="renderer crashed"):
        validate_and_write_plan_folder(
            tmp_path / "plan", case.trajectory, case.drawing, case.cell, validate=lambda: good,
            parallel=True, extra_files=[("preview.png", broken)],
        )  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_a_failed_child_is_written_again(
    case: Case, good: ValidationReport, tmp_path: Path
) -> None:
    """A writer that fails only in the child: the parent deletes its files and writes all."""
    parent = os.getpid()

    def child_only_fails(path: Path) -> None:
        if os.getpid() != parent:
            (path.parent / "stray.txt").write_text("from the child")
            raise RuntimeError("child only")
        path.write_text("ok")

    out, _ = validate_and_write_plan_folder(
        tmp_path / "plan", case.trajectory, case.drawing, case.cell, validate=lambda: good,
        parallel=True, extra_files=[("extra.txt", child_only_fails)],
    )  # fmt: skip
    assert out is not None
    assert (out / "extra.txt").read_text() == "ok" and not (out / "stray.txt").exists()
    assert (out / "trajectory.csv").exists() and (out / "plan.json").exists()


def test_pipeline_parallel_equals_serial(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, bad: ValidationReport
) -> None:
    src = small_strokes(tmp_path / "s.json")
    job = PlanJob(input=src, out=tmp_path / "serial", cell=default_cell())
    monkeypatch.setattr(export, "PARALLEL_EXPORT_SAMPLES", 10**9)
    serial = run(job)
    monkeypatch.setattr(export, "PARALLEL_EXPORT_SAMPLES", 0)
    parallel = run(replace(job, out=tmp_path / "parallel"))
    assert serial.out is not None and parallel.out is not None
    assert "export" in serial.timings and "export" in parallel.timings
    a, b = _files(serial.out), _files(parallel.out)
    assert a.keys() == b.keys()
    for name in a:
        if name == "plan.json":
            da, db = json.loads(a[name]), json.loads(b[name])
            for d in (da, db):
                d["metrics"].pop("planning_time")
            assert da == db
        elif name != "replay.html":  # its title is the folder's name
            assert a[name] == b[name], name
    # An invalid plan: no folder, status INVALID, as the serial path.
    monkeypatch.setattr(pipeline, "validate_plan", lambda *_: bad)
    invalid = run(replace(job, out=tmp_path / "invalid"))
    assert invalid.status is Status.INVALID and invalid.out is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["parallel", "s.json", "serial"]


def test_writers_are_shared_by_cost() -> None:
    names = ["trajectory.csv", "trajectory.npz", "program", "egm.mod", "preview.png",
             "joints.png", "replay.html", "unknown.txt"]  # fmt: skip
    groups = export.share_writers(names, 2)
    assert sorted(i for g in groups for i in g) == list(range(len(names)))
    assert all(g == sorted(g) for g in groups)
    loads = [sum(export.WRITER_COST.get(names[i], 1.0) for i in g) for g in groups]
    assert max(loads) - min(loads) <= max(export.WRITER_COST.values())
    assert export.share_writers(names[:1], 2) == [[0]]
    assert export.share_writers(names, 1) == [list(range(len(names)))]
