"""Resuming after a stop (issue 27): ``paintplan resume``, the RAPID restart logic read back
by ``paintplan check``, and ``paintplan stream --from-stroke``, on a 4-stroke plan in three
colours planned by the pipeline."""

from __future__ import annotations

import json
import re
import shutil
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from skimage.metrics import structural_similarity

from planner.check import check_folder, validate_files
from planner.cli.main import main
from planner.io.export import read_plan_folder
from planner.io.plan import brush_model_from_plan, drawing_from_plan
from planner.job import PlanJob
from planner.pipeline import run
from planner.resume import next_stroke, resume
from planner.types import Trajectory
from planner.view.preview import painted_image
from robot.cell import default_cell
from tests.planner.cli.test_trust_cli import _control, _stream_cli

STROKES = [
    ([[0.10, 0.10], [0.13, 0.10]], 0.003, "#000000"),
    ([[0.10, 0.12], [0.13, 0.12]], 0.003, "#000000"),
    ([[0.15, 0.10], [0.18, 0.11]], 0.004, "#d62728"),
    ([[0.15, 0.13], [0.18, 0.13], [0.18, 0.15]], 0.003, "#1f77b4"),
]


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("resume")
    cell = default_cell()
    doc = {
        "format": "paintplan.strokes/1",
        "canvas": {"width": cell.canvas.width, "height": cell.canvas.height},
        "strokes": [
            {"index": i, "points": p, "width": w, "color": c} for i, (p, w, c) in enumerate(STROKES)
        ],
    }
    (d / "strokes.json").write_text(json.dumps(doc))
    result = run(PlanJob(d / "strokes.json", d / "plan", cell))
    assert result.out is not None and result.report.ok
    return result.out


@pytest.fixture(scope="module")
def resumed(plan_dir: Path) -> Path:
    result = resume(plan_dir, 2, plan_dir.parent / "resumed")
    assert result.out is not None
    return Path(result.out)


def _slice(tr: Trajectory, stop: int, offset: int = 0) -> Trajectory:
    """Samples ``0..stop-1`` of ``tr``, stroke labels moved by ``offset``."""
    s = np.where(tr.stroke[:stop] >= 0, tr.stroke[:stop] + offset, -1)
    return Trajectory(tr.t[:stop], tr.q[:stop], tr.qd[:stop], tr.qdd[:stop], tr.tau[:stop], s, ())


def _joined(a: Trajectory, b: Trajectory) -> Trajectory:
    cat = lambda name: np.concatenate([getattr(a, name), getattr(b, name)])  # noqa: E731
    return Trajectory(
        np.arange(len(a.t) + len(b.t)) * 0.004, cat("q"), cat("qd"), cat("qdd"), cat("tau"),
        cat("stroke"), (),
    )  # fmt: skip


def test_the_resumed_plan_validates_and_keeps_the_numbering(plan_dir: Path, resumed: Path) -> None:
    report = validate_files(resumed)
    assert report.ok, report.violations[:3]
    doc = json.loads((resumed / "plan.json").read_text())
    origin = doc["settings"]["origin"]
    assert origin["from_stroke"] == 2 and origin["original_index"] == [2, 3]
    assert origin["plan"] == plan_dir.name and len(origin["plan_sha256"]) == 64
    source = json.loads((plan_dir / "plan.json").read_text())
    assert [s["points"] for s in doc["strokes"]] == [s["points"] for s in source["strokes"][2:]]
    # From the rest pose (the same as the first plan's), a rinse (stroke 1 was black, stroke
    # 2 is red) and a dip in the red pot before the first stroke.
    _, tr = read_plan_folder(resumed)
    _, first = read_plan_folder(plan_dir)
    np.testing.assert_allclose(tr.q[0], first.q[0], atol=1e-9)
    kinds = [g.kind for g in tr.segments]
    assert kinds.index("approach") > kinds.index("dip") and kinds.count("dip") >= 4
    assert doc["settings"]["plan"]["brush_paint"] == "#000000"


