"""The compiled footprint sweep gives numpy's pixels, in the same order (bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

from strokes.footprint import paint_segments, sweep_pixels


@pytest.mark.parametrize("seed", range(4))
def test_compiled_sweep_equals_numpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(60):
        n = int(rng.integers(1, 30))
        shape = (int(rng.integers(5, 120)), int(rng.integers(5, 120)))
        # Paths partly off the canvas, short and long segments, constant or varying radius.
        uv = rng.uniform(-15, max(shape) + 15, (n, 2)) * rng.choice([1.0, 0.1])
        radius = rng.uniform(0.3, 6, n) if rng.random() < 0.5 else float(rng.uniform(0.3, 6))
        want = sweep_pixels(shape, uv, radius, compiled=False)
        got = sweep_pixels(shape, uv, radius, compiled=True)
        assert np.array_equal(got[0], want[0])
        assert np.array_equal(got[1], want[1])
        assert got[0].dtype == want[0].dtype


@pytest.mark.parametrize("compiled", [False, True])
def test_sweep_paints_a_disc(compiled: bool) -> None:
    """One point of radius 2 px at a pixel corner: the 12 pixels whose centres are within 2."""
    rows, cols = sweep_pixels((10, 10), np.array([[5.0, 5.0]]), 2.0, compiled)
    got = set(zip(rows.tolist(), cols.tolist(), strict=True))
    want = {
        (i, j)
        for i in range(10)
        for j in range(10)
        if (j + 0.5 - 5.0) ** 2 + (i + 0.5 - 5.0) ** 2 <= 4.0
    }
    assert got == want and len(want) == 12


@pytest.mark.parametrize("seed", range(3))
def test_painted_segments_cover_the_pixels_of_the_sweep(seed: int) -> None:
    """Many straight strokes painted at once cover, each, the pixels the sweep of the
    same two-point polyline covers; later strokes paint over earlier ones."""
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(20, 90)), int(rng.integers(20, 90)))
    n = 40
    a = rng.uniform(-10, max(shape) + 10, (n, 2))
    b = a + rng.normal(0, 12, (n, 2)) * rng.choice([1.0, 0.05], (n, 1))
    radius = rng.uniform(0.5, 5, n)
    got = np.zeros(shape + (1,))
    paint_segments(got, a, b, radius, np.arange(1, n + 1, dtype=float)[:, None])
    want = np.zeros(shape)
    for k in range(n):
        rows, cols = sweep_pixels(shape, np.array([a[k], b[k]]), radius[k])
        want[rows, cols] = k + 1
    assert np.array_equal(got[..., 0], want)
