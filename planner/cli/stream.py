"""``paintplan stream PLAN_DIR --egm HOST:PORT``: run a plan on a controller through EGM.

The folder is checked first (:func:`planner.check.check_folder`, what ``paintplan check``
runs) and the arrays of ``trajectory.npz`` that were checked are what is streamed; a folder
that does not validate streams nothing.

``--from-stroke N`` resumes after a stop: the folder is checked, then its strokes from ``N``
on (plan.json's ``index``) are planned again as a plan of their own from the rest pose
with a dip first (:func:`planner.resume.resume`, what ``paintplan resume`` writes), that
plan is checked the same way and streamed. Not a slice of the trajectory: a slice starts
wherever the stop left the plan, in the air at speed or on the paper, with a dry brush;
the resumed plan starts at rest at the pose ``egm.mod``'s ``egm_run`` moves the arm to (the
rest pose both plans start from, checked equal), and every sample of it is validated.

When a stream stops early the message names the stroke to resume from, in the folder's
numbering.

Exit codes: 0 every sample streamed; 1 the folder (or the resumed plan) failed validation
(nothing sent); 2 bad input (options, an unreadable folder, an address this PC cannot listen
on); 5 the stream failed (no controller within ``--wait``, the link lost, a malformed or
implausible message from the controller: the controller holds the arm); 130 stopped with
Ctrl-C.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from planner.cli import bounds as B
from planner.cli.common import EXIT_INVALID, EXIT_OK, EXIT_STREAM, error, warn
from planner.errors import SettingsError

#: Bounds of --wait and --timeout [s]: the controller's first message may take a day; a
#: silence shorter than 10 ms is a few controller periods, longer than 10 s no longer a link.
WAIT_RANGE = (0.001, 86_400.0)
TIMEOUT_RANGE = (0.01, 10.0)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "stream",
        help="stream a plan's timed joints to an IRC5 with Externally Guided Motion (UDP)",
        description="Check the plan folder, then serve its joint positions and speeds, one "
        "sample per EGM message of the controller (run egm.mod's egm_run on the controller). "
        "Exit codes: 0 streamed, 1 the folder failed validation, 2 bad input, 5 the stream "
        "failed, 130 Ctrl-C.",
    )
    p.add_argument("plan_dir", metavar="PLAN_DIR", help="folder written by `paintplan plan`")
    p.add_argument(
        "--egm", required=True, metavar="HOST:PORT", help="address to listen on (this PC's)"
    )
    p.add_argument(
        "--wait",
        default="60",
        metavar="S",
        help=f"seconds to wait for the controller ({WAIT_RANGE[0]:g} to {WAIT_RANGE[1]:g}, "
        "default 60)",
    )
    p.add_argument(
        "--timeout",
        default="0.5",
        metavar="S",
        help=f"silence [s] that ends the link ({TIMEOUT_RANGE[0]:g} to {TIMEOUT_RANGE[1]:g}, "
        "default 0.5)",
    )
    p.add_argument(
        "--from-stroke",
        metavar="N",
        help="after a stop: stream the plan of strokes N (plan.json's index) to the end, "
        f"planned again from the rest pose with a dip first ({B.FROM_STROKE})",
    )
    p.set_defaults(func=run)


def parse_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise SettingsError(f"--egm: expected HOST:PORT (port 0 to 65535), got {text!r}")
    return host, int(port)


def seconds(option: str, text: str, bounds: tuple[float, float]) -> float:
    """``text`` as a time [s] within ``bounds``; raises SettingsError naming ``option``."""
    lo, hi = bounds
    try:
        value = float(text)
    except ValueError:
        raise SettingsError(f"{option}: expected seconds, got {text!r}") from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise SettingsError(f"{option}: must be {lo:g} to {hi:g} s, got {text}")
    return value


def _checked(folder: Path, quiet: bool, what: str = "the plan folder") -> Any:
    """``check_folder(folder)`` when it validates, else None (the report printed, the
    error said)."""
    from planner.check import check_folder
    from planner.cli.check import format_report

    checked = check_folder(folder)
    if not checked.report.ok or checked.npz is None:
        if not quiet:
            sys.stdout.write(format_report(checked.report, 5) + "\n")
        first = "; ".join(str(v) for v in checked.report.violations[:2])
        error(f"{folder}: {what} does not validate, nothing streamed: {first}")
        return None
    return checked


def _resumed(args: argparse.Namespace, original: Any, start: int, tmp: Path) -> Any:
    """The checked folder of ``args.plan_dir``'s strokes from ``start`` on, planned into
    ``tmp`` (None when it does not validate: said)."""
    from planner.check.shipped import JOINT_TOLERANCE
    from planner.job import Status
    from planner.resume import resume

    if not args.quiet:
        print(f"planning strokes {start} to the end of {args.plan_dir} again ...", file=sys.stderr)
    result = resume(Path(args.plan_dir), start, tmp / "resumed")
    if result.status is Status.INVALID or result.out is None:
        first = "; ".join(str(v) for v in result.report.violations[:2])
        error(f"the plan resumed at stroke {start} failed validation, nothing streamed: {first}")
        return None
    checked = _checked(result.out, args.quiet, f"the plan resumed at stroke {start}")
    if checked is not None:
        off = float(abs(checked.npz.q[0] - original.npz.q[0]).max())
        if not off <= JOINT_TOLERANCE:  # egm.mod's start pose is written to 1e-4 deg
            error(
                f"the resumed plan starts {off:.3g} rad from {args.plan_dir}'s start pose, "
                "where its egm.mod moves the arm: nothing streamed"
            )
            return None
    return checked


def run(args: argparse.Namespace) -> int:
    from planner.cli.resume import stroke_number
    from planner.io.egm import StreamAddressError, StreamError, StreamStopped, stream
    from planner.io.plan import segments_from_plan
    from planner.resume import next_stroke

    address = parse_address(args.egm)
    wait = seconds("--wait", args.wait, WAIT_RANGE)
    timeout = seconds("--timeout", args.timeout, TIMEOUT_RANGE)
    start = None if args.from_stroke is None else stroke_number(args.from_stroke)
    checked = _checked(Path(args.plan_dir), args.quiet)
    if checked is None:
        return EXIT_INVALID
    with tempfile.TemporaryDirectory(prefix="paintplan-resume-") as tmp:
        if start is not None:
            checked = _resumed(args, checked, start, Path(tmp))
            if checked is None:
                return EXIT_INVALID
        trajectory = replace(checked.npz, segments=segments_from_plan(checked.plan))
        offset = start or 0  # the streamed plan's stroke k is the folder's offset + k

        def listening(bound: tuple[str, int]) -> None:
            if not args.quiet:
                print(
                    f"{args.plan_dir} validates; waiting for the controller on "
                    f"{bound[0]}:{bound[1]} (up to {wait:g} s) ...",
                    file=sys.stderr,
                )

        try:
            result = stream(trajectory, address, timeout=timeout, wait=wait, on_bound=listening)
        except StreamAddressError as exc:
            raise SettingsError(f"--egm: {exc}") from None
        except StreamError as exc:
            again = ""
            if exc.sent >= 0:
                k = offset + next_stroke(trajectory.stroke, exc.sent)
                again = f"; to resume: paintplan stream {args.plan_dir} --from-stroke {k}"
            if isinstance(exc, StreamStopped):
                print(f"paintplan: {exc}{again}", file=sys.stderr)
                return 130
            error(f"stream failed: {exc}{again}")
            return EXIT_STREAM
    if result.ignored or result.stale:
        who = f" (first from {result.stranger[0]}:{result.stranger[1]})" if result.stranger else ""
        warn(
            f"{result.ignored} datagrams from other senders ignored{who}, "
            f"{result.stale} repeated or late controller messages dropped"
        )
    if not args.quiet:
        print(
            f"streamed {result.sent} samples ({trajectory.t[-1]:.2f} s) to "
            f"{result.controller[0]}:{result.controller[1]}, {result.skipped} skipped"
        )
    return EXIT_OK
