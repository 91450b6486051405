"""``python -m benchmarks.studies.motion [--case NAME ...] [--cache DIR]``: motion quality
of the timing.

Per case, the same joint plan is retimed three times, side by side in one run: rest to
rest per segment (:func:`benchmarks.studies.timing_baselines.rest_to_rest`, the oldest
timing), ``before``
(the continuous timing as the previous round left it, :func:`before_settings`) and
continuous (the default). For each it prints

* ``cycle``: the trajectory's duration [s];
* ``bound``: a lower bound on any cycle over these strokes: painted length / paint speed
  (no ramps at all) plus, for each pair of consecutive paint segments, the rest-to-rest
  bang-bang time of the slowest joint from the end of one to the start of the next,
  ``T_j = d/v + v/a`` if ``d >= v^2/a`` else ``2 sqrt(d/a)`` (lifting and dipping free);
* ``ratio`` = cycle / bound;
* ``floor``: the bound plus what the timing's rules make necessary on these paths
  (:func:`rules_floor`: ramps at rests and true corners at the TCP acceleration, presses
  and releases through the paper, the ways through the paint of dips), and cycle / floor:
  how far the timing is from what its own rules allow;
* ``slow/stroke``: slow-downs per paint segment, runs of painting samples with TCP speed
  below 20 % of the paint speed that touch neither end of the segment (the ramps), and
  ``corners/stroke``: TCP turns above the stop angle (where a stop is expected);
* ``within10``: share of painting samples within 10 % of the paint speed, and
  ``smooth``: the same on the paint segments without a true corner (the issue's goal is
  stated on smooth strokes; ramps at both ends still count);
* time in each segment kind [s], and the retiming wall time [s].

``--cost`` adds, per case, the ``retime()`` wall of the default (the compiled solver,
:mod:`planner.retime.solvers.compiled`, in this process) and of toppra on the same problems
(``solver="seidel"``, its process pool, ``RetimeSettings.workers``), side by side;
and for ``before``, toppra and the default the cost model of :func:`cost_model`: problems
(paths), solves, gridpoints, CPU per path and the set-up per problem and cost per
gridpoint (fitted for toppra; totals per unit for the compiled pass, which solves all
pieces of a round in one call).

TCP speeds come from independent forward kinematics (the validator's DH chain) of the
sampled ``q``, differenced over the controller period. Plans are cached (pickled) in
``--cache`` so that repeated runs only retime.
"""

from __future__ import annotations

import argparse
import math
import pickle
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.studies.timing_baselines import rest_to_rest
from benchmarks.suite.cases import _bundled, _picture_case, _skimage
from planner.check import ValidationSettings, validate_plan
from planner.errors import RetimingError
from planner.path.plan import plan_drawing
from planner.pipeline import StrokeOptions
from planner.retime import RetimeSettings, plan_pieces, retime, workers_for
from planner.settings import PlanSettings
from planner.types import SEGMENT_KINDS, JointPlan, Trajectory
from robot import irb120
from robot.cell import default_cell
from robot.kinematics import fk_batch
from robot.model import RobotModel
from strokes.types import Drawing

#: Slow-down threshold, as a fraction of the paint speed.
SLOW = 0.2
#: Band around the paint speed counted as "at speed".
BAND = 0.1


@dataclass(frozen=True)
class MotionCase:
    name: str
    make: Callable[[Path], Drawing]


def _picture(source: Callable[[Path], Path], opts: StrokeOptions) -> Callable[[Path], Drawing]:
    make = _picture_case(source, opts)
    return lambda folder: make(folder)[0]


CASES = (
    MotionCase("line_art", _picture(_bundled("demo.png"), StrokeOptions())),
    MotionCase(
        "silhouette", _picture(_skimage("camera", 160, grey=True), StrokeOptions(mode="outline"))
    ),
    MotionCase("svg", _picture(_bundled("demo.svg"), StrokeOptions())),
    MotionCase("hatch", _picture(_skimage("camera", 160, grey=True), StrokeOptions(mode="hatch"))),
    MotionCase(
        "paint",
        _picture(_skimage("astronaut", 128), StrokeOptions(mode="paint", colors=3, width=0.006)),
    ),
    MotionCase(  # about 2,000 strokes: the retiming cost goal
        "paint_2000",
        _picture(_skimage("astronaut", 384), StrokeOptions(mode="paint", colors=4, width=0.003)),
    ),
)


