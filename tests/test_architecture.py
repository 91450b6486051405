"""Dependencies flow one way: parsed with ``ast`` (every import, function-level ones too).

- no import cycles between the modules of ``robot``, ``strokes``, ``planner``, ``benchmarks``;
- the library (anything outside ``planner/cli``) imports neither ``argparse``, ``planner.cli``
  nor rich's console, table or progress: the CLI parses, prints and draws bars;
- ``strokes`` knows nothing of robots or planners, ``robot`` nothing of strokes or planners;
- ``safeio`` (the reader of the user's files every package shares) imports none of ours;
- ``planner/check`` imports nothing of the planner's own code paths (ik, path, retime).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("safeio", "robot", "strokes", "planner", "benchmarks")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def modules() -> dict[str, Path]:
    """Every module of our packages by dotted name."""
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _imported(node: ast.Import | ast.ImportFrom, here: str, is_pkg: bool) -> Iterator[str]:
    """Dotted names ``node`` imports; ``from pkg import sub`` names the submodule ``pkg.sub``."""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names)
        return
    base = node.module or ""
    if node.level:
        anchor = here.split(".") if is_pkg else here.split(".")[:-1]
        anchor = anchor[: len(anchor) - (node.level - 1)]
        base = ".".join([*anchor, base] if base else anchor)
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        yield sub if sub in modules() else base


@cache
def imports() -> dict[str, frozenset[str]]:
    """Each module's imports (all of them, at any depth of the syntax tree)."""
    graph = {}
    for name, path in modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        is_pkg = path.name == "__init__.py"
        found = {
            target
            for node in ast.walk(tree)
            if isinstance(node, ast.Import | ast.ImportFrom)
            for target in _imported(node, name, is_pkg)
        }
        graph[name] = frozenset(found)
    return graph


def internal_edges() -> dict[str, set[str]]:
    """Imports between our own modules (an import of a package is an edge to its __init__)."""
    mods = modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, targets in imports().items():
        for t in targets:
            while t and t not in mods:  # ``import a.b.c`` of a name inside a module
                t = t.rpartition(".")[0]
            if t and t != m:
                edges[m].add(t)
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))
    return found


def _in(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def offenders(importers: str, forbidden: tuple[str, ...], exempt: str | None = None) -> list[str]:
    """``module -> import`` lines where a module under ``importers`` imports a forbidden one."""
    return sorted(
        f"{m} -> {t}"
        for m, targets in imports().items()
        if _in(m, importers) and not (exempt and _in(m, exempt))
        for t in targets
        if any(_in(t, f) for f in forbidden)
    )


# The robot.cell <-> robot.collision <-> robot.reach circle is the `core` helper's (robot/),
# and the check package's split (its import of planner.io) the `check` helper's; both are
# restructured there, not here. Listed so that every other circle fails now.
def test_the_parser_sees_function_level_imports() -> None:
    assert "planner.io.export" in imports()["planner.pipeline"]  # a lazy import
    assert "robot.irb120" in imports()["planner.retime.settings"]  # ``from robot import irb120``
    found = cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()})
    assert found == [["a", "b", "c"]]


def test_no_import_cycles() -> None:
    assert cycles(internal_edges()) == []


def test_library_does_not_import_the_cli() -> None:
    forbidden = ("argparse", "planner.cli", "rich.console", "rich.table", "rich.progress")
    for pkg in ("robot", "strokes", "planner"):
        assert offenders(pkg, forbidden, exempt="planner.cli") == []


def test_strokes_and_robot_stand_alone() -> None:
    assert offenders("strokes", ("robot", "planner")) == []
    assert offenders("robot", ("strokes", "planner")) == []


def test_the_shared_reader_imports_none_of_ours() -> None:
    assert offenders("safeio", ("robot", "strokes", "planner", "benchmarks")) == []


def test_check_does_not_use_the_planners_code_paths() -> None:
    forbidden = ("planner.ik", "planner.path", "planner.retime")
    assert offenders("planner.check", forbidden) == []


# -- inside planner/retime: one concept a module, each importing only those below it --------

#: The layers of ``planner.retime``, lowest first (its ``__init__`` documents them).
RETIME_LAYERS = (
    "settings", "kernels", "spline", "dynamics", "zones", "profile", "grid", "pieces",
    "problem", "refine", "solvers", "checks", "sample", "timing",
)  # fmt: skip


