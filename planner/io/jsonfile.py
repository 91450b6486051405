"""JSON as the plan files write it: one cleaning function, one pretty printer.

:func:`plain` is the project's only JSON cleaner (plan.json, replay.html, ``paintplan check
--json``, the benchmark reports use it).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import asdict, is_dataclass
from typing import Any

import numpy as np

__all__ = ["plain", "dumps_plan"]


def plain(x: Any, digits: int | None = None) -> Any:
    """JSON-able plain data: numpy to Python, tuples to lists, non-finite floats to None.

    ``digits``: round floats to that many decimals (compact pages); None keeps them exact.
    """
    if isinstance(x, Mapping):
        return {str(k): plain(v, digits) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        kind = x.dtype.kind
        exact = digits is None and (kind in "iu" or kind == "f" and bool(np.isfinite(x).all()))
        # tolist() gives Python ints / floats already: only non-finite or rounding needs more.
        return x.tolist() if exact else plain(x.tolist(), digits)
    if isinstance(x, list | tuple):
        if digits is None and _plain_numbers(x):
            return list(x)
        return [plain(v, digits) for v in x]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        f = float(x)
        if not math.isfinite(f):
            return None
        return f if digits is None else round(f, digits)
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    if is_dataclass(x) and not isinstance(x, type):
        return plain(asdict(x), digits)
    raise TypeError(f"cannot write {type(x).__name__} as JSON")


def _plain_numbers(x: list[Any] | tuple[Any, ...]) -> bool:
    """Only finite Python floats and ints (not bools): nothing to clean (fast path)."""
    return all(type(v) is int or type(v) is float and math.isfinite(v) for v in x)


def _is_flat(x: Any) -> bool:
    """Numbers, strings, or (nested) lists of them: written on one line."""
    if isinstance(x, list):
        return all(_is_flat(v) for v in x)
    return not isinstance(x, dict)


def dumps_plan(x: Any, level: int = 0) -> str:
    """Pretty JSON of plain data: sorted keys, objects and lists of objects one item a line,
    flat lists inline (so a stroke's points stay on one line)."""
    pad, inner = "  " * level, "  " * (level + 1)
    if isinstance(x, dict):
        if not x:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {dumps_plan(x[k], level + 1)}" for k in sorted(x)]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(x, list) and not _is_flat(x):
        items = [f"{inner}{dumps_plan(v, level + 1)}" for v in x]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(x, allow_nan=False, separators=(", ", ": "))