def joint_plan(case: MotionCase, cache: Path | None) -> JointPlan:
    """The case's joint plan (pickled in ``cache`` when given)."""
    path = None if cache is None else cache / f"{case.name}.pkl"
    if path is not None and path.exists():
        with path.open("rb") as f:
            plan: JointPlan = pickle.load(f)
        return plan
    with tempfile.TemporaryDirectory() as tmp:
        drawing = case.make(Path(tmp))
    plan = plan_drawing(drawing, default_cell(), PlanSettings())
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            pickle.dump(plan, f)
    return plan


def bang_bang(d: np.ndarray, v: np.ndarray, a: np.ndarray) -> float:
    """Rest-to-rest time of the slowest joint over distances ``d`` (velocity ``v``, accel ``a``)."""
    d = np.abs(d)
    t = np.where(d >= v**2 / a, d / v + v / a, 2.0 * np.sqrt(d / a))
    return float(t.max())


def lower_bound(plan: JointPlan, settings: RetimeSettings) -> float:
    """Painted length / paint speed + bang-bang times between consecutive paint segments."""
    return sum(lower_bound_parts(plan, settings))


def lower_bound_parts(plan: JointPlan, settings: RetimeSettings) -> tuple[float, float]:
    """(painted length / paint speed, bang-bang air time) of :func:`lower_bound`."""
    v = irb120.VELOCITY_LIMITS * settings.velocity_scale
    a = irb120.ACCELERATION_LIMITS * settings.acceleration_scale
    paints = [s for s in plan.segments if s.kind == "paint"]
    length = sum(float(np.linalg.norm(np.diff(s.tcp, axis=0), axis=1).sum()) for s in paints)
    air = sum(
        bang_bang(b.q[0] - a_.q[-1], v, a) for a_, b in zip(paints[:-1], paints[1:], strict=True)
    )
    return length / settings.tcp_speed, air


def ramp_time(length: float, v: float, a0: float, a1: float) -> float:
    """Least time [s] over ``length`` [m] from rest to rest at speed <= ``v`` [m/s],
    accelerating at <= ``a0`` and braking at <= ``a1`` [m/s^2]: ``l/v + v/2a0 + v/2a1``
    when ``v`` is reached, else the triangle ``v_p (1/a0 + 1/a1)``, ``v_p^2 = 2 l a0 a1 /
    (a0 + a1)``."""
    if length >= v * v / (2 * a0) + v * v / (2 * a1):
        return length / v + v / (2 * a0) + v / (2 * a1)
    vp = math.sqrt(2 * length * a0 * a1 / (a0 + a1))
    return vp / a0 + vp / a1


def press_times(d: float, a: float, v_press: float, v_land: float) -> tuple[float, float]:
    """Least times [s] of a release (from rest ``d`` [m] below the paper up to it) and of a
    press (from the paper, met at <= ``v_land`` along the normal, down to rest ``d``
    below it), at normal acceleration <= ``a`` and speed <= ``v_press``."""

    def run(v0: float) -> float:  # from v0 to rest over d, at most v_press
        vp = min(v_press, math.sqrt(max(a * d + v0 * v0 / 2, v0 * v0)))
        cruise = d - (vp * vp - v0 * v0) / (2 * a) - vp * vp / (2 * a)
        return (vp - v0) / a + vp / a + max(cruise, 0.0) / vp

    release = (
        math.sqrt(2 * d / a)
        if d <= v_press**2 / (2 * a)
        else v_press / a + (d - v_press**2 / (2 * a)) / v_press
    )
    return release, run(min(v_land, v_press))


def normal_acceleration(q: np.ndarray, n: np.ndarray, flange_T_tcp: np.ndarray) -> float:
    """Largest TCP acceleration [m/s^2] along ``n`` from rest at ``q`` on the straight
    move along ``n`` with the tool's orientation held: ``min_i a_i / |dq_i/ds|``,
    ``dq/ds = J^-1 [n; 0]`` (the 6x6 Jacobian of TCP position and orientation, central
    differences of the DH chain, independent of the planner's model). At rest the joint
    accelerations are ``dq/ds s_ddot``: one axis binds first."""
    h = 1e-6
    qs = np.vstack([q + h * e for e in np.eye(6)] + [q - h * e for e in np.eye(6)])
    T = fk_batch(qs)[5] @ flange_T_tcp
    J = np.empty((6, 6))
    J[:3] = ((T[:6, :3, 3] - T[6:, :3, 3]) / (2 * h)).T
    for k in range(6):  # angular velocity from dR R^T (skew), base frame
        W = (T[k, :3, :3] - T[6 + k, :3, :3]) / (2 * h) @ T[k, :3, :3].T
        J[3:, k] = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    dq = np.linalg.solve(J, np.concatenate([n, np.zeros(3)]))
    return float(np.min(irb120.ACCELERATION_LIMITS / np.maximum(np.abs(dq), 1e-12)))


