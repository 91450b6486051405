"""replay.html: the embedded data (Python) and the page itself in headless Chromium."""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import threading
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from planner.cli.view import add_parser as add_view
from planner.cli.view import make_server
from planner.errors import PlanFormatError
from planner.io.export import cell_from_plan, write_plan_folder
from planner.pipeline import PlanJob, PlanResult, Status, run
from planner.types import Trajectory
from planner.view.replay import (
    FRAME_NAMES,
    REPLAY_FORMAT,
    ReplayOptions,
    _capsules,
    _decimate,
    _frame_points,
    _tracked_points,
    decode_array,
    read_replay_data,
    replay_data,
    replay_frames,
    replay_writer,
    write_replay,
)
from robot.cell import default_cell
from robot.kinematics import fk, fk_batch
from robot.model import RobotModel
from tests.planner.cli.test_cli_plan import small_strokes

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, PlanResult]:
    """A two-stroke plan folder with its replay.html, and the in-memory result."""
    tmp = tmp_path_factory.mktemp("replay")
    result = run(
        PlanJob(input=small_strokes(tmp / "s.json"), out=tmp / "plan", cell=default_cell())
    )
    assert result.out is not None and result.status is Status.COMPLETE
    write_replay(result.out)
    return result.out, result


@pytest.fixture(scope="module")
def data(planned: tuple[Path, PlanResult]) -> dict[str, Any]:
    return read_replay_data(planned[0] / "replay.html")


# ---------------------------------------------------------------------------------------------
# The embedded data


def test_poses_decode_back_to_the_kinematics(
    planned: tuple[Path, PlanResult], data: dict[str, Any]
) -> None:
    plan_dir, result = planned
    tr = result.trajectory
    assert data["format"] == REPLAY_FORMAT and data["frames"] == list(FRAME_NAMES)
    t = decode_array(data["poses"]["t"])
    m = decode_array(data["poses"]["m"])
    assert t.dtype == np.float32 and m.shape == (len(t), 7, 3, 4)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert abs(float(t[-1]) - tr.duration) < 1e-5 and data["duration"] == pytest.approx(tr.duration)
    assert 2 <= len(t) < len(tr.t)  # decimated
    # Every embedded pose is the pinocchio pose of that frame at that sample.
    robot = RobotModel.for_cell(default_cell())
    idx = np.searchsorted(tr.t, t.astype(float) - 1e-6)
    for j in np.linspace(0, len(t) - 1, 7).astype(int):
        q = tr.q[idx[j]]
        for f, name in enumerate(FRAME_NAMES):
            np.testing.assert_allclose(m[j, f], fk(robot, q, name)[:3, :], atol=2e-6)


