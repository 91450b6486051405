"""Touch-up from a photo (issue 27): ``python -m benchmarks.studies.touchup [--cache DIR]``.

A synthetic photo of the 2,000-stroke astronaut painting (``benchmarks.studies.resume``'s
``paint_2000`` plan, cached in ``--cache``) with a known set of strokes removed and a
known set smudged (shifted 1.5 mm and painted at 60 % of their width), rendered at
0.25 mm and photographed (:func:`synthetic_photo`): on a dark, uneven table, in perspective
(each corner moved up to 6 % of the frame), under uneven light (25 % across the frame) with
a warm colour cast (linear gains 1.0, 0.88, 0.72), blurred (sigma 1.2 px), with noise
(sigma 2 %), 8-bit. ``paintplan touchup`` must find them. Ground truth at the comparison's
0.5 mm pixels: the defects are where the damaged painting differs from the intended one
(CIEDE2000 > 2); the removed strokes' area is the part of them.

Prints: the registration error (largest over a 21 x 21 grid of canvas points, the
target < 1 mm), the removed strokes' area repainted (the touch-up's paint covering it, and
right after the touch-up: CIEDE2000 <= 5; target >= 95 %), the smudged strokes repainted,
the share of the touch-up's length over paint that was already right (a footprint that
touches no defect; target < 5 %), whether the touch-up plan validates, and the bad photos
(no sheet, the sheet cut by the frame, another painting): each one line, exit 2, nothing
written. Then one JSON line. Exits 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from strokes.types import Drawing

RNG_SEED = 27
REMOVED, SMUDGED = 40, 25
#: Rendering of the damaged painting [px/m] (0.25 mm: finer than the photo's pixels).
RENDER_PX_PER_M = 4000.0


def damaged(
    drawing: Drawing, removed: set[int], smudged: set[int], shift: float = 1.5e-3
) -> Drawing:
    """``drawing`` without ``removed`` and with ``smudged`` shifted by ``shift`` [m] (a
    direction of its own each) and painted at 60 % of their width."""
    rng = np.random.default_rng(RNG_SEED + 1)
    out = []
    for i, s in enumerate(drawing.strokes):
        if i in removed:
            continue
        if i in smudged:
            a = rng.uniform(0, 2 * np.pi)
            pts = np.asarray(s.points) + shift * np.array([np.cos(a), np.sin(a)])
            pts = np.clip(pts, 0.0, [drawing.width, drawing.height])
            s = replace(s, points=pts, width=0.6 * s.width)
        out.append(s)
    return Drawing(drawing.width, drawing.height, tuple(out), drawing.palette)


def synthetic_photo(
    painting: np.ndarray,
    rng: np.random.Generator,
    size: tuple[int, int] = (1800, 1350),
    cast: tuple[float, float, float] = (1.0, 0.88, 0.72),
    light: float = 0.25,
    blur: float = 1.2,
    noise: float = 0.02,
    skew: float = 0.06,
) -> tuple[np.ndarray, np.ndarray]:
    """A photo (uint8 (h, w, 3)) of the canvas raster ``painting`` (uint8) and the
    homography raster px -> photo px it was taken with."""
    import cv2

    from planner.touchup.register import linear_to_srgb, srgb_to_linear

    w, h = size
    rows, cols = painting.shape[:2]
    fit = 0.72 * min(w / cols, h / rows)
    cx, cy = w / 2, h / 2
    base = np.array([[-cols, -rows], [cols, -rows], [cols, rows], [-cols, rows]]) * fit / 2
    corners = base + [cx, cy] + rng.uniform(-skew, skew, (4, 2)) * [w, h]
    src = np.array([[0, 0], [cols, 0], [cols, rows], [0, rows]], float) - 0.5
    H = cv2.getPerspectiveTransform(src.astype(np.float32), corners.astype(np.float32))
    lin = srgb_to_linear(painting.astype(float) / 255.0).astype(np.float32)
    # The sheet's own colour up to its edge (replicated), its coverage from ``inside``.
    sheet = cv2.warpPerspective(
        lin, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    inside = cv2.warpPerspective(
        np.ones((rows, cols), np.float32), H, (w, h), flags=cv2.INTER_LINEAR
    )
    yy, xx = np.mgrid[0:h, 0:w] / max(w, h)
    table = 0.03 + 0.02 * np.sin(7 * xx + 3 * yy) + 0.01 * rng.standard_normal((h, w))
    img = inside[..., None] * sheet + (1 - inside[..., None]) * table[..., None]
    field = 1.0 - light * xx - 0.5 * light * (yy - 0.5) ** 2
    img = img * field[..., None] * np.array(cast)
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), blur)
    out = linear_to_srgb(img) + noise * rng.standard_normal(img.shape)
    return (np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8), H


def _changes(drawing: Drawing, k: float) -> np.ndarray:
    """Per stroke, the area [m^2] whose colour changes when it alone is left out: where it
    is on top over a stroke (or the paper) of another colour (the stroke under it at a
    pixel is the one on top there just before it was painted)."""
    from strokes.footprint import sweep_pixels

    rows, cols = int(np.ceil(drawing.height * k)), int(np.ceil(drawing.width * k))
    owner = np.full((rows, cols), -1, np.int64)
    under = np.full((rows, cols), -1, np.int64)
    for i, s in enumerate(drawing.strokes):
        pts = np.asarray(s.points)
        uv = np.column_stack([pts[:, 0] * k, (drawing.height - pts[:, 1]) * k])
        r, c = sweep_pixels((rows, cols), uv, 0.5 * s.width * k)
        under[r, c] = owner[r, c]
        owner[r, c] = i
    color = np.array([s.color for s in drawing.strokes] + ["#ffffff"])
    top = owner >= 0
    differs = top & (color[owner] != color[under])  # under = -1: the paper ("#ffffff")
    return np.bincount(owner[differs], minlength=len(drawing.strokes)) / k**2


def _choose(drawing: Drawing, rng: np.random.Generator) -> tuple[set[int], set[int]]:
    """Strokes to remove and to smudge, among those whose removal alone changes at least
    6 mm^2 of the painting (a stroke over its own colour leaves nothing to find)."""
    big = np.flatnonzero(_changes(drawing, 2000.0) >= 6e-6)
    pick = rng.choice(big, REMOVED + SMUDGED, replace=False)
    return {int(i) for i in pick[:REMOVED]}, {int(i) for i in pick[REMOVED:]}


def _over_right(drawing: Drawing, defect: np.ndarray, k: float, height: float) -> float:
    """Share of the strokes' length (every 0.5 mm) whose footprint touches no ``defect``."""
    from scipy import ndimage

    dist = ndimage.distance_transform_edt(~defect) / k  # [m] to the nearest defect pixel
    total = over = 0
    for s in drawing.strokes:
        pts = np.asarray(s.points)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        t = np.linspace(0, arc[-1], max(int(arc[-1] / 5e-4), 1) + 1)
        x, y = np.interp(t, arc, pts[:, 0]), np.interp(t, arc, pts[:, 1])
        c = np.clip(np.round(x * k - 0.5).astype(int), 0, defect.shape[1] - 1)
        r = np.clip(np.round((height - y) * k - 0.5).astype(int), 0, defect.shape[0] - 1)
        total += len(t)
        over += int(np.sum(dist[r, c] > s.width / 2))
    return over / max(total, 1)


