"""The ``paintplan`` command: a thin argparse layer over the Python API.

Every user mistake ends as one line ``paintplan: error: ...`` on stderr and exit code 2; a
bug as one line ``paintplan: internal error: ...`` and exit code 4 (the traceback with -v).
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from collections.abc import Sequence

from planner.cli.common import EXIT_BAD_INPUT, EXIT_INTERNAL, error, error_message
from planner.errors import BAD_INPUT, describe


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="paintplan", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log per-stage timing")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from planner.cli.batch import add_parser as add_batch
    from planner.cli.calibrate import add_parser as add_calibrate
    from planner.cli.check import add_parser as add_check
    from planner.cli.plan import add_parser as add_plan
    from planner.cli.resume import add_parser as add_resume
    from planner.cli.robot import add_parser as add_robot
    from planner.cli.simulate import add_parser as add_simulate
    from planner.cli.stream import add_parser as add_stream
    from planner.cli.strokes import add_parser as add_strokes
    from planner.cli.touchup import add_parser as add_touchup
    from planner.cli.view import add_parser as add_view

    add_plan(sub)
    add_batch(sub)
    add_check(sub)
    add_resume(sub)
    add_simulate(sub)
    add_view(sub)
    add_strokes(sub)
    add_robot(sub)
    add_stream(sub)
    add_calibrate(sub)
    add_touchup(sub)
    return parser


class _Formatter(logging.Formatter):
    """Our packages' warnings as the CLI's own (``paintplan: warning: ...``); the rest (the
    per-stage timing of -v, libraries' lines) as ``logger: message``."""

    def format(self, record: logging.LogRecord) -> str:
        ours = record.name.split(".")[0] in ("planner", "strokes", "robot", "safeio")
        if ours and record.levelno == logging.WARNING:
            return f"paintplan: warning: {record.getMessage()}"
        return f"{record.name}: {record.getMessage()}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code (see planner.cli.common)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # -v: our packages' INFO lines (per-stage timing); libraries stay at WARNING.
    handler = logging.StreamHandler()
    handler.setFormatter(_Formatter())
    logging.basicConfig(level=logging.ERROR if args.quiet else logging.WARNING, handlers=[handler])
    if args.verbose:
        for name in ("planner", "strokes", "robot"):
            logging.getLogger(name).setLevel(logging.INFO)
    try:
        return int(args.func(args))
    except BAD_INPUT as exc:
        error(error_message(exc))
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("paintplan: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line, the traceback only when asked for
        if args.verbose:
            traceback.print_exc()
        hint = "" if args.verbose else " (run with -v for the traceback)"
        print(
            f"paintplan: internal error: {type(exc).__name__}: {describe(exc)}{hint}",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
