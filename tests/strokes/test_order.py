"""Ordering: never drops, duplicates or lengthens; keeps layers; beats the given order."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import strokes
from strokes import Drawing, Stroke


def _key(s: Stroke) -> tuple:
    """Identity of a stroke up to painting direction."""
    pts = np.asarray(s.points)
    fwd, bwd = pts.tobytes(), pts[::-1].copy().tobytes()
    return ("open", min(fwd, bwd), s.width, s.color, s.layer)


def _random_drawing(
    seed: int, count: int, layers: int = 1, closed_share: float = 0.2, grouped: bool = False
) -> Drawing:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        start = rng.uniform(0.01, 0.2, 2)
        pts = start + np.cumsum(rng.normal(0, 0.01, (int(rng.integers(2, 6)), 2)), axis=0)
        if rng.random() < closed_share:
            pts = np.vstack([pts, pts[:1]])
        layer = int(rng.integers(0, layers))
        width = float(rng.choice([1e-3, 2e-3]))
        out.append(Stroke(pts, width, ["#000000", "#ff0000", "#00ff00"][layer % 3], layer))
    if grouped:  # layers in order, then one run per (colour, width)
        out.sort(key=lambda s: (s.layer, s.color, s.width))
    return Drawing(0.3, 0.3, tuple(out))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    count=st.integers(0, 60),
    layers=st.integers(1, 3),
    start=st.none() | st.tuples(st.floats(0, 0.3), st.floats(0, 0.3)),
    reverse=st.booleans(),
    grouped=st.booleans(),
)
def test_order_properties(
    seed: int, count: int, layers: int, start, reverse: bool, grouped: bool
) -> None:
    drawing = _random_drawing(seed, count, layers, grouped=grouped)
    ordered, report = strokes.order(drawing, start=start, reverse=reverse, time_budget=0.2)

    # same strokes: none dropped, none duplicated (closed loops may start elsewhere)
    def ident(s: Stroke) -> tuple:
        if s.closed:
            ring = np.asarray(s.points[:-1])
            return ("loop", len(ring), round(float(np.sum(ring)), 9), s.width, s.color, s.layer)
        return _key(s)

    assert sorted(map(ident, ordered)) == sorted(map(ident, drawing))
    assert report.strokes == len(drawing) == len(ordered)
    # travel never increases (given grouped input), and the report tells the truth
    if grouped:
        assert report.travel_after <= report.travel_before + 1e-12
    assert report.travel_after == pytest.approx(ordered.travel_length(start), abs=1e-12)
    assert report.travel_before == pytest.approx(drawing.travel_length(start), abs=1e-12)
    # layers stay in increasing order
    assert [s.layer for s in ordered] == sorted(s.layer for s in ordered)
    if not reverse:
        assert report.reversed == 0
        given = {np.asarray(t.points).tobytes() for t in drawing}
        assert all(np.asarray(s.points).tobytes() in given for s in ordered if not s.closed)
    assert ordered.size == drawing.size


def test_order_groups_colour_within_a_layer() -> None:
    drawing = _random_drawing(1, 80, layers=1)
    mixed = drawing.with_strokes(
        s if i % 2 else Stroke(s.points, 3e-3, "#0000ff", 0) for i, s in enumerate(drawing)
    )
    ordered, report = strokes.order(mixed)
    runs = [s.color for s in ordered]
    changes = sum(a != b for a, b in zip(runs[:-1], runs[1:], strict=True))
    assert changes == report.groups - 1 == 1


def test_order_does_not_group_widths() -> None:
    """A width is a press depth, not a brush: strokes of one colour in alternating widths
    along a row are painted in one sweep (grouping by width made two sweeps, the second
    back over the whole row)."""
    row = tuple(
        Stroke([[0.01 + 0.01 * i, 0.05], [0.015 + 0.01 * i, 0.05]], (1e-3, 2e-3)[i % 2])
        for i in range(20)
    )
    ordered, report = strokes.order(Drawing(0.3, 0.1, row))
    assert report.groups == 1
    assert report.travel_after == pytest.approx(19 * 0.005, rel=1e-6)


def test_order_improves_a_lot_on_a_shuffled_grid() -> None:
    rng = np.random.default_rng(0)
    segments = [
        Stroke([[x, y], [x + 0.005, y]], 1e-3)
        for x in np.arange(0.01, 0.2, 0.01)
        for y in np.arange(0.01, 0.2, 0.01)
    ]
    rng.shuffle(segments)
    drawing = Drawing(0.3, 0.3, tuple(segments))
    ordered, report = strokes.order(drawing)
    assert report.travel_after < 0.06 * report.travel_before
    # lower bound: each of the n - 1 hops is at least 5 mm on this grid
    assert report.travel_after < 1.3 * (len(segments) - 1) * 0.005


def test_order_flips_strokes_when_that_helps() -> None:
    a = Stroke([[0.0, 0.0], [0.1, 0.0]], 1e-3)
    b = Stroke([[0.2, 0.0], [0.1001, 0.0]], 1e-3)  # best painted backwards
    ordered, report = strokes.order(Drawing(0.3, 0.3, (a, b)))
    assert report.travel_after == pytest.approx(1e-4)
    assert report.reversed == 1


def test_closed_loops_start_near_their_neighbours() -> None:
    square = Stroke([[0.1, 0.1], [0.2, 0.1], [0.2, 0.2], [0.1, 0.2], [0.1, 0.1]], 1e-3)
    before = Stroke([[0.25, 0.21], [0.21, 0.21]], 1e-3)
    ordered, report = strokes.order(Drawing(0.3, 0.3, (before, square)), reverse=False)
    assert ordered.strokes[1].points[0] == pytest.approx([0.2, 0.2])
    assert ordered.strokes[1].closed


def test_order_empty_and_single() -> None:
    empty = Drawing(0.1, 0.1)
    assert strokes.order(empty)[0] == empty
    one = Drawing(0.1, 0.1, (Stroke([[0, 0], [0.01, 0]], 1e-3),))
    ordered, report = strokes.order(one)
    assert ordered == one and report.travel_after == 0.0
