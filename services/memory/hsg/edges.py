"""The HSG's typed edge store: relation-indexed adjacency both ways.

A landmark can have thousands of out-edges; the queries ask for one relation of a node at a time,
so edges are kept as ``node → relation → {nodes}`` in both directions (an edge lookup is O(result),
not O(degree)). :meth:`SceneGraph.to_networkx` materialises the same edges as a networkx
``MultiDiGraph`` (key = relation) for the node-link view and graph algorithms.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator

from shared.schemas.vocab import EdgeRelation

_EMPTY: frozenset[str] = frozenset()


class EdgeStore:
    def __init__(self) -> None:
        self.out: dict[str, dict[EdgeRelation, set[str]]] = {}
        self.inn: dict[str, dict[EdgeRelation, set[str]]] = {}
        self.per_relation: Counter[EdgeRelation] = Counter()

    def __len__(self) -> int:
        return sum(self.per_relation.values())

    def add(self, u: str, v: str, rel: EdgeRelation) -> None:
        targets = self.out.setdefault(u, {}).setdefault(rel, set())
        if v in targets:
            return
        targets.add(v)
        self.inn.setdefault(v, {}).setdefault(rel, set()).add(u)
        self.per_relation[rel] += 1

    def remove(self, u: str, v: str, rel: EdgeRelation) -> None:
        targets = self.out.get(u, {}).get(rel)
        if not targets or v not in targets:
            return
        targets.discard(v)
        self.inn[v][rel].discard(u)
        self.per_relation[rel] -= 1

    def targets(self, u: str, rel: EdgeRelation) -> set[str] | frozenset[str]:
        return self.out.get(u, {}).get(rel, _EMPTY)

    def sources(self, v: str, rel: EdgeRelation) -> set[str] | frozenset[str]:
        return self.inn.get(v, {}).get(rel, _EMPTY)

    def drop_incident(self, n: str, relations: Iterable[EdgeRelation]) -> None:
        """Remove every edge of ``n`` (either direction) whose relation is in ``relations``."""
        rels = set(relations)
        out = self.out.get(n, {})
        for rel in rels & out.keys():
            for v in out[rel]:
                self.inn[v][rel].discard(n)
            self.per_relation[rel] -= len(out[rel])
            out[rel] = set()
        inn = self.inn.get(n, {})
        for rel in rels & inn.keys():
            for u in inn[rel]:
                self.out[u][rel].discard(n)
            self.per_relation[rel] -= len(inn[rel])
            inn[rel] = set()

    def __iter__(self) -> Iterator[tuple[str, str, EdgeRelation]]:
        """Every edge in a deterministic order (source, relation, target)."""
        for u in sorted(self.out):
            rels = self.out[u]
            for rel in sorted(rels):
                for v in sorted(rels[rel]):
                    yield u, v, rel