def test_linear_interpolation_of_the_poses_stays_within_tolerance(
    planned: tuple[Path, PlanResult], data: dict[str, Any]
) -> None:
    tr = planned[1].trajectory
    t = decode_array(data["poses"]["t"]).astype(float)
    m = decode_array(data["poses"]["m"]).astype(float)
    # The page's interpolation, at every sample of the trajectory.
    k = np.clip(np.searchsorted(t, tr.t, side="right") - 1, 0, len(t) - 2)
    u = np.clip((tr.t - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0)
    lerp = m[k] + u[:, None, None, None] * (m[k + 1] - m[k])
    frames = np.concatenate(
        [lerp, np.broadcast_to([0.0, 0.0, 0.0, 1.0], (*lerp.shape[:2], 1, 4))], 2
    )
    caps = _capsules(default_cell())
    err = np.linalg.norm(
        _frame_points(frames, caps) - _frame_points(replay_frames(tr.q), caps), axis=-1
    )
    # The DH-frame points the decimation uses equal the link-frame ones (two formulations).
    dh_points = _tracked_points(fk_batch(tr.q), caps)
    np.testing.assert_allclose(dh_points, _frame_points(replay_frames(tr.q), caps), atol=1e-12)
    assert err.max() <= ReplayOptions().pose_tolerance + 1e-5
    assert np.all(np.diff(t) <= ReplayOptions().max_pose_gap + 1e-6)


def test_strokes_paint_and_segments_match_the_plan(
    planned: tuple[Path, PlanResult], data: dict[str, Any]
) -> None:
    plan_dir, result = planned
    plan = json.loads((plan_dir / "plan.json").read_text())
    assert len(data["strokes"]) == len(plan["strokes"]) == 2
    for s, p in zip(data["strokes"], plan["strokes"], strict=True):
        np.testing.assert_allclose(decode_array(s["points"]), p["points"], atol=1e-7)
        assert s["color"] == p["color"] and s["width"] == pytest.approx(p["width"])
    assert [g[0] for g in data["segments"]] == [g["kind"] for g in plan["segments"]]
    pt = decode_array(data["paint"]["t"])
    xy = decode_array(data["paint"]["xy"])
    runs = data["paint"]["runs"]
    assert xy.shape == (len(pt), 2) and np.all(np.diff(pt) >= 0)
    assert {r[2] for r in runs} == {int(s) for s in result.trajectory.stroke if s >= 0}
    assert runs[0][0] == 0 and runs[-1][1] == len(pt)
    # The painted path lies on its stroke (within the planner's tracking tolerance).
    for a, b, s in runs:
        poly = np.array(plan["strokes"][s]["points"])
        for p in xy[a:b]:
            d = p - poly[:-1]
            e = poly[1:] - poly[:-1]
            u = np.clip(np.einsum("ij,ij->i", d, e) / np.einsum("ij,ij->i", e, e), 0, 1)
            assert np.min(np.linalg.norm(d - u[:, None] * e, axis=1)) < 1e-3
    # The cell is the plan's.
    cell = cell_from_plan(plan)
    assert len(data["cell"]["pots"]) == len(cell.pots)
    np.testing.assert_allclose(
        data["cell"]["canvas"]["base_T_canvas"], cell.base_T_canvas, atol=1e-9
    )


def test_writer_from_memory_matches_the_folder(
    planned: tuple[Path, PlanResult], data: dict[str, Any], tmp_path: Path
) -> None:
    _, result = planned
    replay_writer(result.trajectory, result.drawing, default_cell(), title="plan")(
        tmp_path / "replay.html"
    )
    again = read_replay_data(tmp_path / "replay.html")
    assert again["poses"] == data["poses"] and again["paint"] == data["paint"]
    assert [p.name for p in tmp_path.iterdir()] == ["replay.html"]  # no temp file left


def test_writer_as_an_extra_file_of_the_plan_folder(
    planned: tuple[Path, PlanResult], tmp_path: Path
) -> None:
    _, result = planned
    out = write_plan_folder(
        tmp_path / "plan",
        result.trajectory,
        result.drawing,
        default_cell(),
        report=result.report,
        extra_files=[
            ("replay.html", replay_writer(result.trajectory, result.drawing, default_cell()))
        ],
    )
    assert read_replay_data(out / "replay.html")["format"] == REPLAY_FORMAT


def test_page_is_self_contained_and_small(planned: tuple[Path, PlanResult]) -> None:
    text = (planned[0] / "replay.html").read_text(encoding="utf-8")
    assert "<script src" not in text and "<link" not in text and "@import" not in text
    assert "http://" not in text and "https://" not in text
    assert len(text) < 2_000_000


def test_decimate_keeps_only_what_a_line_cannot_carry() -> None:
    t = np.arange(101) * 0.01
    line = np.stack([t, 2 * t, 0 * t], axis=1)[:, None, :]
    assert _decimate(t, line, 1e-6, 10.0).tolist() == [0, 100]
    assert _decimate(t, line, 1e-6, 10.0, marks=[40]).tolist() == [0, 40, 100]
    assert np.all(np.diff(t[_decimate(t, line, 1e-6, 0.25)]) <= 0.25 + 1e-12)
    bent = line.copy()
    bent[50:, 0, 1] = bent[50, 0, 1]  # a corner at sample 50
    assert 50 in _decimate(t, bent, 1e-6, 10.0).tolist()


def test_a_one_sample_and_a_two_sample_trajectory(planned: tuple[Path, PlanResult]) -> None:
    tr = planned[1].trajectory
    cell, drawing = default_cell(), planned[1].drawing
    k = int(np.flatnonzero(tr.stroke >= 0)[0])  # a painting sample: its TCP is embedded
    for idx in ([k], [k, k + 1]):
        one = Trajectory(tr.t[idx] - tr.t[idx[0]], tr.q[idx], tr.qd[idx], tr.qdd[idx],
                         tr.tau[idx], tr.stroke[idx], ())  # fmt: skip
        data = replay_data(one, drawing, cell)
        assert data["poses"]["t"]["shape"] == [len(idx)]
        xy = decode_array(data["paint"]["xy"]).astype(float)
        want = np.linalg.inv(cell.base_T_canvas) @ fk_batch(tr.q[idx])[5] @ cell.brush.flange_T_tcp
        np.testing.assert_allclose(xy, want[:, :2, 3], atol=1e-6)


# ---------------------------------------------------------------------------------------------
# paintplan view


def _view(*argv: str) -> int:
    """``paintplan view ...`` through its own parser (as planner.cli.main registers it)."""
    parser = argparse.ArgumentParser(prog="paintplan")
    add_view(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["view", *argv])
    return int(args.func(args))


def test_view_writes_a_missing_replay(
    planned: tuple[Path, PlanResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan_dir = tmp_path / "copy"
    shutil.copytree(planned[0], plan_dir)
    (plan_dir / "replay.html").unlink()
    (plan_dir / "trajectory.npz").unlink()  # falls back to trajectory.csv
    assert _view(str(plan_dir), "--no-open") == 0
    assert (plan_dir / "replay.html").is_file()
    assert f"replay: {plan_dir / 'replay.html'}" in capsys.readouterr().out
    assert len(read_replay_data(plan_dir / "replay.html")["strokes"]) == 2
    before = (plan_dir / "replay.html").stat().st_mtime_ns
    assert _view(str(plan_dir), "--no-open") == 0  # present: left alone
    assert (plan_dir / "replay.html").stat().st_mtime_ns == before
    with pytest.raises(PlanFormatError, match="not a plan folder"):
        _view(str(tmp_path / "nothing"), "--no-open")


def test_server_serves_the_folder(planned: tuple[Path, PlanResult]) -> None:
    server = make_server(planned[0])
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        host, port = server.server_address[:2]
        assert host == "127.0.0.1"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/replay.html", timeout=10) as r:
            assert r.status == 200 and b"paintplan-data" in r.read()
    finally:
        server.shutdown()
        server.server_close()


# ---------------------------------------------------------------------------------------------
# In a real browser


def _chromium() -> str | None:
    """A Chromium/Chrome executable: $PAINTPLAN_CHROMIUM, else one on PATH."""
    env = os.environ.get("PAINTPLAN_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def test_replay_plays_in_headless_chromium(planned: tuple[Path, PlanResult]) -> None:
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="playwright is not installed (pip install playwright)"
    )
    exe = _chromium()
    if exe is None:
        pytest.skip("no Chromium found (apt-get install chromium, or set PAINTPLAN_CHROMIUM)")
    with sync_api.sync_playwright() as pw:
        try:
            browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS, timeout=30_000)
        except Exception as exc:  # noqa: BLE001 - any launch failure means no usable browser
            pytest.skip(f"Chromium at {exe} does not start: {exc}")
        try:
            page = browser.new_page(viewport={"width": 900, "height": 650})
            problems: list[str] = []
            page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(str(e)))
            page.on(
                "request",
                lambda r: (
                    problems.append(f"network: {r.url}")
                    if not r.url.startswith(("file:", "data:", "about:"))
                    else None
                ),
            )
            page.goto((planned[0] / "replay.html").resolve().as_uri())
            page.wait_for_function("window.paintplanReplay && window.paintplanReplay.ready")
            api = "window.paintplanReplay"
            assert page.evaluate(f"{api}.errors") == []
            assert page.evaluate(f"{api}.strokeCount") == 2
            duration = page.evaluate(f"{api}.duration")
            assert duration == pytest.approx(planned[1].trajectory.duration, rel=1e-6)

            page.evaluate(f"{api}.seek(0)")
            assert page.evaluate(f"{api}.paintedStrokes()") == 0
            start = page.locator("#view").screenshot()
            assert page.evaluate(f"{api}.seek({duration})") == pytest.approx(duration)
            assert page.evaluate(f"{api}.paintedStrokes()") == 2
            end = page.locator("#view").screenshot()
            assert page.inner_text("#time").startswith(f"{duration:.2f} / {duration:.2f}")
            assert page.inner_text("#count").strip() == "strokes painted: 2 / 2"
            a, b = _pixels(start), _pixels(end)
            assert a.shape == b.shape
            changed = np.abs(a - b).max(axis=2) > 40
            assert changed.sum() >= 40, "the painted strokes do not show at the end"

            # Playing advances the clock; dragging turns the camera.
            page.evaluate(f"{api}.seek(0); {api}.play()")
            page.wait_for_function(f"{api}.time > 0", timeout=10_000)
            page.evaluate(f"{api}.pause()")
            yaw = page.evaluate(f"{api}.camera.yaw")
            page.mouse.move(450, 300)
            page.mouse.down()
            page.mouse.move(550, 320, steps=4)
            page.mouse.up()
            assert page.evaluate(f"{api}.camera.yaw") != yaw
            assert problems == []
        finally:
            browser.close()


def test_page_comes_from_the_package_data_files(planned: tuple[Path, PlanResult]) -> None:
    """The HTML/CSS/JS live in planner/view/data (shipped as package data), not in Python."""
    import tomllib
    from importlib import resources

    files = resources.files("planner.view").joinpath("data")
    page = (planned[0] / "replay.html").read_text(encoding="utf-8")
    for name in ("replay.css", "replay.js"):
        assert files.joinpath(name).read_text(encoding="utf-8") in page, name
    html_head = files.joinpath("replay.html").read_text(encoding="utf-8").split("__PAINTPLAN")[0]
    assert page.startswith(html_head)
    root = Path(__file__).resolve().parents[3]
    data = tomllib.loads((root / "pyproject.toml").read_text())
    listed = data["tool"]["setuptools"]["package-data"]["planner.view"]
    assert {f"data/replay.{x}" for x in ("html", "css", "js")} <= set(listed)
