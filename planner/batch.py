"""Batch planning: many inputs, one plan folder each, on a local pool or a Dask cluster.

Every input is planned in its own task (``plan_one``, a plain top-level function so that
process pools and Dask can ship it) from one :class:`planner.job.PlanJob` template whose
input and output are replaced per item. A failing input is recorded and never stops the
others. ``batch.json`` (written atomically after every finished input) lists each input's
status. A rerun keeps a plan folder only when it validates from its files and its
``plan.json`` ``settings`` equal what this job would record (the input's sha256 and every
option); the kept input keeps its status (``ok`` or ``incomplete``) with ``resumed: true``.
Plan folders are never half-written (see ``planner.io.export``).

Statuses: ``ok`` (complete), ``incomplete``, ``invalid``, ``error`` (bad input: a
:data:`planner.errors.BAD_INPUT` error) and ``crashed`` (anything else: a bug, with its
traceback; on Dask also a worker that died). On Dask the inputs are read and the plan
folders written by this process, the workers plan from the bytes (:mod:`planner.cluster`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from planner.errors import BAD_INPUT, describe
from planner.job import PlanJob, Status
from strokes.io import atomic_write_bytes

log = logging.getLogger(__name__)

BATCH_FORMAT = "paintplan.batch/1"
STATUS_NAMES = {Status.COMPLETE: "ok", Status.INCOMPLETE: "incomplete", Status.INVALID: "invalid"}


@dataclass(frozen=True)
class BatchItem:
    """One input and the plan folder it goes to."""

    input: str
    out: str


def job_for(item: BatchItem, template: PlanJob) -> PlanJob:
    """The template's job for ``item``: its input and folder; an existing plan is replaced
    (the template's other export options, e.g. ``rapid``, kept)."""
    return replace(
        template,
        input=Path(item.input),
        out=Path(item.out),
        export=replace(template.export, force=True),
    )


def plan_one(item: BatchItem, template: PlanJob) -> dict[str, Any]:
    """Plan one input (in a worker); never raises: errors become a status record."""
    from planner.pipeline import run

    started = time.perf_counter()
    record: dict[str, Any] = {"input": item.input, "out": item.out}
    try:
        result = run(job_for(item, template))
        record.update(
            status=STATUS_NAMES[result.status], summary=result.summary(), timings=result.timings
        )
        if result.warnings:
            record["warnings"] = list(result.warnings)
        if result.status is Status.INVALID:
            record["error"] = "; ".join(str(v) for v in result.report.violations[:3])
    except BAD_INPUT as exc:
        record.update(status="error", error=describe(exc))
    except Exception as exc:  # a bug: recorded with its traceback; the batch goes on
        record.update(
            status="crashed",
            error=f"{type(exc).__name__}: {describe(exc)}",
            traceback=traceback.format_exc(limit=5),
        )
    record["seconds"] = time.perf_counter() - started
    return record


def up_to_date(item: BatchItem, template: PlanJob) -> str | None:
    """The status of ``item``'s existing plan folder when it can be kept, else None.

    Kept: it validates from its files, and its ``settings`` and ``cell`` equal the ones this
    job would record (same input bytes, same options, same cell). A damaged or different
    folder is planned again.
    """
    out = Path(item.out)
    if not (out / "plan.json").is_file():
        return None
    from planner.check import validate_files
    from planner.io.cell import cell_to_dict
    from planner.io.export import read_plan_json

    try:
        doc = read_plan_json(out / "plan.json")
        wanted = _plain(job_for(item, template).record(Path(item.input)))
        same_cell = doc.get("cell") == _plain(cell_to_dict(template.cell))
        if doc.get("settings") != wanted or not same_cell or not validate_files(out).ok:
            return None
    except Exception as exc:  # a damaged folder or unreadable input is simply planned again
        log.info("%s: planned again (%s)", out, describe(exc))
        return None
    return "incomplete" if doc.get("skipped") else "ok"


def _plain(doc: dict[str, Any]) -> Any:
    """``doc`` as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(doc))


def write_json_atomic(path: Path, doc: dict[str, Any]) -> None:
    atomic_write_bytes(path, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode("utf-8"))


def items_for(inputs: Iterable[str], outdir: Path) -> list[BatchItem]:
    """One output folder per distinct input, named after the file: ``a`` for ``a.png``,
    then ``a-1``, ``a-2``... for the next inputs of that stem, skipping any name already
    given (``a-1.json``'s own folder is ``a-1``). An input given twice (the same file,
    however spelled) is one item, its first spelling."""
    taken: set[str] = set()
    seen: set[str] = set()
    items = []
    for inp in inputs:
        real = os.path.realpath(inp)
        if real in seen:
            continue
        seen.add(real)
        stem = Path(inp).stem or "input"
        name, k = stem, 0
        while name in taken:
            k += 1
            name = f"{stem}-{k}"
        taken.add(name)
        items.append(BatchItem(str(inp), str(outdir / name)))
    return items


def run_batch(
    items: list[BatchItem],
    template: PlanJob,
    outdir: Path,
    jobs: int = 1,
    scheduler: str | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    wait_workers: float = 60.0,
    notify: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Plan every item from ``template``; returns (and writes) the batch.json document.

    ``on_done(record)`` is called after each input (kept or planned): the progress interface.
    With ``scheduler`` (a Dask address) the cluster is reached first
    (:func:`planner.cluster.connect`: ``wait_workers`` [s] for a worker, ``notify(message)``
    hears the waiting), so a cluster that cannot plan fails before anything is written;
    inputs and outputs stay on this machine (:mod:`planner.cluster`). When the batch fails
    before any input is recorded, the ``batch.json`` (and ``outdir``) it made are removed.

    Raises:
        planner.cluster.ClusterError: the cluster cannot plan.
    """
    with contextlib.ExitStack() as stack:
        client = None
        if scheduler:
            from planner.cluster import client_of

            client = stack.enter_context(client_of(scheduler, wait_workers, notify))
        made = [p for p in (outdir, *outdir.parents) if not p.exists()]
        outdir.mkdir(parents=True, exist_ok=True)
        path = outdir / "batch.json"
        doc: dict[str, Any] = {"format": BATCH_FORMAT, "inputs": {}}
        try:
            _run(items, template, jobs, client, doc, path, on_done)
        except BaseException:
            if not doc["inputs"]:
                path.unlink(missing_ok=True)
                for folder in made:  # (innermost first) the folders this call made, if empty
                    with contextlib.suppress(OSError):
                        folder.rmdir()
            raise
    return doc


def _run(
    items: list[BatchItem],
    template: PlanJob,
    jobs: int,
    client: Any,
    doc: dict[str, Any],
    path: Path,
    on_done: Callable[[dict[str, Any]], None] | None,
) -> None:
    """:func:`run_batch`'s work: resume what is up to date, plan the rest, count."""

    def finish(rec: dict[str, Any]) -> None:
        doc["inputs"][rec["input"]] = rec
        write_json_atomic(path, doc)
        if on_done:
            on_done(rec)

    todo = []
    for item in items:
        kept = up_to_date(item, template)
        if kept is None:
            todo.append(item)
        else:
            note = "plan folder up to date (same input and settings, validates)"
            finish(
                {
                    "input": item.input,
                    "out": item.out,
                    "status": kept,
                    "resumed": True,
                    "note": note,
                }
            )
    write_json_atomic(path, doc)
    for rec in _plan_all(todo, template, jobs, client):
        finish(rec)
    counts: dict[str, int] = {}
    for rec in doc["inputs"].values():
        counts[rec["status"]] = counts.get(rec["status"], 0) + 1
    doc["counts"] = counts
    write_json_atomic(path, doc)


def _plan_all(
    todo: list[BatchItem], template: PlanJob, jobs: int, client: Any
) -> Iterable[dict[str, Any]]:
    """Records of ``todo`` as they finish: in this process, a process pool, or on Dask."""
    if client is not None:
        yield from _plan_on_dask(todo, template, client)
    elif jobs <= 1:
        for item in todo:
            yield plan_one(item, template)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futs = [pool.submit(plan_one, item, template) for item in todo]
            for f in as_completed(futs):
                yield f.result()


def _failed(item: BatchItem, status: str, exc: BaseException) -> dict[str, Any]:
    error = describe(exc) if status == "error" else f"{type(exc).__name__}: {describe(exc)}"
    return {"input": item.input, "out": item.out, "status": status, "error": error}


def _plan_on_dask(
    todo: list[BatchItem], template: PlanJob, client: Any
) -> Iterable[dict[str, Any]]:
    """Each input's bytes to a worker (:func:`planner.cluster.plan_shipped`), its plan
    folder's files back into its folder here; inputs that cannot be read or written here
    are ``error`` records, a task whose worker died ``crashed``."""
    from distributed import as_completed as dask_completed

    from planner.cluster import plan_shipped, read_input, write_shipped
    from planner.pipeline import check_output

    futures = {}
    for item in todo:
        try:
            data = read_input(Path(item.input))
            check_output(Path(item.out), True)
        except BAD_INPUT as exc:
            yield _failed(item, "error", exc)
            continue
        [shipped] = client.scatter([data], hash=False)
        futures[client.submit(plan_shipped, plan_one, item, template, shipped, pure=False)] = item
    for fut in dask_completed(list(futures)):
        item = futures.pop(fut)
        try:
            result = fut.result()
        except Exception as exc:  # KilledWorker (it died: memory?), a lost scheduler
            yield _failed(item, "crashed", exc) | {"traceback": traceback.format_exc(limit=5)}
            continue
        finally:
            fut.release()
        record = result["record"]
        if result["files"]:
            try:
                write_shipped(Path(item.out), result["files"])
            except BAD_INPUT as exc:
                record = _failed(item, "error", exc)
        yield record
