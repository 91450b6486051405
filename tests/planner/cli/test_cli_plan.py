"""``paintplan plan`` / ``batch`` end to end: files read back, bad input, batch resume, Dask."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw

from planner.batch import items_for, run_batch
from planner.cli.main import main
from planner.io.export import read_program
from planner.job import PlanJob
from robot.cell import default_cell
from strokes.io import write_strokes_json
from strokes.types import Drawing, Stroke
from tests.planner.path.test_plan import dh_tcp

A4 = (0.297, 0.210)


def small_picture(path: Path) -> Path:
    im = Image.new("L", (300, 210), 255)
    d = ImageDraw.Draw(im)
    d.rectangle([60, 50, 160, 150], outline=0, width=4)
    d.line([200, 60, 260, 150], fill=0, width=4)
    im.save(path)
    return path


def small_strokes(path: Path, shift: float = 0.0) -> Path:
    drawing = Drawing(
        *A4,
        (
            Stroke(np.array([[0.05 + shift, 0.05], [0.12 + shift, 0.09]]), 0.003),
            Stroke(np.array([[0.20, 0.15], [0.24, 0.10 + shift]]), 0.002),
        ),
    )
    write_strokes_json(drawing, path)
    return path


def paintplan(*argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "planner.cli.main", *argv],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
        timeout=600,
    )


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("plan")
    pic = small_picture(tmp / "pic.png")
    proc = paintplan("plan", str(pic), "-o", str(tmp / "out"))
    assert proc.returncode == 0, proc.stderr
    assert "max tracking err" in proc.stdout and "min clearance" in proc.stdout
    return tmp / "out"


def test_plan_folder_has_every_file(planned: Path) -> None:
    names = {p.name for p in planned.iterdir()}
    assert {
        "trajectory.csv",
        "plan.json",
        "program.mod",
        "trajectory.npz",
        "preview.png",
        "joints.png",
    } <= names
    assert not [p for p in planned.parent.iterdir() if p.name.startswith(".")]  # no temp leftovers


def test_csv_fk_lies_on_the_strokes_of_plan_json(planned: Path) -> None:
    doc = json.loads((planned / "plan.json").read_text())
    assert doc["format"] == "paintplan.plan/1"
    with open(planned / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert header[:7] == ["t", "q1", "q2", "q3", "q4", "q5", "q6"] and header[-1] == "stroke"
    t, q, stroke = data[:, 0], data[:, 1:7], data[:, -1].astype(int)
    np.testing.assert_allclose(np.diff(t)[:-1], 0.004, atol=1e-9)  # uniform 4 ms (+ final instant)
    base_T_canvas = np.array(doc["canvas"]["base_T_canvas"])
    flange_T_tcp = np.array(doc["tool"]["flange_T_tcp"])
    canvas_T_base = np.linalg.inv(base_T_canvas)
    strokes = {s["index"]: np.array(s["points"]) for s in doc["strokes"]}
    painted = np.flatnonzero(stroke >= 0)
    assert len(painted) > 100 and set(stroke[painted]) == set(strokes)
    worst = 0.0
    for k in painted[::5]:
        p = (canvas_T_base @ dh_tcp(q[k], flange_T_tcp))[:3, 3]
        poly = strokes[stroke[k]]
        a, b = poly[:-1], poly[1:]
        ab = b - a
        tt = np.clip(
            np.einsum("ij,ij->i", p[:2] - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18),
            0,
            1,
        )
        worst = max(worst, float(np.min(np.linalg.norm(a + tt[:, None] * ab - p[:2], axis=1))))
    assert worst <= 1e-4


def test_rapid_matches_csv(planned: Path) -> None:
    data = np.loadtxt(planned / "trajectory.csv", delimiter=",", skiprows=1)
    moves = read_program(planned).moves
    assert len(moves) > 10 and {m.instr for m in moves} == {"MoveL", "MoveAbsJ"}
    for m in moves:  # each target is named after its sample (MoveL poses: paintplan check)
        if m.q is not None:
            np.testing.assert_allclose(m.q, data[m.sample, 1:7], atol=2e-6)  # 1e-4 deg


def test_check_passes_on_the_written_folder(planned: Path) -> None:
    proc = paintplan("check", str(planned))
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_simulate_tracks_the_plan(planned: Path) -> None:
    exact = json.loads(paintplan("simulate", str(planned), "--json").stdout)
    heavy = json.loads(paintplan("simulate", str(planned), "--mass-error", "10%", "--json").stdout)
    assert exact["tcp_error_max_m"] < 5e-5  # the exact model: computed torque cancels it
    assert exact["tcp_error_max_m"] < heavy["tcp_error_max_m"] < 3e-3
    assert heavy["mass_scale"] == pytest.approx(1.1)


def test_deterministic_output(tmp_path: Path) -> None:
    src = small_strokes(tmp_path / "s.json")
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["-q", "plan", str(src), "-o", str(out)]) == 0
    for name in ("trajectory.csv", "program.mod"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes()
    docs = [json.loads((o / "plan.json").read_text()) for o in outs]
    # Wall-clock planning time is the one field that cannot repeat.
    for d in docs:
        d["metrics"].pop("planning_time")
    assert docs[0] == docs[1]


@pytest.mark.parametrize(
    "case", ["missing", "directory", "exists", "typo", "unwritable", "corrupt"]
)
def test_bad_input_is_one_line_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    out = tmp_path / "out"
    src = small_strokes(tmp_path / "s.json")
    argv = ["plan", str(src), "-o", str(out)]
    if case == "missing":
        argv[1] = str(tmp_path / "nope.png")
    elif case == "directory":
        argv[1] = str(tmp_path)
    elif case == "exists":
        out.mkdir()
        (out / "keep.txt").write_text("mine")
    elif case == "typo":
        cfg = tmp_path / "cell.toml"
        cfg.write_text("[canvas]\nwidht = 0.3\n")
        argv += ["--config", str(cfg)]
    elif case == "unwritable":
        if os.geteuid() == 0:
            argv[3] = "/proc/paintplan-out"  # not writable even for root
        else:
            ro = tmp_path / "ro"
            ro.mkdir(mode=0o500)
            argv[3] = str(ro / "out")
    elif case == "corrupt":
        bad = tmp_path / "bad.png"
        bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 20)
        argv[1] = str(bad)
    code = main(argv)
    _, err = capsys.readouterr()
    assert code == 2, err
    assert err.startswith("paintplan: error:") and err.count("\n") == 1, err
    if case == "exists":
        assert [p.name for p in out.iterdir()] == ["keep.txt"]
    elif case != "unwritable":
        assert not out.exists()


def test_force_replaces_a_plan_folder(tmp_path: Path) -> None:
    src = small_strokes(tmp_path / "s.json")
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").write_text('{"format": "paintplan.plan/1"}')
    (out / "program_007.mod").write_text("old")  # a part of an older, longer plan
    assert main(["-q", "plan", str(src), "-o", str(out)]) == 2
    assert main(["-q", "plan", str(src), "-o", str(out), "--force"]) == 0
    assert not (out / "program_007.mod").exists() and (out / "trajectory.csv").exists()


def _template(outdir: Path) -> PlanJob:
    return PlanJob(None, outdir, default_cell())


def test_batch_with_a_corrupt_input_and_resume(tmp_path: Path) -> None:
    good = [small_strokes(tmp_path / "a.json"), small_strokes(tmp_path / "b.json", 0.01)]
    bad = tmp_path / "c.png"
    bad.write_bytes(b"not a picture")
    outdir = tmp_path / "batch"
    items = items_for([str(good[0]), str(bad), str(good[1])], outdir)
    doc = run_batch(items, _template(outdir), outdir)
    status = {Path(k).name: v["status"] for k, v in doc["inputs"].items()}
    assert status == {"a.json": "ok", "c.png": "error", "b.json": "ok"}
    assert "c.png" in doc["inputs"][str(bad)]["error"]
    on_disk = json.loads((outdir / "batch.json").read_text())
    assert on_disk["counts"] == {"ok": 2, "error": 1}
    # Resume: a "killed" run left b's folder damaged; a's folder validates and is skipped.
    (outdir / "b" / "trajectory.csv").write_text("t,q1\n0,0\n")
    doc2 = run_batch(items, _template(outdir), outdir)
    status2 = {Path(k).name: v["status"] for k, v in doc2["inputs"].items()}
    assert status2 == {"a.json": "ok", "c.png": "error", "b.json": "ok"}
    assert doc2["inputs"][str(good[0])].get("resumed") is True
    assert "resumed" not in doc2["inputs"][str(good[1])]


def test_batch_on_dask_local_cluster_equals_local(tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    src = [small_strokes(tmp_path / "a.json"), small_strokes(tmp_path / "b.json", 0.01)]
    local = run_batch(
        items_for(map(str, src), tmp_path / "local"), _template(tmp_path), tmp_path / "local"
    )
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_batch(
            items_for(map(str, src), tmp_path / "dask"),
            _template(tmp_path),
            tmp_path / "dask",
            scheduler=cluster.scheduler_address,
        )
    assert {v["status"] for v in remote["inputs"].values()} == {"ok"}
    for name in ("a", "b"):
        assert (tmp_path / "local" / name / "trajectory.csv").read_bytes() == (
            tmp_path / "dask" / name / "trajectory.csv"
        ).read_bytes()
    assert len(local["inputs"]) == len(remote["inputs"]) == 2


def test_batch_cli_summary(tmp_path: Path) -> None:
    src = small_strokes(tmp_path / "a.json")
    proc = paintplan("batch", str(src), str(tmp_path / "missing.png"), "-o", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    assert "error" in proc.stdout and "ok" in proc.stdout
    assert (tmp_path / "out" / "a" / "plan.json").exists()


def test_refine_option_plans_and_records_it(tmp_path: Path) -> None:
    src = small_strokes(tmp_path / "s.json")
    assert main(["-q", "plan", str(src), "-o", str(tmp_path / "out"), "--refine"]) == 0
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert doc["settings"]["plan"]["refine"] is True
    assert doc["metrics"]["max_tracking_error"] <= 1e-4


def test_motion_options_reach_the_timing_in_si(tmp_path: Path) -> None:
    src = small_strokes(tmp_path / "s.json")
    out = tmp_path / "out"
    argv = ["plan", str(src), "-o", str(out), "--contact-zone", "2mm", "--contact-speed"]
    argv += ["80mm/s", "--tcp-accel", "3m/s^2", "--stop-angle", "45deg", "--touchdown", "moving"]
    assert main(argv) == 0
    retime = json.loads((out / "plan.json").read_text())["settings"]["retime"]
    assert retime["contact_zone"] == pytest.approx(0.002)
    assert retime["contact_speed"] == pytest.approx(0.08)
    assert retime["tcp_acceleration"] == pytest.approx(3.0)
    assert retime["stop_angle"] == pytest.approx(np.radians(45.0))
    assert retime["touchdown"] == "moving"


@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        ("--contact-zone", "-1mm", "--contact-zone: must be 0.5 mm to 15 mm, got -1 mm"),
        ("--contact-speed", "0mm/s", "--contact-speed: must be 5 mm/s to 250 mm/s"),
        ("--tcp-accel", "2m/s", "--tcp-accel: expected a value like 2m/s^2"),
        ("--paint-speed", "2m/s^2", "--paint-speed: expected a value like 50mm/s"),
        ("--stop-angle", "0deg", "--stop-angle: must be 1 deg to 180 deg"),
    ],
)
def test_bad_motion_option_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, says: str
) -> None:
    out = tmp_path / "out"
    src = small_strokes(tmp_path / "s.json")
    code = main(["plan", str(src), "-o", str(out), f"{option}={value}"])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and says in err, err
    assert not out.exists()
