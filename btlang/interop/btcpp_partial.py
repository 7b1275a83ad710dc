"""``btlang import --partial``: the largest part of a BT.CPP tree that btlang translates exactly.

A Nav2 navigator wraps its reactive core in nodes btlang refuses (RecoveryNode, PipelineSequence,
RateController, Sequence with memory). With ``--partial`` the importer looks below each refused
node for subtrees it can translate whole, keeps the one with the most leaves, and lists every
refusal it met on the way (located, with its reason): the written spec says at its top that it
is a part, and what was left out. Nothing inside the part is changed or approximated: a subtree
is kept only when every node of it translates.
"""

from __future__ import annotations

import copy
from typing import Any

from btlang.errors import SpecValidationError


def _leaves(tree: dict[str, Any]) -> int:
    for kind in ("sequence", "fallback"):
        if kind in tree:
            return sum(_leaves(child) for child in tree[kind])
    return 1


def largest_translatable(importer: Any, root: Any, path: tuple[str, ...]) -> tuple[dict[str, Any], list[str], Any]:
    """(the translated subtree with the most leaves, the refusals met, as "line:col <Tag>: why",
    the XML element it translates). The importer's own refusal when nothing below the root
    translates either."""
    state = ("names", "next_suffix", "todo", "count", "entries", "ports", "kind_of_id")
    clean = {k: copy.copy(getattr(importer, k)) for k in state}
    best: tuple[int, Any, tuple[str, ...]] | None = None
    cut: list[str] = []
    first_error: SpecValidationError | None = None
    stack = [(root, path)]
    while stack:
        element, where = stack.pop()
        for k in state:
            setattr(importer, k, copy.copy(clean[k]))
        try:
            tree = importer.convert(element, where)
        except SpecValidationError as err:
            loc = err.location
            if loc is not None and loc.line is not None and (loc.line, loc.column) == (element.line, element.col):
                # The element itself is refused: look below it.
                cut.append(f"{loc.line}:{loc.column} <{element.tag}>: {err.message}")
                children, below = list(element.children), where
                if element.tag == "SubTree" and element.attrs.get("ID") in importer.trees:
                    tree_id = element.attrs["ID"]
                    # A SubTree that includes itself has no part below it: its body holds the same SubTree.
                    children = [] if tree_id in where else list(importer.trees[tree_id].children)
                    below = where + (tree_id,)
                stack += [(child, below) for child in reversed(children)]
            else:  # a node below it is refused: that node is found when its own turn comes
                stack += [(child, where) for child in reversed(element.children)]
            first_error = first_error or err
            continue
        size = _leaves(tree)
        if best is None or size > best[0]:
            best = (size, element, where)
    if best is None:
        assert first_error is not None
        raise first_error
    # Translate the chosen part again from a clean state: its names do not depend on the search.
    for k in state:
        setattr(importer, k, copy.copy(clean[k]))
    tree = importer.convert(best[1], best[2])
    return tree, sorted(set(cut), key=lambda c: tuple(int(v) for v in c.split()[0].split(":"))), best[1]
