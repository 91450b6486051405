"""Nothing of a user's lost, nothing written where it should not be (issue 23, section 3).

Each test failed on the code before the fix it guards (the symptom on main is noted).
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import replace
from pathlib import Path

import pytest

from planner.batch import items_for, run_batch
from planner.cli.main import main
from planner.job import ExportOptions, PlanJob
from robot.cell_file import load_cell
from tests.planner.cli.test_cli_plan import small_strokes

CELL = (Path(__file__).parents[3] / "robot" / "data" / "cell.toml").read_text()


def one_line_error(err: str) -> bool:
    return err.startswith("paintplan: error:") and err.count("\n") == 1 and "Traceback" not in err


def test_force_refuses_a_plan_folder_holding_the_users_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """main: the folder was replaced, the user's files (the input among them) deleted."""
    plan = tmp_path / "P"
    assert main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(plan)]) == 0
    mine = small_strokes(plan / "my.json")
    (plan / "notes.txt").write_text("n")
    code = main(["-q", "plan", str(mine), "-o", str(plan), "--force"])
    err = capsys.readouterr().err
    assert code == 2 and one_line_error(err), err
    assert "did not write (my.json, notes.txt)" in err
    assert (plan / "notes.txt").read_text() == "n" and mine.exists()
    # its own files only: --force replaces it
    os.unlink(mine)
    os.unlink(plan / "notes.txt")
    src = small_strokes(tmp_path / "s2.json", 0.01)
    assert main(["-q", "plan", str(src), "-o", str(plan), "--force"]) == 0


def test_batch_folder_names_never_collide(tmp_path: Path) -> None:
    """main: a.svg and a-1.json both went to B/a-1."""
    items = items_for(["b/a.png", "b/a.svg", "b/a-1.json", "c/a.png"], tmp_path)
    outs = [Path(i.out).name for i in items]
    assert len(set(outs)) == len(outs) == 4, outs
    assert outs[0] == "a"


def test_a_batch_input_given_twice_is_one_record_one_folder(tmp_path: Path) -> None:
    """main: planned twice into B/a and B/a-1, one record (pointing at a-1)."""
    src = small_strokes(tmp_path / "a.json")
    outdir = tmp_path / "B"
    spelled = str(tmp_path / "." / "a.json")
    items = items_for([str(src), spelled, str(src)], outdir)
    assert [i.input for i in items] == [str(src)]
    doc = run_batch(items, PlanJob(None, outdir, load_cell()), outdir)
    assert list(doc["inputs"]) == [str(src)]
    assert sorted(p.name for p in outdir.iterdir()) == ["a", "batch.json"]


def test_a_batch_of_colliding_stems_plans_every_input(tmp_path: Path) -> None:
    b = tmp_path / "b"
    b.mkdir()
    a, a1 = small_strokes(b / "a.json"), small_strokes(b / "a-1.json", 0.01)
    other = tmp_path / "c"
    other.mkdir()
    a2 = small_strokes(other / "a.json", 0.02)
    outdir = tmp_path / "B"
    doc = run_batch(
        items_for([str(a), str(a2), str(a1)], outdir), PlanJob(None, outdir, load_cell()), outdir
    )
    outs = {rec["out"] for rec in doc["inputs"].values()}
    assert len(outs) == 3 and all(r["status"] == "ok" for r in doc["inputs"].values())
    for path, rec in doc["inputs"].items():  # each folder holds its own input's plan
        plan = json.loads((Path(rec["out"]) / "plan.json").read_text())
        src = json.loads(Path(path).read_text())
        assert plan["strokes"][0]["points"][0] == src["strokes"][0]["points"][0]


@pytest.mark.parametrize("kind", ["char", "fifo"])
def test_output_onto_a_device_or_fifo_is_refused_and_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    """main: the node was replaced by a regular file (as root, -o /dev/null the system's)."""
    node = tmp_path / "n"
    if kind == "fifo":
        os.mkfifo(node)
    elif os.geteuid() == 0:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # another /dev/null
    else:
        node.symlink_to("/dev/null")
    src = small_strokes(tmp_path / "s.json")
    for argv in (
        ["strokes", str(src), "-o", str(node)],
        ["strokes", str(src), "-o", str(tmp_path / "ok.json"), "--preview", str(node)],
        ["robot", "urdf", "-o", str(node)],
        ["plan", str(src), "-o", str(node)],
    ):
        code = main(["-q", *argv])
        err = capsys.readouterr().err
        assert code == 2 and one_line_error(err) and str(node) in err, (argv, err)
        mode = os.stat(node).st_mode
        assert (stat.S_ISFIFO if kind == "fifo" else stat.S_ISCHR)(mode), argv
    assert not (tmp_path / "ok.json").exists()