def rules_floor(plan: JointPlan, settings: RetimeSettings) -> dict[str, float]:
    """A lower bound on the cycle that also charges what the timing's own rules make
    necessary and :func:`lower_bound` leaves free (an upright brush over a level canvas,
    ``touchdown="rest"``; joint and torque limits ignored except where named):

    * paint: each run between rests (stroke ends, turns above ``stop_angle``) at
      :func:`ramp_time`, the along-path acceleration at a rest being ``tcp_acceleration /
      ||u||_inf`` (the limit is per axis, ``u`` the run's first or last chord direction);
    * between strokes: the release and the press (:func:`press_times`: straight along the
      normal below the paper, at the largest acceleration the joints allow along it at the
      stroke's end or start (:func:`normal_acceleration`), ``press_speed``, met at
      ``contact_speed``) plus the rest-to-rest
      bang-bang of axes 1, 4 and 6 (which that normal motion leaves at rest), or the
      bang-bang of all axes if longer;
    * a dip: each way at least the bang-bang to or from its bottom (a rest) and the way
      through ``dip_depth`` of paint and the ``contact_zone`` above it at ``contact_speed``.

    The path's curvature term (``q'' s_dot^2``) is neglected in the normal acceleration: a
    few per cent at press speeds.
    """
    v = irb120.VELOCITY_LIMITS * settings.velocity_scale
    a = irb120.ACCELERATION_LIMITS * settings.acceleration_scale
    T = plan.cell.base_T_canvas
    n, o = T[:3, 2], T[:3, 3]
    flange_T_tcp = plan.cell.brush.flange_T_tcp
    dip_depth = plan.settings.dip_depth
    segs = plan.segments
    paint_t = press_t = air_t = 0.0
    paints = [i for i, g in enumerate(segs) if g.kind == "paint"]
    for i in paints:
        tcp = segs[i].tcp
        d = np.diff(tcp, axis=0)
        ln = np.linalg.norm(d, axis=1)
        d, ln = d[ln > 1e-9], ln[ln > 1e-9]
        if len(d) == 0:
            continue
        u = d / ln[:, None]
        turn = np.flatnonzero(np.einsum("ij,ij->i", u[:-1], u[1:]) < math.cos(settings.stop_angle))
        for lo, hi in zip([0, *(turn + 1)], [*(turn + 1), len(d)], strict=True):
            a0 = settings.tcp_acceleration / np.abs(u[lo]).max()
            a1 = settings.tcp_acceleration / np.abs(u[hi - 1]).max()
            paint_t += ramp_time(float(ln[lo:hi].sum()), settings.tcp_speed, a0, a1)
    for i, j in zip(paints[:-1], paints[1:], strict=True):
        between = segs[i + 1 : j]
        qa, qb = segs[i].q[-1], segs[j].q[0]
        depth_a = -float((segs[i].tcp[-1] - o) @ n)
        depth_b = -float((segs[j].tcp[0] - o) @ n)
        release, _ = press_times(
            depth_a, normal_acceleration(qa, n, flange_T_tcp), settings.press_speed,
            settings.contact_speed,
        )  # fmt: skip
        _, press = press_times(
            depth_b, normal_acceleration(qb, n, flange_T_tcp), settings.press_speed,
            settings.contact_speed,
        )  # fmt: skip
        press_t += release + press
        bottoms = [g.q[-1] for g in between if g.kind == "dip" and g.tcp[-1, 2] < g.tcp[0, 2]]
        if not bottoms:
            lateral = bang_bang((qb - qa)[[0, 3, 5]], v[[0, 3, 5]], a[[0, 3, 5]])
            air_t += max(bang_bang(qb - qa, v, a) - release - press, lateral)
            continue
        wet = (dip_depth + settings.contact_zone) / settings.contact_speed
        stops = [qa, *bottoms, qb]
        for k, (x, y) in enumerate(zip(stops[:-1], stops[1:], strict=True)):
            leg = bang_bang(y - x, v, a)
            if k == 0:
                air_t += max(leg - release, wet)  # the release is charged above
            elif k == len(stops) - 2:
                air_t += max(leg - press, wet)
            else:
                air_t += max(leg, 2 * wet)
    total = paint_t + press_t + air_t
    return {"floor": total, "paint": paint_t, "press": press_t, "air": air_t}


