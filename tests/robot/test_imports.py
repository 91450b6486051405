"""robot/'s modules import each other one way (no circles); the cell's data stays light."""

from __future__ import annotations

import ast
import graphlib
import subprocess
import sys
from pathlib import Path

ROBOT = Path(__file__).resolve().parents[2] / "robot"


def _imports(path: Path) -> set[str]:
    """The robot.* modules a file imports anywhere in it (function-level imports too)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "robot":  # from robot import irb120
                out.update(f"robot.{a.name}" for a in node.names)
            elif node.module.startswith("robot."):
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("robot."))
    return out


def robot_import_graph() -> dict[str, set[str]]:
    """Module -> the robot modules it imports (robot/__init__ left out: it re-exports)."""
    return {
        f"robot.{p.stem}": _imports(p) for p in sorted(ROBOT.glob("*.py")) if p.stem != "__init__"
    }


def _reach(g: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for m in g.get(todo.pop(), set()) - seen:
            seen.add(m)
            todo.append(m)
    return seen


def test_robot_modules_have_no_import_circles() -> None:
    g = robot_import_graph()
    order = list(graphlib.TopologicalSorter(g).static_order())  # raises CycleError on a circle
    assert set(order) >= set(g)
    # The data knows no loader, no model and no collision; the loader sits on top.
    assert _reach(g, "robot.cell") <= {
        "robot.tool",
        "robot.surface",
        "robot.calibration",
        "robot.errors",
    }
    assert {"robot.cell", "robot.reach", "robot.collision"} <= _reach(g, "robot.cell_file")
    assert not any("robot.cell_file" in deps for deps in g.values())


def test_a_circle_is_found() -> None:
    with __import__("pytest").raises(graphlib.CycleError):
        list(graphlib.TopologicalSorter({"a": {"b"}, "b": {"a"}}).static_order())


def test_importing_the_cell_data_loads_no_pinocchio_or_fcl() -> None:
    code = "import sys, robot.cell; print('pinocchio' in sys.modules or 'fcl' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
