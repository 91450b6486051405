"""The compiled TOPP-RA pass (planner.retime_pass) against its references: pinocchio for the
dynamics and kinematics, scipy/toppra for the splines, toppra's TOPPRA for the path velocity.

Tolerances: dynamics and kinematics 1e-10 (round-off of the same equations); splines 1e-12
relative; path velocity ``sd`` 1e-6 of the piece's largest ``sd`` where both solve the same
problem on the same grid (toppra's seidel LP and the exact interval ends here differ by
round-off; at a pinched controllable set a tie-break may move one gridpoint by more, so
the largest deviation is also bounded, by 1e-3).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
import toppra

import planner.retime as rt
from planner import retime_pass as rp
from planner.retime import RetimeSettings, SegmentRetimingError, plan_pieces, retime
from planner.types import JointPlan
from robot.model import RobotModel
from tests.planner.test_retime import _wave_plan


@pytest.fixture(scope="module")
def wave() -> tuple[JointPlan, RobotModel]:
    return _wave_plan()


def test_path_dynamics_and_kinematics_match_pinocchio(wave: tuple) -> None:
    _, robot = wave
    rng = np.random.default_rng(3)
    n = 50
    q = rng.uniform(robot.q_min, robot.q_max, (n, 6))
    qs, qss = rng.normal(size=(n, 6)), 3.0 * rng.normal(size=(n, 6))
    tables = rp.tables_for(robot)
    p, ps, pss, a, b, c = rp.path_dynamics(tables, q, qs, qss)
    P, PS, PSS = rt._tcp_kinematics(robot, q, qs, qss)  # pinocchio frame kinematics
    m, d = robot.model, robot.data
    z = np.zeros(6)
    C = np.array([pin.rnea(m, d, q[i], z, z) for i in range(n)])
    A = np.array([pin.rnea(m, d, q[i], z, qs[i]) for i in range(n)]) - C
    B = np.array([pin.rnea(m, d, q[i], qs[i], qss[i]) for i in range(n)]) - C
    for ours, ref in ((p, P), (ps, PS), (pss, PSS), (a, A), (b, B), (c, C)):
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10)
    tau = np.array([pin.rnea(m, d, q[i], qs[i], qss[i]) for i in range(n)])
    np.testing.assert_allclose(rp.inverse_dynamics(tables, q, qs, qss), tau, atol=1e-10)
    np.testing.assert_allclose(rp.tcp_positions(tables, q), P, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 4, 7, 300])
def test_spline_equals_toppras(n: int) -> None:
    rng = np.random.default_rng(n)
    x = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-4, 0.1, n - 1))))  # uneven knots
    y = rng.normal(size=(n, 6))
    ours, ref = rt._Spline(x, y), toppra.SplineInterpolator(x, y)
    s = np.linspace(0.0, x[-1], 777)
    for order in (0, 1, 2):
        scale = max(float(np.abs(ref(s, order)).max()), 1.0)
        np.testing.assert_allclose(ours(s, order), ref(s, order), rtol=0, atol=1e-12 * scale)


def _single_round(monkeypatch: pytest.MonkeyPatch) -> None:
    """No refinement: both solvers solve the first grid only (the same problem)."""
    monkeypatch.setattr(rt, "_REFINE_ROUNDS", 0)
    monkeypatch.setattr(rt, "logger", rt.logging.getLogger("quiet"))


@pytest.mark.parametrize("torque_scale", [1.0, 0.3])
def test_compiled_pass_gives_toppras_path_velocity(
    wave: tuple, monkeypatch: pytest.MonkeyPatch, torque_scale: float
) -> None:
    # Every piece of a plan (paint, lift-off, travel, touch-down; TCP speed, TCP and joint
    # acceleration, torque), the same grid and constraints, toppra's TOPPRA against ours.
    plan, robot = wave
    settings = RetimeSettings(torque_scale=torque_scale, workers=1)
    _single_round(monkeypatch)
    pieces = plan_pieces(plan, robot, settings)
    common, _, _ = rt.segment_constraints(robot, settings)
    ref = [rt.retime_piece(p, plan, robot, replace(settings, solver="seidel"), common)
           for p in pieces]  # fmt: skip
    ours = rt.retime_pieces(pieces, plan, robot, settings)
    _, _, tau_lim = settings.limits(robot)
    worst_torque = 0.0
    for a, b in zip(ours, ref, strict=True):
        if b.path is None:
            assert a.path is None
            continue
        np.testing.assert_array_equal(a.grid, b.grid)
        scale = float(b.sd.max())
        err = np.abs(a.sd - b.sd) / scale
        assert np.median(err) < 1e-6 and err.max() < 1e-3
        # how close toppra's profile comes to a torque limit at the gridpoints
        q, qs, qss = b.path(b.grid), b.path(b.grid, 1), b.path(b.grid, 2)
        _, _, _, ta, tb, tc = rp.path_dynamics(rp.tables_for(robot), q, qs, qss)
        x = b.sd**2
        u = np.append(b.sdd, 0.0)
        worst_torque = max(worst_torque, float((np.abs(ta * u[:, None] + tb * x[:, None] + tc)
                                                / tau_lim).max()))  # fmt: skip
    if torque_scale < 1.0:
        assert worst_torque > 0.99  # the torque constraint binds: it was compared too
    np.testing.assert_allclose(
        sum(p.duration for p in ours), sum(p.duration for p in ref), rtol=1e-6
    )


def test_compiled_retime_matches_toppra(wave: tuple) -> None:
    plan, robot = wave
    ours = retime(plan, robot, RetimeSettings(solver="compiled"))
    ref = retime(plan, robot, RetimeSettings(workers=1, solver="seidel"))
    assert abs(ours.t[-1] - ref.t[-1]) <= 1e-6 * ref.t[-1]
    assert len(ours.t) == len(ref.t)
    np.testing.assert_allclose(ours.q, ref.q, atol=1e-5)  # rad: the same motion


@pytest.mark.parametrize("solver", ["compiled", "seidel"])
def test_infeasible_piece_is_named(wave: tuple, solver: str) -> None:
    # Gravity alone exceeds the torque limits: no parametrisation, the first piece is named.
    plan, robot = wave
    with pytest.raises(SegmentRetimingError, match=r"segment 0 \(.*\): TOPP-RA found no"):
        retime(plan, robot, RetimeSettings(torque_scale=0.01, solver=solver, workers=1))


def test_auto_solver_picks_by_plan_size(wave: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    # "auto" is toppra below COMPILED_MIN_PIECES pieces (no compile wait on small plans) and
    # the compiled pass from there on; explicit solvers are kept at any size.
    plan, robot = wave
    auto = RetimeSettings(workers=1)
    n = len(plan_pieces(plan, robot, auto))
    assert rt.solver_for(auto, rt.COMPILED_MIN_PIECES - 1) == "seidel"
    assert rt.solver_for(auto, rt.COMPILED_MIN_PIECES) == "compiled"
    assert rt.solver_for(replace(auto, solver="compiled"), 1) == "compiled"
    assert rt.solver_for(replace(auto, solver="seidel"), 10**6) == "seidel"
    for limit, solver in ((n + 1, "seidel"), (n, "compiled")):
        monkeypatch.setattr(rt, "COMPILED_MIN_PIECES", limit)
        ours = retime(plan, robot, auto)
        ref = retime(plan, robot, replace(auto, solver=solver))
        np.testing.assert_array_equal(ours.q, ref.q)  # the same solver ran: bit-equal


def test_topp_batch_solves_a_known_profile() -> None:
    # Independent check on a problem with a closed-form answer: q(s) = s e_1 (|q'| = 1,
    # q'' = 0), only |sdd| <= a and sd <= v: the bang-coast-bang profile
    # x(s) = min(2 a s, v^2, 2 a (L - s)), for three lengths solved in one call.
    a, v = 2.0, 1.5
    grids = [np.linspace(0.0, L, n) for L, n in ((0.3, 31), (2.0, 201), (5.0, 101))]
    off = np.concatenate(([0], np.cumsum([len(g) for g in grids])))
    s = np.concatenate(grids)
    G = len(s)
    qs = np.zeros((G, 6))
    qs[:, 0] = 1.0
    zero6, zero3 = np.zeros((G, 6)), np.zeros((G, 3))
    big = np.full(6, 1e9)
    a_lim = np.array([a, *big[:5]])
    x, status = rp.topp_batch(off, s, qs, zero6, (zero6, zero6, zero6), (zero3, zero3),
                              np.full(G, v**2), a_lim, big, 1.0)  # fmt: skip
    assert (status == -1).all()
    for k, g in enumerate(grids):
        exact = np.minimum(np.minimum(2 * a * g, v**2), 2 * a * (g[-1] - g))
        np.testing.assert_allclose(x[off[k] : off[k + 1]], exact, atol=1e-9)


def test_screened_cutting_equals_the_per_piece_cutting(wave: tuple) -> None:
    # plan_pieces' batched first check (screen_pieces) only clears pieces the exact check
    # would not cut: the same pieces, the same waypoints, the same splines (to round-off).
    from benchmarks.bench_retime import plan_from_strokes, robot_for
    from robot.cell import default_cell

    cell = default_cell()
    corners = plan_from_strokes(
        robot_for(cell), cell, [np.array([[0.10, 0.15], [0.12, 0.05], [0.20, 0.06]])]
    )
    zigzag = plan_from_strokes(  # (moving touch-downs: pieces cut again at depth 1)
        robot_for(cell), cell, [np.array([[0.10 + 0.004 * i, 0.10 + 0.003 * (i % 2)]
                                          for i in range(12)])]
    )  # fmt: skip
    for plan, touchdown in ((wave[0], "rest"), (corners, "rest"), (zigzag, "moving")):
        settings = RetimeSettings(touchdown=touchdown)
        exact = plan_pieces(plan, wave[1], settings, screen=False)
        screened = plan_pieces(plan, wave[1], settings)
        assert len(exact) == len(screened)
        # in path order (the cutting goes level by level): each piece starts where the
        # one before ends, and they cover the plan's waypoints from its start to its end
        for a, b in zip(screened[:-1], screened[1:], strict=True):
            np.testing.assert_array_equal(a.q[-1], b.q[0])
        np.testing.assert_array_equal(screened[0].q[0], plan.segments[0].q[0])
        np.testing.assert_array_equal(screened[-1].q[-1], plan.segments[-1].q[-1])
        moving = 0
        for a, b in zip(exact, screened, strict=True):
            for name in ("q", "tcp", "press", "owner"):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert a.spline is not None and b.spline is not None
            np.testing.assert_array_equal(a.spline[1], b.spline[1])
            if a.spline[0] is not None:
                ca, cb = a.spline[0].cspl.c, b.spline[0].cspl.c
                np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-12 * np.abs(ca).max())
                moving += 1
        assert moving > 0


def test_refined_grids_equal_the_per_piece_rule() -> None:
    # The batched refinement step against the per-piece rule it replaces: per item, the
    # intervals above the limit and their neighbours, if longer than _MIN_STEP, quartered,
    # the new grid np.union1d of the old one and those points; old points keep their index.
    rng = np.random.default_rng(5)
    grids = [np.sort(rng.uniform(0.0, 1.0, n)) for n in (2, 5, 40, 3, 17, 9)]
    grids[4][5] = grids[4][4] + 1e-7  # an interval too short to split
    off = np.concatenate(([0], np.cumsum([len(g) for g in grids])))
    s = np.concatenate(grids)
    pid = np.repeat(np.arange(len(grids)), [len(g) for g in grids])
    ratio = np.where(rng.uniform(size=len(s)) < 0.2, 1.5, 0.5)
    ratio[off[1:] - 1] = 0.0  # (a piece's last entry)
    ratio[off[4] + 4] = 2.0
    ratio[off[3] : off[4]] = 0.5  # an item that needs nothing
    refined = rt._refined_grids(s, pid, off, ratio)
    assert refined is not None
    s_new, pid_new, src = refined
    f = np.array([0.25, 0.5, 0.75])
    for j, grid in enumerate(grids):
        r = ratio[off[j] : off[j + 1] - 1]
        bad = np.flatnonzero(r > 1.0 + rt._LIMIT_SLACK)
        bad = np.unique(np.clip(np.concatenate((bad - 1, bad, bad + 1)), 0, len(grid) - 2))
        bad = bad[np.diff(grid)[bad] > rt._MIN_STEP]
        mine = s_new[pid_new == j]
        if len(bad) == 0:
            assert len(mine) == 0
            continue
        ref = np.union1d(grid, (grid[bad, None] + f * np.diff(grid)[bad, None]).ravel())
        np.testing.assert_array_equal(mine, ref)
        k = src[pid_new == j]
        old = k >= 0
        np.testing.assert_array_equal(s[k[old]], mine[old])
        assert old.sum() == len(grid)
    assert rt._refined_grids(s, pid, off, np.zeros(len(s))) is None


def test_refinement_reusing_point_data_equals_recomputing_it(wave: tuple) -> None:
    # retime_pieces computes only the new gridpoints of a refined grid: the same profiles,
    # bit for bit, as computing every gridpoint again; and batched over all pieces as one
    # piece at a time.
    plan, robot = wave
    settings = RetimeSettings(workers=1, solver="compiled")
    pieces = plan_pieces(plan, robot, settings)
    stats: dict[str, float] = {}
    reused = rt.retime_pieces(pieces, plan, robot, settings, stats)
    assert stats["rounds"] > 1
    again = rt.retime_pieces(pieces, plan, robot, settings, reuse=False)
    single = [rt.retime_pieces([p], plan, robot, settings)[0] for p in pieces]
    for a, b, c in zip(reused, again, single, strict=True):
        for name in ("grid", "sd", "sdd", "ts"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            np.testing.assert_array_equal(getattr(a, name), getattr(c, name))


def test_tables_follow_the_model_not_its_id() -> None:
    # tables_for caches per model object; a model freed and another allocated (often at the
    # same address) must get its own tables (a stale entry gave a heavier payload's robot
    # the old masses, and the torque rows were wrong).
    for mass in (0.2, 1.5, 0.7, 2.0):
        robot = RobotModel(payload_mass=mass)
        got = rp.tables_for(robot)
        np.testing.assert_array_equal(got.mass, rp.RobotTables.of(robot).mass)
        del robot


@pytest.mark.parametrize("per_waypoint", [1.0, 0.0])
def test_spread_grids_equal_the_per_piece_spread(per_waypoint: float) -> None:
    # The batched first grids (retime_pass.spread_grids) against GridPolicy.spread and
    # _with_extra, one piece at a time: bit-equal (the same operations).
    rng = np.random.default_rng(11)
    policy = rt.GridPolicy(per_waypoint=per_waypoint)
    settings = RetimeSettings(grid=policy)
    knots, rhos, extras = [], [], []
    for n in (2, 3, 9, 60, 200, 5):
        kn = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-4, 0.05, n - 1))))
        knots.append(kn)
        rhos.append(rng.uniform(1.0, 3e3, n - 1))
    knots.append(np.array([0.0, 1e-3, 1.0]))  # a spread point 5e-9 before the knot 1e-3
    rhos.append(np.array([1e3, (3.0 - 2e-5) / (1.0 - 1e-3)]))
    for kn in knots:
        e = rng.uniform(-0.01, kn[-1] + 0.01, rng.integers(0, 4))
        if len(kn) == 60:  # one right on a knot, one within the gap tolerance of another
            e = np.concatenate((e, [kn[7], kn[20] + 1e-9]))
        extras.append(e)
    knot_off = np.concatenate(([0], np.cumsum([len(k) for k in knots]))).astype(np.int64)
    extra_off = np.concatenate(([0], np.cumsum([len(e) for e in extras]))).astype(np.int64)
    all_knots = np.concatenate(knots)
    ds = np.concatenate([np.diff(k) for k in knots])
    weight = np.maximum(np.concatenate(rhos), per_waypoint / ds) * ds
    grids, off = rp.spread_grids(
        all_knots, knot_off, weight, per_waypoint > 0, policy.min_intervals,
        policy.max_intervals, np.concatenate(extras), extra_off, rt._EXTRA_GAP,
    )  # fmt: skip
    for j, (kn, rho, e) in enumerate(zip(knots, rhos, extras, strict=True)):
        ref = rt._with_extra(settings, policy.spread(kn, np.diff(kn), rho), e)
        np.testing.assert_array_equal(grids[off[j] : off[j + 1]], ref)


@pytest.mark.parametrize("touchdown", ["rest", "moving"])
def test_batched_sampling_equals_the_per_profile_loop(
    wave: tuple, monkeypatch: pytest.MonkeyPatch, touchdown: str
) -> None:
    # sample_profiles' batched spans and stroke labels (time_at_batch, press_batch)
    # against its per-profile loop (_time_at, SegmentProfile.pressed): bit-equal.
    plan, robot = wave
    settings = RetimeSettings(workers=1, solver="compiled", touchdown=touchdown)
    batched = retime(plan, robot, settings)
    monkeypatch.setattr(
        rt, "_batched_spans_and_labels", lambda profiles, *a: ([], np.zeros(len(profiles), bool))
    )
    looped = retime(plan, robot, settings)
    for name in ("t", "q", "qd", "qdd", "tau", "stroke"):
        np.testing.assert_array_equal(getattr(batched, name), getattr(looped, name))
    assert batched.segments == looped.segments
    assert (batched.stroke >= 0).any() and (batched.stroke < 0).any()


def test_segment_cumsum_equals_numpys_per_segment() -> None:
    # The times of all profiles in one pass: per segment [0, cumsum(steps)], bit-equal.
    rng = np.random.default_rng(2)
    sizes = [2, 1, 7, 300, 3]
    steps = [rng.uniform(1e-4, 1.0, n - 1) for n in sizes]
    off = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    x = np.concatenate([np.append(st, rng.uniform()) for st in steps])[:-1]  # (+ a junk gap)
    out = rp.segment_cumsum(x, off)
    for j, st in enumerate(steps):
        np.testing.assert_array_equal(
            out[off[j] : off[j + 1]], np.concatenate(([0.0], np.cumsum(st)))
        )


def test_all_piece_parts_equal_the_per_piece_set_up(wave: tuple) -> None:
    # The pieces' set-up for the compiled pass, all at once, against _piece_parts per piece.
    plan, robot = wave
    pieces = plan_pieces(plan, robot, RetimeSettings())
    static = rt.Piece(np.repeat(pieces[0].q[:1], 3, axis=0), pieces[0].tcp[:3],
                      pieces[0].press[:3], pieces[0].owner[:2])  # fmt: skip
    pieces = [*pieces, replace(static, spline=rt.joint_path(static.q))]
    batched = rt._all_piece_parts(pieces, plan)
    for piece, got in zip(pieces, batched, strict=True):
        ref = rt._piece_parts(piece, plan)
        assert (got[0].kind, got[0].stroke) == (ref[0].kind, ref[0].stroke)
        for f in ("q", "tcp", "press"):
            np.testing.assert_array_equal(getattr(got[0], f), getattr(ref[0], f))
        assert got[1] is ref[1]
        for a, b in zip(got[2:6], ref[2:6], strict=True):
            np.testing.assert_array_equal(a, b)
        assert (got[6] is None) == (ref[6] is None)
    assert batched[-1][1] is None and batched[-1][6] is not None


def test_segments_that_do_not_meet_are_named(wave: tuple) -> None:
    # The junction check (all junctions at once): the first gap above junction_tol.
    plan, robot = wave
    segs = list(plan.segments)
    for k in (2, len(segs) - 1):
        moved = list(segs)
        g = moved[k]
        moved[k] = type(g)(g.kind, g.stroke, g.q + 0.01, g.tcp, g.press)
        bad = replace(plan, segments=tuple(moved))
        with pytest.raises(
            SegmentRetimingError, match=rf"segment {k} .*rad away from where segment {k - 1}"
        ):
            retime(bad, robot, RetimeSettings(workers=1))


def test_blend_cuts_of_many_pieces_equal_the_per_piece_check(wave: tuple) -> None:
    # The cutting's blend check over many pieces at once against _blend_cuts per piece, on
    # the first pieces of plans whose splines stray (moving touch-downs, a zigzag), and the
    # spline evaluation it uses against scipy's (bit-equal: the same arithmetic).
    from benchmarks.bench_retime import plan_from_strokes, robot_for
    from robot.cell import default_cell

    cell = default_cell()
    zigzag = plan_from_strokes(
        robot_for(cell), cell, [np.array([[0.10 + 0.004 * i, 0.10 + 0.003 * (i % 2)]
                                          for i in range(12)])]
    )  # fmt: skip
    robot = wave[1]
    n_cuts = 0
    for plan in (wave[0], zigzag):
        settings = RetimeSettings(touchdown="moving", blend_tolerance=2e-5)
        whole = rt._concat(plan)
        parts = rt._split(whole, rt._hard_cuts(whole, plan, settings))
        parts = [replace(p, spline=rt.joint_path(p.q)) for p in parts]
        many = rt._blend_cuts_many(parts, plan, robot, settings)
        for piece, cuts in zip(parts, many, strict=True):
            np.testing.assert_array_equal(cuts, rt._blend_cuts(piece, plan, robot, settings))
            n_cuts += len(cuts)
            path, knots, _ = piece.spline  # type: ignore[misc]
            if path is None:
                continue
            s = np.concatenate((knots, 0.5 * (knots[:-1] + knots[1:]), [knots[-1] * 0.3]))
            koff = np.array([0, len(knots)], dtype=np.int64)
            coef = np.ascontiguousarray(np.transpose(path.coef, (1, 0, 2)))
            ours = rp.ppoly_eval(np.zeros(len(s), dtype=np.int64), s, koff, knots, coef)
            np.testing.assert_array_equal(ours, path(s))
    assert n_cuts > 0


def test_a_first_grid_has_no_sliver_next_to_a_knot() -> None:
    # A spread point 5e-9 rad before a waypoint knot (one 6 mm lift-off of the 1,906-stroke
    # painting had one 8.8e-9 away) left toppra an interval whose constraints had no
    # feasible set ("not controllable"); such points are dropped, the knot stays.
    policy = rt.GridPolicy(per_waypoint=1.0)
    kn = np.array([0.0, 1e-3, 1.0])
    grid = policy.spread(kn, np.diff(kn), np.array([1e3, (3.0 - 2e-5) / (1.0 - 1e-3)]))
    assert np.diff(grid).min() > rp.GRID_MIN_GAP
    assert 1e-3 in grid and grid[0] == 0.0 and grid[-1] == 1.0
