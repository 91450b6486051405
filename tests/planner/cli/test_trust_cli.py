"""The commands that read a plan folder trust nothing (issue 23, sections 2, 4 and 6):
``stream`` refuses a folder that does not validate and sends what was checked, its options
and ``view --port``, ``simulate --mass-error`` and ``robot fk`` are bounded, ``render``
refuses a malformed plan.json, ``view --serve`` serves only the folder's own files, and
``simulate`` gives a verdict. Each test failed on the code before its fix."""

from __future__ import annotations

import http.client
import json
import math
import os
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.check import ValidationScene, validate
from planner.cli.main import main
from planner.cli.view import make_server
from planner.io.egm import egm_messages
from planner.io.export import write_plan_folder
from tests.planner.check.test_validate import Case, make_case


@pytest.fixture(scope="module")
def case() -> Case:
    return make_case()


@pytest.fixture
def folder(case: Case, tmp_path: Path) -> Path:
    report = validate(case.trajectory, case.drawing, ValidationScene.from_cell(case.cell))
    return write_plan_folder(
        tmp_path / "plan", case.trajectory, case.drawing, case.cell, report=report
    )


def one_line_error(err: str) -> bool:
    return err.startswith("paintplan: error:") and err.count("\n") == 1 and "Traceback" not in err


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------------------------------------
# Bounds (section 2)


@pytest.mark.parametrize(
    "option", ["--wait=inf", "--wait=-1", "--wait=nan", "--timeout=-1", "--timeout=nan"]
)
def test_stream_times_are_bounded(
    folder: Path, capsys: pytest.CaptureFixture[str], option: str
) -> None:
    code, _, err = run(capsys, "stream", str(folder), "--egm", "127.0.0.1:0", option)
    assert code == 2 and one_line_error(err), err
    assert option.split("=")[0] in err


def test_view_port_is_bounded(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "view", str(folder), "--serve", "--port", "70000", "--no-open")
    assert code == 2 and one_line_error(err) and "--port" in err, err


@pytest.mark.parametrize("value", ["inf%", "nan", "-60%", "1e9%"])
def test_simulate_mass_error_is_bounded(
    folder: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    code, _, err = run(capsys, "simulate", str(folder), f"--mass-error={value}")
    assert code == 2 and one_line_error(err) and "--mass-error" in err, err


@pytest.mark.parametrize(
    ("q", "says"),
    [
        (["nan", "0", "0", "0", "0", "0"], "axis 1: not a finite angle"),
        (["0", "inf", "0", "0", "0", "0"], "axis 2: not a finite angle"),
        (["0", "130", "0", "0", "0", "0", "--deg"], "axis 2 at 130 deg is outside its range"),
        (["0", "0", "0", "0", "0", "7.5"], "axis 6 at 7.5 rad is outside its range"),
    ],
)
def test_robot_fk_refuses_nonfinite_and_out_of_range_joints(
    capsys: pytest.CaptureFixture[str], q: list[str], says: str
) -> None:
    code, out, err = run(capsys, "robot", "fk", *q)
    assert code == 2 and one_line_error(err) and says in err, err
    assert "nan" not in out


def _edit_plan(folder: Path, edit: Any) -> None:
    path = folder / "plan.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda d: d["settings"].setdefault("plan", {}).update(brush={"foo": 1}), "brush.foo"),
        (lambda d: d["settings"].setdefault("plan", {}).update(brush={"slope": -1}), "slope"),
        (lambda d: d["canvas"].update(width=1e6, height=1e6), "canvas"),
        (lambda d: d["canvas"].update(width=float("nan")), "canvas"),
        (lambda d: d["cell"]["canvas"].update(origin=[float("inf"), 0, 0]), "cell"),
    ],
    ids=["brush key", "brush slope", "canvas 1e6 m", "canvas nan", "origin inf"],
)
def test_render_refuses_a_malformed_plan_json(
    folder: Path, capsys: pytest.CaptureFixture[str], edit: Any, says: str
) -> None:
    _edit_plan(folder, edit)
    before = sorted(p.name for p in folder.iterdir())
    code, _, err = run(capsys, "render", str(folder))
    assert code == 2 and one_line_error(err) and says in err, err
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing written


# ---------------------------------------------------------------------------------------------
# stream checks the folder first (section 4)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stream_cli(folder: Path, *extra: str) -> tuple[threading.Thread, dict[str, Any], int]:
    port = _free_port()
    box: dict[str, Any] = {}

    def go() -> None:
        box["code"] = main(["-q", "stream", str(folder), "--egm", f"127.0.0.1:{port}", *extra])

    th = threading.Thread(target=go, daemon=True)
    th.start()
    return th, box, port


