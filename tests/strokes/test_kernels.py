"""A kernel's first call says in the log when it compiled, and stays quiet when it loaded
the machine code numba cached on disk."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

_LOOP = """
def total(a):
    s = 0.0
    for i in range(len(a)):
        s += a[i]
    return s
"""

_STROKES = """
import logging, sys
import numba as nb, numpy as np
sys.path.insert(0, sys.argv[1])
import loopmod
from strokes.kernels import logged
logging.basicConfig(level=logging.INFO, format="%(message)s")
run = logged(nb.njit(cache=True)(loopmod.total), "loopmod.total")
print(run(np.arange(4.0)), run(np.arange(3.0)))
"""


def twice(tmp_path: Path, script: str) -> list[subprocess.CompletedProcess[str]]:
    """``script`` run twice, each in a fresh process, over a fresh module ``loopmod`` in
    ``tmp_path`` (its path the script's argument): the first compiles, the second loads."""
    (tmp_path / "loopmod.py").write_text(_LOOP)
    return [
        subprocess.run(
            [sys.executable, "-c", script, str(tmp_path)],
            capture_output=True,
            text=True,
            check=True,
        )  # fmt: skip
        for _ in range(2)
    ]


def test_a_strokes_kernel_says_when_it_compiled(tmp_path: Path) -> None:
    first, second = twice(tmp_path, _STROKES)
    assert first.stdout.split() == second.stdout.split() == ["6.0", "3.0"]
    assert "compiled loopmod.total with numba in" in first.stderr
    assert first.stderr.count("compiled") == 1  # (the first call only)
    assert "compiled" not in second.stderr  # (loaded from the disk cache)
