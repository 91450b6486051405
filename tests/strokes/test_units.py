import math

import pytest

from strokes.errors import StrokesError, UnitsError
from strokes.units import parse_angle, parse_canvas, parse_length


@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("10mm", 0.01),
        ("1cm", 0.01),
        ("0.01m", 0.01),
        ("2in", 0.0508),
        (" 3.5 mm ", 0.0035),
        ("72pt", 0.0254),
        ("1e-3m", 0.001),
        ("-2mm", -0.002),
    ],
)
def test_parse_length(text: str, metres: float) -> None:
    assert parse_length(text) == pytest.approx(metres)


@pytest.mark.parametrize("text", ["10", "10furlong", "mm", "", "ten mm", "1..2mm", "nanmm"])
def test_parse_length_rejects(text: str) -> None:
    with pytest.raises(UnitsError) as info:
        parse_length(text)
    assert isinstance(info.value, StrokesError)
    assert info.value.text == text


def test_parse_length_default_unit() -> None:
    assert parse_length("10", default_unit="mm") == pytest.approx(0.01)


def test_parse_angle() -> None:
    assert parse_angle("45deg") == pytest.approx(math.pi / 4)
    assert parse_angle("90") == pytest.approx(math.pi / 2)
    assert parse_angle("1rad") == pytest.approx(1.0)
    assert parse_angle("0.5turn") == pytest.approx(math.pi)
    with pytest.raises(UnitsError):
        parse_angle("45grad")


@pytest.mark.parametrize(
    ("text", "size"),
    [
        ("A4", (0.297, 0.210)),
        ("a4", (0.297, 0.210)),
        ("A3", (0.420, 0.297)),
        ("A5", (0.210, 0.148)),
        ("A4P", (0.210, 0.297)),
        ("A4-portrait", (0.210, 0.297)),
        ("297x210mm", (0.297, 0.210)),
        ("0.3x0.2m", (0.3, 0.2)),
        ("30cmx20cm", (0.3, 0.2)),
        ("12in x 9in", (0.3048, 0.2286)),
    ],
)
def test_parse_canvas(text: str, size: tuple[float, float]) -> None:
    assert parse_canvas(text) == pytest.approx(size)


@pytest.mark.parametrize("text", ["A9", "297x210", "297x210furlong", "0x0.2m", "1x2x3mm", "big"])
def test_parse_canvas_rejects(text: str) -> None:
    with pytest.raises(UnitsError):
        parse_canvas(text)
