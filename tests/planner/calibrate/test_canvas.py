"""Fitting the canvas to touched points: the pose, the surface, and what is refused."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from benchmarks.studies.calibration import (
    NOISE,
    bowed,
    grid,
    points_csv,
    pose_error,
    touch,
    true_pose,
)
from planner.calibrate.canvas import (
    CanvasPoints,
    centred_terms,
    fit_canvas,
    read_points,
    rigid_fit,
    surface_degree,
)
from planner.calibrate.errors import CalibrationError
from robot.surface import basis, canvas_points

W, H = 0.297, 0.210
T = true_pose()


def _points(xy: np.ndarray, base: np.ndarray) -> CanvasPoints:
    return CanvasPoints(xy, base, tuple(range(2, len(xy) + 2)))


def _abb_user_frame(x1: np.ndarray, x2: np.ndarray, y1: np.ndarray) -> np.ndarray:
    """ABB's 3-point user frame: origin X1, x toward X2, y in the plane toward Y1."""
    x = (x2 - x1) / np.linalg.norm(x2 - x1)
    y = (y1 - x1) - ((y1 - x1) @ x) * x
    y /= np.linalg.norm(y)
    F = np.eye(4)
    F[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    F[:3, 3] = x1
    return F


def test_three_points_give_the_pose_exactly_as_abb_user_frame() -> None:
    xy = np.array([[0.0, 0.0], [W, 0.0], [0.0, H]])
    base = touch(T, xy, noise=0.0)
    fit = fit_canvas(_points(xy, base), W, H)
    d, a = pose_error(fit.base_T_canvas, T)
    assert d < 1e-12 and a < 1e-9
    np.testing.assert_allclose(fit.base_T_canvas, _abb_user_frame(*base), atol=1e-12)
    assert np.abs(fit.residuals).max() < 1e-12
    assert any("three points" in n for n in fit.notes)  # said: nothing checks them


@pytest.mark.parametrize(("nx", "ny"), [(3, 3), (4, 4), (5, 3)])
def test_noisy_points_give_the_pose_back(nx: int, ny: int) -> None:
    # 0.05 mm of noise per axis on every touched point; 20 seeded trials each.
    xy = grid(W, H, nx, ny)
    for seed in range(20):
        base = touch(T, xy, noise=NOISE, rng=np.random.default_rng(seed))
        fit = fit_canvas(_points(xy, base), W, H)
        d, a = pose_error(fit.base_T_canvas, T)
        assert d <= 1e-4 and a <= 0.05, (seed, d, a)
        # A flat board: the plane, or a surface of the noise's size at most.
        assert fit.surface.extremes()[0] < 0.15e-3


def test_the_rigid_fit_is_the_least_squares_optimum() -> None:
    # Independent check: a generic nonlinear least squares over rotation vector and origin.
    rng = np.random.default_rng(7)
    xy = grid(W, H, 3, 2)
    base = touch(T, xy, noise=3 * NOISE, rng=rng)
    local = np.column_stack([xy, np.zeros(len(xy))])

    def res(p: np.ndarray) -> np.ndarray:
        R = Rotation.from_rotvec(p[:3]).as_matrix()
        return (local @ R.T + p[3:] - base).ravel()

    p0 = np.concatenate([Rotation.from_matrix(T[:3, :3]).as_rotvec() * 0.9, T[:3, 3] + 0.01])
    sol = least_squares(res, p0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    F = rigid_fit(local, base)
    np.testing.assert_allclose(F[:3, :3], Rotation.from_rotvec(sol.x[:3]).as_matrix(), atol=1e-9)
    np.testing.assert_allclose(F[:3, 3], sol.x[3:], atol=1e-9)


def test_a_bowed_board_is_fitted_to_its_true_surface() -> None:
    h = bowed(W, H)
    xy = grid(W, H, 4, 4)
    base = touch(T, xy, h, rng=np.random.default_rng(0))
    fit = fit_canvas(_points(xy, base), W, H)
    assert fit.surface.degree >= 2
    # The fitted surface points against the true ones, all over the canvas, along the normal.
    g = grid(W, H, 30, 21, inset=0.0)
    p = canvas_points(fit.base_T_canvas, fit.surface, g, 0.0)
    local = (p - T[:3, 3]) @ T[:3, :3]
    assert float(np.abs(local[:, 2] - h(local[:, :2])).max()) < 0.15e-3
    # The surface's mean and tilt over the canvas are the pose's: |h| stays near the bow's
    # (3.67 mm from its mean plane at the corners).
    assert fit.surface.extremes()[0] < 3.8e-3
    assert float(np.abs(fit.normal).max()) < 0.25e-3


def test_noise_free_surface_in_the_model_is_recovered_exactly() -> None:
    # A surface of the model's own form (the centred cubic terms over the canvas, whose mean
    # plane is the pose's): pose and surface come back to rounding.
    coef = np.array([2e-3, -1e-3, 0.8e-3, 0.5e-3, 0.0, -0.3e-3, 0.2e-3])
    full = centred_terms(3) @ coef

    def h(xy: np.ndarray) -> np.ndarray:
        return basis((2 * xy[:, 0] - W) / W, (2 * xy[:, 1] - H) / H, 3) @ full

    xy = grid(W, H, 5, 4, inset=0.0)
    fit = fit_canvas(_points(xy, touch(T, xy, h, noise=0.0)), W, H)
    assert fit.surface.degree == 3
    np.testing.assert_allclose(fit.base_T_canvas, T, atol=1e-12)
    np.testing.assert_allclose(fit.surface.coefficients, full, atol=1e-12)
    assert np.abs(fit.residuals).max() < 1e-12


def test_centred_terms_have_no_mean_and_no_tilt_over_the_square() -> None:
    u, v = np.meshgrid(np.linspace(-1, 1, 401), np.linspace(-1, 1, 401))
    A = basis(u.ravel(), v.ravel(), 3) @ centred_terms(3)
    wts = np.outer(*(2 * [np.r_[0.5, np.ones(399), 0.5]])).ravel()  # trapezoid weights
    for col in A.T:
        for f in (np.ones_like(u.ravel()), u.ravel(), v.ravel()):
            assert abs(float(np.sum(wts * col * f)) / wts.sum()) < 1e-5


def test_leave_one_out_error_matches_refits() -> None:
    # PRESS from the hat matrix against refitting without each point (independent).
    rng = np.random.default_rng(5)
    xy = grid(W, H, 4, 4) + rng.normal(0, 0.003, (16, 2))
    heights = bowed(W, H)(xy) + rng.normal(0, 5e-5, 16)
    bounds = (0.0, W, 0.0, H)
    choice = surface_degree(xy, heights, bounds)
    u, v = (2 * xy[:, 0] - W) / W, (2 * xy[:, 1] - H) / H
    for degree, loo in choice.loo.items():
        A = basis(u, v, degree)
        errs = []
        for k in range(len(xy)):
            keep = np.arange(len(xy)) != k
            c = np.linalg.lstsq(A[keep], heights[keep], rcond=None)[0]
            errs.append(heights[k] - A[k] @ c)
        assert loo == pytest.approx(float(np.sqrt(np.mean(np.square(errs)))), rel=1e-9)
    assert choice.degree == min(choice.loo, key=choice.loo.__getitem__)
    assert choice.degree >= 2  # the bow is seen


def _refused(xy: np.ndarray, base: np.ndarray, match: str) -> str:
    with pytest.raises(CalibrationError, match=match) as err:
        fit_canvas(_points(xy, base), W, H)
    return str(err.value)


def test_collinear_points_are_refused() -> None:
    xy = np.array([[0.0, 0.0], [0.1, 0.001], [0.2, 0.0], [0.297, 0.002]])
    _refused(xy, touch(T, xy, noise=0.0), "collinear")


def test_wrong_units_are_refused() -> None:
    xy = grid(W, H, 2, 2)
    _refused(xy / 10.0, touch(T, xy, noise=0.0), "both must be in mm")  # canvas in cm


def test_a_mirrored_canvas_is_refused() -> None:
    # y reversed, or x and y swapped: a rigid fit would turn the board over.
    xy = grid(W, H, 3, 2)
    base = touch(T, xy, noise=0.0)
    _refused(xy * [1.0, -1.0] + [0.0, H], base, "facing away")
    _refused(xy[:, ::-1], base, "facing away")


def test_a_mistyped_point_is_named() -> None:
    xy = grid(W, H, 3, 3)
    base = touch(T, xy, rng=np.random.default_rng(1))
    base[4] += [0.0, 0.002, 0.0]  # a digit off: 2 mm
    msg = _refused(xy, base, "mistyped")
    assert "line 6" in msg  # the fifth point, on the file's sixth line


def test_a_bowed_board_with_few_points_asks_for_more() -> None:
    xy = grid(W, H, 3, 2)
    _refused(xy, touch(T, xy, bowed(W, H), noise=0.0), "nine or more points")


def test_points_in_one_corner_fit_no_surface_and_say_so() -> None:
    xy = grid(0.12, 0.08, 3, 3)
    fit = fit_canvas(_points(xy, touch(T, xy, noise=NOISE)), W, H)
    assert fit.surface.flat
    assert any("span" in n for n in fit.notes)


def test_reading_a_points_file(tmp_path: Path) -> None:
    xy = grid(W, H, 2, 2)
    text = points_csv(xy, touch(T, xy, noise=0.0))
    lines = text.splitlines()
    p = tmp_path / "p.csv"
    # Columns in another order, a comment and a blank line: fine.
    cols = lines[0].split(",")
    order = [4, 0, 3, 1, 2]
    body = [",".join(line.split(",")[i] for i in order) for line in lines[1:]]
    p.write_text(",".join(cols[i] for i in order) + "\n# touched 2025\n\n" + "\n".join(body))
    pts = read_points(p)
    np.testing.assert_allclose(pts.xy, xy, atol=1e-9)
    assert pts.lines == (4, 5, 6, 7)
    bad = {
        "header must be": lines[0].replace("base_z_mm", "z"),
        "not a number": lines[0] + "\n1,2,3,4,x\n" + "\n".join(lines[1:]),
        "at least three": "\n".join(lines[:3]),
        "not a length": lines[0] + "\n1,2,3,4,inf\n" + "\n".join(lines[1:]),
        "4 values": lines[0] + "\n1,2,3,4\n" + "\n".join(lines[1:]),
    }
    for says, content in bad.items():
        p.write_text(content)
        with pytest.raises(CalibrationError, match=says):
            read_points(p)
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError, match="UTF-8"):
        read_points(p)
    with pytest.raises(CalibrationError, match="cannot read"):
        read_points(tmp_path / "missing.csv")


def test_every_ordering_of_the_points_gives_the_same_fit() -> None:
    xy = grid(W, H, 2, 2)
    base = touch(T, xy, rng=np.random.default_rng(2))
    ref = fit_canvas(_points(xy, base), W, H).base_T_canvas
    for perm in itertools.permutations(range(4)):
        idx = list(perm)
        F = fit_canvas(_points(xy[idx], base[idx]), W, H).base_T_canvas
        np.testing.assert_allclose(F, ref, atol=1e-12)
    assert math.isfinite(float(ref.sum()))
