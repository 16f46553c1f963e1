"""``filter_by_class``: the target class (never dropped for another class)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.query.step import Step, step_for
from shared.schemas.query import (
    FilterByClass,
    OpMethod,
    OpParams,
    resolve_class,
)
from shared.schemas.vocab import ObjectClass

CLASS_KIN: dict[ObjectClass, tuple[ObjectClass, ...]] = {
    ObjectClass.CAR: (ObjectClass.VAN_TRUCK,),
    ObjectClass.VAN_TRUCK: (ObjectClass.CAR,),
    ObjectClass.PARKING_LOT: (ObjectClass.GROUND, ObjectClass.ROAD),
    ObjectClass.ROAD: (ObjectClass.PARKING_LOT,),
    ObjectClass.GROUND: (ObjectClass.TREE_VEGETATION, ObjectClass.PARKING_LOT),
    ObjectClass.TREE_VEGETATION: (ObjectClass.GROUND,),
}


@dataclass
class ClassStep(Step):
    label: str
    classes: frozenset[ObjectClass]
    method = OpMethod.FILTER_BY_CLASS
    backtrackable = True

    def detail(self) -> str:
        return self.label

    def run(self, ctx: Context, cur: Ids) -> Ids:
        return [i for i in cur if ctx.node(i).object_class in self.classes]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        wider = set(self.classes)
        for c in self.classes:
            wider |= set(CLASS_KIN.get(c, ()))
        if wider != self.classes:
            names = ",".join(sorted(c.value for c in wider))
            yield f"{self.label} → {names}", ClassStep(names, frozenset(wider))


@step_for(FilterByClass)
def _class(p: OpParams) -> Step:
    assert isinstance(p, FilterByClass)
    return ClassStep(p.object_class, frozenset(resolve_class(p.object_class)))
