"""What every command shares: exit codes, the wording of errors, the progress bar.

Exit codes (README "Exit codes"): 0 a complete, valid plan; 1 the plan failed validation;
2 bad input; 3 a valid plan with unpaintable parts; 4 an internal error (a bug).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from planner.errors import OutputExistsError, describe
from planner.job import Progress, Status

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT, EXIT_INCOMPLETE, EXIT_INTERNAL = 0, 1, 2, 3, 4

EXIT_BY_STATUS = {
    Status.COMPLETE: EXIT_OK,
    Status.INCOMPLETE: EXIT_INCOMPLETE,
    Status.INVALID: EXIT_INVALID,
}

#: a batch input's status (planner.batch) to the exit code the same plan alone would give
EXIT_BY_BATCH_STATUS = {
    "ok": EXIT_OK,
    "incomplete": EXIT_INCOMPLETE,
    "invalid": EXIT_INVALID,
    "error": EXIT_BAD_INPUT,
    "crashed": EXIT_INTERNAL,
}

STAGE_NAMES = {
    "strokes": "reading strokes",
    "plan": "planning strokes",
    "refine": "refining strokes",
    "retime": "retiming",
    "validate": "validating",
    "export": "writing the plan folder",
}


def error_message(exc: BaseException) -> str:
    """The one-line message for a bad-input error, in the CLI's words (naming its flags)."""
    text = describe(exc)
    if isinstance(exc, OutputExistsError):
        if exc.replaceable:
            return f"{text} (use --force to replace it)"
        if exc.path.is_dir() and "not a plan folder" in text:
            return f"{text} (--force replaces only a plan folder or an empty folder)"
    return text


def error(message: str) -> None:
    print(f"paintplan: error: {message}", file=sys.stderr)


def warn(message: str) -> None:
    print(f"paintplan: warning: {message}", file=sys.stderr)


@contextmanager
def progress_bar(quiet: bool) -> Iterator[Progress]:
    """A rich progress bar on stderr (only on a terminal), driven by the library's callback."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    bar = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=quiet or not console.is_terminal,
    )
    with bar:
        task = bar.add_task("starting", total=None)

        def update(stage: str, done: int, total: int | None) -> None:
            bar.update(task, description=STAGE_NAMES.get(stage, stage), completed=done, total=total)

        yield update
