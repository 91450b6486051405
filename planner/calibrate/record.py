"""Which calibration a plan was made with, in words (``paintplan check`` prints it)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Figures a record may carry and how they are shown: (label, scale, unit).
_SHOWN = {
    "points": ("points", None, ""),
    "strokes": ("strokes", None, ""),
    "left_out": ("left out", None, ""),
    "rms_residual": ("rms", 1e3, "mm"),
    "max_in_plane": ("max along", 1e3, "mm"),
    "max_normal": ("max across", 1e3, "mm"),
    "surface_degree": ("surface degree", None, ""),
}


def describe_calibration(plan: Mapping[str, Any]) -> str:
    """One line naming the calibrations recorded in a plan.json document's
    ``settings.calibration`` (source file, sha256 prefix, date, figures), or saying there
    were none (the cell's typed values). Malformed records are named as such."""
    settings = plan.get("settings")
    cal = settings.get("calibration") if isinstance(settings, Mapping) else None
    if cal is None:
        return "none (the cell's typed canvas and the default brush model)"
    if not isinstance(cal, Mapping) or not cal:
        return "malformed settings.calibration in plan.json"
    parts = []
    for kind in ("canvas", "brush"):
        rec = cal.get(kind)
        if rec is None:
            parts.append(f"{kind} not calibrated")
            continue
        if not isinstance(rec, Mapping) or not all(
            isinstance(rec.get(k), str) for k in ("source", "sha256", "date")
        ):
            parts.append(f"{kind}: malformed record")
            continue
        figures = []
        for key, (label, scale, unit) in _SHOWN.items():
            v = rec.get(key)
            if isinstance(v, int | float) and not isinstance(v, bool):
                text = f"{v * scale:.3f} {unit}" if scale else f"{v:g}"
                figures.append(f"{label} {text}".rstrip())
        head = f"{kind} from {rec['source']} (sha256 {rec['sha256'][:12]}, {rec['date']}"
        parts.append(head + (f"; {', '.join(figures)})" if figures else ")"))
    return "; ".join(parts)