def tcp_turns(tcp: np.ndarray, angle: float) -> int:
    """Interior waypoints where the TCP polyline turns by more than ``angle`` [rad]."""
    d = np.diff(tcp, axis=0)
    n = np.linalg.norm(d, axis=1)
    d = d[n > 1e-9] / n[n > 1e-9, None]
    if len(d) < 2:
        return 0
    return int(np.sum(np.einsum("ij,ij->i", d[:-1], d[1:]) < math.cos(angle)))


def motion_figures(
    plan: JointPlan, traj: Trajectory, settings: RetimeSettings, stop_angle: float
) -> dict[str, Any]:
    """The figures of the module docstring for one timed plan."""
    flange = fk_batch(traj.q)[5]
    tcp = (flange @ plan.cell.brush.flange_T_tcp)[:, :3, 3]
    dt = np.diff(traj.t)
    speed = np.zeros(len(traj.t))
    speed[1:-1] = np.linalg.norm(tcp[2:] - tcp[:-2], axis=1) / (dt[1:] + dt[:-1])
    v = settings.tcp_speed
    kinds = dict.fromkeys(SEGMENT_KINDS, 0.0)
    slow = 0
    strokes = 0
    painting: list[np.ndarray] = []
    smooth: list[np.ndarray] = []  # painting samples of segments without a true corner
    paints = iter([tcp_turns(s.tcp, stop_angle) == 0 for s in plan.segments if s.kind == "paint"])
    for timing in traj.segments:
        kinds[timing.kind] += timing.t_end - timing.t_start
        if timing.kind != "paint":
            continue
        strokes += 1
        is_smooth = next(paints)
        inside = (traj.t >= timing.t_start) & (traj.t <= timing.t_end) & (traj.stroke >= 0)
        sp = speed[inside][1:-1]
        if len(sp) == 0:
            continue
        painting.append(sp)
        if is_smooth:
            smooth.append(sp)
        low = sp < SLOW * v
        runs = np.flatnonzero(np.diff(np.concatenate(([0], low.astype(int), [0]))) == 1)
        ends = np.flatnonzero(np.diff(np.concatenate(([0], low.astype(int), [0]))) == -1)
        slow += int(sum(1 for a, b in zip(runs, ends, strict=True) if a > 0 and b < len(sp)))
    if next(paints, None) is not None:
        raise ValueError("the trajectory has fewer paint segments than the plan")
    all_sp = np.concatenate(painting) if painting else np.zeros(0)
    smooth_sp = np.concatenate(smooth) if smooth else np.zeros(0)
    corners = sum(tcp_turns(s.tcp, stop_angle) for s in plan.segments if s.kind == "paint")
    bound_paint, bound_air = lower_bound_parts(plan, settings)
    bound = bound_paint + bound_air
    floor = rules_floor(plan, settings)
    return {
        "floor": floor["floor"],
        "floor_parts": floor,
        "floor_ratio": traj.duration / floor["floor"],
        "cycle": traj.duration,
        "bound": bound,
        "bound_paint": bound_paint,
        "bound_air": bound_air,
        "ratio": traj.duration / bound,
        "strokes": strokes,
        "slow_per_stroke": slow / max(strokes, 1),
        "corners_per_stroke": corners / max(strokes, 1),
        "within10": float(np.mean(np.abs(all_sp - v) <= BAND * v)) if len(all_sp) else 0.0,
        "within10_smooth": (
            float(np.mean(np.abs(smooth_sp - v) <= BAND * v)) if len(smooth_sp) else 0.0
        ),
        "smooth_strokes": len(smooth),
        "time_per_kind": kinds,
    }


