"""EGM streaming against a fake controller on the loopback: order, period, values, lost link.

The fake controller plays the IRC5's side: it sends ``EgmRobot`` messages every 4 ms (its
header time stamp advancing 4 ms each) and records the ``EgmSensor`` replies. Asserted: every
sample arrives once and in order with the trajectory's exact joint values [deg] and speeds
[deg/s], the stream's own clock (planned.time) advances by the period (within 1 us), the
final pose is held, a silent controller ends the stream with a clear error. The wall-clock
spacing of the replies is measured and printed (tolerance: the controller's period +- 2 ms
on an idle machine) but not asserted: the project keeps timed asserts out of its tests.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from typing import Any

import numpy as np
import pytest

from planner.cli.main import main
from planner.io.egm import StreamError, egm_messages, egm_module_text, stream
from planner.types import Trajectory

PERIOD = 0.004


def _trajectory(n: int = 120) -> Trajectory:
    t = np.arange(n) * PERIOD
    w = np.arange(1, 7)[None, :]
    q = 0.3 * np.sin(t[:, None] * w)
    qd = 0.3 * w * np.cos(t[:, None] * w)
    z = np.zeros_like(q)
    return Trajectory(t, q, qd, z, z, -np.ones(n, dtype=int), ())


def _controller(
    port: int, messages: int, replies: list[tuple[float, Any]], period: float = PERIOD
) -> None:
    """Send ``messages`` EgmRobot messages to ``port`` at ``period``, record the replies."""
    M = egm_messages()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(1.0)
        start = time.perf_counter()
        for i in range(messages):
            robot = M["EgmRobot"]()
            robot.header.seqno, robot.header.tm, robot.header.mtype = i, 1000 + 4 * i, 2
            robot.feedBack.joints.joints.extend([0.0] * 6)
            sock.sendto(robot.SerializeToString(), ("127.0.0.1", port))
            data = sock.recv(65536)
            msg = M["EgmSensor"]()
            msg.ParseFromString(data)
            replies.append((time.perf_counter(), msg))
            time.sleep(max(start + (i + 1) * period - time.perf_counter(), 0.0))


def _serve(trajectory: Trajectory, **kw: Any) -> tuple[threading.Thread, dict[str, Any]]:
    """Run :func:`stream` in a thread on a free loopback port; returns the thread and a dict
    that receives ``port`` and ``result`` or ``error``."""
    box: dict[str, Any] = {}
    bound = threading.Event()

    def on_bound(addr: tuple[str, int]) -> None:
        box["port"] = addr[1]
        bound.set()

    def run() -> None:
        try:
            box["result"] = stream(trajectory, ("127.0.0.1", 0), on_bound=on_bound, **kw)
        except StreamError as exc:
            box["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    assert bound.wait(5.0)
    return th, box


def test_every_sample_in_order_at_the_period() -> None:
    tr = _trajectory()
    n = len(tr.t)
    th, box = _serve(tr, timeout=0.3, wait=5.0, hold=10.0)  # ends when the controller stops
    replies: list[tuple[float, Any]] = []
    _controller(box["port"], n + 3, replies)
    th.join(10.0)
    assert not th.is_alive() and "error" not in box, box
    assert box["result"].sent == n and box["result"].skipped == 0
    msgs = [m for _, m in replies]
    assert [m.header.seqno for m in msgs] == list(range(1, n + 4))  # +1 per message, in order
    assert all(m.header.mtype == 3 for m in msgs)  # MSGTYPE_CORRECTION
    got = np.array([list(m.planned.joints.joints) for m in msgs])
    want = np.degrees(tr.q)
    np.testing.assert_array_equal(got[:n], want)  # doubles on the wire: exact
    np.testing.assert_array_equal(got[n:], np.repeat(want[-1:], len(got) - n, axis=0))  # held
    speeds = np.array([list(m.speedRef.joints.joints) for m in msgs[:n]])
    np.testing.assert_array_equal(speeds, np.degrees(tr.qd))
    stamp = np.array([m.planned.time.sec + 1e-6 * m.planned.time.usec for m in msgs[:n]])
    np.testing.assert_allclose(np.diff(stamp), PERIOD, atol=1e-6)
    wall = np.diff([tm for tm, _ in replies]) * 1e3
    print(f"reply spacing: median {np.median(wall):.2f} ms, p95 {np.percentile(wall, 95):.2f} ms")


def test_a_controller_clock_ahead_skips_the_missed_samples() -> None:
    tr = _trajectory(40)
    th, box = _serve(tr, timeout=0.3, wait=5.0, hold=0.0)
    M = egm_messages()
    seen = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(1.0)
        for i, tm in enumerate([0, 4, 8, 20, 24]):  # a 12 ms gap: two messages lost
            robot = M["EgmRobot"]()
            robot.header.seqno, robot.header.tm = i, tm
            sock.sendto(robot.SerializeToString(), ("127.0.0.1", box["port"]))
            msg = M["EgmSensor"]()
            msg.ParseFromString(sock.recv(65536))
            seen.append(msg.planned.joints.joints[0])
    th.join(5.0)
    np.testing.assert_array_equal(seen, np.degrees(tr.q[[0, 1, 2, 5, 6], 0]))
    assert "lost the link" in str(box["error"])  # stopped at sample 7 of 40


def test_lost_link_stops_with_a_clear_message() -> None:
    tr = _trajectory(200)
    th, box = _serve(tr, timeout=0.2, wait=5.0)
    _controller(box["port"], 20, [])
    th.join(5.0)
    assert not th.is_alive()
    msg = str(box["error"])
    assert "lost the link to the controller" in msg and "sample 20 of 200" in msg


def test_no_controller_is_an_error() -> None:
    th, box = _serve(_trajectory(10), wait=0.2)
    th.join(5.0)
    assert "no EGM message from a controller" in str(box["error"])


def test_messages_follow_the_published_field_numbers() -> None:
    M = egm_messages()
    sensor = M["EgmSensor"].DESCRIPTOR
    assert {f.name: f.number for f in sensor.fields} == {"header": 1, "planned": 2, "speedRef": 3}
    robot = M["EgmRobot"].DESCRIPTOR
    assert robot.fields_by_name["feedBack"].number == 2
    assert robot.fields_by_name["planned"].number == 3
    h = M["EgmHeader"](seqno=1, tm=2, mtype=3)
    assert h.SerializeToString() == bytes([0x08, 1, 0x10, 2, 0x18, 3])  # varints, fields 1..3
    j = M["EgmJoints"](joints=[1.0])
    # proto2 repeated double: unpacked, tag (1 << 3 | 1), then the IEEE double little-endian.
    assert j.SerializeToString() == bytes([0x09]) + np.float64(1.0).tobytes()


def test_egm_module_declares_the_rapid_side() -> None:
    text = egm_module_text(_trajectory(10))
    for word in ("EGMGetId", "EGMSetupUC", "EGMActJoint", "EGMRunJoint", "EGMReset"):
        assert word in text
    assert text.startswith("MODULE paintplan_egm") and text.rstrip().endswith("ENDMODULE")
    q0 = [float(v) for v in text.split("egmStart := [[")[1].split("]")[0].split(",")]
    np.testing.assert_allclose(q0, np.degrees(_trajectory(10).q[0]), atol=1e-4)


def test_cli_reports_a_bad_address(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stream", "nowhere", "--egm", "localhost"]) == 2
    assert "HOST:PORT" in capsys.readouterr().err
    assert math.isfinite(PERIOD)


# ---------------------------------------------------------------------------------------------
# The streamer trusts no datagram (issue 23, section 4): each test failed before the fix.


def _robot_bytes(seqno: int, tm: int, joints: list[float] | None = None) -> bytes:
    robot = egm_messages()["EgmRobot"]()
    robot.header.seqno, robot.header.tm, robot.header.mtype = seqno, tm, 2
    if joints is not None:
        robot.feedBack.joints.joints.extend(joints)
    data: bytes = robot.SerializeToString()
    return data


class _Peer:
    """A UDP socket on the loopback that sends datagrams to the streamer and reads replies."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.3)

    def send(self, data: bytes) -> Any:
        """Send ``data``; the EgmSensor reply, or None when none comes within 0.3 s."""
        self.sock.sendto(data, ("127.0.0.1", self.port))
        try:
            reply = self.sock.recv(65536)
        except TimeoutError:
            return None
        msg = egm_messages()["EgmSensor"]()
        msg.ParseFromString(reply)
        return msg

    def close(self) -> None:
        self.sock.close()


