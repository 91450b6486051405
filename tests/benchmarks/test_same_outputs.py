"""The output comparison of two checkouts sees a changed byte and ignores the planning time."""

from __future__ import annotations

from pathlib import Path

from benchmarks.studies.same_outputs import CASES, compare


def test_compare_sees_a_changed_byte_and_ignores_the_planning_time(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for d, t in ((a, 1.5), (b, 2.5)):
        d.mkdir()
        (d / "plan.json").write_text(f'{{\n  "duration": 3.0,\n  "planning_time": {t}\n}}\n')
        (d / "trajectory.csv").write_bytes(b"t,q1\n0,0.1\n")
    assert compare(a, b) == {"plan.json": True, "trajectory.csv": True}
    (b / "trajectory.csv").write_bytes(b"t,q1\n0,0.2\n")
    (b / "extra.mod").write_text("MODULE x\n")
    assert compare(a, b) == {"extra.mod": False, "plan.json": True, "trajectory.csv": False}
    assert {"demo", "paint_2000"} <= set(CASES)
