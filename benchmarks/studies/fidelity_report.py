"""The fidelity benchmark's page, ``results/fidelity.md``: its tables from the results
:func:`benchmarks.studies.fidelity.main` gathers."""

from __future__ import annotations

from typing import Any

from benchmarks.studies.painting import paint_markdown


def _more_lines(
    results: list[dict[str, Any]], smooth: list[dict[str, Any]], timed: dict[str, float]
) -> list[str]:
    """:func:`markdown`'s tables after the first: hatch at equal length, planned cases,
    outline smoothness, the 1024 px timing."""
    lines: list[str] = []
    budget = [r for r in results if "at_hatched_length_ssim" in r]
    if budget:
        lines += [
            "",
            "## Hatch at equal line length",
            "",
            "*paintplan @ hatched length*: the same picture held to `hatched`'s line length"
            " (hatch option `length`; spacing = line width: one family, no cross-hatch"
            " overlap, tones near 1/2 and above 3/4 snapped to the stripe-free every-other"
            " and solid; to fit, the tone lines spread, the lightest tones left to the paper,"
            " filled shapes' fill lines reach the edge without a contour). From the strokes.",
            "",
            "| case | paintplan SSIM | dE | m | hatched SSIM | dE | m |"
            " paintplan @ hatched length SSIM | dE | m |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['case']} | {r['ssim']:.3f} | {r['de']:.2f} | {r['paint_length_m']:.2f} | "
            f"{r['hatched_ssim']:.3f} | {r['hatched_de']:.2f} | {r['hatched_length_m']:.2f} | "
            f"{r['at_hatched_length_ssim']:.3f} | {r['at_hatched_length_de']:.2f} | "
            f"{r['at_hatched_length_m']:.2f} |"
            for r in budget
        ]
    planned = [r for r in results if "trajectory_ssim" in r]
    if planned:
        lines += [
            "",
            "## Planned cases (default cell)",
            "",
            "| case | trajectory vs strokes SSIM | complete | valid | duration s | plan s |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['case']} | {r['trajectory_vs_strokes_ssim']:.4f} | {r['complete']} | "
            f"{r['valid']} | {r['duration_s']:.1f} | {r['plan_seconds']:.1f} |"
            for r in planned
        ]
    lines += [
        "",
        "## Outline smoothness (direction changes > 8 deg per 100 mm; edge F1)",
        "",
        "| case | paintplan | potrace | paintplan F1 | potrace F1 |"
        " paintplan to potrace mean / p95 mm |",
        "|---|---|---|---|---|---|",
    ]
    for r in smooth:
        lines.append(
            f"| {r['case']} | {r['direction_changes']:.1f} | "
            f"{r.get('potrace_direction_changes', float('nan')):.1f} | {r['edge_f1']:.3f} | "
            f"{r.get('potrace_edge_f1', float('nan')):.3f} | "
            f"{r.get('distance_to_potrace_mm', float('nan')):.2f} / "
            f"{r.get('distance_to_potrace_p95_mm', float('nan')):.2f} |"
        )
    if timed:
        lines += ["", "## Time, 1024 px photo to strokes (median of 3)", ""]
        lines += [f"- {mode}: {sec:.2f} s" for mode, sec in timed.items()]
    return lines


def markdown(
    results: list[dict[str, Any]],
    smooth: list[dict[str, Any]],
    timed: dict[str, float],
    paint: list[dict[str, Any]],
    curve: list[dict[str, Any]],
) -> str:
    """The page: the paint cases and the budget curve (:func:`paint_markdown`), the grey
    and line modes, then :func:`_more_lines`."""

    def f(r: dict[str, Any], key: str, fmt: str = ".3f") -> str:
        return format(r[key], fmt) if key in r else "-"

    lines = [
        "# Fidelity: the painting vs the input",
        "",
        "`python -m benchmarks.studies.fidelity`; 0.5 mm pixels, both images seen at the viewing "
        "scale (a 2 mm Gaussian blur in linear light, `strokes.canvas.viewed`: the canvas "
        "model), then grey SSIM, mean CIEDE2000, and edge F1 (Canny edges of the two viewed "
        "greys, matched within 1 mm). *strokes*: painting rendered from the strokes "
        "(`strokes.render`); *trajectory*: painting rendered from the timed trajectory the "
        "planner exports on the default cell (`planner.view.preview.painted_image`, as in "
        "preview.png), for the cases planned. Reference: the picture posterised to the pots "
        "(+ paper) in CIELAB. `hatched` 0.2.0 at the same 2 mm line, pitch chosen for the "
        "nearest line length.",
        "",
        *paint_markdown(paint, curve),
        "## Grey and line modes",
        "",
        "| case | strokes SSIM | strokes dE | strokes edge F1 | trajectory SSIM |"
        " trajectory dE | trajectory edge F1 |"
        " posterised SSIM | posterised dE | hatched SSIM | hatched dE |"
        " length m | hatched length m | strokes | s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['case']} | {f(r, 'ssim')} | {f(r, 'de', '.2f')} | {f(r, 'edge_f1')} | "
            f"{f(r, 'trajectory_ssim')} | {f(r, 'trajectory_de', '.2f')} | "
            f"{f(r, 'trajectory_edge_f1')} | {f(r, 'reference_ssim')} | "
            f"{f(r, 'reference_de', '.2f')} | {f(r, 'hatched_ssim')} | "
            f"{f(r, 'hatched_de', '.2f')} | "
            f"{f(r, 'paint_length_m', '.1f')} | {f(r, 'hatched_length_m', '.1f')} | "
            f"{r['strokes']} | {f(r, 'seconds', '.2f')} |"
        )
    return "\n".join(lines + _more_lines(results, smooth, timed)) + "\n"