@pytest.mark.parametrize(
    ("tm", "says"),
    [(0xFFFFFFF0, "time stamp"), (60_000, "ahead of this PC"), (0xFFFFFFF0 // 2, "time stamp")],
    ids=["0xFFFFFFF0 (8 ms back, mod 2^32)", "a minute ahead", "24 days ahead"],
)
def test_an_implausible_time_stamp_stops_the_stream_instead_of_jumping_ahead(
    tm: int, says: str
) -> None:
    tr = _trajectory(200)
    th, box = _serve(tr, timeout=0.5, wait=5.0, hold=0.0)
    ctl = _Peer(box["port"])
    first = [ctl.send(_robot_bytes(i, 4 * i)) for i in range(3)]
    late = ctl.send(_robot_bytes(3, tm))  # one message after the last
    ctl.close()
    th.join(5.0)
    assert [m.planned.joints.joints[0] for m in first] == list(np.degrees(tr.q[:3, 0]))
    assert late is None  # never answered (with the last sample, as before)
    assert says in str(box["error"]), box


def test_a_time_stamp_going_backwards_stops_the_stream() -> None:
    th, box = _serve(_trajectory(100), timeout=0.5, wait=5.0)
    ctl = _Peer(box["port"])
    ctl.send(_robot_bytes(0, 1000))
    ctl.send(_robot_bytes(1, 1004))
    assert ctl.send(_robot_bytes(2, 500)) is None
    ctl.close()
    th.join(5.0)
    assert "backwards" in str(box["error"])


def test_other_senders_and_empty_datagrams_are_ignored() -> None:
    tr = _trajectory(30)
    th, box = _serve(tr, timeout=1.0, wait=5.0, hold=0.0)
    stranger = _Peer(box["port"])
    stranger.sock.settimeout(0.1)
    assert stranger.send(b"") is None  # before the controller: not taken for it
    ctl = _Peer(box["port"])
    replies = [ctl.send(_robot_bytes(0, 0))]
    assert stranger.send(b"") is None
    assert stranger.send(_robot_bytes(50, 4)) is None  # a well-formed one: still not served
    replies += [ctl.send(_robot_bytes(i, 4 * i)) for i in range(1, 30)]
    ctl.close()
    stranger.close()
    th.join(5.0)
    assert "error" not in box, box
    got = [m.planned.joints.joints[0] for m in replies]
    np.testing.assert_array_equal(got, np.degrees(tr.q[:, 0]))  # every sample, in order
    res = box["result"]
    assert (res.ignored, res.stale) == (3, 0) and res.stranger is not None
    assert res.controller[1] != res.stranger[1]


def test_repeated_sequence_numbers_are_dropped_and_a_wild_jump_stops() -> None:
    tr = _trajectory(100)
    th, box = _serve(tr, timeout=0.5, wait=5.0)
    ctl = _Peer(box["port"])
    ctl.send(_robot_bytes(10, 0))
    ctl.send(_robot_bytes(11, 4))
    assert ctl.send(_robot_bytes(11, 4)) is None  # a duplicate: no second answer
    assert ctl.send(_robot_bytes(5, 8)) is None  # an old one
    assert ctl.send(_robot_bytes(11 + 100_000, 8)) is None  # 100,000 lost in 4 ms
    ctl.close()
    th.join(5.0)
    assert "sequence number" in str(box["error"])


def test_an_empty_datagram_from_the_controller_stops_the_stream() -> None:
    th, box = _serve(_trajectory(100), timeout=0.5, wait=5.0)
    ctl = _Peer(box["port"])
    ctl.send(_robot_bytes(0, 0))
    assert ctl.send(b"") is None
    ctl.close()
    th.join(5.0)
    assert "empty datagram" in str(box["error"])


def test_a_controller_away_from_the_start_pose_gets_nothing() -> None:
    tr = _trajectory(50)
    th, box = _serve(tr, timeout=0.5, wait=5.0)
    ctl = _Peer(box["port"])
    off = np.degrees(tr.q[0]).tolist()
    off[2] += 20.0
    assert ctl.send(_robot_bytes(0, 0, off)) is None
    ctl.close()
    th.join(5.0)
    assert "not at the plan's start pose: axis 3" in str(box["error"])


def test_strangers_do_not_extend_the_wait_for_the_controller() -> None:
    th, box = _serve(_trajectory(10), wait=0.4)
    stranger = _Peer(box["port"])
    stranger.sock.settimeout(0.05)
    started = time.monotonic()
    while th.is_alive() and time.monotonic() - started < 3.0:
        stranger.send(b"x")
    stranger.close()
    th.join(5.0)
    assert not th.is_alive()
    message = str(box["error"])
    assert "no EGM message from a controller" in message and "ignored" in message
