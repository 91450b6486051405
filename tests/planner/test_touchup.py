"""Touch-up from a photo (issue 27): registration, light, defects, the touch-up plan, and the
photos it must refuse; on a 10-stroke painting in four colours planned by the pipeline and a
synthetic photo of it (benchmarks.studies.touchup.synthetic_photo: perspective, uneven light, a
colour cast, blur, noise) with two strokes removed and one smudged."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import strokes
from benchmarks.studies.touchup import damaged, synthetic_photo
from planner.check import check_folder
from planner.cli.main import main
from planner.io.plan import drawing_from_plan
from planner.job import PlanJob
from planner.pipeline import run
from planner.touchup import (
    find_corners,
    intended_painting,
    registration_error,
    touchup,
    touchup_strokes,
)
from planner.touchup.register import flatten_light, linear_to_srgb, srgb_to_linear
from planner.touchup.run import PX_PER_M, TouchupResult
from robot.cell import default_cell
from strokes.types import Drawing

COLORS = ("#ffbf00", "#d62728", "#1f77b4", "#000000")
REMOVED, SMUDGED = {4, 7}, {2}


def _strokes() -> list[dict[str, object]]:
    out = []
    for i in range(10):
        y = 0.07 + 0.008 * i
        x0 = 0.09 + 0.01 * (i % 3)
        out.append(
            {"index": i, "points": [[x0, y], [x0 + 0.05, y + 0.004]], "width": 0.006,
             "color": COLORS[i * len(COLORS) // 10]}
        )  # fmt: skip
    return out


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("touchup")
    cell = default_cell()
    doc = {
        "format": "paintplan.strokes/1",
        "canvas": {"width": cell.canvas.width, "height": cell.canvas.height},
        "strokes": _strokes(),
    }
    (d / "strokes.json").write_text(json.dumps(doc))
    result = run(PlanJob(d / "strokes.json", d / "plan", cell))
    assert result.out is not None and result.report.ok
    return result.out


@pytest.fixture(scope="module")
def drawing(plan_dir: Path) -> Drawing:
    return drawing_from_plan(json.loads((plan_dir / "plan.json").read_text()))


@pytest.fixture(scope="module")
def photo(drawing: Drawing, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """The damaged painting photographed; the homography comparison raster -> photo."""
    fine = np.asarray(strokes.render(damaged(drawing, REMOVED, SMUDGED), 4000.0))
    img, H = synthetic_photo(fine, np.random.default_rng(5), size=(1000, 760))
    s = 2.0  # the 4000 px/m raster against the comparison's 2000
    to_fine = np.array([[s, 0, 0.5 * (s - 1)], [0, s, 0.5 * (s - 1)], [0, 0, 1]])
    path = tmp_path_factory.mktemp("photo") / "photo.png"
    Image.fromarray(img).save(path)
    return path, H @ to_fine


@pytest.fixture(scope="module")
def result(plan_dir: Path, photo: tuple[Path, np.ndarray]) -> TouchupResult:
    return touchup(plan_dir, photo[0], plan_dir.parent / "touchup")


def test_registration_is_within_a_millimetre(
    result: TouchupResult, photo: tuple[Path, np.ndarray], drawing: Drawing
) -> None:
    reg = result.registered
    err = registration_error(reg.homography, photo[1], (drawing.width, drawing.height), PX_PER_M)
    assert err < 1e-3, err


def test_the_removed_strokes_are_repainted_and_nothing_else(
    result: TouchupResult, drawing: Drawing
) -> None:
    r = result
    assert REMOVED | SMUDGED <= set(r.source)
    intended = intended_painting(drawing, PX_PER_M)
    from planner.touchup.pieces import _footprints

    shape = (int(intended.owner.shape[0]), int(intended.owner.shape[1]))
    cover = _footprints(r.drawing.strokes, shape, PX_PER_M, drawing.height)
    for i in REMOVED:
        mine = intended.owner == i
        assert cover[mine].mean() >= 0.95, i
    # Strokes that are right get no touch-up paint where they show alone.
    untouched = np.isin(intended.owner, [0, 9])
    assert cover[untouched].mean() < 0.05


def test_the_touchup_is_a_validated_plan_folder_with_its_preview(result: TouchupResult) -> None:
    out = Path(result.plan.out)
    assert check_folder(out).report.ok
    doc = json.loads((out / "plan.json").read_text())
    origin = doc["settings"]["origin"]
    assert origin["photo"] == "photo.png" and len(origin["original_index"]) == len(doc["strokes"])
    assert doc["settings"]["input"] == "photo.png"
    with Image.open(out / "preview.png") as im:
        assert im.width > 2.5 * im.height  # photo | difference | touch-up strokes


def test_corners_given_by_hand(
    plan_dir: Path, photo: tuple[Path, np.ndarray], drawing: Drawing, tmp_path: Path
) -> None:
    w, h = drawing.width * PX_PER_M, drawing.height * PX_PER_M
    raster = np.array([[0, 0, 1], [w, 0, 1], [w, h, 1], [0, h, 1]], float) - [0.5, 0.5, 0]
    c = raster @ photo[1].T
    c = c[:, :2] / c[:, 2:]
    text = ",".join(f"{x:.2f}" for x in c.ravel())
    r = touchup(plan_dir, photo[0], tmp_path / "t", corners=text)
    err = registration_error(
        r.registered.homography, photo[1], (drawing.width, drawing.height), PX_PER_M
    )
    assert err < 5e-4 and REMOVED <= set(r.source)


def test_a_photo_of_the_intended_painting_needs_nothing(
    plan_dir: Path, drawing: Drawing, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fine = np.asarray(strokes.render(drawing, 4000.0))
    img, _ = synthetic_photo(fine, np.random.default_rng(6), size=(1000, 760))
    path = tmp_path / "good.png"
    Image.fromarray(img).save(path)
    out = tmp_path / "t"
    assert main(["touchup", str(plan_dir), str(path), "-o", str(out)]) == 0
    assert "nothing to touch up" in capsys.readouterr().out and not out.exists()


def _refused(
    plan_dir: Path, img: np.ndarray, tmp: Path, capsys: pytest.CaptureFixture[str], *extra: str
) -> str:
    path = tmp / "bad.png"
    Image.fromarray(img).save(path)
    out = tmp / "t"
    code = main(["touchup", str(plan_dir), str(path), "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("paintplan: error:") and err.count("\n") == 1, err
    assert not out.exists()
    return err


def test_bad_photos_are_one_line_exit_2_and_nothing_written(
    plan_dir: Path, drawing: Drawing, photo: tuple[Path, np.ndarray], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    rng = np.random.default_rng(7)
    dark = (rng.random((600, 800, 3)) * 40).astype(np.uint8)
    assert "no whole sheet" in _refused(plan_dir, dark, tmp_path, capsys)
    good = np.asarray(Image.open(photo[0]))
    assert "no whole sheet" in _refused(plan_dir, good[200:, 250:], tmp_path, capsys)
    other = Drawing(
        drawing.width, drawing.height, tuple(reversed(drawing.strokes)), drawing.palette
    )
    shifted = [
        s.__class__(np.asarray(s.points) + [0.06, 0.05], s.width, s.color, s.layer)
        for s in other.strokes
    ]
    other = Drawing(drawing.width, drawing.height, tuple(shifted), drawing.palette)
    img, _ = synthetic_photo(np.asarray(strokes.render(other, 4000.0)), rng, size=(1000, 760))
    assert "another painting" in _refused(plan_dir, img, tmp_path, capsys)
    assert "--corners" in _refused(plan_dir, good, tmp_path, capsys, "--corners", "1,2,3")


class _Blocked(Exception):
    """The photo's read blocked (not an OSError, so no reader's ``except OSError`` eats it)."""


def _blocked(signum: int, frame: object) -> None:
    raise _Blocked("the touch-up blocked reading its photo")


def test_a_photo_that_is_no_regular_file_or_no_picture_is_refused_at_once(
    plan_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Read through safeio: a FIFO neither blocks nor /dev/zero runs on; nothing written."""
    fifo, zero, text = tmp_path / "fifo.png", tmp_path / "zero.png", tmp_path / "notes.png"
    os.mkfifo(fifo)
    zero.symlink_to("/dev/zero")
    text.write_text("not a picture\n")
    cases = [(fifo, "a FIFO"), (zero, "a character device"), (tmp_path, "a directory")]
    cases.append((text, "not a picture"))
    old = signal.signal(signal.SIGALRM, _blocked)
    signal.setitimer(signal.ITIMER_REAL, 30)
    try:
        for path, says in cases:
            out = tmp_path / "t"
            code = main(["touchup", str(plan_dir), str(path), "-o", str(out)])
            err = capsys.readouterr().err
            assert code == 2 and err.startswith("paintplan: error:"), (path, err)
            assert err.count("\n") == 1 and says in err, err
            assert not out.exists()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# ---------------------------------------------------------------------------------------------