def cost_model(plan: JointPlan, robot: RobotModel, settings: RetimeSettings) -> dict[str, float]:
    """Retiming cost split into set-up per TOPP-RA problem (path) and work per gridpoint: a
    least-squares fit ``t = a + b n`` of each piece's CPU time (this process's, so other
    jobs on a shared machine do not count) against its final gridpoints; also the TOPP-RA
    solves (refinement re-solves included) and the gridpoints they solved over."""
    from planner.retime import build_problem, refine, solver_for
    from planner.retime.settings import kernels_compiled
    from planner.retime.solvers import solver

    t0 = time.process_time()
    pieces = plan_pieces(plan, robot, settings)
    t_cut = time.process_time() - t0
    name = solver_for(settings, len(pieces))
    if name == "compiled":
        return _compiled_cost(plan, robot, settings, pieces, t_cut)
    problem = build_problem(pieces, plan, robot, settings, kernels_compiled(settings, len(pieces)))
    solve = solver(name)
    solves = [0, 0]
    n, t = [], []
    for k in range(len(problem)):
        stats: dict[str, float] = {}
        t0 = time.process_time()
        (prof,) = refine.solve(problem, solve, np.array([k]), stats=stats)
        t.append(time.process_time() - t0)
        n.append(len(prof.grid))
        solves[0] += int(stats["solves"])
        solves[1] += int(stats["solved_gridpoints"])
    A = np.column_stack([np.ones(len(n)), n])
    (a, b), *_ = np.linalg.lstsq(A, np.array(t), rcond=None)
    return {
        "pieces": len(pieces), "gridpoints": float(sum(n)), "cut_s": t_cut,
        "solve_s": float(sum(t)), "per_path_ms": 1e3 * a, "per_gridpoint_us": 1e6 * b,
        "solves": solves[0], "solved_gridpoints": solves[1],
        "ms_per_path": 1e3 * float(sum(t)) / max(len(pieces), 1),
    }  # fmt: skip


def _compiled_cost(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings, pieces: list, t_cut: float
) -> dict[str, float]:
    """:func:`cost_model` of the compiled solver (``solver="compiled"``): it solves all pieces
    of a refinement round in one call, so there is no per-piece time to fit; the figures
    are the totals over the plan divided by the problems (paths) and by the gridpoints
    solved (refinement re-solves included). CPU of this process (all its threads)."""
    from planner.retime import retime_pieces

    stats: dict[str, float] = {}
    retime_pieces(pieces[:2], plan, robot, settings)  # load the compiled code first
    t0 = time.process_time()
    retime_pieces(pieces, plan, robot, settings, stats)
    t_solve = time.process_time() - t0
    return {
        "pieces": len(pieces), "gridpoints": stats["gridpoints"], "cut_s": t_cut,
        "solve_s": t_solve, "per_path_ms": 1e3 * t_solve / max(stats["problems"], 1),
        "per_gridpoint_us": 1e6 * t_solve / max(stats["solved_gridpoints"], 1),
        "solves": int(stats["solves"]), "solved_gridpoints": int(stats["solved_gridpoints"]),
        "ms_per_path": 1e3 * t_solve / max(len(pieces), 1),
    }  # fmt: skip


def before_settings(new: RetimeSettings) -> RetimeSettings:
    """The continuous timing with the previous round's choices, for side-by-side figures:
    the length and chord-error grid (``GridPolicy(interval=None)``), the contact crawl
    below the paper (``press_speed = contact_speed``), one process, and toppra's solver
    (``solver="seidel"``, per piece) instead of the compiled pass. The fixes (exact
    between-gridpoint check, zone ends as gridpoints, dips slow only near the paint) apply
    to both, so this is close to, not identical with, the previous round's timing."""
    return replace(
        new, grid=replace(new.grid, interval=None), press_speed=new.contact_speed, workers=1,
        solver="seidel",
    )  # fmt: skip


def _timed(fn: Callable[[], Trajectory], repeats: int) -> tuple[Trajectory, float]:
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    assert out is not None
    return out, statistics.median(times)


def _print_cost(
    case: MotionCase, plan: JointPlan, robot: RobotModel, new: RetimeSettings, repeats: int
) -> None:
    """The ``--cost`` lines of a case: both solvers' ``retime()`` wall side by side and the
    cost model of each (continuous timing only; rest to rest: benchmarks/micro/retime.py)."""
    before, serial = before_settings(new), replace(new, workers=1)
    toppra = replace(new, solver="seidel")  # the previous solver, same problems
    compiled = replace(new, solver="compiled")  # at any size ("auto" may pick toppra)
    _, wall_c = _timed(partial(retime, plan, robot, compiled), repeats)
    _, wall_t = _timed(partial(retime, plan, robot, toppra), repeats)
    procs = workers_for(toppra, len(plan_pieces(plan, robot, new)))
    print(
        f"{case.name:11} wall        retime() compiled pass {wall_c:.2f} s; toppra "
        f"({procs} processes) {wall_t:.2f} s: toppra / compiled {wall_t / wall_c:.1f}"
    )
    for label, settings in (
        ("before", before), ("toppra", replace(toppra, workers=1)),
        ("continuous", replace(serial, solver="compiled")),
    ):  # fmt: skip
        c = cost_model(plan, robot, settings)
        split = (
            f"or {c['per_gridpoint_us']:.2f} us a gridpoint solved (totals / counts)"
            if settings.solver == "compiled"
            else f"fit {c['per_path_ms']:.3f} ms a problem + "
            f"{c['per_gridpoint_us']:.2f} us a gridpoint"
        )
        print(
            f"{case.name:11} {label:11} cost (CPU): {c['pieces']} problems, "
            f"{c['solves']} solves over {c['solved_gridpoints']} gridpoints, "
            f"{c['gridpoints']:.0f} final; cutting {c['cut_s']:.2f} s, solving "
            f"{c['solve_s']:.2f} s = {c['ms_per_path']:.2f} ms a path; {split}"
        )
    sys.stdout.flush()


