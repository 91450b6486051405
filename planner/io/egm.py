"""EGM (Externally Guided Motion): the messages, the RAPID side, and the joint streamer.

The message classes are built at run time from ``planner/io/data/egm.proto`` (our own file,
written from ABB's published ``EgmRobot``/``EgmSensor`` layout): :func:`file_descriptor`
reads the proto2 subset it uses (messages, enums, scalar/message fields with labels and
defaults) into a ``FileDescriptorProto`` and ``protobuf`` makes the classes, so no
``protoc`` step is needed.

:func:`stream` is the sensor side: it waits for the controller's first ``EgmRobot``
message, then answers every message with the next sample of the trajectory (joint positions
[deg] and speeds [deg/s]). Time follows the controller: a message whose header time stamp
says more than one period has passed since the last one skips the missed samples, so the
arm never lags behind the plan. It stops when the controller falls silent for ``timeout``
(after the last sample: done; before: :class:`StreamError`).

It trusts no datagram: the controller is the first sender of a well-formed ``EgmRobot``
message (and its joint feedback, when sent, must find the arm at the plan's start); anyone
else is ignored and counted; the controller's sequence numbers must advance, and its time
stamps never run backwards or ahead of this PC's clock, else the stream stops with a
:class:`StreamError` (the controller then holds the arm: ``EGM_STOP_HOLD``).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import re
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import PlannerError
from planner.types import Trajectory

__all__ = [
    "EGM_MODULE",
    "StreamError",
    "StreamStopped",
    "StreamAddressError",
    "StreamResult",
    "robot_message",
    "file_descriptor",
    "egm_messages",
    "egm_module_text",
    "write_egm_module",
    "stream",
]

log = logging.getLogger(__name__)

EGM_MODULE = "egm.mod"
_MSGTYPE_CORRECTION = 3


class StreamError(PlannerError):
    """The EGM stream could not run to its end (no controller, lost link, bad message).

    ``sent``: the last sample sent before it stopped (-1: none), set by :func:`stream`.
    """

    sent: int = -1


class StreamStopped(StreamError):
    """The user stopped the stream (Ctrl-C); the message says how far it got."""


class StreamAddressError(StreamError):
    """The address to listen on cannot be used (not this machine's, in use, no permission)."""


# ---------------------------------------------------------------------------------------------
# Messages from the .proto


_SCALARS = {"double": 1, "float": 2, "int64": 3, "uint64": 4, "int32": 5, "bool": 8,
            "string": 9, "uint32": 13}  # fmt: skip
_LABELS = {"optional": 1, "required": 2, "repeated": 3}
_RE_TOKEN = re.compile(r"//[^\n]*|[A-Za-z_][\w.]*|-?\d+|[{}=;\[\]]|\"[^\"]*\"")


def file_descriptor(text: str, name: str = "egm.proto") -> Any:
    """A ``FileDescriptorProto`` of a proto2 file using messages, nested enums and fields
    ``label type name = number [default = X];`` (the subset egm.proto needs)."""
    from google.protobuf import descriptor_pb2

    fd = descriptor_pb2.FileDescriptorProto(name=name, syntax="proto2")
    tokens = [t for t in _RE_TOKEN.findall(text) if not t.startswith("//")]
    i = 0
    stack: list[Any] = []
    enums: dict[str, str] = {}  # enum short name -> full name

    def take(n: int = 1) -> list[str]:
        nonlocal i
        out, i = tokens[i : i + n], i + n
        return out

    while i < len(tokens):
        tok = tokens[i]
        if tok == "syntax":
            take(4)
        elif tok == "package":
            fd.package = take(3)[1]
        elif tok == "message":
            msg = fd.message_type.add(name=take(3)[1])
            stack.append(msg)
        elif tok == "enum":
            ename = take(3)[1]
            en = stack[-1].enum_type.add(name=ename)
            enums[ename] = f".{fd.package}.{stack[-1].name}.{ename}"
            while tokens[i] != "}":
                vname, _, number, _ = take(4)
                en.value.add(name=vname, number=int(number))
            take()
        elif tok == "}":
            stack.pop()
            take()
        elif tok in _LABELS:
            label, ftype, fname, _, number = take(5)
            f = stack[-1].field.add(name=fname, number=int(number), label=_LABELS[label])
            if ftype in _SCALARS:
                f.type = _SCALARS[ftype]
            elif ftype in enums:
                f.type, f.type_name = 14, enums[ftype]
            else:
                f.type, f.type_name = 11, f".{fd.package}.{ftype}"
            if tokens[i] == "[":
                f.default_value = take(5)[3]
            take()  # ;
        else:
            raise ValueError(f"{name}: unexpected {tok!r}")
    return fd


@functools.cache
def egm_messages() -> dict[str, type]:
    """The message classes of ``egm.proto`` by short name (``EgmRobot``, ``EgmSensor``...)."""
    from google.protobuf import descriptor_pool, message_factory

    text = resources.files("planner.io").joinpath("data/egm.proto").read_text(encoding="utf-8")
    pool = descriptor_pool.DescriptorPool()
    fdesc = pool.Add(file_descriptor(text))
    return {
        name: message_factory.GetMessageClass(desc)
        for name, desc in fdesc.message_types_by_name.items()
    }


# ---------------------------------------------------------------------------------------------
# The RAPID side


def egm_module_text(trajectory: Trajectory, *, sample_rate_ms: int = 4) -> str:
    """``egm.mod``: move to the start pose, then follow ``paintplan stream`` with EGM joint
    mode. Needs the EGM option, a UDPUC transmission protocol named ``PaintplanPC`` (the PC's
    address and the port given to ``--egm``) and the ``program.mod`` data (``tBrush``)."""
    q0 = ",".join(f"{math.degrees(x):.4f}" for x in np.asarray(trajectory.q, float)[0])
    cond = float(trajectory.t[-1]) + 5.0
    return "\n".join(
        [
            "MODULE paintplan_egm",
            "  ! paintplan: the timed trajectory from paintplan stream PLAN_DIR --egm HOST:PORT",
            "  ! EGM joint mode; positions from the PC in degrees at the controller period.",
            "  VAR egmident egmId;",
            "  CONST egm_minmax egmConv := [-0.1,0.1];",
            f"  CONST jointtarget egmStart := [[{q0}],[9E9,9E9,9E9,9E9,9E9,9E9]];",
            "",
            "  PROC egm_run()",
            "    MoveAbsJ egmStart\\NoEOffs, v100, fine, tBrush;",
            "    EGMGetId egmId;",
            '    EGMSetupUC ROB_1, egmId, "default", "PaintplanPC" \\Joint \\CommTimeout:=5;',
            "    EGMActJoint egmId \\Tool:=tBrush \\J1:=egmConv \\J2:=egmConv \\J3:=egmConv"
            f" \\J4:=egmConv \\J5:=egmConv \\J6:=egmConv \\SampleRate:={sample_rate_ms}"
            " \\MaxSpeedDeviation:=100;",
            "    EGMRunJoint egmId, EGM_STOP_HOLD \\J1 \\J2 \\J3 \\J4 \\J5 \\J6"
            f" \\CondTime:={cond:.1f} \\RampInTime:=0.05;",
            "    EGMReset egmId;",
            "  ENDPROC",
            "ENDMODULE",
            "",
        ]
    )


def write_egm_module(path: Path, trajectory: Trajectory) -> Path:
    """Write :func:`egm_module_text` to ``path``."""
    path.write_text(egm_module_text(trajectory), encoding="ascii", newline="\n")
    return path


# ---------------------------------------------------------------------------------------------
# The streamer

_MSGTYPE_DATA = 2
_U32 = 1 << 32
#: Joint feedback of the controller's first message this far from the plan's first sample
#: [rad] means the arm is not at the start pose egm.mod moves it to: nothing is streamed.
START_TOLERANCE = math.radians(1.0)
#: How far the controller's clock may run ahead of this PC's since its first message [s]
#: (the first message read late, scheduling jitter) plus a drift of :data:`CLOCK_DRIFT`.
CLOCK_SLACK = 0.2
CLOCK_DRIFT = 1e-3


@dataclass(frozen=True)
class StreamResult:
    """What a stream did: samples sent, samples skipped (the controller's clock ran ahead),
    messages answered, the controller's address, and the datagrams not answered:
    ``ignored`` from other senders or not EGM messages (``stranger``: the first such
    sender), ``stale`` from the controller but older than one already answered."""

    sent: int
    skipped: int
    messages: int
    controller: tuple[str, int]
    ignored: int = 0
    stale: int = 0
    stranger: tuple[str, int] | None = None


def sensor_message(seqno: int, tm_ms: int, t: float, q: np.ndarray, qd: np.ndarray) -> bytes:
    """One ``EgmSensor`` message: header, planned joints [deg] and time, joint speeds [deg/s]."""
    M = egm_messages()
    msg = M["EgmSensor"]()
    msg.header.seqno = seqno
    msg.header.tm = tm_ms
    msg.header.mtype = _MSGTYPE_CORRECTION
    msg.planned.joints.joints.extend(np.degrees(q).tolist())
    sec = int(t)
    msg.planned.time.sec, msg.planned.time.usec = sec, int(round((t - sec) * 1e6))
    msg.speedRef.joints.joints.extend(np.degrees(qd).tolist())
    data: bytes = msg.SerializeToString()
    return data


def robot_message(data: bytes) -> Any:
    """``data`` as an ``EgmRobot`` message with a header carrying ``seqno`` and ``tm`` (and,
    if set, ``mtype`` DATA), else None: an empty datagram parses as an empty message, so
    only the header tells an EGM message from noise."""
    robot = egm_messages()["EgmRobot"]()
    try:
        robot.ParseFromString(data)
    except Exception:  # protobuf's DecodeError and friends
        return None
    h = robot.header
    if not (robot.HasField("header") and h.HasField("seqno") and h.HasField("tm")):
        return None
    if h.HasField("mtype") and h.mtype != _MSGTYPE_DATA:
        return None
    return robot


class _Link:
    """The controller's side as this PC sees it: who it is and what its messages may say.

    Bound to the first sender of a well-formed ``EgmRobot`` message; after that, datagrams of
    anyone else are ignored (counted), and the controller's own must be plausible:
    ``seqno`` one more than the last (mod 2^32: a repeated or older one is stale and dropped,
    a jump of more than ``max_jump`` is an error), ``tm`` [ms] never backwards and never
    ahead of this PC's clock since the first message by more than :data:`CLOCK_SLACK` +
    :data:`CLOCK_DRIFT` of it.
    """

    def __init__(self, max_jump: int, clock: Callable[[], float]) -> None:
        self.max_jump = max_jump
        self.clock = clock
        self.peer: tuple[str, int] | None = None
        self.seq = self.tm = 0
        self.elapsed_ms = 0  # controller time since its first message [ms]
        self.wall0 = 0.0
        self.ignored = self.stale = 0
        self.stranger: tuple[str, int] | None = None
        self.sent = -1  # the last sample sent

    def _ignore(self, peer: tuple[str, int]) -> None:
        if self.stranger is None:
            self.stranger = peer
            log.warning("ignoring datagrams from %s:%d (not the controller)", *peer)
        self.ignored += 1

    def accept(self, data: bytes, peer: tuple[str, int]) -> Any:
        """The ``EgmRobot`` message to answer, or None (ignored or stale).

        Raises:
            StreamError: the controller sent a malformed or implausible message.
        """
        robot = robot_message(data)
        if self.peer is None:
            if robot is None:
                self._ignore(peer)
                return None
            self.peer, self.wall0 = peer, self.clock()
            self.seq, self.tm = robot.header.seqno, robot.header.tm
            return robot
        if peer != self.peer:
            self._ignore(peer)
            return None
        who = f"the controller {peer[0]}:{peer[1]}"
        if robot is None:
            what = "an empty datagram" if not data else f"a malformed message ({len(data)} bytes)"
            raise StreamError(f"{who} sent {what}, not an EGM robot message")
        seq, tm = robot.header.seqno, robot.header.tm
        jump = (seq - self.seq) % _U32
        if jump == 0 or jump >= _U32 // 2:
            self.stale += 1
            return None
        if jump > self.max_jump:
            raise StreamError(
                f"{who} sent sequence number {seq} after {self.seq}: {jump} messages lost "
                f"without a pause is not plausible (at most {self.max_jump})"
            )
        step = (tm - self.tm) % _U32
        if step >= _U32 // 2:
            raise StreamError(f"{who}'s time stamp went backwards: {tm} ms after {self.tm} ms")
        wall = self.clock() - self.wall0
        ahead = (self.elapsed_ms + step) * 1e-3 - wall
        if ahead > CLOCK_SLACK + CLOCK_DRIFT * wall:
            raise StreamError(
                f"{who}'s time stamp {tm} ms runs {ahead:.3f} s ahead of this PC's clock "
                f"({wall:.3f} s since its first message): not plausible, stopped"
            )
        self.seq, self.tm = seq, tm
        self.elapsed_ms += step
        return robot


def _check_start(robot: Any, q0: np.ndarray) -> None:
    """The controller's joint feedback (when it sends one) at the plan's first sample."""
    fb = list(robot.feedBack.joints.joints) if robot.HasField("feedBack") else []
    if len(fb) < 6:
        return
    off = np.abs(np.radians(np.asarray(fb[:6], float)) - q0)
    j = int(np.argmax(off))
    if not np.all(np.isfinite(off)) or off[j] > START_TOLERANCE:
        raise StreamError(
            f"the arm is not at the plan's start pose: axis {j + 1} at {fb[j]:.3f} deg, the "
            f"plan starts at {math.degrees(q0[j]):.3f} deg (run egm_run of this plan's egm.mod)"
        )


@contextlib.contextmanager
def _listen(address: tuple[str, int]) -> Iterator[socket.socket]:
    """A UDP socket bound to ``address``; :class:`StreamAddressError` when it cannot be."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(address)
        except (OSError, OverflowError) as exc:
            reason = getattr(exc, "strerror", None) or str(exc)
            raise StreamAddressError(
                f"cannot listen on {address[0]}:{address[1]} ({reason})"
            ) from None
        yield sock


def _silence(
    link: _Link, bound: tuple[str, int], wait: float, timeout: float, k: int, t: np.ndarray
) -> StreamError:
    """The error of a silence: no controller within ``wait``, or the link lost."""
    if link.peer is None:
        heard = f" ({link.ignored} other datagrams ignored)" if link.ignored else ""
        return StreamError(
            f"no EGM message from a controller on {bound[0]}:{bound[1]} within {wait:g} s{heard}"
        )
    return StreamError(
        f"lost the link to the controller: no message for {timeout:g} s after "
        f"sample {k + 1} of {len(t)} (t = {t[k]:.3f} s)"
    )


def stream(
    trajectory: Trajectory,
    address: tuple[str, int],
    *,
    timeout: float = 0.5,
    wait: float = 60.0,
    hold: float = 2.0,
    on_bound: Callable[[tuple[str, int]], None] | None = None,
) -> StreamResult:
    """Serve ``trajectory`` to an EGM controller over UDP on ``address`` (bind address).

    The first sender of a well-formed ``EgmRobot`` message is the controller; every other
    datagram is ignored and counted, and the controller's own messages must be plausible
    (:class:`_Link`). The controller's first message, when it carries joint feedback, must
    find the arm at the first sample (:data:`START_TOLERANCE`).

    Args:
        timeout: silence [s] that ends the stream (an error before the last sample).
        wait: how long to wait for the controller's first message [s].
        hold: after the last sample, how long [s] to keep answering with the final pose
            (the controller's EGMRunJoint settles on it), unless it falls silent first.
        on_bound: called with the bound address once listening (tests use port 0).

    Raises:
        StreamAddressError: ``address`` cannot be listened on.
        StreamError: no controller within ``wait``, a lost link, or a malformed or
            implausible message from the controller.
    """
    for name, value in (("timeout", timeout), ("wait", wait), ("hold", hold)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite time >= 0 [s], got {value!r}")
    t = np.asarray(trajectory.t, float)
    period = float(t[1] - t[0]) if len(t) > 1 else 0.004
    link = _Link(max_jump=int(2 * timeout / period) + 10, clock=time.monotonic)
    with _listen(address) as sock:
        bound = sock.getsockname()
        if on_bound is not None:
            on_bound(bound)
        started = time.monotonic()
        deadline = started + wait  # for the controller's first message
        try:
            return _serve(sock, bound, link, trajectory, timeout, wait, hold, (started, deadline))
        except StreamError as exc:
            exc.sent = link.sent
            raise


def _serve(
    sock: socket.socket,
    bound: tuple[str, int],
    link: _Link,
    trajectory: Trajectory,
    timeout: float,
    wait: float,
    hold: float,
    clock: tuple[float, float],
) -> StreamResult:
    """:func:`stream`'s loop on the bound ``sock`` (``link.sent``: the last sample sent);
    ``clock``: when it started listening and the deadline of the first message."""
    started, deadline = clock
    t = np.asarray(trajectory.t, float)
    q, qd = np.asarray(trajectory.q, float), np.asarray(trajectory.qd, float)
    n = len(t)
    period = float(t[1] - t[0]) if n > 1 else 0.004
    k, skipped, messages = -1, 0, 0
    done_at: float | None = None

    def result() -> StreamResult:
        assert link.peer is not None
        return StreamResult(
            n, skipped, messages, link.peer, link.ignored, link.stale, link.stranger
        )

    while True:
        # Until the controller speaks, strangers' datagrams do not extend the wait.
        left = timeout if link.peer is not None else deadline - time.monotonic()
        sock.settimeout(max(left, 1e-3))
        try:
            data, peer = sock.recvfrom(65536)
        except KeyboardInterrupt:
            at = f"after sample {k + 1} of {n} (t = {t[max(k, 0)]:.3f} s)"
            raise StreamStopped(f"stream stopped by the user (Ctrl-C) {at}") from None
        except TimeoutError:
            if link.peer is None and time.monotonic() < deadline:
                continue
            if link.peer is not None and k >= n - 1:
                return result()
            raise _silence(link, bound, wait, timeout, k, t) from None
        first = link.peer is None
        robot = link.accept(data, peer)
        if robot is None:
            continue
        if first:
            _check_start(robot, q[0])
            log.info("controller %s:%d connected", *peer)
        # The controller's clock: samples due since its first message.
        due = int(round(link.elapsed_ms * 1e-3 / period))
        step = max(k + 1, min(due, n - 1)) if k < n - 1 else n - 1
        skipped += max(step - k - 1, 0)
        k = step
        tm = int((time.monotonic() - started) * 1e3) & 0xFFFFFFFF
        sock.sendto(sensor_message(messages + 1, tm, float(t[k]), q[k], qd[k]), peer)
        link.sent = k
        messages += 1
        if k == n - 1:
            done_at = time.monotonic() if done_at is None else done_at
            if time.monotonic() - done_at >= hold:
                return result()
