"""``nearest_to``: the candidate nearest to a named landmark, a junction, or the UAV."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

import shapely

from services.memory.hsg.names import RELAXED_CUTOFF, STRICT_CUTOFF, is_uav, match_landmarks
from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.query.step import Step, step_for
from services.memory.hsg.rules import (
    meeting_point,
)
from shared.geometry import distance
from shared.schemas.query import (
    NearestTo,
    OpMethod,
    OpParams,
)


@dataclass
class NearestStep(Step):
    name: str
    other: str | None = None
    cutoff: float = STRICT_CUTOFF
    method = OpMethod.NEAREST_TO

    def detail(self) -> str:
        return repr(self.name) + (f" & {self.other!r}" if self.other else "")

    def run(self, ctx: Context, cur: Ids) -> Ids:
        if not cur:
            return []
        if is_uav(self.name):
            if ctx.uav is None:
                return []
            ref: shapely.Geometry = shapely.Point(ctx.uav)
            centre = (ctx.uav.x, ctx.uav.y)
        else:
            lms = match_landmarks(self.name, ctx.graph.landmark_nodes(), self.cutoff)
            if not lms:
                return []
            ref = shapely.union_all([lm.geom for lm in lms])
            centre = lms[0].centroid
            if self.other is not None:
                others = match_landmarks(self.other, ctx.graph.landmark_nodes(), self.cutoff)
                if not others:
                    return []
                ref = meeting_point(ref, shapely.union_all([lm.geom for lm in others]))
                c = ref.centroid
                centre = (c.x, c.y)

        def key(i: str) -> tuple[float, float, tuple[int, int]]:
            n = ctx.node(i)
            return float(ref.distance(shapely.Point(n.centroid))), distance(n.centroid, centre), n.order_key

        ranked = sorted(cur, key=key)
        return [next((i for i in ranked if not ctx.is_sighting(i)), ranked[0])]  # a landmark's sighting last

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if not is_uav(self.name):
            yield f"fuzzy name cut-off {self.cutoff:.0f} → {RELAXED_CUTOFF:.0f}", replace(self, cutoff=RELAXED_CUTOFF)
        if self.other is not None:
            yield f"nearest to {self.name!r} alone", replace(self, other=None, cutoff=RELAXED_CUTOFF)


@step_for(NearestTo)
def _nearest(p: OpParams) -> Step:
    assert isinstance(p, NearestTo)
    return NearestStep(p.name, p.other)