def test_the_painting_before_the_stop_plus_the_resumed_one_is_the_whole(
    plan_dir: Path, resumed: Path
) -> None:
    doc, tr = read_plan_folder(plan_dir)
    drawing, brush = drawing_from_plan(doc), brush_model_from_plan(doc)
    from planner.io.cell import cell_from_plan

    cell = cell_from_plan(doc)
    whole = np.asarray(painted_image(tr, drawing, cell, brush))
    mid = [k for k in np.flatnonzero(tr.stroke == 2)]
    stop = int(mid[len(mid) // 2])  # stopped in the middle of stroke 2
    _, rest = read_plan_folder(resumed)
    both = _joined(_slice(tr, stop), _slice(rest, len(rest.t), offset=2))
    painted = np.asarray(painted_image(both, drawing, cell, brush))
    before = np.asarray(painted_image(_slice(tr, stop), drawing, cell, brush))
    ssim = structural_similarity(whole, painted, channel_axis=2, data_range=255)
    assert ssim >= 0.999
    assert structural_similarity(whole, before, channel_axis=2, data_range=255) < ssim


def test_next_stroke_is_the_one_after_the_last_finished() -> None:
    s = np.array([-1, 0, 0, -1, 1, 1, -1, 3, 3, -1])
    assert [next_stroke(s, k) for k in (0, 1, 2, 4, 5, 6, 8, 9)] == [0, 0, 1, 1, 2, 2, 4, 4]


def test_from_stroke_outside_the_plan_is_one_line_and_writes_nothing(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for value in ("4", "-1", "two"):
        out = tmp_path / f"r{value}"
        code = main(["resume", str(plan_dir), "--from-stroke", value, "-o", str(out)])
        err = capsys.readouterr().err
        assert (
            code == 2 and err.startswith("paintplan: error: --from-stroke") and err.count("\n") == 1
        )
        assert not out.exists()


# ---------------------------------------------------------------------------------------------
# The RAPID restart logic, read back by paintplan check


def _text(folder: Path) -> str:
    return "".join(p.read_text() for p in sorted(folder.glob("program*.mod")))


def _edit(folder: Path, tmp: Path, old: str, new: str, count: int = 1) -> Path:
    """A copy of ``folder`` with ``old`` replaced by ``new`` in its part modules."""
    out = tmp / "edited"
    shutil.copytree(folder, out)
    for p in out.glob("program_*.mod"):
        text = p.read_text()
        if old in text:
            p.write_text(text.replace(old, new, count))
            return out
    raise AssertionError(f"{old!r} not in the program")


def _restart_violations(folder: Path) -> list[str]:
    return [str(v) for v in check_folder(folder).report.violations if v.kind == "program"]


def test_every_stroke_is_a_restart_point_with_a_dip_in_its_colour(plan_dir: Path) -> None:
    assert _restart_violations(plan_dir) == []
    text = _text(plan_dir)
    main_text = (plan_dir / "program.mod").read_text()
    assert "PERS num nStroke := 0;" in main_text
    assert "FOR i FROM nStroke TO 3 STEP 1 DO" in main_text and 'CallByVar "pp_s", i;' in main_text
    for i in range(4):
        assert f"PROC pp_s{i}()" in text and f"PROC pp_r{i}()" in text
        assert text.count(f"nStroke := {i + 1};") == 1
    # The restart at stroke 2 (red after black) rinses, then dips in the red pot.
    cell = default_cell()
    rinse = next(k for k, p in enumerate(cell.pots) if p.color == "rinse")
    red = next(k for k, p in enumerate(cell.pots) if p.color == "#d62728")
    body = re.search(r"PROC pp_r2\(\)(.*?)ENDPROC", text, re.S)
    assert body is not None
    assert re.findall(r"pp_dip(\d+);", body.group(1)) == [str(rinse), str(red)]


@pytest.mark.parametrize(
    ("old", "new", "says"),
    [
        ("nStroke := 2;\n", "\n", "nStroke := 2 must follow"),
        ("PROC pp_s3()", "PROC pp_x3()", "pp_s3"),
        ("FOR i FROM nStroke TO 3", "FOR i FROM nStroke TO 2", "loops over 3"),
        ('CallByVar "pp_r", nStroke;', "pp_r1;", "pp_restart"),
    ],
    ids=["no counter update", "a stroke procedure gone", "a stroke left out", "no restart call"],
)
def test_a_broken_restart_logic_fails_the_check(
    plan_dir: Path, tmp_path: Path, old: str, new: str, says: str
) -> None:
    target = plan_dir
    if old.startswith(("FOR", "CallByVar")):
        target = tmp_path / "edited"
        shutil.copytree(plan_dir, target)
        p = target / "program.mod"
        p.write_text(p.read_text().replace(old, new))
    else:
        target = _edit(plan_dir, tmp_path, old, new)
    found = _restart_violations(target)
    assert any(says in v for v in found), found


def test_a_restart_dipping_in_the_wrong_pot_fails(plan_dir: Path, tmp_path: Path) -> None:
    """pp_r3 (blue) made to dip where pp_r2 dips (red)."""
    text = _text(plan_dir)
    r2 = re.search(r"PROC pp_r2\(\)(.*?)ENDPROC", text, re.S)
    r3 = re.search(r"PROC pp_r3\(\)(.*?)ENDPROC", text, re.S)
    assert r2 is not None and r3 is not None
    red, blue = (
        re.findall(r"pp_dip\d+;", r2.group(1))[-1],
        re.findall(r"pp_dip\d+;", r3.group(1))[-1],
    )
    edited = _edit(plan_dir, tmp_path, r3.group(1), r3.group(1).replace(blue, red))
    found = _restart_violations(edited)
    assert any("pp_r3" in v and "colour" in v for v in found), found


def test_a_restart_move_into_the_canvas_fails(plan_dir: Path, tmp_path: Path) -> None:
    """The way to stroke 1 bent down through the paper: its second joint far forward."""
    text = _text(plan_dir)
    m = re.search(r"CONST jointtarget (jw\d+_0) := \[\[([^\]]*)\]", text)
    assert m is not None
    q = [float(x) for x in m.group(2).split(",")]
    q[1] += 25.0
    new = ",".join(f"{x:.4f}" for x in q)
    edited = _edit(plan_dir, tmp_path, m.group(2), new)
    found = _restart_violations(edited)
    assert any(m.group(1) in v for v in found), found


# ---------------------------------------------------------------------------------------------
# stream --from-stroke


def test_stream_from_a_stroke_sends_the_resumed_plan_from_the_rest_pose(plan_dir: Path) -> None:
    _, tr = read_plan_folder(plan_dir)
    th, box, port = _stream_cli(plan_dir, "--from-stroke", "3", "--timeout", "0.3", "--wait", "60")
    replies: list[Any] = _control(port, tr.q[0], 40, wait=60.0)
    th.join(60.0)
    assert not th.is_alive() and box["code"] == 5  # the fake controller stops: a lost link
    assert len(replies) == 40
    first = np.radians(np.array(replies[0].planned.joints.joints))
    np.testing.assert_allclose(first, tr.q[0], atol=1e-9)  # at rest, where egm_run put it
    # Not the original's samples after its start: the resumed plan's (a dip in blue first).
    sent = np.radians(np.array([r.planned.joints.joints for r in replies]))
    assert not np.allclose(sent, tr.q[: len(sent)], atol=1e-6)


def test_a_stopped_stream_names_the_stroke_to_resume_from(
    plan_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, tr = read_plan_folder(plan_dir)
    th, box, port = _stream_cli(plan_dir, "--timeout", "0.2")
    done = threading.Event()
    replies = _control(port, tr.q[0], 30)
    done.set()
    th.join(30.0)
    err = capsys.readouterr().err
    assert box["code"] == 5 and len(replies) == 30
    assert f"--from-stroke {next_stroke(tr.stroke, 29)}" in err, err
