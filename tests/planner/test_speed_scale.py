"""``--speed-scale K`` (issue 23, section 6): the validated trajectory itself is the slowed one,
``t -> t / K`` exactly, and every export follows it (the Cartesian program's speeddata, its
air moves, the joint-timed program's times, egm.mod); plan.json records K, so a batch
resume and ``check`` see it, and ``check`` refuses a plan faster than the K it records or a
program faster than its trajectory. Each test failed on the code before the fix."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planner.batch import items_for, run_batch
from planner.check import validate_files
from planner.check.rapid import read_program
from planner.cli.main import main
from planner.job import PlanJob
from planner.retime import RetimeSettings
from robot.cell import default_cell
from robot.dynamics import rnea
from robot.model import RobotModel
from tests.planner.cli.test_cli_plan import small_strokes


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same strokes planned at full speed and at half speed (Cartesian program), and
    at half speed with the joint-timed program: (full, half) folders; half-joint beside."""
    tmp = tmp_path_factory.mktemp("speed")
    src = small_strokes(tmp / "s.json")
    for name, extra in (("full", []), ("half", ["--speed-scale", "0.5"]),
                        ("joint", ["--speed-scale", "0.5", "--rapid", "joint"])):  # fmt: skip
        assert main(["-q", "plan", str(src), "-o", str(tmp / name), *extra]) == 0
    return tmp / "full", tmp / "half"


def _arrays(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "trajectory.npz") as z:
        return {k: z[k] for k in z.files}


def test_the_trajectory_is_uniformly_slowed(pair: tuple[Path, Path], robot: RobotModel) -> None:
    full, half = (_arrays(d) for d in pair)
    assert half["t"][-1] == pytest.approx(2 * full["t"][-1], abs=1e-9)
    n = len(full["t"])
    even = half["t"][: 2 * n - 1 : 2]  # t' = 2 t on the 4 ms grid: every other sample
    common = min(len(even), n - 1)
    np.testing.assert_allclose(even[:common], 2 * full["t"][:common], atol=1e-12)
    k = slice(0, 2 * common, 2)
    np.testing.assert_allclose(half["q"][k], full["q"][:common], atol=1e-9)
    np.testing.assert_allclose(half["qd"][k], 0.5 * full["qd"][:common], atol=1e-9)
    np.testing.assert_allclose(half["qdd"][k], 0.25 * full["qdd"][:common], atol=1e-7)
    assert (half["stroke"][k] == full["stroke"][:common]).mean() > 0.999
    # torques from the model at the slowed motion, not the full-speed ones
    rng = np.random.default_rng(0).choice(len(half["t"]), 20, replace=False)
    tau = [rnea(robot, half["q"][i], half["qd"][i], half["qdd"][i]) for i in rng]
    np.testing.assert_allclose(half["tau"][rng], tau, atol=1e-6)
    v_full = np.abs(full["qd"]).max(axis=0)
    np.testing.assert_allclose(np.abs(half["qd"]).max(axis=0), 0.5 * v_full, rtol=1e-3)


def test_every_export_follows_it(pair: tuple[Path, Path]) -> None:
    full, half = pair
    joint = half.parent / "joint"
    for d in (full, half, joint):
        report = validate_files(d)
        assert report.ok, (d, [str(v) for v in report.violations])
    doc = json.loads((half / "plan.json").read_text())
    assert doc["settings"]["retime"]["speed_scale"] == 0.5

    def speeds(d: Path) -> dict[str, float]:
        text = (d / "program.mod").read_text()
        return {m[0]: float(m[1]) for m in re.findall(r"speeddata (\w+) := \[([\d.]+),", text)}

    assert speeds(half)["vPaint"] == pytest.approx(0.5 * speeds(full)["vPaint"], rel=1e-3)
    assert speeds(half)["vContact"] == pytest.approx(0.5 * speeds(full)["vContact"], rel=1e-3)
    air = [m for m in read_program(half).moves if m.instr == "MoveAbsJ"][1:]
    assert air and all(m.move_time is not None for m in air)  # timed, not vmax
    t = _arrays(joint)["t"]
    moves = read_program(joint).moves
    assert moves[-1].time == pytest.approx(t[-1] - t[moves[0].sample or 0], abs=2e-4)
    cond = float(re.findall(r"CondTime:=([\d.]+)", (half / "egm.mod").read_text())[0])
    assert cond >= _arrays(half)["t"][-1]


