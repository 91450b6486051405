"""The bundled demo pictures stay small enough to plan quickly."""

from pathlib import Path

import pytest

import strokes

DATA = Path(__file__).resolve().parents[2] / "planner" / "data"


@pytest.mark.parametrize(
    ("name", "mode"), [("demo.png", "outline"), ("demo.png", "centerline"), ("demo.svg", None)]
)
def test_demo_has_10_to_40_strokes_on_a4(name: str, mode: str | None) -> None:
    drawing = strokes.load(DATA / name, mode, canvas=(0.297, 0.21))
    assert 10 <= len(drawing) <= 40
    ordered, report = strokes.order(drawing)
    assert report.travel_after < report.travel_before
    if name.endswith(".png"):
        assert strokes.similarity(ordered, DATA / name).score > 0.9
