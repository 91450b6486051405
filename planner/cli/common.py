"""What every command shares: exit codes, the wording of errors, the progress bar.

Exit codes (docs/usage.md): 0 a complete, valid plan; 1 the plan failed validation;
2 bad input; 3 a valid plan with unpaintable parts; 4 an internal error (a bug); 5 the
stream to the controller failed (``stream``); 130 stopped with Ctrl-C. The checking
commands (``check``, ``simulate``) exit 1 when their verdict is negative.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from planner.errors import OutputExistsError, describe
from planner.job import Progress, Status

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT, EXIT_INCOMPLETE, EXIT_INTERNAL = 0, 1, 2, 3, 4
#: ``stream``: the stream to the controller failed (no controller, lost link, bad message).
EXIT_STREAM = 5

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


class StageBars:
    """The library's progress callback drawn on a rich ``Progress``: one bar a stage with
    that stage's own count (``done/total``; a stage of unknown size pulses, showing its
    time), filled when the stage ends (its last call has ``done == total``, or the next
    stage starts, or :meth:`close`)."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar
        self.tasks: dict[str, Any] = {}

    def _finish(self, task: Any) -> None:
        t = self.bar.tasks[task]
        total = t.total if t.total is not None else 1.0
        self.bar.update(task, total=total, completed=total)
        self.bar.stop_task(task)  # its clock stops at the stage's own time

    def __call__(self, stage: str, done: int, total: int | None) -> None:
        task = self.tasks.get(stage)
        if task is None:
            self.close()
            task = self.tasks[stage] = self.bar.add_task(STAGE_NAMES.get(stage, stage), total=total)
        self.bar.update(task, completed=done, total=total)
        if total is not None and done >= total:
            self._finish(task)

    def close(self) -> None:
        """Fill every stage not yet ended."""
        for task in self.tasks.values():
            if not self.bar.tasks[task].finished:
                self._finish(task)


@contextmanager
def progress_bar(quiet: bool) -> Iterator[Progress]:
    """A rich progress display on stderr (only on a terminal): :class:`StageBars`."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Task, TextColumn, TimeElapsedColumn
    from rich.progress import Progress as Bars
    from rich.text import Text

    class CountColumn(MofNCompleteColumn):
        """``done/total`` of a stage that counts, nothing for one that does not."""

        def render(self, task: Task) -> Text:
            return Text("") if task.total is None else super().render(task)

    console = Console(stderr=True)
    bar = Bars(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        CountColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=quiet or not console.is_terminal,
    )
    stages = StageBars(bar)
    with bar:
        yield stages
        stages.close()
