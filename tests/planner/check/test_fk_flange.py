"""The validator's FK: blocks and the flange-only frames change no bit."""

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
