"""The validator's FK and capsules: blocks and the flange-only frames change no bit."""

from __future__ import annotations

import numpy as np
import pytest

from planner.check.fk import fk_batch, fk_flange
from robot.model import RobotModel
from tests.conftest import random_q


@pytest.mark.parametrize("block", [1, 7, 4096])
def test_fk_flange_equals_fk_batch_bitwise(
    robot: RobotModel, rng: np.random.Generator, block: int
) -> None:
    q = random_q(rng, robot, 1000)
    q[::50] = 0.0  # exact angles too (cos 0, sin 0)
    want = fk_batch(q)[5]
    got = fk_flange(q, block)
    assert got.shape == want.shape
    assert np.array_equal(got, want)


@pytest.mark.parametrize("block", [1, 5, 64])
def test_fk_batch_does_not_depend_on_its_block(
    robot: RobotModel, rng: np.random.Generator, block: int
) -> None:
    """Every frame, every sample: blocks of any size give the one-block frames bit for bit."""
    q = random_q(rng, robot, 300)
    assert np.array_equal(fk_batch(q, block), fk_batch(q, len(q)))


def test_fk_flange_of_no_samples() -> None:
    assert fk_flange(np.zeros((0, 6))).shape == (0, 4, 4)


def test_capsules_of_equals_moving_capsules_bitwise(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    """Blockwise capsules (the forked clearance check's) are those of the full frames, and
    give the same clearances."""
    from planner.check.geometry import capsules_of, clearances, moving_capsules
    from planner.check.scene import ValidationScene
    from robot.cell import default_cell

    scene = ValidationScene.from_cell(default_cell())
    q = random_q(rng, robot, 200)
    frames = fk_batch(q)
    want = moving_capsules(frames, scene)
    got = capsules_of(q, scene, block=7)
    assert got.keys() == want.keys()
    for name, (p0, p1, r) in want.items():
        assert np.array_equal(got[name][0], p0), name
        assert np.array_equal(got[name][1], p1), name
        assert got[name][2] == r
    names, dists = clearances(frames, scene, 0.01)
    names2, dists2 = clearances(None, scene, 0.01, caps=got)
    assert names == names2
    assert all(np.array_equal(a, b) for a, b in zip(dists, dists2, strict=True))
