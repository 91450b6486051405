"""Plan files: each writer read back, determinism, the atomic folder write, the check CLI."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.check import (
    ValidationReport,
    ValidationScene,
    ValidationSettings,
    validate,
    validate_files,
)
from planner.cli.main import main
from planner.errors import PlanFormatError, ValidationError
from planner.io.export import (
    CSV_COLUMNS,
    CSV_DECIMALS,
    PLAN_FORMAT,
    RapidOptions,
    cell_from_plan,
    drawing_from_plan,
    plan_document,
    rapid_targets,
    read_plan_folder,
    read_plan_json,
    read_rapid,
    read_trajectory_csv,
    read_trajectory_npz,
    skipped_from_plan,
    write_plan_folder,
    write_plan_json,
    write_rapid,
    write_trajectory_csv,
    write_trajectory_npz,
)
from planner.io.rapid import _marks
from planner.io.rapid_program import ProgramOptions
from planner.io.trajectory import format_fixed
from planner.path.restart import plan_restarts
from planner.types import SkippedPart, Trajectory
from robot.cell import Cell
from strokes.types import Drawing, Stroke
from tests.planner.check.test_validate import Case, make_case


@pytest.fixture(scope="module")
def case() -> Case:
    return make_case()


@pytest.fixture(scope="module")
def plan_dir(case: Case, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plans") / "plan"
    return _folder(out, case.trajectory, case.drawing, case.cell, metrics={"planning_time": 1.5})


def _folder(
    out: Path,
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    *,
    validation: ValidationSettings | None = None,
    **kw: Any,
) -> Path:
    """Validate, then write the plan folder with that report (as the pipeline does)."""
    vs = validation or ValidationSettings()
    report = validate(trajectory, drawing, ValidationScene.from_cell(cell), vs)
    return write_plan_folder(
        out, trajectory, drawing, cell, report=report, validation=validation, **kw
    )


def test_write_plan_folder_requires_the_report(case: Case, tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="report"):
        write_plan_folder(tmp_path / "p", case.trajectory, case.drawing, case.cell)  # type: ignore[call-arg]
    assert not (tmp_path / "p").exists()


def _assert_same_arrays(a: Trajectory, b: Trajectory) -> None:
    for name in ("t", "q", "qd", "qdd", "tau", "stroke"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _assert_csv_close(a: Trajectory, b: Trajectory) -> None:
    """Equal within the CSV's digits (:data:`CSV_DECIMALS`)."""
    for name, digits in CSV_DECIMALS.items():
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=0.51 * 10.0**-digits)
    np.testing.assert_array_equal(a.stroke, b.stroke)


def _strip(report: ValidationReport) -> ValidationReport:
    return replace(report, elapsed=0.0)


# ---------------------------------------------------------------------------------------------
# Each file read back


def test_csv_round_trip_within_the_stated_digits(case: Case, tmp_path: Path) -> None:
    path = tmp_path / "trajectory.csv"
    write_trajectory_csv(path, case.trajectory)
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS)
    assert lines[0].startswith("t,q1,") and lines[0].endswith(",tau6,stroke")
    assert len(lines) == len(case.trajectory.t) + 1
    back = read_trajectory_csv(path)
    for name, digits in CSV_DECIMALS.items():
        a, b = getattr(back, name), getattr(case.trajectory, name)
        err = np.max(np.abs(a - b))
        assert err <= 0.5 * 10.0**-digits * (1 + 1e-6) + 1e-15 * np.max(np.abs(b)), name
        assert err > 0 or name == "t"  # really rounded (the test can fail)
    np.testing.assert_array_equal(back.stroke, case.trajectory.stroke)
    assert back.stroke.dtype.kind == "i"
    assert re.fullmatch(r"-?\d+\.\d{9}", lines[1].split(",")[1])  # q1: 1e-9 rad


def _percent(x: np.ndarray, digits: list[int]) -> str:
    """The reference: Python's ``%`` formatting, row by row (``-0`` written ``0``)."""
    row = ",".join(f"%.{k}f" for k in digits) + "\n"
    text = "".join(row % tuple(r) for r in x.tolist())
    return re.sub(r"(?<![\d.])-(0(\.0*)?)(?=[,\n])", r"\1", text)


