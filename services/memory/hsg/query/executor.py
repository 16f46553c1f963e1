"""The executor: run the steps, relax a step that empties the candidates, choose the answer."""

from __future__ import annotations

from dataclasses import dataclass

from services.memory.hsg.graph import BLOCK_ID, SceneGraph
from services.memory.hsg.nodes import LandmarkNode, Node, ObjectNode
from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.query.evidence import confidence
from services.memory.hsg.query.scored import ScoredRun, runner_up
from services.memory.hsg.query.step import STEPS, Step
from services.memory.hsg.query.steps_children import ChildStep
from services.memory.hsg.query.steps_class import ClassStep
from services.memory.hsg.query.steps_ordinal import OrdinalStep
from services.memory.hsg.query.trace import count_nodes, join_trace, trace_line
from shared.geometry import Point2D, distance
from shared.schemas.memory import Layer
from shared.schemas.query import (
    QueryRequest,
    QueryResult,
    TraceStep,
    bind_chain,
)
from shared.settings.memory import RelationParams

MAX_CANDIDATES_LISTED = 50


@dataclass
class _Outcome:
    ids: Ids
    note: str


class QueryExecutor:
    """Runs a :class:`QueryRequest` on one scene graph."""

    def __init__(self, graph: SceneGraph, rules: RelationParams | None = None) -> None:
        self.graph = graph
        self.rules = rules or graph.rules

    def run(self, req: QueryRequest) -> QueryResult:
        """Execute; raises :class:`shared.schemas.query.ChainError` only for a chain that does not bind.

        With ``relax`` the steps weigh the candidates (:mod:`.scored`); without, each step keeps or
        drops them and the first that keeps none ends the query.
        """
        steps = [STEPS[type(op.params)](op.params) for op in bind_chain(req.chain)]
        ctx = Context(self.graph, self.rules, req.uav_position)
        start = [lm.id for lm in self.graph.landmark_nodes()] + list(self.graph.objects)  # already in order
        if req.relax:
            return self._scored(ctx, steps, start, req.max_trials)
        inputs: list[Ids] = []
        cur = start
        trace: list[TraceStep] = []
        trials = 0
        failure = ""
        for i, step in enumerate(steps):
            inputs.append(cur)
            out = step.run(ctx, cur)
            if out:
                trace.append(TraceStep(method=step.method, detail=step.detail(), count=len(out)))
                cur = out
                continue
            if not req.relax or trials >= req.max_trials:
                failure = "relaxation is off" if not req.relax else f"no trials left (max_trials={req.max_trials})"
                trace.append(TraceStep(method=step.method, detail=step.detail(), count=0, note=failure))
                cur = []
                break
            trials += 1
            outcome = self._fallback(ctx, steps, inputs, i)
            trace.append(
                TraceStep(
                    method=step.method, detail=step.detail(), count=len(outcome.ids), fallback=True, note=outcome.note
                )
            )
            cur = outcome.ids
            if not cur:
                failure = "no candidates left to relax"
                break
        return self._result(ctx, cur, trace, trials, failure)

    def _scored(self, ctx: Context, steps: list[Step], start: Ids, max_trials: int) -> QueryResult:
        out = ScoredRun(ctx, steps, max_trials).run(start)
        cands = [i for i in out.front if i != BLOCK_ID]
        if not cands:
            return self._result(ctx, [], out.trace, out.trials, out.failure)
        chosen = choose(ctx, cands).id
        second = runner_up(ctx, out.score, chosen)
        trials = 0
        for t, ev in zip(out.trace, out.evidence, strict=False):
            mine = ev.get(chosen)
            t.evidence = {k: round(ev[k].weight if k in ev else 1.0, 4) for k in (chosen, second) if k is not None}
            t.fallback = mine is not None and mine.weight < 1.0
            t.note = mine.note[:500] if t.fallback and mine is not None else ""
            trials += t.fallback
        result = self._result(ctx, cands, out.trace, trials, out.failure)
        best = out.score[chosen]
        return result.model_copy(
            update={
                "match_confidence": confidence(best, None if second is None else out.score[second]),
                "match_score": best,
                "runner_up": second,
            }
        )

    def _fallback(self, ctx: Context, steps: list[Step], inputs: list[Ids], i: int) -> _Outcome:
        step, cur = steps[i], inputs[i]
        if step.backtrackable and _checks_an_ordinal(steps, i):
            widened = self._backtrack(ctx, steps, inputs, i, OrdinalStep)
            if widened is not None:
                return widened
        for note, relaxed in step.ladder(ctx):
            out = relaxed.run(ctx, cur)
            if out:
                steps[i] = relaxed
                return _Outcome(out, note)
        if step.backtrackable:
            widened = self._backtrack(ctx, steps, inputs, i, ChildStep)
            if widened is not None:
                return widened
        if isinstance(step, ClassStep):
            # Never another class in the target's place: only the landmarks (the anchor) remain.
            return _Outcome(
                [c for c in cur if ctx.node(c).layer is not Layer.OBJECT], "constraint dropped (landmarks only)"
            )
        return _Outcome(cur, "constraint dropped")

    def _backtrack(
        self, ctx: Context, steps: list[Step], inputs: list[Ids], i: int, kind: type[Step]
    ) -> _Outcome | None:
        """Widen the nearest upstream step of ``kind`` and re-run the steps up to ``i`` strictly."""
        j = next((k for k in range(i - 1, -1, -1) if isinstance(steps[k], kind)), None)
        if j is None:
            return None
        for note, relaxed in steps[j].ladder(ctx):
            cur = relaxed.run(ctx, inputs[j])
            staged = [cur]
            for k in range(j + 1, i + 1):
                if not cur:
                    break
                cur = steps[k].run(ctx, cur)
                staged.append(cur)
            if cur:
                steps[j] = relaxed
                for k in range(j + 1, i + 1):
                    inputs[k] = staged[k - j - 1]
                return _Outcome(cur, f"widened step {j + 1} {steps[j].method} ({note})")
        return None

    def _result(self, ctx: Context, cur: Ids, trace: list[TraceStep], trials: int, failure: str) -> QueryResult:
        cands = [i for i in cur if i != BLOCK_ID]
        lines = [trace_line(t) for t in trace]
        if not cands:
            why = failure or "the chain ended with no candidates"
            lines.append(f"Query completed: nothing found ({why}).")
            return QueryResult(
                found=False, relaxed=trials > 0, trials=trials, trace=trace, trace_text=join_trace(lines)
            )
        chosen = choose(ctx, cands)
        where = f"at ({chosen.centroid[0]:.1f}, {chosen.centroid[1]:.1f})"
        tail = f", distance = {distance(ctx.uav, chosen.centroid):.2f} m" if ctx.uav is not None else ""
        kind = "geo" if chosen.layer is Layer.LANDMARK else chosen.layer.value
        label = chosen.id + (f" {chosen.name}" if chosen.name and chosen.layer is Layer.LANDMARK else "")
        lines.append(
            f"Query completed: {count_nodes(len(cands))} found — {label} ({kind}) {where}, "
            f"confidence {chosen.confidence:.2f}{tail}."
        )
        return QueryResult(
            found=True,
            node_id=chosen.id,
            node_layer=chosen.layer.value,
            node_class=chosen.object_class.value,
            position=Point2D(*chosen.centroid),
            candidates=cands[:MAX_CANDIDATES_LISTED],
            relaxed=trials > 0,
            trials=trials,
            confidence=min(max(chosen.confidence, 0.0), 1.0),
            trace=trace,
            trace_text=join_trace(lines),
        )


def _checks_an_ordinal(steps: list[Step], i: int) -> bool:
    """Is step ``i`` a check on what an ordinal picked (only filters between them)?"""
    for k in range(i - 1, -1, -1):
        if isinstance(steps[k], OrdinalStep):
            return True
        if not steps[k].backtrackable:
            return False
    return False


def choose(ctx: Context, ids: Ids) -> Node:
    """argmax confidence, objects before landmarks (and before a landmark's own sighting); ties:
    sightings, last seen, creation order."""
    nodes = [ctx.node(i) for i in ids]
    objects = [n for n in nodes if isinstance(n, ObjectNode)]
    pool: list[Node] = list(objects) if objects else [n for n in nodes if isinstance(n, LandmarkNode)] or nodes
    ranked = sorted(pool, key=lambda n: (-n.confidence, -n.sightings, -n.last_seen, n.order_key))
    return next((n for n in ranked if not ctx.is_sighting(n.id)), ranked[0])
