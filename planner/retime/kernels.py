"""Kernels written once, run two ways: as numpy array expressions or compiled by numba.

A kernel is a plain Python function of scalars or of equally shaped arrays: arithmetic,
``np.cos``/``np.sin``/``np.sqrt``/``abs``, indexing, and :func:`maximum`, :func:`minimum`,
:func:`select` for what a compiled loop writes as ``max``, ``min`` and ``a if c else b``.
Called on arrays it is one numpy expression over all items; called per item from a loop
that :func:`compiled` hands to numba it is machine code. numba compiles without fast-math,
so each operation rounds as numpy's does and the two give the same bits (the tests compare
them). numba is imported on the first compiled call only, so a small plan never loads it;
it compiles a loop once per installation (``cache=True``) and says so in the log
(``paintplan -v``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from strokes.kernels import logged

__all__ = ["compiled", "maximum", "minimum", "select"]

#: Kernels already registered with numba (``register_jitable``), once each.
_REGISTERED: set[Callable[..., Any]] = set()


def maximum(a: Any, b: Any) -> Any:
    """Python's ``max(a, b)`` elementwise: ``a`` unless ``b > a`` (a tie keeps ``a``, so
    signed zeros come out as in a compiled loop; ``np.maximum`` keeps ``b``)."""
    return np.where(b > a, b, a)


def minimum(a: Any, b: Any) -> Any:
    """Python's ``min(a, b)`` elementwise: ``a`` unless ``b < a``."""
    return np.where(b < a, b, a)


def select(cond: Any, a: Any, b: Any) -> Any:
    """``a if cond else b`` elementwise (both are evaluated: the loops divide with numpy's
    error model, so a discarded ``x / 0`` is harmless)."""
    return np.where(cond, a, b)


def _register_builtins() -> None:
    """Compile :func:`maximum`, :func:`minimum`, :func:`select` as the scalar builtins."""
    from numba.extending import overload

    # (no annotations: numba compares the typing and implementation signatures)
    @overload(maximum)
    def _maximum(a, b):
        return lambda a, b: max(a, b)

    @overload(minimum)
    def _minimum(a, b):
        return lambda a, b: min(a, b)

    @overload(select)
    def _select(cond, a, b):
        return lambda cond, a, b: a if cond else b


@functools.cache
def compiled(
    loop: Callable[..., Any],
    helpers: tuple[Callable[..., Any], ...] = (),
    inline: tuple[Callable[..., Any], ...] = (),
) -> Callable[..., Any]:
    """``loop`` compiled by numba (``njit``, numpy's error model, cached on disk), one
    dispatcher per process.

    ``helpers`` are the kernels ``loop`` calls (and those they call), registered with numba
    first; those in ``inline`` are inlined into their callers. The returned function logs,
    at INFO, when its first call compiled the loop (a cache miss: once per installation;
    :func:`strokes.kernels.logged`).
    """
    import numba as nb
    from numba.extending import register_jitable

    if not _REGISTERED:
        _register_builtins()
        _REGISTERED.update((maximum, minimum, select))
    for fn in (*inline, *helpers):
        if fn not in _REGISTERED:
            register_jitable(inline="always" if fn in inline else "never")(fn)
            _REGISTERED.add(fn)
    dispatcher = nb.njit(cache=True, error_model="numpy")(loop)
    return logged(dispatcher, f"{loop.__module__}.{loop.__name__}")
