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
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from threading import Lock

from services.reasoner.opchain import ChainSpec, LandmarkRole, Ordinal, Role, between_pair, build_chain
from services.reasoner.parsing.colors import body_colors, groups, part_colors
from services.reasoner.parsing.coverage import UnusedRelation, unused_relations
from services.reasoner.parsing.front import at_its_front
from services.reasoner.parsing.junctions import meeting_corners
from services.reasoner.parsing.landmarks import LandmarkGrounder, Mention, is_road_name
from services.reasoner.parsing.lexicon import DETERMINERS
from services.reasoner.parsing.objects import ObjMention, find_objects, premodifier_start
from services.reasoner.parsing.ordinals import Counts, find_counts
from services.reasoner.parsing.phrases import Rewrite, canonical_tokens
from services.reasoner.parsing.prototypes import read_unknown_phrases, shared_prototypes
from services.reasoner.parsing.relations import cue_after, cue_before, relation_phrases, relation_tags, side_before
from services.reasoner.parsing.road_counts import RoadCount, road_place_count
from services.reasoner.parsing.roles import ROLE_RELATIONS, landmark_roles, second_of_between
from services.reasoner.parsing.structure import counts_with_frames, egocentric_sides, reattach
from services.reasoner.parsing.target import TargetReader, sentence_of
from services.reasoner.parsing.text import normalize, sentences, tokenize
from services.reasoner.parsing.typos import repair_tokens
from services.reasoner.semantic import SemanticClassifier
from shared.schemas.instruction import ParsedInstruction, Surrounding, TargetSpec
from shared.schemas.query import Operation
from shared.schemas.vocab import VEHICLE_CLASSES, Color, ObjectClass, Relation

MAX_SURROUNDINGS = 16


@dataclass(frozen=True, slots=True)
class KnownLandmark:
    """A landmark name the parser may ground to; ``road`` from its category when known."""

    name: str
    road: bool | None = None

    @property
    def is_road(self) -> bool:
        return is_road_name(self.name) if self.road is None else self.road


@dataclass(frozen=True, slots=True)
class ParseDetail:
    """The parse plus what the planner and the stage policies need beyond the six fields."""

    parsed: ParsedInstruction
    target_found: bool
    roof_colors: tuple[Color, ...]
    primary_side: str | None  # compass side of the target relative to the primary landmark
    primary_relation: Relation | None
    anchors: tuple[str, ...]  # the other landmarks mentioned (they pick the stretch of a road)
    ordinal: Ordinal | None
    normalized: str
    spec: ChainSpec | None = None  # everything the chain was built from (landmark roles, counts, …)
    #: Relations the parse found that the chain does not carry, each with the reason.
    unused: tuple[UnusedRelation, ...] = ()
    #: Phrases read by meaning ("on the other side of the street from" → "across from").
    rewrites: tuple[Rewrite, ...] = ()
    #: Relation-like phrases before a landmark that no relation was sure enough for ("unknown relation").
    unknown_phrases: tuple[str, ...] = ()

    @property
    def op_chain(self) -> list[Operation]:
        return list(self.parsed.op_chain)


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
        words = [t.text for t in tokens]
        objs = find_objects(words, mentions)
        sents = sentences(tokens) or [(0, 0)]
        detail = _Analysis(words, objs, mentions, sents, roads, self.semantic).run(norm)
        return replace(detail, rewrites=tuple(rewrites), unknown_phrases=tuple(unknown))


