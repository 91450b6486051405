"""``python -m benchmarks.studies.same_outputs --base DIR``: plan the benchmark cases with
two checkouts and compare every file they write, byte for byte.

For a change that must not move any output (a refactoring): each case is planned by
``paintplan plan`` of this checkout and of ``--base`` (each with its own ``.venv`` when it
has one, else this interpreter with the checkout first on ``PYTHONPATH``), and the two plan
folders are compared file by file (every file either writes: trajectory.csv/.npz, the RAPID
modules, egm.mod, the previews): equal bytes, plan.json apart from its ``planning_time``
line (the one wall-clock field it holds). The cases: the bundled demo, its SVG, 120
generated hatch lines, the paint mode on the astronaut at 128 px, the demo on the easel
cell, and the 1,906-stroke painting (the astronaut at 384 px, 4 colours, 3 mm;
``benchmarks.studies.motion``'s ``paint_2000``).

Exit status 0 when every compared file is equal, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Case name -> ``paintplan plan`` arguments (``{in}``: the inputs folder).
CASES = {
    "demo": [],
    "svg": ["{in}/demo.svg"],
    "hatch": ["{in}/hatch.json"],
    "paint": ["{in}/astronaut_128.png", "--mode", "paint", "--colors", "3", "--width", "5mm"],
    "easel": ["{in}/demo.png", "--preset", "easel"],
    "paint_2000": ["{in}/astronaut_384.png", "--mode", "paint", "--colors", "4", "--width", "3mm"],
}


def write_inputs(folder: Path) -> None:
    """The cases' input files: the bundled pictures, the astronaut downscaled, the hatch
    lines as strokes.json."""
    from PIL import Image
    from skimage import data

    import strokes
    from benchmarks.suite.cases import hatch_drawing
    from planner.pipeline import demo_input

    for name in ("demo.png", "demo.svg"):
        (folder / name).write_bytes(demo_input().with_name(name).read_bytes())
    for side in (128, 384):
        image = Image.fromarray(data.astronaut())
        scale = side / max(image.size)
        size = (max(int(image.width * scale), 1), max(int(image.height * scale), 1))
        image.resize(size, Image.Resampling.LANCZOS).save(folder / f"astronaut_{side}.png")
    strokes.write_strokes_json(hatch_drawing(120, 0.0015), folder / "hatch.json")


def plan(tree: Path, case: str, inputs: Path, out: Path) -> float:
    """Plan ``case`` with the checkout ``tree`` into ``out``; the wall time [s]."""
    venv = tree / ".venv" / "bin" / "python"
    python = str(venv) if venv.exists() else sys.executable
    env = {**os.environ, "PYTHONPATH": str(tree)}
    args = [a.replace("{in}", str(inputs)) for a in CASES[case]]
    shutil.rmtree(out, ignore_errors=True)  # a kept folder of an earlier run (--out)
    started = time.perf_counter()
    subprocess.run(
        [python, "-m", "planner.cli.main", "-q", "plan", *args, "-o", str(out)],
        cwd=tree, env=env, check=True,
    )  # fmt: skip
    return time.perf_counter() - started


def compare(a: Path, b: Path) -> dict[str, bool]:
    """Per file of either plan folder: whether the two hold the same bytes (plan.json:
    apart from its ``planning_time`` line)."""
    out = {}
    for name in sorted({p.name for p in a.iterdir()} | {p.name for p in b.iterdir()}):
        pa, pb = a / name, b / name
        if not (pa.is_file() and pb.is_file()):
            out[name] = False
        elif name == "plan.json":
            keep = [
                [line for line in p.read_text().splitlines() if '"planning_time"' not in line]
                for p in (pa, pb)
            ]
            out[name] = keep[0] == keep[1]
        else:
            out[name] = pa.read_bytes() == pb.read_bytes()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.studies.same_outputs", description=__doc__
    )
    parser.add_argument("--base", type=Path, required=True, help="the checkout to compare with")
    parser.add_argument("--tree", type=Path, default=ROOT, help="this checkout (default)")
    parser.add_argument("--case", action="append", choices=sorted(CASES), default=[])
    parser.add_argument("--out", type=Path, default=None, help="keep the plan folders here")
    args = parser.parse_args(argv)
    differ = 0
    with tempfile.TemporaryDirectory() as tmp:
        work = args.out or Path(tmp)
        inputs = work / "inputs"
        inputs.mkdir(parents=True, exist_ok=True)
        write_inputs(inputs)
        for case in args.case or list(CASES):
            walls = [
                plan(tree.resolve(), case, inputs, work / side / case)
                for side, tree in (("base", args.base), ("tree", args.tree))
            ]
            same = compare(work / "base" / case, work / "tree" / case)
            bad = [name for name, ok in same.items() if not ok]
            differ += len(bad)
            print(
                f"{case:11} {len(same) - len(bad)}/{len(same)} files equal"
                f"{': DIFFER ' + ', '.join(bad) if bad else ''} (wall {walls[0]:.1f} s base, "
                f"{walls[1]:.1f} s this tree)"
            )
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