def test_output_dot_is_refused_before_planning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """main: planned everything, then failed naming ``..paintplan-HOST-PID.x.tmp``."""
    import planner.pipeline

    def never_planned(*args: object, **kwargs: object) -> None:
        raise AssertionError("planning started")

    monkeypatch.setattr(planner.pipeline, "plan_drawing", never_planned)
    src = small_strokes(tmp_path / "s.json")
    empty = tmp_path / "here"
    empty.mkdir()
    monkeypatch.chdir(empty)
    for out in (".", "..", str(empty)):
        code = main(["-q", "plan", str(src), "-o", out])
        err = capsys.readouterr().err
        assert code == 2 and one_line_error(err) and "which a plan cannot replace" in err, err
        assert "paintplan-" not in err  # never our temporary's name
    assert list(empty.iterdir()) == []


@pytest.mark.parametrize("command", ["plan", "strokes"])
def test_an_unwritable_output_names_the_users_path_before_any_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    command: str,
) -> None:
    """main: /proc/foo planned, then failed naming /proc/.foo.paintplan-HOST-PID.x.tmp."""
    import planner.pipeline
    import strokes.api

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("work started")

    monkeypatch.setattr(planner.pipeline, "plan_drawing", never)
    monkeypatch.setattr(strokes.api, "vectorize", never)
    out = "/proc/paintplan-out" + (".json" if command == "strokes" else "")
    from planner.pipeline import demo_input

    code = main(["-q", command, str(demo_input()), "-o", out])
    err = capsys.readouterr().err
    assert code == 2 and one_line_error(err), err
    assert err.startswith(f"paintplan: error: {out}: cannot write it"), err
    assert ".tmp" not in err


def test_batch_resume_honours_rapid(tmp_path: Path) -> None:
    """main: --rapid was lost in batch (every plan Cartesian), and a rerun with another
    --rapid resumed the old folder."""
    src = small_strokes(tmp_path / "a.json")
    outdir = tmp_path / "B"
    items = items_for([str(src)], outdir)
    template = PlanJob(None, outdir, load_cell())
    run_batch(items, template, outdir)
    joint = replace(template, export=ExportOptions(rapid="joint"))
    doc = run_batch(items, joint, outdir)
    assert doc["inputs"][str(src)].get("resumed") is not True
    plan = json.loads((outdir / "a" / "plan.json").read_text())
    assert plan["settings"]["export"] == {"rapid": "joint"}
    assert "\\T:=" in (outdir / "a" / "program_001.mod").read_text()  # timed MoveAbsJ
    assert run_batch(items, joint, outdir)["inputs"][str(src)]["resumed"] is True


def test_a_copied_cell_with_a_moved_pot_is_not_the_preset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """main: named "table", planned, then failed ``check`` ("scene pot moved"), so a batch
    never resumed it."""
    cfg = tmp_path / "cell.toml"
    moved = CELL.replace("base = [0.28, 0.235, 0.0]", "base = [0.28, 0.26, 0.0]")
    assert moved != CELL
    cfg.write_text(moved)
    cell = load_cell(cfg)
    assert cell.name == "table-custom"
    same = tmp_path / "same.toml"
    same.write_text(CELL)
    assert load_cell(same).name == "table"  # the bundled file itself is the preset
    src = small_strokes(tmp_path / "a.json")
    outdir = tmp_path / "B"
    argv = ["-q", "batch", str(src), "-o", str(outdir), "--config", str(cfg)]
    assert main(argv) == 0
    assert main(["check", str(outdir / "a")]) == 0
    capsys.readouterr()
    assert main(argv) == 0
    doc = json.loads((outdir / "batch.json").read_text())
    assert doc["inputs"][str(src)]["resumed"] is True
    # the cell's content is in the settings: another move is another plan
    cfg.write_text(CELL.replace("base = [0.28, 0.235, 0.0]", "base = [0.28, 0.27, 0.0]"))
    assert main(argv) == 0
    doc = json.loads((outdir / "batch.json").read_text())
    assert doc["inputs"][str(src)].get("resumed") is not True
