"""The paint sweep, small: paint mode on a few pictures and widths, every retimed piece
within its reference time and none stalled (``benchmarks.studies.paint_sweep`` runs the
large one)."""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import pytest

from benchmarks.studies.paint_sweep import skimage_picture, sweep_plan, synthetic_picture
from planner.path.plan import plan_drawing
from planner.pipeline import StrokeOptions, load_drawing
from planner.retime import RetimeSettings
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import default_cell

CASES = {
    "blobs_6mm": (synthetic_picture("blobs", 96), 0.006),
    "chelsea_3mm": (skimage_picture("chelsea"), 0.003),
    "ramp_4mm": (synthetic_picture("ramp", 64), 0.004),
}


@pytest.fixture(scope="module")
def plans() -> dict[str, JointPlan]:
    cell = default_cell()  # a 60 x 45 mm canvas: tens of strokes a case
    cell = replace(
        cell, canvas=replace(cell.canvas, width=0.06, height=0.045, origin=(0.30, 0.03, 0.005))
    )
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (picture, width) in CASES.items():
            drawing = load_drawing(
                picture(Path(tmp)), cell, StrokeOptions(mode="paint", width=width)
            )
            out[name] = plan_drawing(drawing, cell, PlanSettings())
    return out


@pytest.mark.parametrize("solver", ["compiled", "seidel"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_every_piece_within_its_reference(
    plans: dict[str, JointPlan], case: str, solver: str
) -> None:
    r = sweep_plan(plans[case], RetimeSettings(solver=solver))
    assert r["pieces"] >= 20
    assert r["stalls"] == 0
    assert r["defects"] == 0
    assert r["worst"] < 3.0, r  # (measured 1.17-1.29; the retiming refuses 10x)
