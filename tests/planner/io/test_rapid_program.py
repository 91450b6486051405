"""The Cartesian RAPID program read back: targets on the strokes, confdata, tool load,
module bounds, and a hand-edited robtarget caught by ``paintplan check``."""

from __future__ import annotations

import math
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planner.check import validate, validate_files
from planner.cli.main import main
from planner.io.export import write_plan_folder
from planner.io.rapid_program import (
    ProgramOptions,
    RapidMove,
    cartesian_moves,
    confdata,
    read_program,
    tool_load,
    write_cartesian_program,
)
from planner.io.restart_program import Proc, pack_procs
from planner.path.restart import plan_restarts
from planner.types import SegmentTiming, Trajectory
from tests.planner.check.test_validate import Case, make_case

TOL = 1e-4  # the case's tracking tolerance [m]


@pytest.fixture(scope="module")
def case() -> Case:
    return make_case()


@pytest.fixture(scope="module")
def plan_dir(case: Case, tmp_path_factory: pytest.TempPathFactory) -> Path:
    report = validate(case.trajectory, case.drawing, case.scene)
    out = tmp_path_factory.mktemp("cartesian") / "plan"
    return write_plan_folder(out, case.trajectory, case.drawing, case.cell, report=report)


def _paint_moves(plan_dir: Path, case: Case) -> list[RapidMove]:
    moves = read_program(plan_dir).moves
    return [m for m in moves if m.pose is not None and case.trajectory.stroke[m.sample] >= 0]


def _polyline_distance(p: np.ndarray, pts: np.ndarray) -> float:
    a, d = pts[:-1], np.diff(pts, axis=0)
    u = np.clip(np.sum((p - a) * d, axis=1) / np.sum(d * d, axis=1), 0, 1)
    return float(np.min(np.linalg.norm(a + u[:, None] * d - p, axis=1)))


def test_painting_robtargets_lie_on_their_strokes(case: Case, plan_dir: Path) -> None:
    moves = _paint_moves(plan_dir, case)
    assert len(moves) >= 4 and {m.instr for m in moves} == {"MoveL"}
    assert {m.speed for m in moves} >= {"vPaint"}
    for m in moves:
        s = case.drawing.strokes[int(case.trajectory.stroke[m.sample])]
        assert _polyline_distance(m.pose[:2, 3], s.points) <= TOL, m.name
        assert m.pose[2, 3] <= 1e-6  # pressed: at or below the canvas surface
        tool_z = m.pose[:3, 2]
        assert math.degrees(math.acos(-tool_z[2])) < 5.0  # brush along canvas -z
    # Between consecutive paint targets the samples stay within half the tolerance of the
    # chord (what the thinning promises; the controller's zPaint zone is that radius too).
    from robot.kinematics import fk_batch

    T = np.linalg.inv(case.cell.base_T_canvas) @ fk_batch(case.trajectory.q)[5]
    p = (T @ case.cell.brush.flange_T_tcp)[:, :3, 3]
    prog = read_program(plan_dir).moves
    pairs = [(m.sample, n.sample) for m, n in zip(prog[:-1], prog[1:], strict=True)]
    pairs = [(a, b) for (a, b), n in zip(pairs, prog[1:], strict=True) if n.speed == "vPaint"]
    assert pairs
    for a, b in pairs:
        d = p[b] - p[a]
        x = p[a + 1 : b] - p[a]
        u = np.clip(x @ d / max(d @ d, 1e-30), 0, 1)
        assert np.all(np.linalg.norm(x - u[:, None] * d, axis=1) <= 0.5 * TOL + 1e-12)


