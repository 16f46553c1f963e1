"""``filter_by_attribute``: colour, size, shape, kind."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

from services.memory.hsg.colors import family
from services.memory.hsg.nodes import Node, ObjectNode
from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.query.evidence import FAMILY, MISREAD, UNREAD, colour_likelihood
from services.memory.hsg.query.step import Evidence, Step, step_for
from shared.schemas.query import (
    FilterByAttribute,
    OpMethod,
    OpParams,
)
from shared.schemas.vocab import Color

SIZE_WORDS = {"large": "large", "big": "large", "huge": "large", "small": "small", "little": "small"}
SIZE_WORDS |= {"compact": "small", "tiny": "small", "medium": "medium", "mid": "medium"}


@dataclass
class AttributeStep(Step):
    key: str
    value: str
    level: int = 0  # colour: 0 exact, 1 family, 2 family or unknown; size: 1 = neighbouring sizes
    method = OpMethod.FILTER_BY_ATTRIBUTE
    backtrackable = True

    def detail(self) -> str:
        return f"{self.key}={self.value}"

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if self.key == "color":
            return [i for i in cur if self._colour_ok(ctx.node(i))]
        if self.key == "size":
            return self._by_size(ctx, cur)
        want = self.value.strip().lower()
        out = []
        for i in cur:
            attrs = ctx.node(i).attributes()
            have = attrs.get(self.key, "") or (attrs.get("phrase", "") if self.key == "kind" else "")
            if want and want in have.lower():
                out.append(i)
        return out

    def _colour_ok(self, node: Node) -> bool:
        want, c = Color(self.value), node.color
        if c is None:  # only an object can be of a colour nobody read
            return self.level >= 2 and isinstance(node, ObjectNode)
        return c is want or second_reading(node, want) or (self.level >= 1 and c in family(want))

    def evidence(self, ctx: Context, rejected: Ids) -> dict[str, Evidence]:
        """Colour: the likelihood of the wanted colour given the node's colour observations."""
        if self.key != "color":
            return super().evidence(ctx, rejected)
        want = Color(self.value)
        out: dict[str, Evidence] = {}
        for i in rejected:
            n = ctx.node(i)
            w = colour_likelihood(n, want)
            if not isinstance(n, ObjectNode) and n.color is None:
                note = "constraint dropped"
            elif w == FAMILY:
                note = f"colour {self.value} → its family"
            elif w == UNREAD:
                note = f"colour {self.value} → family or unknown"
            elif w <= MISREAD:
                note = f"colour {self.value} doubted (seen {n.color.value if n.color else 'no colour'})"
            else:
                note = f"colour {self.value} in part of the readings ({w:.2f})"
            out[i] = Evidence(w, note)
        return out

    def _by_size(self, ctx: Context, cur: Ids) -> Ids:
        word = SIZE_WORDS.get(self.value.strip().lower())
        if word is None:
            return []
        ok = {"small": {"small"}, "medium": {"medium"}, "large": {"large"}}[word]
        if self.level >= 1:
            ok |= {"medium"}
        return [i for i in cur if size_class(ctx, ctx.node(i)) in ok]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if self.key == "color":
            yield f"colour {self.value} → its family", replace(self, level=1)
            yield f"colour {self.value} → family or unknown", replace(self, level=2)
        elif self.key == "size":
            yield f"size {self.value} → or medium", replace(self, level=1)


#: A colour that got this share of an object's colour votes is one of its colours, not only the
#: majority: a gray car read as silver in 6 of 10 frames is still "the gray car" people see.
SECOND_READING_SHARE = 0.35


def second_reading(node: Node, want: Color) -> bool:
    if not isinstance(node, ObjectNode) or not node.color_votes:
        return False
    total = sum(node.color_votes.values())
    return total > 0 and node.color_votes.get(want.value, 0.0) >= SECOND_READING_SHARE * total


def size_class(ctx: Context, node: Node) -> str:
    """small / medium / large by area tercile among the objects of the node's class."""
    areas = sorted(o.area for o in ctx.graph.objects.values() if o.object_class is node.object_class)
    if len(areas) < 3:
        return "medium"
    lo, hi = areas[len(areas) // 3], areas[(2 * len(areas)) // 3]
    if node.area < lo:
        return "small"
    if node.area > hi:
        return "large"
    return "medium"


@step_for(FilterByAttribute)
def _attribute(p: OpParams) -> Step:
    assert isinstance(p, FilterByAttribute)
    return AttributeStep(p.key, p.value)