# The parts


def test_corners_are_found_to_a_fraction_of_a_pixel() -> None:
    h, w = 600, 800
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    quad = np.array([[150.3, 120.7], [640.2, 100.1], [700.8, 480.4], [110.6, 500.9]])
    inside = np.ones((h, w), bool)
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        inside &= (b[0] - a[0]) * (yy - a[1]) - (b[1] - a[1]) * (xx - a[0]) >= 0
    img = np.where(inside[..., None], 0.9, 0.1) * np.ones(3)
    found = find_corners(img)
    assert np.abs(found - (quad - 0.5)).max() < 0.2  # OpenCV's pixel centres at integers


def test_the_paper_becomes_white_under_a_cast_and_uneven_light() -> None:
    rows, cols = 120, 160
    v, u = np.mgrid[0:rows, 0:cols] / cols
    field = (1.0 - 0.3 * u + 0.1 * v)[..., None] * np.array([0.95, 0.8, 0.6])
    truth = np.ones((rows, cols, 3))
    truth[40:80, 50:110] = srgb_to_linear(np.array([0.84, 0.15, 0.16]))  # red paint
    photo = linear_to_srgb(truth * field)
    paper = np.ones((rows, cols), bool)
    paper[38:82, 48:112] = False
    flat = flatten_light(photo, paper)
    assert np.abs(flat[paper & (u < 0.95)] - 1.0).max() < 0.01
    np.testing.assert_allclose(flat[60, 80], [0.84, 0.15, 0.16], atol=0.01)


def test_pieces_only_where_the_stroke_is_defective(drawing: Drawing) -> None:
    intended = intended_painting(drawing, PX_PER_M)
    defect = intended.owner == 4
    defect[:, : defect.shape[1] // 2] = False  # only the right half of stroke 4 is missing
    pieces, source = touchup_strokes(drawing, intended, defect)
    assert source and set(source) == {4}
    xs = np.concatenate([np.asarray(p.points)[:, 0] for p in pieces.strokes])
    assert xs.min() >= drawing.width / 2 - drawing.strokes[4].width
