"""The ``paintplan`` command: a thin argparse layer over the Python API.

Every user mistake ends as one line ``paintplan: error: ...`` on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from robot.errors import RobotError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="paintplan", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log per-stage timing")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from robot.cli import add_parser as add_robot

    add_robot(sub)
    try:
        from strokes.cli import add_parser as add_strokes
    except ImportError:  # pragma: no cover - strokes/ is part of the distribution
        pass
    else:
        add_strokes(sub)
    from planner.cli_check import add_parser as add_check

    add_check(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from planner.errors import PlannerError

    errors: list[type[BaseException]] = [RobotError, PlannerError]
    try:
        from strokes.errors import StrokesError
    except ImportError:  # pragma: no cover
        pass
    else:
        errors.append(StrokesError)
    return tuple(errors)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.verbose else logging.ERROR if args.quiet else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except _user_errors() as exc:
        print(f"paintplan: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("paintplan: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