def test_landing_at_vcontact_pressing_at_vpress(case: Case, plan_dir: Path) -> None:
    """Approach and retreat: the paper crossing is a target; a move with both ends pressed
    into the paper runs at vPress, one with an end above it at vContact."""
    from planner.io.rapid_program import _PAPER
    from robot.kinematics import fk_batch

    traj = case.trajectory
    T = np.linalg.inv(case.cell.base_T_canvas) @ fk_batch(np.round(traj.q, 9))[5]
    z = (T @ case.cell.brush.flange_T_tcp)[:, 2, 3]
    kind = np.full(len(traj), "", dtype=object)
    for seg in traj.segments:
        a, b = np.searchsorted(traj.t, [seg.t_start, seg.t_end])
        kind[a + 1 : b + 1] = seg.kind
    moves = read_program(plan_dir).moves
    assert "CONST speeddata vPress :=" in (plan_dir / "program.mod").read_text()
    speeds, crossings = set(), 0
    for prev, m in zip(moves[:-1], moves[1:], strict=True):
        if m.pose is None or kind[m.sample] not in ("approach", "retreat"):
            continue
        pressed = max(z[prev.sample], z[m.sample]) <= _PAPER
        assert m.speed == ("vPress" if pressed else "vContact"), m.name
        speeds.add(m.speed)
        # a target at the crossing: pressed, its predecessor above (approach) or v.v.
        crossings += (z[m.sample] <= _PAPER) != (z[prev.sample] <= _PAPER)
    assert speeds == {"vPress", "vContact"}
    assert crossings >= 2


def test_confdata_is_the_quadrants_of_axes_1_4_6(case: Case, plan_dir: Path) -> None:
    moves = [m for m in read_program(plan_dir).moves if m.conf is not None]
    assert moves
    for m in moves:
        q = case.trajectory.q[m.sample]
        quad = [math.floor(round(q[i], 9) / (math.pi / 2)) for i in (0, 3, 5)]
        assert list(m.conf[:3]) == quad, m.name
        assert (m.conf[3] & 1) == (q[4] < 0)


def test_cfx_at_known_poses() -> None:
    q = np.zeros((4, 6))
    q[1, 4] = -0.5  # wrist flipped: axis 5 negative
    q[2, 0] = math.pi  # facing backwards, wrist still in front of axis 1 in the arm's frame
    q[3, 1] = -1.5  # leaning far back: wrist centre behind axis 1
    q[3, 2] = 1.0
    cf = confdata(q)
    assert cf[0].tolist() == [0, 0, 0, 0]
    assert cf[1, 3] == 1
    assert cf[2].tolist() == [2, 0, 0, 0]
    assert cf[3, 3] & 4


def test_tool_load_is_the_cells(case: Case, tmp_path: Path) -> None:
    cell = replace(case.cell, payload_mass=0.25)
    colors = [st.color for st in case.drawing.strokes]
    restarts = plan_restarts(case.trajectory, cell, colors)
    write_cartesian_program(tmp_path, case.trajectory, cell, restarts=restarts)
    data = read_program(tmp_path).data
    nums = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", data["tBrush"].split("TRUE", 1)[1])]
    tcp, mass, cog = nums[0:3], nums[7], nums[8:11]
    assert tcp == pytest.approx(list(cell.brush.flange_T_tcp[:3, 3] * 1e3), abs=1e-3)
    assert mass == pytest.approx(cell.brush.mass + 0.25, abs=1e-4)
    b = cell.brush
    z = (b.mass * b.com_fraction * b.length + 0.25 * b.length) / (b.mass + 0.25)
    assert cog == pytest.approx([0.0, 0.0, z * 1e3], abs=1e-3)
    m, c, inertia = tool_load(cell)
    assert m == mass and inertia[0] > b.inertia_about_com[0, 0]  # parallel axis adds
    assert c[2] == pytest.approx(z)
    uframe = [float(x) for x in data["wCanvas"].split('"')[2].split("]")[0].strip(",[").split(",")]
    assert uframe == pytest.approx(list(cell.base_T_canvas[:3, 3] * 1e3), abs=1e-3)


def _tiled(case: Case, copies: int) -> Trajectory:
    """``copies`` of the case's trajectory back to back (2 strokes each, numbered on)."""
    tr = case.trajectory
    n, dur = len(tr.t), float(tr.t[-1]) + 0.004
    k = len(case.drawing.strokes)
    segs = [
        SegmentTiming(
            g.kind, None if g.stroke is None else g.stroke + c * k, g.t_start + c * dur,
            g.t_end + c * dur,
        )
        for c in range(copies)
        for g in tr.segments
    ]  # fmt: skip
    rep = lambda a: np.concatenate([a] * copies)  # noqa: E731
    t = np.concatenate([tr.t + c * dur for c in range(copies)])
    stroke = np.concatenate(
        [np.where(tr.stroke >= 0, tr.stroke + c * k, -1) for c in range(copies)]
    )
    assert len(t) == n * copies
    return Trajectory(t, rep(tr.q), rep(tr.qd), rep(tr.qdd), rep(tr.tau), stroke, tuple(segs))


