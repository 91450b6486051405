"""The suite's outputs: the machine, the Markdown table, the JSON file and the plots.

Plots use matplotlib, imported only when a plot is written.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.suite.baselines import BASELINES
from planner.io.jsonfile import plain

__all__ = ["machine", "markdown", "source_commit", "plot_cycle_times", "plot_scaling", "write_json"]


def machine() -> dict[str, Any]:
    """Platform, CPU model (``/proc/cpuinfo``), core count, Python and numpy versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "commit": source_commit(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def source_commit() -> str | None:
    """The git commit of the code measured, with ``+dirty`` when the library's packages
    (planner, robot, strokes) differ from it; None outside a git checkout."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
            check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "planner", "robot", "strokes"], cwd=root,
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


def write_json(data: dict[str, Any], path: Path) -> Path:
    """``data`` as indented JSON (non-finite numbers as null)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(plain(data), indent=1) + "\n")
    return path


def _f(x: Any, scale: float = 1.0, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x * scale:.{digits}f}"


def _r(x: Any) -> str:
    return "-" if x is None else f"{x:.2f}"


def _ok(entry: dict[str, Any], expect_complete: bool) -> str:
    if "unavailable" in entry:
        return "n/a"
    if "error" in entry:
        return "error"
    good = entry["success"] if expect_complete else entry["success_reported"]
    return "yes" if good else "NO"


def _baseline_lines(data: dict[str, Any]) -> list[str]:
    """The baselines' section of :func:`markdown`."""
    lines: list[str] = []
    lines += [
        "",
        "## Baselines (ratios to paintplan on the same case, same validator)",
        "",
        *[f"- {k}: {v}" for k, v in BASELINES.items()],
        "",
        "Ratios are baseline / paintplan: max tracking error, min clearance, cycle time, "
        "planning time (plan + retime). ok: the same success criterion as paintplan's.",
        "",
        "| case | baseline | ok | max err um | err ratio | clearance ratio | cycle s | "
        "cycle ratio | plan s | plan-time ratio | violations | notes |",
        "|" + "---|" * 12,
    ]
    for c in data["cases"]:
        for name, b in c["baselines"].items():
            if "unavailable" in b or "error" in b:
                why = b.get("unavailable") or b.get("error", "")
                lines.append(
                    f"| {c['case']} | {name} | {_ok(b, c['expect_complete'])} | "
                    f"- | - | - | - | - | - | - | - | {why[:80]} |"
                )
                continue
            r = b["ratios"]
            kinds = ",".join(b["violation_kinds"])
            vio = f"{b['violations']} ({kinds})" if b["violations"] else "0"
            lines.append(
                f"| {c['case']} | {name} | {_ok(b, c['expect_complete'])} | "
                f"{_f(b['max_tracking_error'], 1e6, 1)} | {_r(r.get('max_tracking_error'))} | "
                f"{_r(r.get('min_clearance'))} | {_f(b['cycle_time'], 1, 1)} | "
                f"{_r(r.get('cycle_time'))} | {_f(b['planning_time'])} | "
                f"{_r(r.get('planning_time'))} | {vio} | {'; '.join(b['notes'])} |"
            )
    return lines


def _qp_and_scaling_lines(data: dict[str, Any]) -> list[str]:
    """The IK step's and the scaling's sections of :func:`markdown`."""
    lines: list[str] = []
    qp = data.get("qp_step")
    if qp:
        lines += ["", "## One IK step (median per call, side by side in one run)", ""]
        lines += ["| method | us per call | ratio to paintplan |", "|---|---|---|"]
        base = qp["results"].get("paintplan_qp_collision_sequence", {}).get("us") or (
            qp["results"].get("paintplan_qp_collision", {}).get("us")
        )
        for name, entry in qp["results"].items():
            if "us" not in entry:
                lines.append(f"| {name} | - ({entry.get('unavailable', '')}) | - |")
                continue
            ratio = entry["us"] / base if base else None
            lines.append(f"| {name}: {entry['what']} | {entry['us']:.1f} | {_r(ratio)} |")
        lines += ["", qp.get("note", "")]
    sc = data.get("scaling")
    if sc:
        lines += ["", "## Scaling of planning time (plan + retime)", ""]
        for key, label in (("waypoints", "waypoints"), ("strokes", "strokes")):
            series = sc.get(key)
            if not series:
                continue
            pts = ", ".join(
                f"{int(n)}: {t:.2f} s" for n, t in zip(series["n"], series["time"], strict=True)
            )
            lines.append(
                f"- against {label}: {pts}; fitted exponent p = {series['exponent']:.2f} "
                f"(time ~ n^p, log-log least squares)"
            )
    return lines