def _edit(path: Path, pattern: str, repl: str) -> None:
    text = path.read_text()
    new = re.sub(pattern, repl, text, count=1)
    assert new != text
    path.write_text(new)


def test_check_refuses_a_plan_or_program_faster_than_it_says(
    pair: tuple[Path, Path], tmp_path: Path
) -> None:
    import shutil

    def copy(src: Path, name: str) -> Path:
        return Path(shutil.copytree(src, tmp_path / name))

    claims = copy(pair[0], "claims")  # full speed, plan.json edited to claim a quarter
    doc = json.loads((claims / "plan.json").read_text())
    doc["settings"]["retime"]["speed_scale"] = 0.25
    (claims / "plan.json").write_text(json.dumps(doc))
    assert {v.kind for v in validate_files(claims).violations} == {"speed_scale"}

    fast_paint = copy(pair[1], "fast_paint")
    _edit(fast_paint / "program.mod", r"speeddata vPaint := \[[\d.]+", "speeddata vPaint := [200")
    bad = validate_files(fast_paint).violations
    assert [v.joint_or_pair for v in bad] == ["program.mod: speeddata vPaint TCP speed [m/s]"]

    fast_move = copy(pair[1].parent / "joint", "fast_move")
    part = fast_move / "program_001.mod"
    _edit(part, r"\\T:=([\d.]+)", lambda m: f"\\\\T:={float(m.group(1)) / 2:.4f}")  # type: ignore[arg-type]
    bad = validate_files(fast_move).violations
    assert bad and {v.kind for v in bad} == {"program"} and "\\T" in str(bad[0].joint_or_pair)


def test_batch_resume_sees_the_speed_scale(tmp_path: Path) -> None:
    src = small_strokes(tmp_path / "a.json")
    out = tmp_path / "B"
    items = items_for([str(src)], out)
    job = PlanJob(None, out, default_cell())
    run_batch(items, job, out)
    slow = replace(job, retime=RetimeSettings(speed_scale=0.5))
    doc = run_batch(items, slow, out)
    rec = doc["inputs"][str(src)]
    assert rec["status"] == "ok" and not rec.get("resumed"), rec
    assert (
        json.loads((out / "a" / "plan.json").read_text())["settings"]["retime"]["speed_scale"]
        == 0.5
    )
    assert run_batch(items, slow, out)["inputs"][str(src)].get("resumed") is True


@pytest.mark.parametrize("value", ["0", "1.5", "nan", "-1", "0.01", "fast"])
def test_speed_scale_is_bounded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    src = small_strokes(tmp_path / "s.json")
    code = main(["-q", "plan", str(src), "-o", str(tmp_path / "out"), f"--speed-scale={value}"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("paintplan: error: --speed-scale") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_the_library_refuses_a_speed_scale_out_of_range() -> None:
    for k in (0.0, 0.01, 1.01, float("nan")):
        with pytest.raises(Exception, match="speed_scale"):
            RetimeSettings(speed_scale=k)


def test_a_painting_too_long_once_slowed_is_refused_before_planning(tmp_path: Path) -> None:
    from planner.errors import InputTooLargeError
    from planner.pipeline import check_duration
    from strokes.types import Drawing, Stroke

    line = np.array([[0.0, 0.1], [0.297, 0.1]])
    drawing = Drawing(0.297, 0.21, tuple(Stroke(line, 0.002) for _ in range(110)))  # 32.7 m
    check_duration(drawing, tmp_path / "x.svg", RetimeSettings())  # 11 min at 50 mm/s
    with pytest.raises(InputTooLargeError, match="at 2.5 mm/s"):
        check_duration(drawing, tmp_path / "x.svg", RetimeSettings(speed_scale=0.05))
