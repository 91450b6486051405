"""How many worker processes a stage forks (the planner's strokes, the retiming's pieces,
the export's writers, the validator's checks): one rule for all."""

from __future__ import annotations

import multiprocessing
import os

__all__ = ["can_fork", "worker_count"]


def worker_count(requested: int, items: int, min_items: int = 1, items_per_worker: int = 1) -> int:
    """Processes for ``items`` independent items: ``requested`` (0: one per core this
    process may run on), at most one per ``items_per_worker`` items; 1 below ``min_items``
    items, without fork, or when this process is itself a child process and ``requested``
    is 0 (``paintplan batch`` runs plans in parallel already: pools in each would
    oversubscribe the cores)."""
    if requested == 0 and multiprocessing.parent_process() is not None:
        return 1
    n = requested or len(os.sched_getaffinity(0))
    if items < min_items or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(n, items // items_per_worker))


def can_fork() -> bool:
    """Whether a stage may fork one more process beside this one (:func:`worker_count` of
    two items at one per core: a second core, fork, and not a child process already)."""
    return worker_count(0, 2) > 1