def _retime_layer(name: str) -> int:
    """The layer of module ``planner.retime.<name>`` (a subpackage's modules: its layer)."""
    top = name.removeprefix("planner.retime.").split(".")[0]
    return RETIME_LAYERS.index(top)


def layer_offenders(edges: dict[str, set[str]]) -> list[str]:
    """``module -> import`` lines where a module of ``planner.retime`` imports the package
    itself or a module of its own layer or a higher one (within a subpackage, its modules
    are one layer and may import each other)."""
    out = []
    for m, targets in edges.items():
        if not m.startswith("planner.retime."):
            continue
        for t in targets:
            if not t.startswith("planner.retime"):
                continue
            if t == "planner.retime" or _retime_layer(t) > _retime_layer(m):
                out.append(f"{m} -> {t}")
            elif _retime_layer(t) == _retime_layer(m) and "." not in m.removeprefix(
                "planner.retime."
            ) + t.removeprefix("planner.retime."):
                out.append(f"{m} -> {t}")  # (two modules of one layer, no subpackage)
    return sorted(out)


def test_retime_modules_import_only_lower_layers() -> None:
    retime = [m for m in modules() if m.startswith("planner.retime.")]
    assert {m.removeprefix("planner.retime.").split(".")[0] for m in retime} == set(RETIME_LAYERS)
    assert layer_offenders(internal_edges()) == []
    # the rule can fail: an import upward and one of the package from inside
    bad = {
        "planner.retime.spline": {"planner.retime.refine"},
        "planner.retime.zones": {"planner.retime"},
    }
    assert layer_offenders(bad) == [
        "planner.retime.spline -> planner.retime.refine", "planner.retime.zones -> planner.retime"
    ]  # fmt: skip


# -- sizes: modules small enough to read, named for their concept ----------------------------

#: Most non-blank lines of a module, and of a function's body (its docstring aside).
MODULE_LINES = 600
FUNCTION_LINES = 80
#: Module names that say a technique or a leftover, not a concept.
TECHNIQUE_NAMES = ("_pass", "_fast", "_utils", "_helpers", "_misc", "_old", "_new")


def size_offenders(source: str, where: str) -> list[str]:
    """What in ``source`` breaks the size rules: the module over :data:`MODULE_LINES`
    non-blank lines, each function whose body without its docstring has over
    :data:`FUNCTION_LINES` non-blank lines (nested functions count in their parents too)."""
    lines = source.splitlines()
    out = []
    n = sum(1 for line in lines if line.strip())
    if n > MODULE_LINES:
        out.append(f"{where}: {n} lines")
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        body = node.body
        first = body[0]
        doc = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
        start = (first.end_lineno or first.lineno) + 1 if doc and len(body) > 1 else body[0].lineno
        assert node.end_lineno is not None
        n = sum(1 for line in lines[start - 1 : node.end_lineno] if line.strip())
        if n > FUNCTION_LINES:
            out.append(f"{where}:{node.lineno} {node.name}: {n} lines")
    return out


def test_size_rules_can_fail() -> None:
    long_function = "def f():\n    '''doc'''\n" + "    x = 1\n" * (FUNCTION_LINES + 1)
    assert size_offenders(long_function, "m") == [f"m:1 f: {FUNCTION_LINES + 1} lines"]
    documented = "def f():\n    '''" + "doc\n" * 200 + "'''\n" + "    x = 1\n" * FUNCTION_LINES
    assert size_offenders(documented, "m") == []  # (a docstring is the contract: not counted)
    assert size_offenders("x = 1\n" * (MODULE_LINES + 1), "m") == [f"m: {MODULE_LINES + 1} lines"]


def test_modules_and_functions_are_small_enough_to_read() -> None:
    found = []
    for path in modules().values():
        found += size_offenders(path.read_text(encoding="utf-8"), str(path.relative_to(ROOT)))
    assert found == []


def test_modules_are_named_for_their_concept() -> None:
    bad = [n for n in modules() if any(n.rpartition(".")[2].endswith(t) for t in TECHNIQUE_NAMES)]
    assert bad == []
