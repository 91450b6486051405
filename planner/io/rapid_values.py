"""RAPID literals as the programs write them: ``num`` within RAPID's 32-bit float (about 7
significant digits), vectors, ``jointtarget`` values (degrees with 4 decimals, external
axes ``9E9``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["EAX", "num", "vec", "jointtarget_value"]

#: Six unused external axes.
EAX = "[9E9,9E9,9E9,9E9,9E9,9E9]"


def num(x: float, digits: int) -> str:
    """``x`` with at most ``digits`` decimals, trailing zeros dropped ("0" for zero)."""
    s = f"{x:.{digits}f}"
    return "0" if float(s) == 0.0 else s.rstrip("0").rstrip(".")


def vec(v: Sequence[float] | np.ndarray, digits: int) -> str:
    """``[a,b,...]`` of :func:`num` values."""
    return "[" + ",".join(num(float(x), digits) for x in v) + "]"


def jointtarget_value(q: np.ndarray) -> str:
    """``[[q1..q6 deg],[9E9 x6]]`` of joints ``q`` [rad]."""
    return f"[{vec(np.degrees(q), 4)},{EAX}]"
