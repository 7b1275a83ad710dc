"""Graph algorithms of the leaf graph: reachability, a cycle, the longest path (by Σ τ)."""

from __future__ import annotations

from typing import Any

N = tuple[str, int]  # (leaf, index of its activity)


def point_text(witness: dict[str, Any] | None) -> str:
    if not witness:
        return "a state not proved absent"
    return ", ".join(f"{k}={float(v):.4g}" for k, v in witness.items())


def reachable(edges: dict[N, dict[N, Any]], sources: set[N]) -> set[N]:
    seen: set[N] = set()
    todo = list(sources)
    while todo:
        a = todo.pop()
        if a not in seen:
            seen.add(a)
            todo += list(edges.get(a, {}))
    return seen


def find_cycle(edges: dict[N, dict[N, Any]]) -> list[N] | None:
    state: dict[N, int] = {}
    stack: list[N] = []

    def visit(a: N) -> list[N] | None:
        state[a] = 1
        stack.append(a)
        for b in edges.get(a, {}):
            if state.get(b) == 1:
                return stack[stack.index(b):] + [b]
            if b not in state:
                found = visit(b)
                if found:
                    return found
        stack.pop()
        state[a] = 2
        return None

    for a in sorted(edges):
        if a not in state:
            found = visit(a)
            if found:
                return found
    return None


def longest_path(edges: dict[N, dict[N, Any]], tau: dict[N, float]) -> tuple[float, list[N]]:
    best: dict[N, tuple[float, list[N]]] = {}

    def longest(a: N) -> tuple[float, list[N]]:
        if a not in best:
            tails = [longest(b) for b in edges[a]]
            tail = max(tails, key=lambda t: t[0]) if tails else (0.0, [])
            best[a] = (tau[a] + tail[0], [a] + tail[1])
        return best[a]

    return max((longest(a) for a in sorted(edges)), key=lambda t: t[0], default=(0.0, []))
