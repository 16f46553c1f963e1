"""The offline instruction parser: text + landmark names → :class:`ParsedInstruction`.

Deterministic and bounded: it never raises on any string (property-tested) and answers in well
under a millisecond per hundred words. The steps:

1. normalise and tokenise (:mod:`.text`); ground landmark mentions (:mod:`.landmarks`);
2. find object mentions (:mod:`.objects`) and pick the *target*: the head of the leading noun
   phrase ("The large white building across ..."), after an introduction ("This is a ...", "it is
   the ...") or a leading context phrase ("On Regina Drive in the parking lot of the McDonald's this
   gray car ..."); a colour phrase with no noun before "that parked" is a car; an unknown head noun
   may be classed by MiniLM;
3. the target's own colours: its pre-modifiers, ``with ... walls``, predicates ("It is white"),
   and for a plural target the members it enumerates ("two houses, one white house ...");
   roof colours are the ``roof`` attribute;
4. surroundings (the other objects, with the relation cue in front of each), relation tags, what
   each landmark is to the target (:mod:`.roles`: the road it is on, the corner it is near, what a
   count starts from), the primary landmark (the first non-road landmark, else the road it is on),
   the side of the target relative to it, the counts (:mod:`.ordinals`: of objects, of a lot's rows),
   and the operation chain (:mod:`services.reasoner.opchain`).

This module is the entry (tokens, grounding, phrases read by meaning); :mod:`.analysis` runs steps
2–4 over a :class:`~.scope.Scope`, with the surroundings (:mod:`.surroundings`), the anchor
(:mod:`.anchor`) and the places of vehicles (:mod:`.vehicle_places`) in modules of their own.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from threading import Lock

from services.reasoner.parsing.analysis import Analysis
from services.reasoner.parsing.colour_heads import mark_colour_nouns
from services.reasoner.parsing.detail import ParseDetail
from services.reasoner.parsing.landmarks import LandmarkGrounder, is_road_name
from services.reasoner.parsing.objects import find_objects
from services.reasoner.parsing.phrases import canonical_tokens
from services.reasoner.parsing.prototypes import read_unknown_phrases, shared_prototypes
from services.reasoner.parsing.scope import Scope
from services.reasoner.parsing.text import normalize, sentences, tokenize
from services.reasoner.parsing.typos import repair_tokens
from services.reasoner.semantic import SemanticClassifier

__all__ = ["InstructionParser", "KnownLandmark", "ParseDetail"]


@dataclass(frozen=True, slots=True)
class KnownLandmark:
    """A landmark name the parser may ground to; ``road`` from its category when known."""

    name: str
    road: bool | None = None

    @property
    def is_road(self) -> bool:
        return is_road_name(self.name) if self.road is None else self.road


class InstructionParser:
    """Parses instructions against landmark name lists (grounders cached per list)."""

    def __init__(self, semantic: SemanticClassifier | None = None, cache_size: int = 64) -> None:
        self.semantic = semantic
        self._grounders: OrderedDict[tuple[str, ...], LandmarkGrounder] = OrderedDict()
        self._cache_size = cache_size
        self._lock = Lock()

    def grounder(self, names: Sequence[str]) -> LandmarkGrounder:
        key = tuple(names)
        with self._lock:
            g = self._grounders.get(key)
            if g is not None:
                self._grounders.move_to_end(key)
                return g
        g = LandmarkGrounder(key)
        with self._lock:
            self._grounders[key] = g
            while len(self._grounders) > self._cache_size:
                self._grounders.popitem(last=False)
        return g

    def parse(self, instruction: str, landmarks: Sequence[str | KnownLandmark] = ()) -> ParseDetail:
        known = [lm if isinstance(lm, KnownLandmark) else KnownLandmark(lm) for lm in landmarks]
        roads = {lm.name: lm.is_road for lm in known}
        norm = normalize(instruction)
        grounder = self.grounder([lm.name for lm in known])
        # Typos of cue words are repaired before grounding ("the corenr of" is no "Couriers"); words of
        # the landmark names never are.
        tokens = repair_tokens(tokenize(norm), grounder.name_words)
        mentions = grounder.all_mentions(tokens, norm)
        # Relation phrases are read by meaning and put in one wording; landmark names stay as written.
        protected = {i for m in mentions for i in range(m.start, m.end)}
        tokens, rewrites = canonical_tokens(tokens, protected)
        if rewrites:
            mentions = grounder.all_mentions(tokens, norm)
        unknown: list[str] = []
        if self.semantic is not None and mentions:  # phrases no relation head covers: MiniLM, with a margin
            tokens, more, unknown = read_unknown_phrases(tokens, [m.start for m in mentions], shared_prototypes())
            if more:
                rewrites += more
                mentions = grounder.all_mentions(tokens, norm)
        # A colour word that heads its phrase or names something is no colour ("the bowling green").
        words = mark_colour_nouns(tokens, norm, {i for m in mentions for i in range(m.start, m.end)})
        scope = Scope(words, find_objects(words, mentions), mentions, sentences(tokens) or [(0, 0)], roads)
        detail = Analysis(scope, self.semantic).run(norm)
        return replace(detail, rewrites=tuple(rewrites), unknown_phrases=tuple(unknown))
