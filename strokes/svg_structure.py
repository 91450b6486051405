"""What an SVG's structure paints, settled on its XML tree before svgelements reads it.

- ``<use>``: :func:`expanded_shapes` counts the shapes a document paints with every
  ``<use>`` expanded (memoised per element, so a 1.5 kB document of 16 nested levels of two
  ``<use>`` each is counted in microseconds: 65,536 shapes), so a bomb is refused before
  svgelements expands it.
- ``<symbol>``: painted only where a ``<use>`` instantiates it (SVG 1.1, 5.5); svgelements
  paints every symbol in place, so :func:`settle` moves each into a ``<defs>`` of its own
  (a ``<use>`` still finds it by id).
- ``<switch>``: paints its first direct child whose conditions hold (SVG 1.1, 5.8);
  svgelements paints them all, so :func:`settle` keeps only that child. Conditions:
  ``requiredExtensions`` fails when it names any (none is supported), ``systemLanguage``
  holds for English (``en``, ``en-*``), ``requiredFeatures`` always holds (SVG 2).
"""

from __future__ import annotations

from xml.etree.ElementTree import Element

__all__ = ["expanded_shapes", "settle", "local_name"]

SVG_NS = "http://www.w3.org/2000/svg"
XLINK_HREF = "{http://www.w3.org/1999/xlink}href"
SHAPES = frozenset({"path", "line", "polyline", "polygon", "rect", "circle", "ellipse"})


def local_name(tag: object) -> str:
    """The tag without its namespace ("" for comments and processing instructions)."""
    return tag.rpartition("}")[2] if isinstance(tag, str) else ""


def _target(use: Element, by_id: dict[str, Element]) -> Element | None:
    href = use.get("href") or use.get(XLINK_HREF) or ""  # svgelements: href wins
    return by_id.get(href[1:]) if href.startswith("#") else None


def expanded_shapes(root: Element, cap: int) -> int:
    """Shapes the document holds with every ``<use>`` replaced by what it refers to (at
    most ``cap + 1``: counting stops there).

    Raises:
        ValueError: a ``<use>`` that refers to itself or to an element holding it.
        RecursionError: elements nested deeper than the interpreter follows.
    """
    by_id = {e.get("id", ""): e for e in root.iter() if e.get("id")}
    memo: dict[int, int] = {}
    active: set[int] = set()

    def count(e: Element) -> int:
        key = id(e)
        if key in memo:
            return memo[key]
        if key in active:
            raise ValueError(f"<use> of #{e.get('id')} refers to an element holding it")
        active.add(key)
        n = 1 if local_name(e.tag) in SHAPES else 0
        for child in e:
            n += count(child)
            if n > cap:
                break
        if local_name(e.tag) == "use":
            target = _target(e, by_id)
            if target is not None:
                n += count(target)
        active.discard(key)
        memo[key] = min(n, cap + 1)
        return memo[key]

    return count(root)


def _passes(e: Element) -> bool:
    if (e.get("requiredExtensions") or "").strip():
        return False
    languages = e.get("systemLanguage")
    if languages is not None:
        tags = [t.strip().lower() for t in languages.split(",")]
        return any(t == "en" or t.startswith("en-") for t in tags)
    return True


def settle(root: Element) -> bool:
    """Rewrite ``root`` in place so that svgelements paints what the SVG specification
    does: symbols only where used, one child of each switch. True when anything changed."""
    parents = {child: parent for parent in root.iter() for child in parent}
    changed = False
    for e in list(root.iter()):
        name = local_name(e.tag)
        if name == "symbol":
            parent = parents.get(e)
            if parent is None or local_name(parent.tag) == "defs":
                continue
            defs = Element(f"{{{SVG_NS}}}defs")
            index = list(parent).index(e)
            parent.remove(e)
            defs.append(e)
            parent.insert(index, defs)
            changed = True
        elif name == "switch":
            children = [c for c in e if local_name(c.tag)]
            chosen = next((c for c in children if _passes(c)), None)
            for c in children:
                if c is not chosen:
                    e.remove(c)
                    changed = True
    return changed
