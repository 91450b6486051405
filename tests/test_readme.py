"""The README's Python example runs as written (on the bundled picture), so it cannot rot."""

from __future__ import annotations

import re
from pathlib import Path

from planner.pipeline import demo_input

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_api_example_plans_a_valid_painting() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "the README lost its Python example"
    code = blocks[0].replace('"picture.png"', repr(str(demo_input())))
    scope: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - our own README
    report = scope["report"]
    assert report.ok  # type: ignore[attr-defined]
    assert len(scope["trajectory"].t) > 100  # type: ignore[attr-defined]