def test_vectorised_csv_format_equals_percent_formatting() -> None:
    rng = np.random.default_rng(7)
    n = 3000
    digits = [9, 6, 3, 0]
    x = np.column_stack(
        [
            rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-12, 6, (n, 3)),
            rng.integers(-1, 3000, n),
        ]
    )
    x[:4, :3] = [[0.0, -1e-12, 123456.5], [-0.0, 0.25, -5e-7], [-7.5e-10, 2.0**-7, 0.0625],
                 [2.0**-10, -(2.0**-11), 3.0]]  # fmt: skip
    got = format_fixed(x, np.array(digits)).decode("ascii")
    want = _percent(x, digits)
    assert got.count("\n") == n
    # Identical where x * 10**d is exact (the first rows, powers of two); elsewhere a last
    # digit may differ when x * 10**d lies within a few ulp of a half: both round correctly.
    mismatched = [a for a, b in zip(got.splitlines(), want.splitlines(), strict=True) if a != b]
    assert got.splitlines()[:4] == want.splitlines()[:4]
    assert len(mismatched) <= n // 100
    back = np.loadtxt(got.splitlines(), delimiter=",")
    for j, d in enumerate(digits):
        bound = 0.5 * 10.0**-d + 4e-16 * np.abs(x[:, j])
        assert np.all(np.abs(back[:, j] - x[:, j]) <= bound), j
    # Not finite: the same text through the fallback.
    odd = np.array([[np.nan, 1.0], [np.inf, -2.0]])
    assert format_fixed(odd, np.array([3, 0])) == b"nan,1\ninf,-2\n"
    assert format_fixed(np.zeros((0, 2)), np.array([3, 0])) == b""


def test_npz_round_trip_is_exact(case: Case, tmp_path: Path) -> None:
    path = tmp_path / "trajectory.npz"
    write_trajectory_npz(path, case.trajectory)
    _assert_same_arrays(read_trajectory_npz(path), case.trajectory)
    with np.load(path) as z:
        assert sorted(z.files) == sorted(["t", "q", "qd", "qdd", "tau", "stroke"])
    import zipfile

    with zipfile.ZipFile(path) as zf:  # the time grid and the stroke column deflated
        kinds = {i.filename: i.compress_type for i in zf.infolist()}
        t, stroke = zf.getinfo("t.npy"), zf.getinfo("stroke.npy")
        assert t.compress_size < t.file_size / 2 and stroke.compress_size < stroke.file_size / 4
    deflated = {n: zipfile.ZIP_DEFLATED for n in ("t.npy", "stroke.npy")}
    stored = {f"{n}.npy": zipfile.ZIP_STORED for n in ("q", "qd", "qdd", "tau")}
    assert kinds == deflated | stored


def test_plan_json_round_trip(case: Case, tmp_path: Path) -> None:
    skipped = [SkippedPart(1, 0.01, 0.02, "collision")]
    doc = plan_document(
        case.trajectory, case.drawing, case.cell, skipped=skipped, settings={"mode": "outline"}
    )
    path = tmp_path / "plan.json"
    write_plan_json(path, doc)
    back = read_plan_json(path)
    assert back == doc
    assert back["format"] == PLAN_FORMAT
    assert set(back) >= {
        "format", "robot", "tool", "canvas", "strokes", "segments", "metrics", "settings",
        "skipped", "cell",
    }  # fmt: skip
    assert set(back["robot"]) == {
        "name", "joint_names", "position_limits", "velocity_limits", "acceleration_limits",
        "torque_limits",
    }  # fmt: skip
    assert set(back["metrics"]) >= {
        "duration", "paint_time", "max_tracking_error", "max_tilt", "min_clearance",
        "max_velocity_ratio", "max_torque_ratio", "planning_time", "travel_length",
    }  # fmt: skip
    assert np.asarray(back["tool"]["flange_T_tcp"]).shape == (4, 4)
    assert np.asarray(back["canvas"]["base_T_canvas"]).shape == (4, 4)
    assert [s["index"] for s in back["strokes"]] == [0, 1]
    assert back["segments"][0] == {
        "kind": "approach",
        "stroke": 0,
        "t_start": 0.0,
        "t_end": case.trajectory.segments[0].t_end,
    }
    assert drawing_from_plan(back) == case.drawing
    assert cell_from_plan(back) == case.cell
    assert skipped_from_plan(back) == skipped
    # Sorted keys at every level.
    text = path.read_text()
    assert text.index('"canvas"') < text.index('"format"') < text.index('"tool"')


