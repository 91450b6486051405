"""``paintplan check`` reads every file a controller or a tool reads (issue 23, section 4):
a hand-edited trajectory.npz, egm.mod or replay.html fails the check as a hand-edited CSV
does. Each test failed on the code before the fix (check read only plan.json, the CSV and
the RAPID program)."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from planner.check import ValidationScene, check_folder, validate, validate_files
from planner.check.shipped import read_npz
from planner.io.export import write_plan_folder
from planner.view.replay import write_replay
from tests.planner.check.test_validate import Case, make_case


@pytest.fixture(scope="module")
def case() -> Case:
    return make_case()


@pytest.fixture
def folder(case: Case, tmp_path: Path) -> Path:
    report = validate(case.trajectory, case.drawing, ValidationScene.from_cell(case.cell))
    out = write_plan_folder(
        tmp_path / "plan", case.trajectory, case.drawing, case.cell, report=report
    )
    write_replay(out, out / "replay.html")
    return out


def _kinds(folder: Path) -> dict[str, set[str | None]]:
    out: dict[str, set[str | None]] = {}
    for v in validate_files(folder).violations:
        out.setdefault(v.kind, set()).add(v.joint_or_pair)
    return out


def test_the_untouched_folder_passes_and_its_npz_is_what_was_checked(folder: Path) -> None:
    checked = check_folder(folder)
    assert checked.report.ok, [str(v) for v in checked.report.violations]
    assert checked.npz is not None
    with np.load(folder / "trajectory.npz") as z:
        np.testing.assert_array_equal(checked.npz.q, z["q"])  # the exact bytes, not the CSV's
    np.testing.assert_allclose(checked.npz.q, checked.trajectory.q, atol=5e-10, rtol=0)


def test_a_raised_joint_in_the_npz_fails(folder: Path) -> None:
    path = folder / "trajectory.npz"
    z = dict(np.load(path))
    z["q"][:, 1] += 1.5  # joint 2 raised by 1.5 rad: what stream would send
    np.savez(path, **z)
    assert _kinds(folder) == {"trajectory_npz": {"trajectory.npz q2"}}


def test_a_nanoradian_edit_of_the_npz_fails_but_csv_rounding_does_not(folder: Path) -> None:
    path = folder / "trajectory.npz"
    z = dict(np.load(path))
    z["q"] = np.round(z["q"], 9)  # what the CSV holds: within half its last decimal
    np.savez(path, **z)
    assert validate_files(folder).ok
    z["q"][7, 3] += 2e-9
    np.savez(path, **z)
    assert _kinds(folder) == {"trajectory_npz": {"trajectory.npz q4"}}


@pytest.mark.parametrize(
    "edit",
    [
        lambda z: z.pop("tau"),
        lambda z: z.update(stroke=z["stroke"] + 1),
        lambda z: z.update(q=z["q"][:-1]),
        lambda z: z.update(t=z["t"].astype(np.float32)),
    ],
    ids=["missing array", "stroke", "one row short", "float32"],
)
def test_a_malformed_npz_fails(folder: Path, edit) -> None:  # type: ignore[no-untyped-def]
    path = folder / "trajectory.npz"
    z = dict(np.load(path))
    edit(z)
    np.savez(path, **z)
    assert set(_kinds(folder)) == {"trajectory_npz"}


def test_a_missing_or_corrupt_npz_fails(folder: Path) -> None:
    path = folder / "trajectory.npz"
    path.write_bytes(b"PK\x03\x04 not a zip")
    assert set(_kinds(folder)) == {"trajectory_npz"}
    path.unlink()
    assert set(_kinds(folder)) == {"trajectory_npz"}
    assert check_folder(folder).npz is None


def test_the_npz_reader_refuses_a_huge_declared_shape_before_loading(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, t=np.zeros(3), q=np.zeros((3, 6)), qd=np.zeros((3, 6)), qdd=np.zeros((3, 6)),
             tau=np.zeros((3, 6)), stroke=np.zeros(3, dtype=np.int64))  # fmt: skip
    arrays, why = read_npz(path, 10**12)
    assert arrays is None and "expected" in why


_ELSEWHERE = "[[0,0,0,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v1000, fine, tool0"


def _edit_egm(folder: Path, pattern: str, repl: str) -> None:
    path = folder / "egm.mod"
    text = path.read_text()
    new = re.sub(pattern, repl, text, count=1)
    assert new != text
    path.write_text(new)


def test_an_edited_egm_start_pose_fails(folder: Path) -> None:
    _edit_egm(folder, r"(egmStart := \[\[[^,]+,)([^,]+)", lambda m: m.group(1) + "80.0")  # type: ignore[arg-type]
    assert _kinds(folder) == {"program": {"egm.mod egmStart joint_2"}}


@pytest.mark.parametrize(
    ("pattern", "repl", "where"),
    [
        (
            r"    EGMGetId",
            f"    MoveAbsJ {_ELSEWHERE}, v1000, fine, tool0;\n    EGMGetId",
            "egm.mod moves",
        ),
        (r"\\SampleRate:=4", r"\\SampleRate:=8", "egm.mod SampleRate [ms]"),
        (r"\\CondTime:=[\d.]+", r"\\CondTime:=0.5", "egm.mod CondTime [s]"),
    ],
    ids=["an extra move", "sample rate", "cond time"],
)
def test_other_egm_edits_fail(folder: Path, pattern: str, repl: str, where: str) -> None:
    _edit_egm(folder, pattern, repl)
    assert _kinds(folder) == {"program": {where}}


def _edit_replay(folder: Path, key: str, row: int, delta: float) -> None:
    path = folder / "replay.html"
    text = path.read_text()
    m = re.search(r'(<script type="application/json" id="paintplan-data">)(.*?)(</script>)', text,
                  flags=re.S)  # fmt: skip
    assert m is not None
    doc = json.loads(m.group(2))
    entry = doc[key.split(".")[0]][key.split(".")[1]]
    arr = np.frombuffer(base64.b64decode(entry["b64"]), "<f4").copy().reshape(entry["shape"])
    arr[row] += delta
    entry["b64"] = base64.b64encode(arr.astype("<f4").tobytes()).decode()
    path.write_text(text[: m.start(2)] + json.dumps(doc) + text[m.end(2) :])


def test_an_edited_replay_motion_fails(folder: Path) -> None:
    _edit_replay(folder, "poses.m", 3, 0.002)  # every frame of one embedded pose, 2 mm off
    assert set(_kinds(folder)) == {"replay"}


def test_an_edited_replay_painted_path_fails(folder: Path) -> None:
    _edit_replay(folder, "paint.xy", 2, 0.001)
    assert _kinds(folder) == {"replay": {"replay.html painted path"}}


def test_a_replay_of_another_plan_fails(folder: Path, tmp_path: Path) -> None:
    other = make_case(tilt_deg=2.0)
    report = validate(other.trajectory, other.drawing, ValidationScene.from_cell(other.cell))
    d = write_plan_folder(tmp_path / "other", other.trajectory, other.drawing, other.cell,
                          report=report)  # fmt: skip
    write_replay(d, d / "replay.html")
    (folder / "replay.html").write_bytes((d / "replay.html").read_bytes())
    assert "replay" in _kinds(folder)