def _control(port: int, q0: np.ndarray, messages: int, wait: float = 10.0) -> list[Any]:
    """A controller at the start pose: ``messages`` EgmRobot messages 4 ms apart (the first
    resent until the stream answers, within ``wait``); the EgmSensor replies."""
    M = egm_messages()
    replies: list[Any] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.2)
        deadline = time.monotonic() + wait
        i = 0
        while i < messages and time.monotonic() < deadline:
            robot = M["EgmRobot"]()
            robot.header.seqno, robot.header.tm, robot.header.mtype = i + 1, 4 * i, 2
            robot.feedBack.joints.joints.extend(np.degrees(q0).tolist())
            sock.sendto(robot.SerializeToString(), ("127.0.0.1", port))
            try:
                data = sock.recv(65536)
            except TimeoutError:
                if replies:
                    break
                continue  # the stream is still checking the folder
            msg = M["EgmSensor"]()
            msg.ParseFromString(data)
            replies.append(msg)
            i += 1
            time.sleep(0.004)
    return replies


def test_stream_refuses_a_tampered_npz_and_sends_nothing(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = folder / "trajectory.npz"
    z = dict(np.load(path))
    q0 = z["q"][0].copy()
    z["q"][:, 1] += 1.5
    np.savez(path, **z)
    th, box, port = _stream_cli(folder, "--wait", "3")
    replies = _control(port, q0 + [0, 1.5, 0, 0, 0, 0], 5, wait=3.0)
    th.join(15.0)
    assert not th.is_alive()
    err = capsys.readouterr().err
    assert box["code"] == 1 and one_line_error(err) and "does not validate" in err, err
    assert replies == []


def test_stream_sends_the_checked_npz(folder: Path, case: Case) -> None:
    """A guard: the checked folder still streams, sample by sample exactly (as before);
    the controller stops after 150 messages, which is a lost link (exit 5)."""
    th, box, port = _stream_cli(folder, "--timeout", "0.2")
    replies = _control(port, case.trajectory.q[0], 150)
    th.join(15.0)
    assert box.get("code") == 5 and len(replies) == 150, box
    got = np.radians([list(m.planned.joints.joints) for m in replies])
    with np.load(folder / "trajectory.npz") as z:
        np.testing.assert_allclose(got, z["q"][:150], rtol=0, atol=1e-12)


def test_stream_failures_exit_5(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "-q", "stream", str(folder), "--egm", "127.0.0.1:0", "--wait", "0.2")
    assert code == 5 and one_line_error(err) and "no EGM message" in err, err


# ---------------------------------------------------------------------------------------------
# view --serve serves the folder's own files only (section 4)


@pytest.fixture(scope="module")
def served(case: Case, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, int]]:
    report = validate(case.trajectory, case.drawing, ValidationScene.from_cell(case.cell))
    folder = write_plan_folder(tmp_path_factory.mktemp("served") / "plan", case.trajectory,
                               case.drawing, case.cell, report=report)  # fmt: skip
    (folder / "sub").mkdir()
    (folder / "sub" / "inner.txt").write_text("inner")
    os.symlink("/etc", folder / "etc")
    os.symlink(folder / "plan.json", folder / "link.json")
    os.mkfifo(folder / "fifo")
    server = make_server(folder, 0)
    th = threading.Thread(target=server.serve_forever, daemon=True)
    th.start()
    try:
        yield folder, int(server.server_address[1])
    finally:
        server.shutdown()
        server.server_close()


def _get(port: int, path: str) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("GET", path)  # sent as given: no client-side normalisation
    resp = conn.getresponse()
    body = resp.read()
    conn.close()
    return resp.status, body


@pytest.mark.parametrize(
    "path", ["/etc/passwd", "/etc/", "/sub/", "/sub/inner.txt", "/link.json", "/fifo"]
)
def test_view_serves_no_listing_no_link_no_way_out(served: tuple[Path, int], path: str) -> None:
    _, port = served
    status, body = _get(port, path)
    assert status == 404, (path, body[:200])
    assert b"root:" not in body


@pytest.mark.parametrize(
    "path", ["/../plan/plan.json", "/%2e%2e/plan/plan.json", "/..%2fplan%2fplan.json", "/x.txt"]
)
def test_view_still_refuses_traversal(served: tuple[Path, int], path: str) -> None:
    """A guard for the rewritten handler (the library's one refused these already)."""
    assert _get(served[1], path)[0] == 404


def test_view_serves_the_folders_own_files(served: tuple[Path, int]) -> None:
    folder, port = served
    status, body = _get(port, "/plan.json")
    assert status == 200 and body == (folder / "plan.json").read_bytes()
    assert _get(port, "/")[0] == 302


# ---------------------------------------------------------------------------------------------
# simulate gives a verdict (section 6)


def test_simulate_says_whether_it_holds_the_tolerance(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "simulate", str(folder), "--json")
    good = json.loads(out)
    assert code == 0 and good["holds_tolerance"] is True
    assert good["stroke_error_max_m"] <= good["tracking_tolerance_m"] == 1e-4
    code, out, _ = run(capsys, "simulate", str(folder), "--mass-error", "30%")
    assert code == 1 and "does NOT hold the 0.1 mm tracking tolerance" in out, out
    assert math.isfinite(good["tcp_error_max_m"])
