"""The scored run: every step weighs the candidates instead of keeping or dropping them.

Each live candidate carries a log score, the sum over the steps of ``log evidence`` (see
:mod:`.evidence`). The *front* is the set of best-scoring candidates (equal scores); steps that
depend on the set — a generator (``get_geonode_by_name``, ``get_child_nodes``), an ordinal, a
nearest pick — run on the front, filters score the live candidates. So the relaxation of the
paper's Algorithm 2 is what the scores do: when no candidate meets a filter, the ones that meet
its loosest readings lead, a count is widened before a colour is doubted (``SPREAD`` > ``FAMILY``),
and a wrongly-coloured but otherwise perfect candidate beats one that is the right colour but
meets no reading of a relation. Hard where logic is hard: the target class filters, and a named
anchor that is not on the map ends the query with ``found=False``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from services.memory.hsg.query.context import Context, Ids, same_place
from services.memory.hsg.query.evidence import CLAMP, DROPPED, NEAR_TAU_M, SPREAD, rung_weight
from services.memory.hsg.query.step import Evidence, Step
from services.memory.hsg.query.steps_children import ChildStep
from services.memory.hsg.query.steps_class import ClassStep
from services.memory.hsg.query.steps_name import NameStep
from services.memory.hsg.query.steps_nearest import NearestStep
from services.memory.hsg.query.steps_ordinal import OrdinalStep
from shared.schemas.memory import Layer
from shared.schemas.query import TraceStep

#: Scores this close are a tie (the front).
TIE = 1e-9
#: The pool a filter scores: the whole front, and behind it the best ``BEAM_SIZE`` candidates no
#: further than ``BEAM_LOG`` below the best (two constraints no reading meets). The size bounds a
#: query's cost (a filter on a landmark's hundred neighbours).
BEAM_SIZE = 32
BEAM_LOG = -2.0 * math.log(DROPPED)


@dataclass
class Scored:
    """The outcome of a scored run."""

    score: dict[str, float]
    front: Ids
    trace: list[TraceStep]
    trials: int
    failure: str = ""
    #: per step, the evidence the candidates got (a candidate missing from a step's map scored 1)
    evidence: list[dict[str, Evidence]] = field(default_factory=list)


@dataclass
class _Stage:
    """What a generator started from (a filter that nobody meets may widen it and re-run)."""

    index: int
    front: Ids
    base: float


class ScoredRun:
    """One scored execution of bound steps on a context."""

    def __init__(self, ctx: Context, steps: list[Step], max_trials: int) -> None:
        self.ctx = ctx
        self.steps = steps
        self.max_trials = max_trials
        self.score: dict[str, float] = {}
        self.stages: list[_Stage] = []

    def run(self, start: Ids) -> Scored:
        self.score = dict.fromkeys(start, 0.0)
        out = Scored(self.score, list(start), [], 0)
        for i, step in enumerate(self.steps):
            # Every start node scores 0 and the start comes in graph order, so the first front is the
            # start itself: sorting every node of a 10k graph for it was most of a chain's time.
            front = list(start) if i == 0 else self.front()
            if isinstance(step, (NameStep, ChildStep)):
                ev = self._generate(i, step, front)
            elif isinstance(step, ClassStep):
                ev = self._classes(step, front)
            elif isinstance(step, OrdinalStep):
                ev = self._ordinal(step, front)
            elif isinstance(step, NearestStep):
                ev = self._nearest(i, step, front)
            else:
                ev = self._filter(i, step)
            out.evidence.append(ev)
            if not self.score:
                why = f"no landmark named {step.detail()} is on the map" if isinstance(step, NameStep) else ""
                out.failure = why or "no candidates left"
                out.trace.append(TraceStep(method=step.method, detail=step.detail(), count=0, note=out.failure))
                break
            new_front = self.front()
            lead = [ev[k] for k in new_front if k in ev]
            if lead and lead[0].weight < 1.0:  # nobody met the strict reading: the scores relaxed it
                if out.trials >= self.max_trials:
                    out.failure = f"no trials left (max_trials={self.max_trials})"
                    out.trace.append(TraceStep(method=step.method, detail=step.detail(), count=0, note=out.failure))
                    self.score.clear()
                    break
                out.trials += 1
                note = lead[0].note[:500]
                out.trace.append(
                    TraceStep(method=step.method, detail=step.detail(), count=len(new_front), fallback=True, note=note)
                )
            else:
                out.trace.append(TraceStep(method=step.method, detail=step.detail(), count=len(new_front)))
        out.score = self.score
        out.front = self.front()
        return out

    def front(self) -> Ids:
        if not self.score:
            return []
        best = max(self.score.values())
        return self.ctx.ordered([k for k, s in self.score.items() if s >= best - TIE])

    def _beam(self) -> Ids:
        """The pool a filter scores: the whole front, and behind it the best BEAM_SIZE candidates within
        BEAM_LOG of the best (the rest are pruned); in graph order."""
        best = max(self.score.values())
        rank = self.ctx.graph.rank
        behind = [k for k, s in self.score.items() if best - BEAM_LOG <= s < best - TIE]
        behind.sort(key=lambda k: (-self.score[k], rank[k]))
        keep = set(self.front()) | set(behind[:BEAM_SIZE])
        self.score = {k: s for k, s in self.score.items() if k in keep}
        return self.ctx.ordered(list(self.score))

    def _add(self, ev: dict[str, Evidence]) -> None:
        for k, e in ev.items():
            if k in self.score:
                self.score[k] += math.log(max(e.weight, 1e-12))

    # --- step families --------------------------------------------------------------------

    def _generate(self, i: int, step: Step, front: Ids) -> dict[str, Evidence]:
        """A new pool from the front: the strict reading, else the first rung of the ladder that
        yields anything (its factor on every node it yields). A name never widens to every landmark."""
        base = max(map(self.score.__getitem__, front), default=0.0)
        self.stages.append(_Stage(i, front, base))
        out, ev = step.run(self.ctx, front), Evidence(1.0)
        if not out:
            for k, (note, relaxed) in enumerate(step.ladder(self.ctx)):
                if isinstance(relaxed, NameStep) and relaxed.everything:
                    break
                out = relaxed.run(self.ctx, front)
                if out:
                    self.steps[i] = relaxed
                    ev = Evidence(rung_weight(k), note)
                    break
        if not out and not isinstance(step, NameStep):  # the paper's "fallback: 1 node": keep the front
            out, ev = front, Evidence(DROPPED, "constraint dropped")
        self.score = {k: base + math.log(ev.weight) for k in out}
        return dict.fromkeys(out, ev)

    def _classes(self, step: ClassStep, front: Ids) -> dict[str, Evidence]:
        """The target class is hard: a kin class (car for van) costs a rung; with neither, only the
        landmarks of the front are left (the answer is the anchor itself)."""
        live = self.ctx.ordered(list(self.score))
        kept = step.run(self.ctx, live)
        if kept:
            self.score = {k: self.score[k] for k in kept}
            return {}
        for k, (note, relaxed) in enumerate(step.ladder(self.ctx)):
            kept = relaxed.run(self.ctx, live)
            if kept:
                ev = Evidence(rung_weight(k), note)
                self.score = {c: self.score[c] for c in kept}
                self._add(dict.fromkeys(kept, ev))
                return dict.fromkeys(kept, ev)
        anchors = [c for c in front if self.ctx.node(c).layer is not Layer.OBJECT]
        ev = Evidence(DROPPED, "constraint dropped (landmarks only)")
        self.score = {c: self.score[c] for c in anchors}
        self._add(dict.fromkeys(anchors, ev))
        return dict.fromkeys(anchors, ev)

    def _filter(self, i: int, step: Step) -> dict[str, Evidence]:
        """Score the beam: 1 for the strict reading, the step's evidence otherwise; when nobody meets
        it, a wider upstream get_child_nodes whose nodes do may win instead."""
        live = self._beam()
        kept = set(step.run(self.ctx, live))
        rejected = [k for k in live if k not in kept]
        if kept:  # the ones that met it lead: score only the best BEAM_SIZE of the others
            rejected.sort(key=lambda k: (-self.score[k], self.ctx.graph.rank[k]))
            rest = rejected[BEAM_SIZE:]
            rejected = self.ctx.ordered(rejected[:BEAM_SIZE])
        else:
            rest = []
        ev = step.evidence(self.ctx, rejected) | {k: Evidence(DROPPED, "constraint dropped") for k in rest}
        if not kept and step.backtrackable:
            widened = self._widen(i, max(self.score[k] + math.log(ev[k].weight) for k in live))
            if widened is not None:
                return widened
        self._add(ev)
        return ev

    def _widen(self, i: int, best: float) -> dict[str, Evidence] | None:
        """Widen the nearest upstream get_child_nodes and re-run the steps up to ``i`` strictly; taken
        when its factor beats the best score the filter left."""
        stage = next((s for s in reversed(self.stages) if isinstance(self.steps[s.index], ChildStep)), None)
        if stage is None or any(isinstance(self.steps[k], (OrdinalStep, NearestStep)) for k in range(stage.index, i)):
            return None
        for k, (note, relaxed) in enumerate(self.steps[stage.index].ladder(self.ctx)):
            w = rung_weight(k)
            if stage.base + math.log(w) <= best:
                return None
            cur = relaxed.run(self.ctx, stage.front)
            for j in range(stage.index + 1, i + 1):
                if not cur:
                    break
                cur = self.steps[j].run(self.ctx, cur)
            if cur:
                self.steps[stage.index] = relaxed
                ev = Evidence(w, f"widened step {stage.index + 1} {relaxed.method} ({note})")
                self.score = {c: stage.base + math.log(w) for c in cur}
                return dict.fromkeys(cur, ev)
        return None

    def _ordinal(self, step: OrdinalStep, front: Ids) -> dict[str, Evidence]:
        """The counted position scores 1, one either side SPREAD, the last (a count past the end)
        CLAMP; everything else DROPPED."""
        picked = step.run(self.ctx, front)
        ev: dict[str, Evidence] = dict.fromkeys(picked, Evidence(1.0))
        for note, relaxed in step.ladder(self.ctx):
            assert isinstance(relaxed, OrdinalStep)
            w = CLAMP if relaxed.clamp else SPREAD
            for k in relaxed.run(self.ctx, front):
                ev.setdefault(k, Evidence(w, note))
        ev |= {k: Evidence(DROPPED, "constraint dropped") for k in self.score if k not in ev}
        self._add({k: e for k, e in ev.items() if e.weight < 1.0})
        return ev

    def _nearest(self, i: int, step: NearestStep, front: Ids) -> dict[str, Evidence]:
        """The nearest of the front scores 1; every other live candidate ``exp(-Δd / NEAR_TAU_M)``
        (at least a metre of Δd: a tie is not a win)."""
        live = self.ctx.ordered(list(self.score))
        chosen, used, rung = step, step.run(self.ctx, front), Evidence(1.0)
        if not used:
            for r, (note, relaxed) in enumerate(step.ladder(self.ctx)):
                assert isinstance(relaxed, NearestStep)
                used = relaxed.run(self.ctx, front)
                if used:
                    chosen, rung, self.steps[i] = relaxed, Evidence(rung_weight(r), note), relaxed
                    break
        if not used:
            ev = {k: Evidence(DROPPED, "constraint dropped") for k in live}
            self._add(ev)
            return ev
        d = chosen.distances(self.ctx, live)
        d0 = d[used[0]][0]
        ev = {used[0]: rung}
        for k in live:
            if k != used[0]:
                gap = max(d[k][0] - d0, 1.0)
                ev[k] = Evidence(rung.weight * math.exp(-gap / NEAR_TAU_M), rung.note or f"{d[k][0]:.0f} m from it")
        self._add({k: e for k, e in ev.items() if e.weight < 1.0})
        return ev


def runner_up(ctx: Context, score: dict[str, float], chosen: str) -> str | None:
    """The best-scoring other candidate (not the chosen node seen twice: a landmark and its sighting)."""
    node = ctx.node(chosen)
    others = [
        k for k in score if k != chosen and not (ctx.node(k).layer is not node.layer and same_place(ctx.node(k), node))
    ]
    if node.layer is Layer.OBJECT:
        others = [k for k in others if ctx.node(k).layer is Layer.OBJECT] or others
    return max(others, key=lambda k: (score[k], -ctx.graph.rank[k]), default=None)
