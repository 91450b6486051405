import json
from pathlib import Path

import numpy as np
import pytest

import strokes
from strokes import Drawing, FormatError, Stroke
from strokes.io import read_strokes_json, write_strokes_json


def _drawing() -> Drawing:
    return Drawing(
        0.297,
        0.21,
        (
            Stroke(np.array([[0.01, 0.02], [0.1, 0.05], [0.2, 0.1]]), 0.002, "#FF0000", 1),
            Stroke([[0.05, 0.05], [0.06, 0.06]], 0.004, "#00f", 0),
        ),
    )


def test_stroke_is_immutable() -> None:
    points = np.array([[0.0, 0.0], [1.0, 1.0]])
    stroke = Stroke(points, 0.001)
    points[0, 0] = 5.0  # the stroke copied on the way in
    assert stroke.points[0, 0] == 0.0
    with pytest.raises(ValueError):
        stroke.points[0, 0] = 1.0
    with pytest.raises(AttributeError):
        stroke.width = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(points=[[0, 0]], width=1e-3),
        dict(points=[[0, 0], [1, np.nan]], width=1e-3),
        dict(points=[[0, 0], [1, 1]], width=0.0),
        dict(points=[[0, 0], [1, 1]], width=1e-3, color="red"),
        dict(points=[[0, 0], [1, 1]], width=1e-3, layer=-1),
    ],
)
def test_stroke_validates(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        Stroke(**kwargs)


def test_stroke_properties() -> None:
    s = Stroke([[0, 0], [3, 4], [3, 0], [0, 0]], 1e-3)
    assert s.length == pytest.approx(12.0)
    assert s.closed
    assert s.reversed().points[0].tolist() == [0, 0]
    assert s.reversed().points[1].tolist() == [3, 0]
    assert s == Stroke([[0, 0], [3, 4], [3, 0], [0, 0]], 1e-3)
    assert len({s, s.with_points(s.points)}) == 1


def test_drawing_palette_and_colours_normalised() -> None:
    d = _drawing()
    assert d.strokes[0].color == "#ff0000"
    assert d.palette == ("#0000ff", "#ff0000")  # layer order
    assert d.layers == (0, 1)


def test_json_round_trip(tmp_path: Path) -> None:
    d = _drawing()
    text = d.to_json()
    data = json.loads(text)
    assert data["format"] == "paintplan.strokes/1"
    assert data["canvas"] == {"width": 0.297, "height": 0.21}
    assert [s["index"] for s in data["strokes"]] == [0, 1]
    assert set(data["strokes"][0]) == {"index", "points", "width", "color", "layer"}
    assert Drawing.from_json(text) == d
    path = write_strokes_json(d, tmp_path / "strokes.json")
    assert read_strokes_json(path) == d
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_from_json_orders_by_index_and_accepts_flat_canvas() -> None:
    data = _drawing().to_dict()
    data["strokes"].reverse()
    data["width"], data["height"] = data.pop("canvas").values()
    assert Drawing.from_dict(data) == _drawing()


_HEAD = '{"format": "paintplan.strokes/1", "canvas": {"width": 1, "height": 1}, "strokes": '
_LINE = '"points": [[0, 0], [1, 1]], "width": 1'


@pytest.mark.parametrize(
    "text",
    [
        "not json",
        "[]",
        '{"format": "other"}',
        '{"format": "paintplan.strokes/1"}',
        _HEAD + '[{"points": [[0, 0]], "width": 1}]}',
        _HEAD + "[{" + '"index": 0, ' + _LINE + "}, {" + '"index": 0, ' + _LINE + "}]}",
        _HEAD + '"nope"}',
    ],
)
def test_from_json_rejects(text: str) -> None:
    with pytest.raises(FormatError):
        Drawing.from_json(text)


def test_read_missing_file(tmp_path: Path) -> None:
    with pytest.raises(strokes.InputError):
        read_strokes_json(tmp_path / "missing.json")


def test_travel_length() -> None:
    d = Drawing(1, 1, (Stroke([[0, 0], [1, 0]], 0.1), Stroke([[1, 1], [0, 1]], 0.1)))
    assert d.travel_length() == pytest.approx(1.0)
    assert d.travel_length(start=(0, -1)) == pytest.approx(2.0)
    assert d.paint_length() == pytest.approx(2.0)