def _cli(*argv: str) -> tuple[int, str]:
    p = subprocess.run(
        [sys.executable, "-m", "planner.cli.main", *argv], capture_output=True, text=True
    )
    return p.returncode, p.stderr


def bad_photos(
    folder: Path, photo: np.ndarray, other: np.ndarray, tmp: Path
) -> list[dict[str, Any]]:
    """``paintplan touchup`` on photos it must refuse: exit 2, one line, nothing written."""
    from PIL import Image

    rng = np.random.default_rng(RNG_SEED + 2)
    h, w = photo.shape[:2]
    cases = {
        "no sheet (a dark room)": (0.1 * rng.random((h, w, 3)) * 255).astype(np.uint8),
        "the sheet cut by the frame": photo[h // 4 :, w // 5 :],
        "another painting": other,
    }
    rows: list[dict[str, Any]] = []
    for name, img in cases.items():
        path = tmp / f"bad_{len(rows)}.png"
        Image.fromarray(img).save(path)
        out = tmp / f"bad_out_{len(rows)}"
        code, err = _cli("touchup", str(folder), str(path), "-o", str(out))
        one = err.startswith("paintplan: error:") and err.count("\n") == 1
        rows.append(
            {
                "photo": name,
                "exit": code,
                "one_line": one,
                "written": out.exists(),
                "error": err.strip(),
            }
        )
    return rows


def run_case(cache: Path, seed: int = RNG_SEED) -> dict[str, Any]:
    from PIL import Image
    from skimage.color import deltaE_ciede2000

    import strokes
    from benchmarks.studies.resume import CASES, plan_case
    from planner.check import check_folder
    from planner.io.export import read_plan_folder
    from planner.io.plan import drawing_from_plan
    from planner.touchup import intended_painting, registration_error, touchup
    from planner.touchup.compare import to_lab
    from planner.touchup.run import PX_PER_M

    rng = np.random.default_rng(seed)
    folder = plan_case(next(c for c in CASES if c.name == "paint_2000"), cache)
    doc, _ = read_plan_folder(folder)
    drawing = drawing_from_plan(doc)
    intended = intended_painting(drawing, PX_PER_M)
    removed, smudged = _choose(drawing, rng)
    bad = damaged(drawing, removed, smudged)
    fine = np.asarray(strokes.render(bad, RENDER_PX_PER_M))
    photo, H_fine = synthetic_photo(fine, rng)
    H_true = H_fine @ _fine_T_comparison(PX_PER_M)  # comparison raster -> photo
    tmp = cache / "touchup"
    tmp.mkdir(exist_ok=True)
    photo_path = tmp / "photo.png"
    Image.fromarray(photo).save(photo_path)
    t0 = time.perf_counter()
    result = touchup(folder, photo_path, tmp / "plan", force=True)
    elapsed = time.perf_counter() - t0
    reg = result.registered
    # Ground truth at the comparison's pixels.
    clean = np.asarray(strokes.render(bad, PX_PER_M))
    gt = deltaE_ciede2000(to_lab(clean), to_lab(intended.rgb)) > 2.0
    gt &= intended.owner >= 0
    removed_area = gt & np.isin(intended.owner, sorted(removed))
    out_dir = Path(result.plan.out)
    tdrawing, ttr, paint = _painted(out_dir, PX_PER_M)
    touched = np.any(paint < 255, axis=2)
    final = clean.copy()
    final[touched] = paint[touched]
    right = deltaE_ciede2000(to_lab(final), to_lab(intended.rgb)) <= 5.0
    smudge_fixed = [
        float(np.mean(right[gt & (intended.owner == i)]))
        if np.any(gt & (intended.owner == i))
        else 1.0
        for i in sorted(smudged)
    ]
    check = check_folder(out_dir).report
    other_photo = _other_photo(drawing, rng)
    row = {
        "seed": seed,
        "strokes": len(drawing.strokes),
        "removed": len(removed),
        "smudged": len(smudged),
        "registration_error_mm": registration_error(
            reg.homography, H_true, (drawing.width, drawing.height), PX_PER_M
        )
        * 1e3,
        "agreement": reg.comparison.agreement,
        "touchup_strokes": len(result.drawing.strokes),
        "touchup_source_strokes": len(set(result.source)),
        "removed_area_mm2": float(removed_area.sum()) / PX_PER_M**2 * 1e6,
        "removed_area_covered": float(np.mean(touched[removed_area])),
        "removed_area_right_after": float(np.mean(right[removed_area])),
        "smudged_strokes_found": int(sum(i in set(result.source) for i in smudged)),
        "smudged_area_right_after": float(np.mean(smudge_fixed)),
        "length_over_right_paint": _over_right(tdrawing, gt, PX_PER_M, drawing.height),
        "touchup_validates": check.ok,
        "touchup_violations": [str(v) for v in check.violations[:3]],
        "touchup_duration_s": float(ttr.t[-1]),
        "touchup_s": elapsed,
        "bad_photos": bad_photos(folder, photo, other_photo, tmp),
    }
    return row


def _fine_T_comparison(px_per_m: float) -> np.ndarray:
    """The homography from the comparison raster (``px_per_m``) to the fine rendering's
    pixels (:data:`RENDER_PX_PER_M`), pixel centres at integers in both."""
    r = RENDER_PX_PER_M / px_per_m
    shift = np.array([[1, 0, 0.5 * (r - 1)], [0, 1, 0.5 * (r - 1)], [0, 0, 1]])
    return shift @ np.diag([r, r, 1.0])


def _painted(folder: Path, px_per_m: float) -> tuple[Drawing, Any, np.ndarray]:
    """A plan folder's drawing, trajectory and painting rendered from the trajectory."""
    from planner.io.cell import cell_from_plan
    from planner.io.export import read_plan_folder
    from planner.io.plan import brush_model_from_plan, drawing_from_plan
    from planner.view.preview import painted_image

    doc, tr = read_plan_folder(folder)
    drawing, cell = drawing_from_plan(doc), cell_from_plan(doc)
    paint = painted_image(tr, drawing, cell, brush_model_from_plan(doc), px_per_m)
    return drawing, tr, np.asarray(paint)


def _other_photo(drawing: Drawing, rng: np.random.Generator) -> np.ndarray:
    """A photo of another painting: every other stroke left out, the rest in the reverse
    order, each pot's colour turned to the next."""
    import strokes

    kept = damaged(drawing, set(range(0, len(drawing.strokes), 2)), set())
    other = Drawing(drawing.width, drawing.height, tuple(reversed(kept.strokes)), drawing.palette)
    photo, _ = synthetic_photo(np.asarray(strokes.render(_recolour(other), RENDER_PX_PER_M)), rng)
    return photo


def _recolour(drawing: Drawing) -> Drawing:
    """Another painting: the strokes' pot colours turned one pot along."""
    pal = sorted({s.color for s in drawing.strokes})
    turn = {c: pal[(k + 1) % len(pal)] for k, c in enumerate(pal)}
    return Drawing(
        drawing.width,
        drawing.height,
        tuple(replace(s, color=turn[s.color]) for s in drawing.strokes),
        drawing.palette,
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cache", type=Path, help="folder for the plans (default: a temporary one)")
    p.add_argument("--seed", type=int, default=RNG_SEED, help="which strokes, the photo's noise")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or Path(tmp)
        cache.mkdir(parents=True, exist_ok=True)
        r = run_case(cache, args.seed)
    for k, v in r.items():
        if k != "bad_photos":
            print(f"{k:28s} {v}")
    for b in r["bad_photos"]:
        print(
            f"bad photo: {b['photo']:28s} exit {b['exit']}, one line {b['one_line']}, "
            f"written {b['written']}: {b['error']}"
        )
    print(json.dumps(r))
    ok = (
        r["registration_error_mm"] < 1.0
        and r["removed_area_covered"] >= 0.95
        and r["length_over_right_paint"] < 0.05
        and r["touchup_validates"]
        and all(b["exit"] == 2 and b["one_line"] and not b["written"] for b in r["bad_photos"])
    )
    if not ok:
        print("FAILED: a target is missed", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
