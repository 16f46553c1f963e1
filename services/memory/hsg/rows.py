"""Parking rows: vehicles linked pairwise (parallel, side by side or nose to tail), rows = components.

A row is a connected component (≥ 2 vehicles) of the pairwise :func:`rules.row_link` graph, so it
is a function of the node states. Its members are ordered along the row's principal axis, pointed
east (or north for a north–south row); members get ``row_id``/``row_index``/``row_size``
attributes, and consecutive members are joined by ``same_row`` edges (a chain, not a clique, so a
30-car row costs 58 edges, not 870; ``get_child_nodes(same_row)`` returns the whole row).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from services.memory.hsg.nodes import ObjectNode


class RowIndex:
    def __init__(self) -> None:
        self.links: dict[str, set[str]] = {}
        self.row_of: dict[str, str] = {}
        self.rows: dict[str, list[str]] = {}

    def set_links(self, node_id: str, linked: Iterable[str]) -> set[str]:
        """Replace ``node_id``'s links; returns the nodes whose row may have changed."""
        new = set(linked)
        old = self.links.pop(node_id, set())
        for n in old - new:
            self.links[n].discard(node_id)
        for n in new:
            self.links.setdefault(n, set()).add(node_id)
        self.links[node_id] = new
        return {node_id} | old | new

    def remove(self, node_id: str) -> set[str]:
        old = self.set_links(node_id, ())
        del self.links[node_id]
        return old - {node_id}

    def regroup(self, seeds: set[str], nodes: Callable[[str], ObjectNode]) -> tuple[list[list[str]], list[list[str]]]:
        """Recompute the rows through ``seeds``: (rows removed, rows created), each an ordered list."""
        removed: list[list[str]] = []
        for s in sorted(seeds):
            rid = self.row_of.get(s)
            if rid is not None and rid in self.rows:
                members = self.rows.pop(rid)
                removed.append(members)
                for m in members:
                    self.row_of.pop(m, None)
        seen: set[str] = set()
        created: list[list[str]] = []
        starts = sorted({m for row in removed for m in row} | seeds)
        for start in starts:
            if start in seen or start not in self.links:
                continue
            comp = self._component(start)
            seen |= comp
            if len(comp) < 2:
                continue
            members = order_row([nodes(m) for m in comp])
            rid = "row_" + min(comp, key=lambda m: nodes(m).seq)
            self.rows[rid] = members
            for m in members:
                self.row_of[m] = rid
            created.append(members)
        return removed, created

    def _component(self, start: str) -> set[str]:
        comp = {start}
        stack = [start]
        while stack:
            for n in self.links.get(stack.pop(), ()):
                if n not in comp:
                    comp.add(n)
                    stack.append(n)
        return comp

    def members(self, node_id: str) -> list[str]:
        rid = self.row_of.get(node_id)
        return list(self.rows[rid]) if rid is not None else []


def row_axis(nodes: list[ObjectNode]) -> tuple[float, float]:
    """Unit principal axis of the members' centroids, pointed east (north when vertical)."""
    pts = np.array([n.centroid for n in nodes], dtype=np.float64)
    centred = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    ax, ay = float(vt[0, 0]), float(vt[0, 1])
    if ax < -1e-9 or (abs(ax) <= 1e-9 and ay < 0):
        ax, ay = -ax, -ay
    return ax, ay


def order_row(nodes: list[ObjectNode]) -> list[str]:
    ax, ay = row_axis(nodes)
    keyed = sorted(nodes, key=lambda n: (n.centroid[0] * ax + n.centroid[1] * ay, n.seq))
    return [n.id for n in keyed]
