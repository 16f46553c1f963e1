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
        d = self.distances(ctx, cur)
        if not d:
            return []
        ranked = sorted(cur, key=d.__getitem__)
        return [next((i for i in ranked if not ctx.is_sighting(i)), ranked[0])]  # a landmark's sighting last

    def distances(self, ctx: Context, cur: Ids) -> dict[str, tuple[float, float, tuple[int, int]]]:
        """Each candidate's (distance to the reference, to its centre, order) — empty when the named
        landmark (or the UAV's position) is unknown."""
        where = self._reference(ctx) if cur else None
        if where is None:
            return {}
        ref, centre = where
        out = {}
        for i in cur:
            n = ctx.node(i)
            out[i] = float(ref.distance(shapely.Point(n.centroid))), distance(n.centroid, centre), n.order_key
        return out

    def _reference(self, ctx: Context) -> tuple[shapely.Geometry, tuple[float, float]] | None:
        if is_uav(self.name):
            if ctx.uav is None:
                return None
            return shapely.Point(ctx.uav), (ctx.uav.x, ctx.uav.y)
        lms = match_landmarks(self.name, ctx.graph.landmark_nodes(), self.cutoff)
        if not lms:
            return None
        ref: shapely.Geometry = shapely.union_all([lm.geom for lm in lms])
        centre = lms[0].centroid
        if self.other is not None:
            others = match_landmarks(self.other, ctx.graph.landmark_nodes(), self.cutoff)
            if not others:
                return None
            ref = meeting_point(ref, shapely.union_all([lm.geom for lm in others]))
            c = ref.centroid
            centre = (c.x, c.y)
        return ref, centre

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        if not is_uav(self.name):
            yield f"fuzzy name cut-off {self.cutoff:.0f} → {RELAXED_CUTOFF:.0f}", replace(self, cutoff=RELAXED_CUTOFF)
        if self.other is not None:
            yield f"nearest to {self.name!r} alone", replace(self, other=None, cutoff=RELAXED_CUTOFF)


@step_for(NearestTo)
def _nearest(p: OpParams) -> Step:
    assert isinstance(p, NearestTo)
    return NearestStep(p.name, p.other)