class _Analysis:
    """One parse (kept as an object so each step is a small method)."""

    def __init__(
        self,
        words: list[str],
        objs: list[ObjMention],
        mentions: list[Mention],
        sents: list[tuple[int, int]],
        roads: dict[str, bool],
        semantic: SemanticClassifier | None,
    ) -> None:
        self.words = words
        self.objs = objs
        self.mentions = mentions
        self.sents = sents
        self.roads = roads
        self.reader = TargetReader(words, objs, sents, semantic)
        self.heads = self.reader.heads
        self.members = self.reader.members
        self.frame_reasons: list[str] = []

    # --- surroundings, relations, landmarks ----------------------------------------------------

    def surroundings(self, t: ObjMention | None) -> list[Surrounding]:
        w = self.words
        out: list[Surrounding] = []
        seen: set[tuple[ObjectClass, tuple[Color, ...], Relation | None]] = set()
        last_rel: Relation | None = None
        last_sentence = -1
        for o in self.objs:
            if (t is not None and o.head == t.head) or o.head in self.members:
                continue
            a, _ = sentence_of(self.sents, o.start)
            if a != last_sentence:
                last_rel, last_sentence = None, a
            p = premodifier_start(w, o, a, self.heads - {o.head})
            q = p
            while q < o.start and w[q] in ("and", ",", "or"):
                q += 1
            rel = cue_before(w, p, a) if q == p else None
            conjunct = "and" in w[p:q] or (p > a and w[p - 1] == "and")  # "between a red and a white car"
            if rel is None and conjunct and (last_rel is Relation.BETWEEN or second_of_between(w, p, a)):
                rel = Relation.BETWEEN  # "between Greggs and the track": the second of the pair
            if rel is None and o.cls in VEHICLE_CLASSES and t is not None and t.cls in VEHICLE_CLASSES:
                # a vehicle beside the target vehicle (a house's vehicles are what :meth:`has` reads)
                rel = cue_after(w, o.end, sentence_of(self.sents, o.start)[1])
                if rel is None and p > a and w[p - 1] == "with":
                    rel = Relation.NEXT_TO  # "a black car with a red car (in the same driveway)"
            if rel is Relation.ON_ROAD and o.cls is not ObjectClass.ROAD:
                rel = Relation.NEAR
            last_rel = rel
            colours = tuple(body_colors(groups(w, q, o.start)))
            key = (o.cls, colours, rel)
            if key in seen:
                continue
            seen.add(key)
            out.append(Surrounding(object_class=o.cls, colors=list(colours)[:8], relation=rel))
            if len(out) >= MAX_SURROUNDINGS:
                break
        return out

    def relations(self) -> list[Relation]:
        masked = list(self.words)
        for m in self.mentions:  # "West Midlands ..." names no direction
            masked[m.start : m.end] = ["_"] * (m.end - m.start)
        found = relation_tags(masked)
        for m in self.mentions:
            if self.roads.get(m.name):
                a, _ = sentence_of(self.sents, m.start)
                if cue_before(self.words, m.start, a) is Relation.ON_ROAD and Relation.ON_ROAD not in found:
                    found.append(Relation.ON_ROAD)
        return found[:32]

    def tag_phrases(self) -> dict[Relation, str]:
        masked = list(self.words)
        for m in self.mentions:
            masked[m.start : m.end] = ["_"] * (m.end - m.start)
        return relation_phrases(masked)

    def landmark_order(self) -> list[str]:
        return list(dict.fromkeys(m.name for m in self.mentions))

    def primary(self, names: Sequence[str], roles: dict[str, LandmarkRole]) -> str | None:
        """The landmark that anchors the target: non-road over road; the road the target is *on*
        over one a route starts *from* ("From Cliveden Road heading down Teddington Grove ...") or a
        count starts from ("the 6th house on X from the corner with Y"); a landmark the target is
        across from, next to, in front of, behind or on a side of; the owner of the parking lot the
        target is in; else the first mentioned."""
        best: tuple[float, int, str] | None = None
        for order, name in enumerate(names):
            m = next(m for m in self.mentions if m.name == name)
            score = 0.0 if self.roads.get(name, False) else 2.0
            before = _before_skipping_dets(self.words, m.start, 4)
            if before[-1:] == ["from"] and before[-2:-1] not in (["across"], ["away"], ["street"], ["road"]):
                score -= 3.0
            if self.roads.get(name, False) and before[-1:] and before[-1] in _ON_A_ROAD:
                score += 0.5
            if "lot" in before[-3:] or "parking" in before[-3:]:
                score += 1.5
            score += _role_score(roles.get(name), before, self.roads.get(name, False))
            key = (score, -order, name)
            if best is None or key[:2] > best[:2]:
                best = key
        return best[2] if best is not None else None

    def primary_cues(self, primary: str | None) -> tuple[Relation | None, str | None]:
        if primary is None:
            return None, None
        m = next(m for m in self.mentions if m.name == primary)
        a, _ = sentence_of(self.sents, m.start)
        return cue_before(self.words, m.start, a), side_before(self.words, m.start, a)

    def roles(self, t: ObjMention | None) -> dict[str, LandmarkRole]:
        sentence = {m.start: sentence_of(self.sents, m.start) for m in self.mentions}
        found = {r.name: r for r in landmark_roles(self.words, self.mentions, sentence, self.roads)}
        found = reattach(
            self.words,
            self.mentions,
            self.objs,
            t,
            found,
            lambda i: sentence_of(self.sents, i),
            lambda name: self.roads.get(name, False),
        )
        starts = {m.start: m.name for m in self.mentions}
        found = meeting_corners(self.words, self.mentions, found, lambda name: self.roads.get(name, False))
        return egocentric_sides(self.words, self.sents, starts.get, found)

    def counts(self, primary: str | None, roles: dict[str, LandmarkRole], t: ObjMention | None = None) -> Counts:
        starts = {m.start: m.name for m in self.mentions}
        anchor_road = primary if primary is not None and self.roads.get(primary, False) else None

        def along(words: Sequence[str], default: bool = False) -> RoadCount | None:
            target = t.cls if t is not None else None
            is_road = self.roads.get
            return road_place_count(
                words, starts.get, lambda n: is_road(n, False), anchor_road, self.objs, target, default
            )

        origin = next(
            (r.name for r in roles.values() if r.name != primary and r.has(Role.CORNER)),
            None,
        )
        masked = list(self.words)  # "Hollybush Lane" is no lane of a car park
        for m in self.mentions:
            masked[m.start : m.end] = ["_"] * (m.end - m.start)
        counts, reasons = counts_with_frames(
            masked,
            self.sents,
            starts.get,
            find_counts(masked, starts.get, origin),
            origin,
            along,
            lambda words: along(words, default=True),
        )
        self.frame_reasons = reasons
        return counts

    def driveway(self, t: ObjMention | None) -> bool:
        """A vehicle "in a driveway" / "in front of a house" (not on the road, not in a lot)."""
        if t is None or t.cls not in VEHICLE_CLASSES:
            return False
        if "driveway" in self.words or "driveways" in self.words:
            return True
        return any(
            o.cls is ObjectClass.BUILDING
            and o.head != t.head
            and cue_before(self.words, o.start, sentence_of(self.sents, o.start)[0]) is Relation.IN_FRONT_OF
            for o in self.objs
        )

    def in_lot(self, t: ObjMention | None, roles: dict[str, LandmarkRole]) -> bool:
        """A vehicle in a parking lot named by (or belonging to) a landmark."""
        return t is not None and t.cls in VEHICLE_CLASSES and any(r.has(Role.IN) for r in roles.values())

    def has(self, t: ObjMention | None) -> tuple[tuple[ObjectClass, Color | None], ...]:
        """A building "with a white car in the driveway" / "There is a gray car parked in front of it":
        vehicles said of the target — in its own sentence, or in one about "it" ("The house to the right
        of it has a red car in the driveway" is about another house)."""
        if t is None or t.cls is not ObjectClass.BUILDING:
            return ()
        w = self.words
        target_sentence = sentence_of(self.sents, t.start)
        out: list[tuple[ObjectClass, Color | None]] = []
        for o in self.objs:
            if o.head == t.head or o.cls not in VEHICLE_CLASSES:
                continue
            a, b = sentence_of(self.sents, o.start)
            said = w[a:b]
            if "driveway" not in said and "driveways" not in said and not at_its_front(said):
                continue
            p = premodifier_start(w, o, a, self.heads - {o.head})
            about_it = (
                said[:1] in (["it"], ["its"])
                or said[:2] in (["there", "is"], ["there", "are"])
                or (p == a and at_its_front(said))  # "A black car sits out front (of it)."
            )
            if (a, b) != target_sentence and not about_it:
                continue
            colours = body_colors(groups(w, p, o.start))
            out.append((o.cls, colours[0] if colours else None))
        return tuple(out[:2])

    def lot_surrounding(self, t: ObjMention | None) -> bool:
        """A vehicle "in a parking lot" that names no landmark for the lot."""
        if t is None or t.cls not in VEHICLE_CLASSES:
            return False
        a, b = sentence_of(self.sents, t.start)
        return any(
            o.cls is ObjectClass.PARKING_LOT
            and a <= o.start < b
            and cue_before(self.words, premodifier_start(self.words, o, a, self.heads - {o.head}), a) is Relation.INSIDE
            for o in self.objs
        )

    # --- all together ---------------------------------------------------------------------------

    def run(self, norm: str) -> ParseDetail:
        r = self.reader
        t = r.find_target()
        r._target_cache = t
        found = r.target_groups(t) if t is not None else []
        colours = body_colors(found)[:8]
        roof = part_colors(found, "roof")[:8]
        cls = t.cls if t is not None else ObjectClass.OTHER
        attrs = r.attributes(t, roof) if t is not None else {}
        names = self.landmark_order()
        roles = self.roles(t)
        primary = self.primary(names, roles)
        rel, side = self.primary_cues(primary)
        surroundings = self.surroundings(t)
        counts = self.counts(primary, roles, t)
        roles = _on_the_counted_road(roles, counts, self.roads)
        driveway = self.driveway(t)
        neighbours = tuple(
            (s.relation, s.object_class, s.colors[0] if s.colors else None)
            for s in surroundings
            if s.relation is not None
            and not (driveway and s.object_class is ObjectClass.BUILDING and s.relation is Relation.IN_FRONT_OF)
        )
        spec = ChainSpec(
            target_class=cls,
            generic_vehicle=t is not None and t.lemma == "vehicle",
            target_colors=tuple(colours),
            roof_colors=tuple(roof),
            primary=primary,
            primary_relation=rel,
            primary_side=side,
            neighbours=neighbours,
            ordinal=counts.objects,
            counted=counts.counted,
            roles=tuple(roles[n] for n in names if n in roles),
            row=counts.row,
            driveway=driveway,
            in_lot=self.in_lot(t, roles),
            in_a_lot=self.lot_surrounding(t),
            has=self.has(t),
        )
        tags = self.relations()
        chain = build_chain(spec)
        unused = unused_relations(
            tags,
            chain,
            self.frame_reasons,
            anchored=primary is not None,
            also=frozenset({"between"}) if between_pair(spec) is not None else frozenset(),
            phrases=self.tag_phrases(),
            anchors=_anchors(roles.values()),
        )
        parsed = ParsedInstruction(
            target=TargetSpec(object_class=cls, colors=colours, attributes=attrs),
            landmarks=names,
            primary_landmark=primary,
            surroundings=surroundings,
            relations=tags,
            op_chain=chain,
            unused=[u.report() for u in unused[:32]],
        )
        return ParseDetail(
            parsed=parsed,
            target_found=t is not None,
            roof_colors=tuple(roof),
            primary_side=side,
            primary_relation=rel,
            anchors=tuple(n for n in names if n != primary),
            ordinal=counts.objects or counts.row,
            normalized=norm,
            spec=spec,
            unused=tuple(unused),
        )