def markdown(data: dict[str, Any]) -> str:
    """The results as Markdown: machine, per-case quality, baselines as ratios, QP step
    timing, scaling, and the failures."""
    m = data["machine"]
    lines = [
        f"# paintplan benchmark results ({'quick' if data['quick'] else 'full'} suite)",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores; {m['platform']}; Python {m['python']}, "
        f"numpy {m['numpy']}. Code at commit {m.get('commit') or '?'}. "
        f"Run at {data['started']} UTC, {data['wall_time']:.0f} s.",
        "",
        "## paintplan per case",
        "",
        "Success: every stroke painted and the validator ok (cases marked * are built to have "
        "unpaintable parts: every stroke painted *or reported*, validator ok). Errors in um, "
        "clearance in mm, tilt in deg, times in s; plan time = plan + retime (medians); "
        "memory = peak-RSS growth (ru_maxrss) over paintplan's stages in a fresh process.",
        "",
        "| case | strokes | waypoints | ok | skipped | max err | rms err | max tilt | "
        "min clear | cycle | paint | travel | pen-up m | joint rad | torque | jerk int | "
        "similarity (painted / strokes) | strokes s | plan s | retime s | validate s | MB |",
        "|" + "---|" * 22,
    ]
    for c in data["cases"]:
        p = c["paintplan"]
        t = p["timings"]
        star = "" if c["expect_complete"] else "*"
        sim = p["similarity"]
        lines.append(
            f"| {c['case']}{star} | {c['strokes']} | {p['waypoints']} | "
            f"{_ok(p, c['expect_complete'])} | {p['skipped_parts']} | "
            f"{_f(p['max_tracking_error'], 1e6, 1)} | {_f(p['rms_tracking_error'], 1e6, 1)} | "
            f"{_f(p['max_tilt'], 180 / math.pi, 3)} | {_f(p['min_clearance'], 1e3, 2)} | "
            f"{_f(p['cycle_time'], 1, 1)} | {_f(p['paint_time'], 1, 1)} | "
            f"{_f(p['travel_time'], 1, 1)} | {_f(p['pen_up_travel'])} | "
            f"{_f(p['joint_path_length'], 1, 1)} | {_f(p['max_torque_ratio'])} | "
            f"{p['jerk_integral']:.3g} | {_f(sim['painted'])} / {_f(sim['strokes'])} | "
            f"{_f(t['strokes'])} | {_f(t['plan'])} | {_f(t['retime'])} | {_f(t['validate'])} | "
            f"{_f(p['memory_mb'], 1, 0)} |"
        )
    lines += _baseline_lines(data) + _qp_and_scaling_lines(data)
    lines += ["", "## Quality checks (those `--quick` asserts)", ""]
    if data.get("failures"):
        lines += [f"- FAILED: {f}" for f in data["failures"]]
    else:
        lines += ["All passed."]
    return "\n".join(lines).rstrip() + "\n"


def plot_scaling(scaling: dict[str, Any], path: Path) -> Path:
    """Planning time against waypoints (and, beside it, against strokes at a fixed total
    length), log-log, each with its fitted power law."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in ("waypoints", "strokes") if scaling.get(k)]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        s = scaling[key]
        n, t = np.asarray(s["n"], float), np.asarray(s["time"], float)
        ax.loglog(n, t, "o", label="measured (median)")
        grid = np.geomspace(n.min(), n.max(), 50)
        ax.loglog(grid, np.exp(s["intercept"]) * grid ** s["exponent"], "-",
                  label=f"fit: time ~ n^{s['exponent']:.2f}")  # fmt: skip
        ax.set_xlabel("waypoints planned" if key == "waypoints" else "strokes (same total length)")
        ax.set_ylabel("planning time (plan + retime) [s]")
        ax.set_title(f"paintplan planning time vs {key}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_cycle_times(cases: list[dict[str, Any]], path: Path) -> Path:
    """Cycle time per case: paintplan beside each baseline (valid runs solid, invalid hatched)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["paintplan", *BASELINES]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(cases)), 4.2))
    from matplotlib.patches import Patch

    width = 0.8 / len(names)
    xs = np.arange(len(cases))
    handles = []
    for j, name in enumerate(names):
        vals, valid = [], []
        for c in cases:
            e = c["paintplan"] if name == "paintplan" else c["baselines"].get(name, {})
            vals.append(e.get("cycle_time", np.nan))
            valid.append(bool(e.get("valid", False)))
        bars = ax.bar(xs + (j - (len(names) - 1) / 2) * width, vals, width, color=f"C{j}")
        handles.append(Patch(color=f"C{j}", label=name))
        for bar, ok in zip(bars, valid, strict=True):
            if not ok:
                bar.set_hatch("//")
                bar.set_alpha(0.5)
    ax.set_xticks(xs, [c["case"] for c in cases], rotation=30, ha="right")
    ax.set_ylabel("cycle time [s]")
    ax.set_yscale("log")
    ax.set_title("cycle time per case (hatched: failed validation)")
    handles.append(Patch(facecolor="white", edgecolor="black", hatch="//", label="invalid"))
    ax.legend(handles=handles, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
