"""Benchmark of :mod:`strokes`: picture-to-strokes time per mode and stroke ordering.

Run with ``python -m benchmarks.micro.strokes [--runs N] [--quick]``. Prints medians of
several runs. Targets (issue 3): a 1024 x 1024 photo to strokes in < 1 s for outline and
hatch, < 5 s for paint; ordering 5,000 strokes in < 2 s with pen-up travel no longer
than vpype's ``linesort --two-opt`` (compared when vpype is installed, an optional extra).
"""

from __future__ import annotations

import argparse
import functools
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

import strokes
from strokes.types import Drawing, Stroke

MODES = ("outline", "centerline", "hatch", "sketch", "paint")


def photo_1024(folder: Path) -> Path:
    """scikit-image's bundled ``astronaut`` photo, upscaled to 1024 x 1024 px, as PNG."""
    from skimage import data

    path = folder / "astronaut_1024.png"
    image = Image.fromarray(data.astronaut()).resize((1024, 1024), Image.Resampling.BICUBIC)
    image.save(path)
    return path


def random_segments(
    count: int, seed: int = 0, canvas: tuple[float, float] = (0.297, 0.21)
) -> Drawing:
    """``count`` short random segments (2 to 20 mm) on the canvas: the hard, unstructured case."""
    rng = np.random.default_rng(seed)
    w, h = canvas
    start = rng.uniform([0.01, 0.01], [w - 0.01, h - 0.01], size=(count, 2))
    angle = rng.uniform(0, 2 * np.pi, count)
    length = rng.uniform(0.002, 0.02, count)
    end = start + length[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    end = np.clip(end, 0.005, [w - 0.005, h - 0.005])
    return Drawing(
        w, h, tuple(Stroke(np.vstack([a, b]), 1e-3) for a, b in zip(start, end, strict=True))
    )


def median_time(func: Callable[[], Any], runs: int) -> tuple[float, Any]:
    """Median wall time of ``runs`` calls [s] and the last result."""
    times = []
    result = None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def vpype_linesort(drawing: Drawing) -> tuple[float, float] | None:
    """Pen-up travel after vpype's ``linesort --two-opt`` and its time, or None without vpype."""
    try:
        import vpype as vp
        import vpype_cli
    except ImportError:
        return None
    lines = vp.LineCollection([s.points[:, 0] + 1j * s.points[:, 1] for s in drawing.strokes])
    document = vp.Document(lines)
    t0 = time.perf_counter()
    result = vpype_cli.execute("linesort --two-opt", document=document)
    seconds = time.perf_counter() - t0
    travel = float(sum(layer.pen_up_length()[0] for layer in result.layers.values()))
    return travel, seconds


def bench_modes(runs: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        photo = photo_1024(Path(tmp))
        print(f"picture to strokes: {photo.name} (1024 x 1024 px), A4, median of {runs} runs")
        print(f"{'mode':<12}{'time [s]':>10}{'strokes':>10}{'similarity':>12}  metric")
        for mode in MODES:
            seconds, drawing = median_time(functools.partial(strokes.load, photo, mode), runs)
            metric = strokes.metric_for(mode)
            score = strokes.similarity(drawing, photo, metric=metric).score
            print(f"{mode:<12}{seconds:>10.3f}{len(drawing):>10d}{score:>12.3f}  {metric}")


def _compare(name: str, drawings: list[Drawing]) -> None:
    """Order each drawing with strokes.order and vpype; print medians and the ratio."""
    med = statistics.median
    ours_t, ours_r, vp_t, vp_r, before = [], [], [], [], []
    strokes.order(drawings[0])  # warm-up, untimed
    for drawing in drawings:
        t0 = time.perf_counter()
        ordered, report = strokes.order(drawing)
        ours_t.append(time.perf_counter() - t0)
        # quality asserted, as vpype's own benchmark does for linesort
        assert len(ordered) == len(drawing)
        assert report.travel_after <= report.travel_before
        before.append(report.travel_before)
        ours_r.append(report.travel_after)
        vp = vpype_linesort(drawing)
        if vp is not None:
            vp_r.append(vp[0])
            vp_t.append(vp[1])
    print(f"\nordering {name}: {len(drawings[0])} strokes, median of {len(drawings)} runs")
    print(f"{'':<22}{'time [s]':>10}{'travel [m]':>12}")
    print(f"{'given order':<22}{'':>10}{med(before):>12.3f}")
    print(f"{'strokes.order':<22}{med(ours_t):>10.3f}{med(ours_r):>12.3f}")
    if vp_r:
        print(f"{'vpype linesort -t':<22}{med(vp_t):>10.3f}{med(vp_r):>12.3f}")
        ratios = [a / b for a, b in zip(ours_r, vp_r, strict=True)]
        print(
            f"travel ratio strokes.order / vpype: median {med(ratios):.3f}, max {max(ratios):.3f}"
        )
    else:
        print("vpype not installed (pip install vpype) - no comparison")


def bench_order(runs: int, count: int) -> None:
    _compare("random segments", [random_segments(count, seed) for seed in range(runs)])


def bench_order_photo(runs: int) -> None:
    """Order the (shuffled) hatch strokes of the photo: a structured, realistic case."""
    with tempfile.TemporaryDirectory() as tmp:
        drawing = strokes.load(photo_1024(Path(tmp)), "hatch", width=1e-3, max_length=0.05)
    rng = np.random.default_rng(0)
    shuffled = []
    for _ in range(runs):
        order = rng.permutation(len(drawing))
        shuffled.append(drawing.with_strokes(drawing.strokes[i] for i in order))
    _compare("photo hatch (shuffled)", shuffled)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per figure (median)")
    parser.add_argument("--strokes", type=int, default=5000, help="strokes to order")
    parser.add_argument("--quick", action="store_true", help="3 runs instead of --runs")
    args = parser.parse_args(argv)
    runs = 3 if args.quick else args.runs
    bench_modes(runs)
    bench_order(runs, args.strokes)
    bench_order_photo(runs)


if __name__ == "__main__":
    main()