def _on_the_counted_road(
    roles: dict[str, LandmarkRole], counts: Counts, roads: dict[str, bool]
) -> dict[str, LandmarkRole]:
    """A count along a road ("second from the Y end of X, on the south side") stands the target
    on that road's frontage: X is a road the target is on, whatever else was said of it."""
    along = counts.objects.along if counts.objects is not None else None
    role = roles.get(along) if along is not None else None
    if role is None or role.has(Role.ON) or not roads.get(role.name, False):
        return roles
    return {**roles, role.name: replace(role, roles=role.roles | {Role.ON})}


#: Words before a road's name that put the target on it ("going into X": the road counted along).
_ON_A_ROAD = frozenset({"on", "along", "off", "onto", "down", "into"})


def _anchors(roles: Iterable[LandmarkRole]) -> dict[Relation, str]:
    """Each relation tag → the first landmark the text says it of (by the landmark's roles)."""
    out: dict[Relation, str] = {}
    for r in sorted(roles, key=lambda r: r.first):
        for role in r.roles:
            rel = ROLE_RELATIONS.get(role)
            if rel is not None:
                out.setdefault(rel, r.name)
    return out


def _role_score(role: LandmarkRole | None, before: Sequence[str], road: bool) -> float:
    """How much a landmark's roles make it the anchor: a place the target is across from, next to, in
    front of, behind or on a side of (+1; a road so named stays behind the road the target is on);
    the second road of "the corner with X" (−1) and what a count starts from (−2) are references."""
    if role is None:
        return 0.0
    score = 0.0
    relational = role.roles & {Role.ACROSS, Role.NEXT_TO, Role.IN_FRONT, Role.BEHIND, Role.BETWEEN} or role.has(
        Role.SIDE
    )
    if relational and not road:
        score += 1.0
    if role.has(Role.CORNER) and before[-1:] == ["with"]:
        score -= 1.0
    if role.has(Role.FROM) and role.has(Role.CORNER) and not role.has(Role.ON):
        score -= 2.0
    if role.has(Role.SEEN):
        score -= 4.0  # "…, across is X": X is seen from the target, a check rather than the anchor
    return score


def _before_skipping_dets(words: Sequence[str], index: int, n: int) -> list[str]:
    """Up to ``n`` words before ``index``, determiners in front of the mention skipped."""
    j = index
    while j > 0 and words[j - 1] in DETERMINERS:
        j -= 1
    return list(words[max(0, j - n) : j])