def run(
    names: list[str],
    cache: Path | None,
    repeats: int,
    speed: float | None,
    check: bool = True,
    cost: bool = False,
    only: tuple[str, ...] = (),
) -> int:
    robot = RobotModel(brush=default_cell().brush, payload_mass=default_cell().payload_mass)
    new = RetimeSettings() if speed is None else RetimeSettings(tcp_speed=speed)
    before = before_settings(new)
    failures = 0
    print(
        f"{'case':11} {'timing':11} {'cycle':>8} {'bound':>8} {'ratio':>6} {'slow/st':>7} "
        f"{'corn/st':>7} {'within10':>8} {'smooth':>6} {'retime s':>8}  time per kind [s]"
    )
    for case in CASES:
        if names and case.name not in names:
            continue
        plan = joint_plan(case, cache)
        timings = (
            ("rest2rest", rest_to_rest, new),
            ("before", retime, before),
            ("continuous", retime, new),
        )
        for label, timing, settings in timings:
            if only and label not in only:
                continue
            try:
                traj, wall = _timed(partial(timing, plan, robot, settings), repeats)
            except RetimingError as exc:
                if label == "continuous":
                    raise
                # A reference timing that cannot time these paths (the previous round's grid
                # with toppra: one 6 mm lift-off of paint_2000 "not controllable") is said,
                # and the default's figures still come.
                print(f"{case.name:11} {label:11} no timing: {exc}")
                continue
            f = motion_figures(plan, traj, settings, new.stop_angle)
            report = validate_plan(traj, plan, ValidationSettings()) if check else None
            if report is not None and not report.ok:
                failures += 1
                print("   INVALID:", "; ".join(str(v) for v in report.violations[:3]))
            kinds = " ".join(f"{k}={v:.1f}" for k, v in f["time_per_kind"].items() if v > 0)
            print(
                f"{case.name:11} {label:11} {f['cycle']:8.1f} {f['bound']:8.1f} "
                f"{f['ratio']:6.2f} {f['slow_per_stroke']:7.2f} {f['corners_per_stroke']:7.2f} "
                f"{f['within10']:8.1%} {f['within10_smooth']:6.1%} {wall:8.2f}  {kinds}  "
                f"({f['strokes']} strokes, {f['smooth_strokes']} smooth; "
                f"bound: paint {f['bound_paint']:.1f} + air {f['bound_air']:.1f})"
            )
            fp = f["floor_parts"]
            print(
                f"{'':11} {'':11} floor {f['floor']:.1f} s = paint {fp['paint']:.1f} + press "
                f"{fp['press']:.1f} + air {fp['air']:.1f}; cycle / floor {f['floor_ratio']:.2f}"
            )
            sys.stdout.flush()
        if cost:
            _print_cost(case, plan, robot, new, repeats)
    return failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.studies.motion", description=__doc__
    )
    parser.add_argument("--case", action="append", default=[], help="only these cases")
    parser.add_argument("--cache", type=Path, default=None, help="folder of pickled plans")
    parser.add_argument("--repeats", type=int, default=1, help="retiming runs (median wall)")
    parser.add_argument("--paint-speed", type=float, default=None, help="TCP paint speed [m/s]")
    parser.add_argument("--no-check", action="store_true", help="skip the validator")
    parser.add_argument("--cost", action="store_true", help="fit set-up and per-gridpoint cost")
    parser.add_argument(
        "--timing",
        action="append",
        default=[],
        choices=("rest2rest", "before", "continuous"),
        help="only these timings (default: all three)",
    )
    args = parser.parse_args(argv)
    failed = run(
        args.case,
        args.cache,
        args.repeats,
        args.paint_speed,
        not args.no_check,
        args.cost,
        tuple(args.timing),
    )
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