def test_modules_stay_within_bounds_on_a_2000_stroke_plan(case: Case, tmp_path: Path) -> None:
    o = ProgramOptions()
    one = cartesian_moves(case.trajectory, case.cell, 0.5 * TOL, o)[1:]
    procs = [Proc(f"pp_s{i}", list(one)) for i in range(1000)]  # 2,000 strokes' worth
    parts = pack_procs(procs, o.max_moves, o.max_bytes)
    assert sum(text.count("\n    Move") for text in parts) == 1000 * len(one)
    assert len(parts) >= 1000 * len(one) // o.max_moves
    for text in parts:
        assert text.count("\n    Move") <= 5000 and len(text.encode()) <= 1_000_000
        assert all(len(w) <= 32 for w in re.findall(r"[A-Za-z_]\w*", text))  # identifiers
    # End to end on 40 strokes with small modules: main loops over every stroke, in order.
    small = ProgramOptions(max_moves=50, max_bytes=20_000)
    tiled = _tiled(case, 20)
    restarts = plan_restarts(tiled, case.cell, ["#000000"] * 40)
    paths = write_cartesian_program(tmp_path, tiled, case.cell, options=small, restarts=restarts)
    prog = read_program(tmp_path)
    assert len(paths) > 3 and prog.units == 40
    samples = [m.sample for m in prog.moves]
    assert samples == sorted(samples) and len(samples) == len(set(samples))
    assert all(p.stat().st_size <= 20_000 for p in paths)
    # A procedure larger than a module is split into chunks its own procedure calls.
    big = Proc("pp_s0", list(one) * 40)
    chunks = pack_procs([big], 50, 20_000)
    assert len(chunks) > 1 and all(text.count("\n    Move") <= 50 for text in chunks)
    assert sum(text.count("\n    Move") for text in chunks) == 40 * len(one)


def test_numbers_fit_rapid_num(plan_dir: Path) -> None:
    for p in plan_dir.glob("*.mod"):
        for x in re.findall(r"(?<![\w.])-?\d+\.\d+|(?<![\w.])-?\d+(?![\w.])", p.read_text()):
            digits = len(x.lstrip("-").replace(".", "").lstrip("0"))
            assert digits <= 7, (p.name, x)  # a 32-bit float's ~7 significant digits


def test_check_passes_then_fails_on_a_robtarget_moved_1mm(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert validate_files(plan_dir).ok
    edited = Path(shutil.copytree(plan_dir, tmp_path / "edited"))
    part = edited / "program_001.mod"
    text = part.read_text()
    m = re.search(r"CONST robtarget (p\d+) := \[\[([-\d.]+),", text)
    assert m is not None
    name, x = m.group(1), float(m.group(2))
    part.write_text(text.replace(m.group(0), m.group(0).replace(m.group(2), f"{x + 1.0:g}"), 1))
    report = validate_files(edited)
    assert not report.ok and report.kinds() == {"program"}
    assert any(f"program_001.mod:{name}" in str(v) for v in report.violations)
    assert main(["check", str(edited)]) == 1
    assert f"program_001.mod:{name}" in capsys.readouterr().out


def test_check_names_a_wrong_confdata(plan_dir: Path, tmp_path: Path) -> None:
    edited = Path(shutil.copytree(plan_dir, tmp_path / "conf"))
    part = edited / "program_001.mod"
    text = part.read_text()
    pat = re.compile(r"(CONST robtarget (p\d+) := [^;]*?\],\[)(-?\d+)(,-?\d+,-?\d+,-?\d+\],\[9E9)")
    m = pat.search(text)
    assert m is not None
    cf1 = int(m.group(3))
    part.write_text(text.replace(m.group(0), f"{m.group(1)}{cf1 + 1}{m.group(4)}", 1))
    report = validate_files(edited)
    assert any("confdata" in str(v) and m.group(2) in str(v) for v in report.violations)