def test_joint_rapid_round_trip(case: Case, tmp_path: Path) -> None:
    opts = RapidOptions(tolerance=2e-3, program=ProgramOptions(max_moves=20))
    colors = [st.color for st in case.drawing.strokes]
    restarts = plan_restarts(case.trajectory, case.cell, colors)
    kept = write_rapid(tmp_path, case.trajectory, case.cell, opts, restarts=restarts)
    times, q = read_rapid(tmp_path)
    t = case.trajectory.t
    assert len(times) == len(kept) < len(t) / 2  # decimated
    assert kept[0] == 0 and kept[-1] == len(t) - 1
    np.testing.assert_allclose(times, np.round(t[kept], 4), atol=1e-9)
    np.testing.assert_allclose(q, case.trajectory.q[kept], atol=1e-6)  # 1e-4 deg written
    # No move shorter than the bound (0.1 ms rounding aside).
    assert np.min(np.diff(times)) >= opts.min_move_time - 1e-4
    # A move longer than the shortest one (plus a sample) was stretched by the tolerance
    # test: its dropped samples lie within the tolerance of the linear interpolation.
    qs = case.trajectory.q
    marks, _ = _marks(case.trajectory, t)  # a mark too close to its neighbour merges moves
    long_moves = 0
    for a, b in zip(kept[:-1], kept[1:], strict=True):
        merged = any(a < m < b for m in marks) or b == len(t) - 1
        if merged or t[b] - t[a] <= opts.min_move_time + 0.004 + 1e-9:
            continue
        u = (t[a + 1 : b] - t[a]) / (t[b] - t[a])
        lin = qs[a] + u[:, None] * (qs[b] - qs[a])
        assert np.all(np.abs(qs[a + 1 : b] - lin) <= opts.tolerance), (a, b)
        long_moves += 1
    assert long_moves > 0
    texts = {p.name: p.read_text() for p in sorted(tmp_path.glob("program*.mod"))}
    parts = [n for n in texts if n != "program.mod"]
    assert len(parts) > 1 and all(texts[n].count("MoveAbsJ") <= 20 for n in parts)
    # A run from the start: the begin procedure, then one procedure a stroke, in order.
    from planner.check.rapid import read_program

    prog = read_program(tmp_path)
    assert prog.units == len(colors) and [m.sample for m in prog.moves] == kept.tolist()
    protect = [k for k in (*restarts.joins, *restarts.lift_offs) if k >= 0]
    _, fine = rapid_targets(case.trajectory, opts, protect)
    assert sum(m.zone == "fine" for m in prog.moves) == int(fine[1:].sum()) + 1  # + the first
    assert sum(m.move_time is not None for m in prog.moves) == len(kept) - 1
    assert "[9E9,9E9,9E9,9E9,9E9,9E9]" in "".join(texts.values())


# ---------------------------------------------------------------------------------------------
# The folder


def test_folder_contents_and_read_back(case: Case, plan_dir: Path) -> None:
    names = sorted(p.name for p in plan_dir.iterdir())
    assert names == [
        "egm.mod", "plan.json", "program.mod", "program_001.mod", "trajectory.csv",
        "trajectory.npz",
    ]  # fmt: skip
    plan, traj = read_plan_folder(plan_dir)
    _assert_csv_close(traj, case.trajectory)
    assert traj.segments == case.trajectory.segments
    m = plan["metrics"]
    assert m["planning_time"] == 1.5
    assert m["duration"] == pytest.approx(case.trajectory.duration)
    assert m["max_tracking_error"] < 1e-9 and m["min_clearance"] > 0.008
    assert m["travel_length"] > 0.06  # two hover legs, the travel and the lifts
    assert plan["settings"]["validation"]["tracking_tolerance"] == 1e-4


def test_validate_files_equals_validate_on_arrays(case: Case, plan_dir: Path) -> None:
    from_files = validate_files(plan_dir)
    _, csv = read_plan_folder(plan_dir)  # the checker checks the CSV's (rounded) numbers
    direct = validate(csv, case.drawing, case.scene)
    assert _strip(from_files) == _strip(direct)
    assert from_files.ok
    exact = validate(case.trajectory, case.drawing, case.scene)
    assert from_files.max_tracking_error == pytest.approx(exact.max_tracking_error, abs=1e-8)


def test_validate_files_equal_on_a_faulty_plan(case: Case, tmp_path: Path) -> None:
    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    drawing = case.drawing.with_strokes([*case.drawing.strokes, extra])
    q = case.trajectory.q.copy()
    q[200:, 4] += 0.05
    traj = replace(case.trajectory, q=q)
    with pytest.raises(ValidationError):
        _folder(tmp_path / "bad", traj, drawing, case.cell)
    assert not (tmp_path / "bad").exists()
    out = _folder(tmp_path / "bad", traj, drawing, case.cell, allow_invalid=True)
    from_files = validate_files(out)
    _, csv = read_plan_folder(out)
    direct = validate(csv, drawing, ValidationScene.from_cell(case.cell))
    assert not from_files.ok and {"coverage", "jump"} <= from_files.kinds()
    # The trajectory checks are the same; the program's targets off the strokes come on top.
    program = [v for v in from_files.violations if v.kind == "program"]
    assert program and all("off stroke" in str(v) for v in program)
    from_files.violations = [v for v in from_files.violations if v.kind != "program"]
    assert _strip(from_files) == _strip(direct)


