"""numba kernels that say in the log when they compiled (every kernel of the project's
packages is wrapped by :func:`logged`).

numba compiles a kernel on its first call in an installation (``cache=True`` keeps the
machine code on disk for every later process); :func:`logged` wraps a dispatcher so that
first call says, at INFO (``paintplan -v``), when it compiled rather than loaded.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

__all__ = ["logged"]

log = logging.getLogger(__name__)


def logged(dispatcher: Any, name: str) -> Callable[..., Any]:
    """``dispatcher`` (a numba ``njit`` dispatcher), logging ``name`` and the seconds its
    first call took when that call compiled it (a cache miss)."""
    first = [True]

    def run(*args: Any) -> Any:
        if not first[0]:
            return dispatcher(*args)
        first[0] = False
        started = time.perf_counter()
        out = dispatcher(*args)
        if sum(dispatcher.stats.cache_misses.values()):
            log.info(
                "compiled %s with numba in %.1f s (once per installation, then cached)",
                name, time.perf_counter() - started,
            )  # fmt: skip
        return out

    return run
