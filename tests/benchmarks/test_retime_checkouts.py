"""The side-by-side retiming timer runs each checkout's retime() on the same plan."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.studies import retime_checkouts

ROOT = Path(__file__).resolve().parents[2]


def test_two_workers_of_one_checkout_time_the_same_cycle(tmp_path: Path) -> None:
    out = tmp_path / "report.md"
    code = retime_checkouts.main(
        ["a=" + str(ROOT), "b=" + str(ROOT), "--calls", "2", "--case", "line_art",
         "--cache", str(tmp_path), "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    rows = [line.split("|") for line in out.read_text().splitlines() if line.startswith("| a")
            or line.startswith("| b")]  # fmt: skip
    assert [r[1].strip() for r in rows] == ["a", "b"]
    walls = [float(r[3]) for r in rows]
    assert all(w > 0.0 for w in walls)
    assert rows[0][5] == rows[1][5]  # (the same plan, the same cycle time)
    assert (tmp_path / "line_art.pkl").exists()


def test_a_folder_that_is_no_checkout_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        retime_checkouts.main([f"x={tmp_path}", "--out", str(tmp_path / "r.md")])
    assert exit_.value.code == 2
    assert "expected LABEL=DIR with DIR a checkout of paintplan" in capsys.readouterr().err
    assert not (tmp_path / "r.md").exists()
