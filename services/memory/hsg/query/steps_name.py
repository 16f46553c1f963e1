"""``get_geonode_by_name``: the landmarks a chain starts from."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

from services.memory.hsg.names import RELAXED_CUTOFF, STRICT_CUTOFF, match_landmarks
from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.query.step import Step, step_for
from shared.schemas.query import (
    GetGeonodeByName,
    OpMethod,
    OpParams,
)


@dataclass
class NameStep(Step):
    name: str
    cutoff: float = STRICT_CUTOFF
    everything: bool = False  # the last rung: every landmark
    method = OpMethod.GET_GEONODE_BY_NAME

    def detail(self) -> str:
        return repr(self.name)

    def run(self, ctx: Context, cur: Ids) -> Ids:
        lms = ctx.graph.landmark_nodes()
        if self.everything:
            return [lm.id for lm in lms]
        return [lm.id for lm in match_landmarks(self.name, lms, self.cutoff)]

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        yield f"fuzzy name cut-off {self.cutoff:.0f} → {RELAXED_CUTOFF:.0f}", replace(self, cutoff=RELAXED_CUTOFF)
        yield "every landmark", replace(self, everything=True)


@step_for(GetGeonodeByName)
def _name(p: OpParams) -> Step:
    assert isinstance(p, GetGeonodeByName)
    return NameStep(p.name)
