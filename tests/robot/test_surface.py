"""The canvas surface model: heights, gradients, points on it, and its cell-file tables."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from robot.calibration import surface_table
from robot.calibration_file import parse_brush_model, parse_calibration
from robot.cell import default_cell, easel_cell
from robot.cell_file import cell_from_dict, default_cell_toml, load_cell
from robot.errors import ConfigError
from robot.surface import (
    MAX_HEIGHT,
    CanvasSurface,
    canvas_points,
    heights_above,
    monomials,
)

W, H = 0.297, 0.210


def _surface(rng: np.random.Generator, degree: int = 3, scale: float = 1e-3) -> CanvasSurface:
    coef = tuple(float(c) for c in rng.normal(0.0, scale, len(monomials(degree))))
    return CanvasSurface(degree, coef, (0.0, W, 0.0, H))


def _inside(rng: np.random.Generator, n: int = 200) -> np.ndarray:
    return np.column_stack([rng.uniform(0.0, W, n), rng.uniform(0.0, H, n)])


def test_flat_points_are_the_plane_bit_for_bit() -> None:
    # What planner.path.plan.Planner.to_base computed before the surface existed.
    rng = np.random.default_rng(1)
    for T in (default_cell().base_T_canvas, easel_cell().base_T_canvas):
        xy = _inside(rng)
        for z in (-0.0021, 0.015, rng.uniform(-0.01, 0.01, len(xy))):
            local = np.column_stack([xy, np.broadcast_to(z, len(xy))])
            plane = local @ T[:3, :3].T + T[:3, 3]
            p = canvas_points(T, CanvasSurface(), xy, z)
            assert np.array_equal(p, plane)
            assert np.array_equal(heights_above(T, CanvasSurface(), p), (p - T[:3, 3]) @ T[:3, 2])


def test_points_on_a_surface_are_at_their_height_above_it() -> None:
    rng = np.random.default_rng(2)
    s = _surface(rng)
    T = easel_cell().base_T_canvas
    xy = _inside(rng)
    z = rng.uniform(-0.006, 0.015, len(xy))
    p = canvas_points(T, s, xy, z)
    np.testing.assert_allclose(heights_above(T, s, p), z, atol=1e-15)
    # Moved along the canvas normal only: the canvas (x, y) is unchanged.
    local = (p - T[:3, 3]) @ T[:3, :3]
    np.testing.assert_allclose(local[:, :2], xy, atol=1e-15)
    np.testing.assert_allclose(local[:, 2], z + s.height(xy), atol=1e-15)


def test_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(3)
    for degree in (1, 2, 3):
        s = _surface(rng, degree)
        xy = _inside(rng, 50) * 0.98 + 0.003  # clear of the clamped edges
        eps = 1e-7
        fd = np.column_stack(
            [
                (s.height(xy + [eps, 0]) - s.height(xy - [eps, 0])) / (2 * eps),
                (s.height(xy + [0, eps]) - s.height(xy - [0, eps])) / (2 * eps),
            ]
        )
        np.testing.assert_allclose(s.gradient(xy), fd, rtol=1e-6, atol=1e-9)
        n = s.normal(xy)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
        g = s.gradient(xy)  # the normal is orthogonal to both tangents (1, 0, hx), (0, 1, hy)
        np.testing.assert_allclose(n[:, 0] + n[:, 2] * g[:, 0], 0.0, atol=1e-15)
        np.testing.assert_allclose(n[:, 1] + n[:, 2] * g[:, 1], 0.0, atol=1e-15)


def test_held_level_beyond_its_bounds() -> None:
    s = _surface(np.random.default_rng(4))
    edge = np.array([[W, 0.1], [0.1, 0.0]])
    beyond = np.array([[W + 0.05, 0.1], [0.1, -0.03]])
    np.testing.assert_array_equal(s.height(beyond), s.height(edge))
    g = s.gradient(beyond)
    assert g[0, 0] == 0.0 and g[1, 1] == 0.0


def test_the_monomials_are_complete_and_ordered() -> None:
    for d in range(4):
        m = monomials(d)
        assert len(m) == (d + 1) * (d + 2) // 2 == len(set(m))
        assert all(i + j <= d for i, j in m)
        assert [i + j for i, j in m] == sorted(i + j for i, j in m)
    assert monomials(2) == [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]


def _doc(surface: dict | None = None, **extra: object) -> dict:
    doc = tomllib.loads(default_cell_toml())
    if surface is not None:
        doc["surface"] = surface
    doc.update(extra)
    return doc


def test_a_surface_round_trips_through_the_cell_file(tmp_path: Path) -> None:
    s = CanvasSurface(2, (1e-4, 0.0, 0.0, 2e-3, -5e-4, 1e-3), (0.0, W, 0.0, H))
    cell = cell_from_dict(_doc(surface_table(s)), check_reach=False)
    assert cell.surface == s
    assert load_cell(None).surface.flat  # the default cell: flat


def _table(degree: object, coefficients: list, bounds: list | None = None, **extra: object) -> dict:
    """A ``[surface]`` table (bounds: the canvas's unless given)."""
    return {
        "degree": degree,
        "coefficients": coefficients,
        "bounds": bounds or [0, W, 0, H],
        **extra,
    }


@pytest.mark.parametrize(
    ("surface", "key", "says"),
    [
        (_table(2, [0.0] * 5), "coefficients", "6"),
        (_table(4, [0.0] * 15), "degree", "1..3"),
        (_table(1, [0.0, math.nan, 0.0]), "coefficients[1]", "number"),
        (_table(1, [0.02, 0.0, 0.0]), "coefficients", "20.0 mm"),
        (_table(2, [0, 0, 0, 0.009, 0, 0]), "coefficients", "deg"),
        (_table(1, [0.0, 0.0, 0.0], [0, 0.1, 0, H]), "bounds", "cover"),
        (_table(1, [0.0, 0.0, 0.0], [0, W, H, 0]), "bounds", "x0 < x1"),
        ({"degree": 1, "coefficients": [0.0, 0.0, 0.0]}, "bounds", "missing"),
        (_table(1, [0, 0, 0], tilt=1), "tilt", "unknown"),
        (_table(True, [0, 0, 0]), "degree", "integer"),
    ],
)
def test_a_bad_surface_table_names_its_key(surface: dict, key: str, says: str) -> None:
    with pytest.raises(ConfigError) as err:
        cell_from_dict(_doc(surface), check_reach=False)
    assert err.value.key == f"surface.{key}"
    assert says in str(err.value)


def test_plausible_heights_bound() -> None:
    # |h| up to MAX_HEIGHT passes, just beyond fails: the check is on the surface's extremes.
    ok = {"degree": 1, "coefficients": [0.99 * MAX_HEIGHT, 0, 0], "bounds": [0, W, 0, H]}
    cell_from_dict(_doc(ok), check_reach=False)
    bad = dict(ok, coefficients=[1.01 * MAX_HEIGHT, 0, 0])
    with pytest.raises(ConfigError, match="from the canvas plane"):
        cell_from_dict(_doc(bad), check_reach=False)


def test_brush_model_and_calibration_tables() -> None:
    m = parse_brush_model({"tip_width": 0.0012, "slope": 0.8, "max_depth": 0.006})
    assert (m.tip_width, m.slope, m.max_depth) == (0.0012, 0.8, 0.006)
    for bad, key in (
        ({"tip_width": 0.0, "slope": 0.8, "max_depth": 0.006}, "brush_model.tip_width"),
        ({"tip_width": 0.001, "slope": -1.0, "max_depth": 0.006}, "brush_model.slope"),
        ({"tip_width": 0.001, "slope": 1.0}, "brush_model.max_depth"),
        ({"tip_width": 0.001, "slope": 1.0, "max_depth": 0.05}, "brush_model.max_depth"),
    ):
        with pytest.raises(ConfigError) as err:
            parse_brush_model(bad)
        assert err.value.key == key
    rec = {"source": "p.csv", "sha256": "ab" * 32, "date": "2025-01-01T00:00:00+00:00", "points": 9}
    (r,) = parse_calibration({"canvas": rec})
    assert r.to_dict() == rec
    with pytest.raises(ConfigError, match="64 hex"):
        parse_calibration({"canvas": {**rec, "sha256": "xyz"}})
    with pytest.raises(ConfigError) as err:
        parse_calibration({"canvass": rec})
    assert err.value.key == "calibration.canvass"
