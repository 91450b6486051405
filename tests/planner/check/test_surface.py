"""The validator against a calibrated surface: its own height map agrees with the planner's,
a painting that follows a bowed board passes on it and fails on the plane, and each
stroke's press depth is checked below the surface."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner.check import ValidationScene, validate
from planner.check.reader import WidthModel, read_width_model
from planner.check.surface import SurfaceMap
from planner.errors import PlanFormatError
from robot.cell import default_cell
from robot.surface import CanvasSurface, monomials
from tests.planner.check.test_validate import PRESS, WIDTH, Case, make_case

BOUNDS = (0.0, 0.297, 0.0, 0.210)
#: the default brush model (tip 1 mm, slope 1): WIDTH is painted at PRESS
MODEL = WidthModel(0.001, 1.0, 0.006)


def _bowed() -> CanvasSurface:
    """A board bowed by up to ~2 mm along its length, a little twisted (degree 2)."""
    c = np.zeros(len(monomials(2)))
    c[0], c[1], c[2], c[3], c[4] = 0.0015, 0.0004, -0.0002, -0.0020, 0.0003
    return CanvasSurface(2, tuple(c), BOUNDS)


@pytest.fixture(scope="module")
def bowed_case() -> Case:
    return make_case(cell=replace(default_cell(), surface=_bowed()))


@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_height_map_agrees_with_the_planners(degree: int, rng: np.random.Generator) -> None:
    c = tuple(rng.normal(0.0, 0.001, len(monomials(degree))))
    planner_surface = CanvasSurface(degree, c, BOUNDS)
    mine = SurfaceMap.from_coefficients(degree, c, BOUNDS)
    xy = rng.uniform([-0.05, -0.05], [0.35, 0.26], size=(500, 2))  # beyond the bounds too
    np.testing.assert_allclose(mine.height(xy), planner_surface.height(xy), atol=1e-15)


def test_a_painting_on_a_bowed_board_passes_on_it_and_fails_on_the_plane(
    bowed_case: Case,
) -> None:
    scene = bowed_case.scene
    assert not scene.surface.flat
    report = validate(bowed_case.trajectory, bowed_case.drawing, scene, width_model=MODEL)
    assert report.ok, report.violations[:3]
    assert report.max_depth_error < 1e-5
    flat = validate(
        bowed_case.trajectory,
        bowed_case.drawing,
        replace(scene, surface=SurfaceMap()),
        width_model=MODEL,
    )
    # on the plane, the strokes are painted too shallow and off the paper where it bows up
    assert "press_depth" in flat.kinds() and flat.kinds() & {"contact", "lifted"}


def test_press_depth_is_checked_per_stroke() -> None:
    case = make_case()
    assert validate(case.trajectory, case.drawing, case.scene, width_model=MODEL).ok
    # A brush whose marks are narrower asks for a deeper press than the one painted.
    deeper = WidthModel(MODEL.tip_width - 0.0005, 1.0, 0.006)
    report = validate(case.trajectory, case.drawing, case.scene, width_model=deeper)
    bad = [v for v in report.violations if v.kind == "press_depth"]
    assert [v.joint_or_pair for v in bad] == ["stroke 0", "stroke 1"]
    assert bad[0].value == pytest.approx(0.0005, abs=1e-5)
    assert report.max_depth_error == pytest.approx(0.0005, abs=1e-5)
    # Without a width model (strokes as bare polylines) the depth is not checked.
    polylines = [s.points for s in case.drawing.strokes]
    assert validate(case.trajectory, polylines, case.scene, width_model=deeper).ok


def test_plan_json_carries_the_surface_and_the_width_model(bowed_case: Case) -> None:
    from planner.io.export import plan_document

    doc = plan_document(bowed_case.trajectory, bowed_case.drawing, bowed_case.cell)
    scene = ValidationScene.from_plan(doc)
    xy = np.random.default_rng(1).uniform([0, 0], [0.297, 0.21], size=(50, 2))
    np.testing.assert_allclose(scene.surface.height(xy), _bowed().height(xy), atol=1e-15)
    doc["settings"] = {"plan": {"brush": {"tip_width": 0.001, "slope": 1.0, "max_depth": 0.006}}}
    assert read_width_model(doc) == MODEL
    assert MODEL.depth(WIDTH) == pytest.approx(PRESS)


@pytest.mark.parametrize(
    "table",
    [
        {"degree": 1, "coefficients": [0.0, 0.001], "bounds": list(BOUNDS)},  # count
        {"degree": 4, "coefficients": [0.0] * 15, "bounds": list(BOUNDS)},  # degree
        {"degree": 0, "coefficients": [float("nan")], "bounds": list(BOUNDS)},
        {"degree": 0, "coefficients": [0.0], "bounds": [0.2, 0.1, 0.0, 0.2]},  # not a rectangle
        {"degree": 0, "coefficients": [0.02], "bounds": list(BOUNDS)},  # 20 mm off the plane
        {"degree": True, "coefficients": [0.0], "bounds": list(BOUNDS)},
    ],
)
def test_a_malformed_surface_in_plan_json_is_refused(bowed_case: Case, table: dict) -> None:
    from planner.io.export import plan_document

    doc = plan_document(bowed_case.trajectory, bowed_case.drawing, bowed_case.cell)
    doc["cell"]["surface"] = table
    with pytest.raises(PlanFormatError, match="plan.json"):
        ValidationScene.from_plan(doc)


def test_a_malformed_width_model_is_refused() -> None:
    doc = {"settings": {"plan": {"brush": {"tip_width": 0.001, "slope": 0.0, "max_depth": 1}}}}
    with pytest.raises(PlanFormatError, match="width model"):
        read_width_model(doc)
    assert read_width_model({"settings": {}}) is None