def test_writes_are_deterministic(case: Case, tmp_path: Path) -> None:
    a = _folder(tmp_path / "a", case.trajectory, case.drawing, case.cell)
    b = _folder(tmp_path / "b", case.trajectory, case.drawing, case.cell)
    for name in ("plan.json", "program.mod", "trajectory.csv", "trajectory.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_failed_write_leaves_nothing(case: Case, tmp_path: Path) -> None:
    def broken(path: Path) -> None:
        path.write_bytes(b"half a png")
        raise RuntimeError("renderer crashed")

    out = tmp_path / "plan"
    with pytest.raises(RuntimeError, match="renderer crashed"):
        _folder(
            out, case.trajectory, case.drawing, case.cell, extra_files=[("preview.png", broken)]
        )
    assert list(tmp_path.iterdir()) == []


def test_extra_files_are_written(case: Case, tmp_path: Path) -> None:
    out = _folder(
        tmp_path / "plan",
        case.trajectory,
        case.drawing,
        case.cell,
        extra_files=[("joints.png", lambda p: p.write_bytes(b"png"))],
    )
    assert (out / "joints.png").read_bytes() == b"png"


def test_existing_folder_needs_force(case: Case, tmp_path: Path) -> None:
    out = tmp_path / "plan"
    out.mkdir()
    _folder(out, case.trajectory, case.drawing, case.cell)  # empty: fine
    with pytest.raises(FileExistsError):
        _folder(out, case.trajectory, case.drawing, case.cell)
    (out / "stale.txt").write_text("old")
    _folder(
        out, case.trajectory, case.drawing, case.cell, force=True, metrics={"planning_time": 2.0}
    )
    assert not (out / "stale.txt").exists()
    assert read_plan_json(out / "plan.json")["metrics"]["planning_time"] == 2.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan"]


# ---------------------------------------------------------------------------------------------
# Malformed folders


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


def test_missing_and_malformed_files(plan_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(PlanFormatError, match="not a plan folder"):
        read_plan_folder(tmp_path / "nowhere")
    d = _copy(plan_dir, tmp_path / "no_json")
    (d / "plan.json").unlink()
    with pytest.raises(PlanFormatError, match="plan.json: missing"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "bad_json")
    (d / "plan.json").write_text("{not json")
    with pytest.raises(PlanFormatError, match="not valid JSON"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "bad_format")
    doc = json.loads((d / "plan.json").read_text())
    doc["format"] = "paintplan.plan/0"
    (d / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(PlanFormatError, match="format must be"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "no_csv")
    (d / "trajectory.csv").unlink()
    with pytest.raises(PlanFormatError, match="trajectory.csv: missing"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "bad_header")
    lines = (d / "trajectory.csv").read_text().splitlines()
    (d / "trajectory.csv").write_text("\n".join(["t,q1"] + lines[1:]))
    with pytest.raises(PlanFormatError, match="header must be"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "ragged")
    (d / "trajectory.csv").write_text("\n".join(lines[:5] + ["0.1,0.2"] + lines[6:]))
    with pytest.raises(PlanFormatError, match=r"trajectory.csv:6: expected 26 columns"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "fractional_stroke")
    bad = lines[3].rsplit(",", 1)[0] + ",0.5"
    (d / "trajectory.csv").write_text("\n".join(lines[:3] + [bad] + lines[4:]))
    with pytest.raises(PlanFormatError, match=r"trajectory.csv:4: stroke must be an integer"):
        read_plan_folder(d)
    d = _copy(plan_dir, tmp_path / "no_cell")
    doc = json.loads((d / "plan.json").read_text())
    del doc["cell"]
    (d / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(PlanFormatError, match="cell"):
        validate_files(d)


# ---------------------------------------------------------------------------------------------
# paintplan check


def test_check_cli(
    case: Case, plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check", str(plan_dir)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "min clearance" in out
    assert main(["check", "--json", str(plan_dir)]) == 0
    assert json.loads(capsys.readouterr().out)["ok"] is True

    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    drawing = case.drawing.with_strokes([*case.drawing.strokes, extra])
    bad = _folder(tmp_path / "bad", case.trajectory, drawing, case.cell, allow_invalid=True)
    assert main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "coverage stroke 2" in out

    assert main(["check", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("paintplan: error:") and "not a plan folder" in err


def test_recorded_looser_settings_are_reported_not_believed(tmp_path: Path) -> None:
    tilted = make_case(tilt_deg=8.0)
    loose = ValidationSettings(tilt_tolerance=0.18)
    out = _folder(
        tmp_path / "tilted", tilted.trajectory, tilted.drawing, tilted.cell, validation=loose
    )
    # A looser cone recorded in plan.json is reported, not believed (issue 15)...
    assert {"tilt", "tolerance"} <= validate_files(out).kinds()
    assert validate_files(out, loose).ok  # ...unless asked for explicitly
    assert "tilt" in validate_files(out, ValidationSettings()).kinds()
