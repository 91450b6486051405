"""The brush test sheet and its scan: registration, widths, the width model's fit."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.studies.calibration import TRUE_BRUSH, Photo, model_error, render_sheet
from planner.calibrate.brushfit import OUTLIER_FLOOR, fit_brush
from planner.calibrate.errors import CalibrationError
from planner.calibrate.scan import StrokeWidth, measure
from planner.calibrate.sheet import DEPTHS, MARK_STROKES, REPEATS, brush_sheet, sheet_drawing
from planner.settings import BrushModel

SHEET = brush_sheet(0.297, 0.210, TRUE_BRUSH.max_depth)
#: The planner's default brush thinks its widest mark is 7 mm; the scan looks 1.5x wider.
WIDEST = 1.5 * BrushModel().width_at_depth(0.006)


@pytest.fixture(scope="module")
def clean() -> np.ndarray:
    return render_sheet(SHEET, seed=1)


@pytest.fixture(scope="module")
def damaged() -> np.ndarray:
    return render_sheet(SHEET, missing=(4,), smudged=(9,), seed=2)


def test_the_sheet_layout() -> None:
    assert len(SHEET.strokes) == DEPTHS * REPEATS
    depths = sorted({round(s.depth, 12) for s in SHEET.strokes})
    assert len(depths) == DEPTHS and depths[-1] == pytest.approx(TRUE_BRUSH.max_depth)
    # Each depth in every row, in a different column each time.
    for d in depths:
        cols = {s.start[0] for s in SHEET.strokes if round(s.depth, 12) == d}
        assert len(cols) == REPEATS
    drawing = sheet_drawing(SHEET, BrushModel(), "#000000")
    assert len(drawing.strokes) == MARK_STROKES + len(SHEET.strokes)
    for s, st in zip(SHEET.strokes, drawing.strokes[MARK_STROKES:], strict=True):
        # The planner presses each stroke to its depth (widths through the same model).
        assert BrushModel().depth_for_width(st.width) == pytest.approx(s.depth, abs=1e-15)
    with pytest.raises(CalibrationError, match="too small"):
        brush_sheet(0.12, 0.09, 0.006)


def test_a_slanted_blurred_noisy_photo_gives_the_width_model_back(clean: np.ndarray) -> None:
    scan = measure(clean, SHEET, WIDEST)
    assert scan.key_error < 0.2e-3  # the key dash is where the crosses put it
    assert all(s.problem is None for s in scan.strokes)
    fit = fit_brush(scan.strokes, TRUE_BRUSH.max_depth)
    assert not fit.left_out
    assert model_error(fit.model) < 0.1e-3  # over the whole 0..6 mm range
    assert fit.rms < 0.05e-3


def test_a_missing_and_a_smudged_stroke_are_left_out_and_named(damaged: np.ndarray) -> None:
    scan = measure(damaged, SHEET, WIDEST)
    fit = fit_brush(scan.strokes, TRUE_BRUSH.max_depth)
    left = {i: reason for i, _, reason in fit.left_out}
    assert set(left) == {4, 9}
    assert "not found" in left[4] and "smudged" in left[9]
    assert fit.used == len(SHEET.strokes) - 2
    assert model_error(fit.model) < 0.1e-3


def test_an_upside_down_photo_is_registered_by_its_key(clean: np.ndarray) -> None:
    # The same sheet photographed turned half round: the crosses alone are symmetric.
    turned = render_sheet(SHEET, photo=Photo(corners=Photo().corners[2:] + Photo().corners[:2]))
    a = measure(clean, SHEET, WIDEST)
    b = measure(turned, SHEET, WIDEST)
    wa = np.array([s.width for s in a.strokes])
    wb = np.array([s.width for s in b.strokes])
    np.testing.assert_allclose(wa, wb, atol=0.06e-3)


def test_a_photo_without_the_sheet_is_refused() -> None:
    rng = np.random.default_rng(0)
    blank = np.clip(0.9 + rng.normal(0, 0.02, (900, 1200)), 0, 1)
    with pytest.raises(CalibrationError, match="registration crosses"):
        measure(blank, SHEET, WIDEST)
    with pytest.raises(CalibrationError, match="registration crosses"):
        measure(np.full((900, 1200), 0.8), SHEET, WIDEST)


def test_a_coarse_photo_is_refused() -> None:
    small = Photo(shape=(420, 560), corners=tuple((c / 4, r / 4) for c, r in Photo().corners))
    with pytest.raises(CalibrationError, match="a pixel"):
        measure(render_sheet(SHEET, photo=small), SHEET, WIDEST)


def _widths(model: BrushModel, noise: float = 0.0, seed: int = 0) -> list[StrokeWidth]:
    rng = np.random.default_rng(seed)
    return [
        StrokeWidth(i, s.depth, model.width_at_depth(s.depth) + rng.normal(0, noise), 0.0)
        for i, s in enumerate(SHEET.strokes)
    ]


def test_the_fit_is_least_squares_and_drops_an_outlier() -> None:
    measured = _widths(TRUE_BRUSH, noise=0.02e-3)
    fit = fit_brush(measured, TRUE_BRUSH.max_depth)
    d = np.array([m.depth for m in measured])
    w = np.array([m.width for m in measured])
    slope, tip = np.polyfit(d, w, 1)  # independent: numpy's polynomial fit
    assert fit.model.tip_width == pytest.approx(tip, abs=1e-12)
    assert fit.model.slope == pytest.approx(slope, abs=1e-9)
    bad = list(measured)
    bad[7] = StrokeWidth(7, bad[7].depth, float(bad[7].width) + 3 * OUTLIER_FLOOR, 0.0)
    fit = fit_brush(bad, TRUE_BRUSH.max_depth)
    assert [i for i, _, _ in fit.left_out] == [7] and "outlier" in fit.left_out[0][2]
    assert model_error(fit.model) < 0.02e-3


def test_too_few_strokes_or_a_brush_that_does_not_widen_are_refused() -> None:
    measured = _widths(TRUE_BRUSH)
    few = [
        m if m.index < 4 else StrokeWidth(m.index, m.depth, None, 0.0, "not found")
        for m in measured
    ]
    with pytest.raises(CalibrationError, match="only 4 of the sheet's 18"):
        fit_brush(few, TRUE_BRUSH.max_depth)
    shrinking = _widths(BrushModel(0.006, -0.5, 0.006))
    with pytest.raises(CalibrationError, match="do not fit a brush"):
        fit_brush(shrinking, TRUE_BRUSH.max_depth)
