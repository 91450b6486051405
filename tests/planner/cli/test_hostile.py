"""Hostile inputs, kills and hand-edited folders (issue 15): nothing of a user's is lost.

Each test failed on the code before the fix it guards.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import planner.pipeline
import planner.view.plots
from planner.batch import items_for, run_batch
from planner.cli.main import main
from planner.io.folder import _temp_prefix, remove_stale_temporaries
from planner.job import PlanJob, StrokeOptions
from planner.settings import MAX_STROKES
from robot.cell import Box, Canvas, default_cell
from strokes.io import write_strokes_json
from strokes.svg import MAX_SVG_SHAPES
from strokes.types import Drawing, Stroke
from tests.planner.cli.test_cli_plan import small_strokes

A4 = (0.297, 0.210)


def one_line_error(err: str) -> bool:
    return err.startswith("paintplan: error:") and err.count("\n") == 1 and "Traceback" not in err


# ---------------------------------------------------------------------------------------------
# --force deletes only plan folders (#3)


def test_force_refuses_a_folder_that_is_not_a_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "X"
    out.mkdir()
    (out / "thesis.txt").write_text("t")
    code = main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(out), "--force"])
    err = capsys.readouterr().err
    assert code == 2 and one_line_error(err), err
    assert "not a plan folder" in err
    assert [p.name for p in out.iterdir()] == ["thesis.txt"]
    assert (out / "thesis.txt").read_text() == "t"


def test_force_refuses_a_file_named_plan_json_that_is_not_a_plan(tmp_path: Path) -> None:
    out = tmp_path / "X"
    out.mkdir()
    (out / "plan.json").write_text('{"format": "my.notes/1"}')
    assert (
        main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(out), "--force"])
        == 2
    )
    assert (out / "plan.json").read_text() == '{"format": "my.notes/1"}'


# ---------------------------------------------------------------------------------------------
# Two runs into one folder; temporaries of killed runs (#6)


def test_a_run_that_finishes_second_fails_and_keeps_the_first_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "same"
    plot = planner.view.plots.plot_joints

    def other_run_finishes_meanwhile(trajectory: object, path: Path) -> None:
        plot(trajectory, path)  # type: ignore[arg-type]
        out.mkdir()
        (out / "plan.json").write_text('{"format": "paintplan.plan/1", "other": true}')

    monkeypatch.setattr(planner.view.plots, "plot_joints", other_run_finishes_meanwhile)
    code = main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and one_line_error(err), err
    assert json.loads((out / "plan.json").read_text())["other"] is True
    assert [p.name for p in out.iterdir()] == ["plan.json"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # temporary removed


def _dead_pid() -> int:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    return int(proc.stdout)


def test_temporaries_of_killed_runs_are_removed_and_nothing_else(tmp_path: Path) -> None:
    out = tmp_path / "out"
    ours = _temp_prefix(tmp_path / "out").rsplit("-", 1)[0]  # .out.paintplan-HOST
    dead = tmp_path / f"{ours}-{_dead_pid()}.abc123.tmp"
    alive = tmp_path / f"{ours}-{os.getppid()}.def456.tmp"  # a running process's
    elsewhere = tmp_path / f".out.paintplan-otherhost-{_dead_pid()}.abc123.tmp"
    mine = tmp_path / ".out.notes.tmp"  # the user's, not ours
    for d in (dead, alive, elsewhere, mine):
        d.mkdir()
        (d / "trajectory.csv").write_text("t\n")
    assert main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(out)]) == 0
    assert not dead.exists() and alive.exists() and elsewhere.exists() and mine.exists()


# ---------------------------------------------------------------------------------------------
# Internal errors are not validation failures (#4)


def test_an_internal_error_is_exit_4_one_line_traceback_only_with_v(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import planner.pipeline

    def broken(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(planner.pipeline, "plan_drawing", broken)
    src = str(small_strokes(tmp_path / "s.json"))
    assert main(["-q", "plan", src, "-o", str(tmp_path / "a")]) == 4
    err = capsys.readouterr().err
    assert err.startswith("paintplan: internal error: ZeroDivisionError: a bug")
    assert err.count("\n") == 1
    assert main(["-v", "plan", src, "-o", str(tmp_path / "b")]) == 4
    assert "Traceback" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


# ---------------------------------------------------------------------------------------------
# Batch resume checks what it resumes (#2)


def _status(doc: dict[str, object]) -> dict[str, tuple[str, bool]]:
    inputs = doc["inputs"]
    assert isinstance(inputs, dict)
    return {Path(k).name: (v["status"], bool(v.get("resumed"))) for k, v in inputs.items()}


def test_batch_resume_replans_swapped_inputs_and_changed_options(tmp_path: Path) -> None:
    a, b = small_strokes(tmp_path / "a.json"), small_strokes(tmp_path / "b.json", 0.01)
    outdir = tmp_path / "batch"
    items = items_for([str(a), str(b)], outdir)
    template = PlanJob(None, outdir, default_cell())
    run_batch(items, template, outdir)
    # Unchanged: both kept.
    assert _status(run_batch(items, template, outdir)) == {
        "a.json": ("ok", True),
        "b.json": ("ok", True),
    }
    # The two files' contents swapped: both planned again, from the new bytes.
    ab, bb = a.read_bytes(), b.read_bytes()
    a.write_bytes(bb)
    b.write_bytes(ab)
    assert _status(run_batch(items, template, outdir)) == {
        "a.json": ("ok", False),
        "b.json": ("ok", False),
    }
    for name, src in (("a", a), ("b", b)):
        doc = json.loads((outdir / name / "plan.json").read_text())
        assert doc["strokes"][0]["points"][0][0] == pytest.approx(
            json.loads(src.read_text())["strokes"][0]["points"][0][0]
        )
    # An option changed: planned again.
    looser = replace(template, strokes=StrokeOptions(margin=0.02))
    assert _status(run_batch(items, looser, outdir))["a.json"][1] is False
    # The cell changed (same name, another canvas place): planned again.
    cell = default_cell()
    moved = replace(cell, canvas=replace(cell.canvas, origin=(0.36, 0.1485, 0.005)))
    assert _status(run_batch(items, replace(looser, cell=moved), outdir))["a.json"][1] is False


def test_batch_resume_keeps_an_incomplete_status(tmp_path: Path) -> None:
    # far edge out of reach; a cell of its own name (the table preset's name means its scene)
    far = replace(default_cell(), name="far", canvas=Canvas(origin=(0.40, 0.1485, 0.005)))
    src = tmp_path / "far.json"
    write_strokes_json(Drawing(*A4, (Stroke(np.array([[0.15, 0.02], [0.15, 0.20]]), 0.003),)), src)
    outdir = tmp_path / "batch"
    items = items_for([str(src)], outdir)
    template = PlanJob(None, outdir, far)
    assert _status(run_batch(items, template, outdir)) == {"far.json": ("incomplete", False)}
    assert _status(run_batch(items, template, outdir)) == {"far.json": ("incomplete", True)}


# ---------------------------------------------------------------------------------------------
# Geometry that is no drawing: bad input, one line (#4, #5)

SVG = '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">{}</svg>'


@pytest.mark.parametrize(
    "shape",
    [
        '<circle cx="50" cy="50" r="1e308" stroke="black" fill="none"/>',
        '<path d="M 10 10 Q 1e308 1e308 50 50" stroke="black" fill="none"/>',
    ],
)
def test_non_finite_svg_geometry_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], shape: str
) -> None:
    src = tmp_path / "huge.svg"
    src.write_text(SVG.format(shape))
    assert main(["-q", "plan", str(src), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and "huge.svg" in err, err
    assert not (tmp_path / "out").exists()


def test_a_cell_file_that_is_not_utf8_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "cell.toml"
    cfg.write_bytes(b"[canvas]\nwidth = 0.3\n# \xff\xfe latin-1 \xe9\n")
    assert main(["-q", "plan", "--config", str(cfg), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and "UTF-8" in err, err


def test_a_stroke_off_the_canvas_is_refused_naming_it_and_how_far(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "off.json"
    inside = Stroke(np.array([[0.05, 0.05], [0.10, 0.05]]), 0.003)
    off = Stroke(np.array([[0.20, 0.10], [0.297 + 0.2, 0.10]]), 0.003)  # 200 mm past the edge
    write_strokes_json(Drawing(*A4, (inside, off)), src)
    assert main(["-q", "plan", str(src), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err), err
    assert "stroke 1 leaves the canvas by 200.0 mm" in err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# Inputs beyond the stated limits are refused at once, not planned for hours (#7)


def test_more_strokes_than_a_plan_supports_are_refused_before_planning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def never_planned(*args: object, **kwargs: object) -> None:
        raise AssertionError("planning started")

    monkeypatch.setattr(planner.pipeline, "plan_drawing", never_planned)
    src = tmp_path / "many.json"
    tiny = Stroke(np.array([[0.05, 0.05], [0.06, 0.05]]), 0.002)
    write_strokes_json(Drawing(*A4, (tiny,) * (MAX_STROKES + 1)), src)
    assert main(["-q", "plan", str(src), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and f"{MAX_STROKES + 1} strokes, more than the" in err, err
    assert not (tmp_path / "out").exists()


def test_an_svg_of_more_shapes_than_supported_is_refused_before_parsing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "many.svg"
    path = '<path d="M 1 1 l 1 0" stroke="black"/>'
    src.write_text(SVG.format(path * (MAX_SVG_SHAPES + 1)))
    assert main(["-q", "strokes", str(src), "-o", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and f"{MAX_SVG_SHAPES + 1} shapes" in err, err
    assert not (tmp_path / "s.json").exists()


# ---------------------------------------------------------------------------------------------
# Settings that make no sense are refused; silent surprises get a word (#7, #8)


@pytest.mark.parametrize(
    ("extra", "cell_text", "words"),
    [
        (["--tilt", "90deg"], None, "--tilt: must be 0.5 deg to 30 deg"),
        (["--mode", "hatch", "--spacing", "0.001mm"], None, "far below the line width"),
        ([], "payload_mass = 1000.0\n", "carries at most 3 kg"),
        (["--preset", "easel"], 'preset = "table"\n', "give one or the other"),
    ],
)
def test_settings_that_make_no_sense_are_one_line_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    cell_text: str | None,
    words: str,
) -> None:
    argv = ["-q", "plan", "-o", str(tmp_path / "out"), *extra]
    if cell_text is not None:
        (tmp_path / "cell.toml").write_text(cell_text)
        argv += ["--config", str(tmp_path / "cell.toml")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and words in err, err
    assert not (tmp_path / "out").exists()


def test_job_warnings_name_what_would_surprise() -> None:
    from planner.pipeline import job_warnings
    from robot.cell import Box, Pot

    drawing = Drawing(*A4, (Stroke(np.array([[0.05, 0.05], [0.10, 0.05]]), 0.5),))  # 500 mm
    cell = default_cell()
    clamp = Box("clamp", (0.30, 0.0, 0.03), (0.04, 0.06, 0.06))  # stands on the canvas
    cases = {
        "no pots": replace(cell, pots=()),
        "only a rinse pot": replace(cell, pots=(Pot("rinse", (0.35, -0.235, 0.0)),)),
        "obstacle 'clamp' lies over the canvas": replace(cell, obstacles=(clamp,)),
    }
    for words, c in cases.items():
        found = job_warnings(PlanJob(None, Path("x"), c), drawing)
        assert any(words in w for w in found), (words, found)
    wide = job_warnings(PlanJob(None, Path("x"), cell), drawing)
    assert wide == ["1 strokes wider than the brush paints (500.0 mm at most, brush 7.0 mm): "
                    "painted 7.0 mm wide"]  # fmt: skip
    narrow = Drawing(*A4, (Stroke(np.array([[0.05, 0.05], [0.10, 0.05]]), 0.003),))
    assert job_warnings(PlanJob(None, Path("x"), cell), narrow) == []


def test_an_svg_stroke_of_width_0_is_not_painted(caplog: pytest.LogCaptureFixture) -> None:
    from strokes.svg import parse_svg

    doc = SVG.format(
        '<path d="M 10 10 L 90 10" stroke="black" stroke-width="0" fill="none"/>'
        '<path d="M 10 50 L 90 50" stroke="black" stroke-width="2" fill="none"/>'
    )
    with caplog.at_level("WARNING"):
        parsed = parse_svg(doc.encode())
    assert len(parsed.paths) == 1 and parsed.paths[0].points[0][1] == pytest.approx(50)
    assert "width 0" in caplog.text


def test_strokes_preview_to_an_unwritable_path_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from planner.pipeline import demo_input

    if os.geteuid() == 0:
        preview = Path("/proc/paintplan-preview.png")  # not writable even for root
    else:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        preview = ro / "p.png"
    out = tmp_path / "strokes.json"
    argv = ["strokes", str(demo_input()), "-o", str(out), "--preview", str(preview)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert one_line_error(err), err
    assert not out.exists()


def test_simulate_on_a_csv_with_nan_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plan"
    assert main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(out)]) == 0
    csv = out / "trajectory.csv"
    lines = csv.read_text().splitlines()
    cells = lines[5].split(",")
    cells[2] = "nan"
    lines[5] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["simulate", str(out)]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and "non-finite" in err, err


def test_a_canvas_under_an_obstacle_is_blocked_not_out_of_reach(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "cell.toml"
    cfg.write_text(  # a slab lying over the whole canvas
        '[[obstacles]]\nname = "slab"\ncenter = [0.355, 0.0, 0.03]\nsize = [0.25, 0.34, 0.04]\n'
    )
    assert main(["-q", "plan", "--config", str(cfg), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert one_line_error(err) and "blocked" in err and "slab" in err, err
    assert "out of reach" not in err


def test_a_plan_a_killed_force_run_had_moved_aside_is_put_back(tmp_path: Path) -> None:

    out = tmp_path / "out"
    ours = _temp_prefix(out).rsplit("-", 1)[0]
    pid = _dead_pid()
    old = tmp_path / f"{ours}-{pid}.abc.old"  # killed between its two renames
    new = tmp_path / f"{ours}-{pid}.def.tmp"
    for d in (old, new):
        d.mkdir()
        (d / "plan.json").write_text(d.suffix)
    remove_stale_temporaries(out)
    assert (out / "plan.json").read_text() == ".old"  # the user's previous plan, back in place
    assert not old.exists() and not new.exists()


# ---------------------------------------------------------------------------------------------
# The free bristles are checked against obstacles (#5, second half)

SLAB = Box("slab", (0.35, -0.05, 0.006), (0.03, 0.03, 0.002))  # 2 mm thick, on the canvas


def test_a_slab_on_the_canvas_is_not_painted_through(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Canvas x runs along base -y from y = 0.1485: the slab covers canvas x 184..214 mm."""
    src = tmp_path / "s.json"
    write_strokes_json(Drawing(*A4, (Stroke(np.array([[0.05, 0.10], [0.25, 0.10]]), 0.002),)), src)
    cfg = tmp_path / "slab.toml"
    cfg.write_text(
        'preset = "table"\n[[obstacles]]\nname = "slab"\n'
        f"center = {list(SLAB.center)}\nsize = {list(SLAB.size)}\n"
    )
    code = main(["-q", "plan", str(src), "--config", str(cfg), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 3, err  # the part under the slab is skipped, the rest painted
    assert "bristles / slab" in err
    plan = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert plan["metrics"]["min_clearance"] >= default_cell().clearance - 1e-9


def test_the_validator_checks_the_bristles_against_obstacles_only() -> None:
    from planner.check.fk import fk_batch
    from planner.check.geometry import clearances
    from planner.check.scene import ValidationScene
    from robot.model import RobotModel
    from robot.reach import reachable_configuration

    cell = default_cell()
    robot = RobotModel.for_cell(cell)
    point = np.array([0.20, 0.10])  # canvas point under the slab's centre
    q = reachable_configuration(robot, cell.canvas.base_T_canvas, point, 0.0)
    assert q is not None
    scene = ValidationScene.from_cell(replace(cell, obstacles=(SLAB,)))
    names, dists = clearances(fk_batch(q[None]), scene, clearance=1.0)
    d = {pair: float(v[0]) for pair, v in zip(names, dists, strict=True)}
    assert d[("bristles", "slab")] < 0.0  # the tip on the canvas is inside the slab
    assert d[("brush", "slab")] > 0.0  # the capsule stops short of the bristles
    touched = {b for a, b in d if a == "bristles"}
    assert touched == {"slab"}  # never the canvas, table or pots it paints and dips into
