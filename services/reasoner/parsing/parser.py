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

import re
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from threading import Lock

from services.reasoner.opchain import ChainSpec, LandmarkRole, Ordinal, Role, build_chain
from services.reasoner.parsing.colors import ColorGroup, body_colors, groups, part_colors
from services.reasoner.parsing.landmarks import LandmarkGrounder, Mention, is_road_name
from services.reasoner.parsing.lexicon import (
    COLOR_FILLERS,
    COLOR_JOINERS,
    COLORS,
    CONTEXT_STARTERS,
    DARKER,
    DETERMINERS,
    INTRO_PATTERNS,
    ISH,
    LIGHTER,
    NOUNS,
    NUMBER_WORDS,
    ORDINALS,
    PARTS,
    SHAPE_WORDS,
    SIZE_WORDS,
    lemma,
)
from services.reasoner.parsing.objects import (
    LEFT_BOUNDARY,
    ObjMention,
    count_of,
    find_objects,
    phrase_colors,
    premodifier_start,
)
from services.reasoner.parsing.ordinals import Counts, find_counts
from services.reasoner.parsing.relations import cue_before, relation_tags, side_before
from services.reasoner.parsing.roles import landmark_roles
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
        words = [t.text for t in tokens]
        mentions = grounder.all_mentions(tokens, norm)
        objs = find_objects(words, mentions)
        sents = sentences(tokens) or [(0, 0)]
        return _Analysis(words, objs, mentions, sents, roads, self.semantic).run(norm)


def _sentence_of(sents: Sequence[tuple[int, int]], i: int) -> tuple[int, int]:
    for a, b in sents:
        if a <= i < b:
            return a, b
    return (0, len(sents) and sents[-1][1])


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
        self.semantic = semantic
        self.heads = {o.head for o in objs}
        self.members: set[int] = set()
        self._target_cache: ObjMention | None = None

    # --- the target -------------------------------------------------------------------------

    def find_target(self) -> ObjMention | None:
        for a, b in self.sents:
            t = self._target_in(a, b)
            if t is not None:
                return t
        return None

    def _target_in(self, a: int, b: int) -> ObjMention | None:
        w = self.words
        in_s = [o for o in self.objs if a <= o.start < b]
        k = _after_intro(w, a, b)
        if k is not None:
            o = self._np_at(in_s, k, b)
            if o is not None:
                return o
        start = k if k is not None else a
        if start < b and w[start] in CONTEXT_STARTERS:
            o = self._after_anaphor(in_s, start, b)
            if o is not None:
                return o
        o = self._np_at(in_s, start, b)
        if o is not None:
            return o
        o = self._headless(start, b)
        if o is not None:
            return o
        return in_s[0] if in_s else None

    def _np_at(self, in_s: Sequence[ObjMention], k: int, b: int) -> ObjMention | None:
        """The first mention at or after ``k`` if only noun-phrase words lie in between."""
        for o in in_s:
            if o.start < k:
                continue
            between = self.words[k : o.start]
            if len(between) <= 10 and not any(x in LEFT_BOUNDARY for x in between):
                return o
            return None
        return None

    def _after_anaphor(self, in_s: Sequence[ObjMention], a: int, b: int) -> ObjMention | None:
        """ "With X in the corner, it is the black car" / "On Regina Drive ... this gray car"."""
        w = self.words
        for j in range(a, b):
            nxt = w[j + 1] if j + 1 < b else ""
            if w[j] in ("it", "these", "this", "they") and nxt in ("is", "are"):
                o = self._np_at(in_s, j + 2, b)
                if o is not None:
                    return o
            elif w[j] == "this":
                o = self._np_at(in_s, j + 1, b)
                if o is not None:
                    return o
        for j in range(a, b):
            if w[j] == ",":
                o = self._np_at(in_s, j + 1, b)
                if o is not None:
                    return o
        return None

    def _headless(self, a: int, b: int) -> ObjMention | None:
        """A leading phrase without a known noun: "The black and silver that parked ..." (a car),
        or an unknown head noun that MiniLM can class ("The bungalow with ...")."""
        w = self.words
        j = a
        while j < b and w[j] not in LEFT_BOUNDARY and j - a < 10:
            j += 1
        span = w[a:j]
        if not span:
            return None
        has_colour = bool(groups(span))
        after = w[j + 1] if j + 1 < b else ""
        if has_colour and j < b and w[j] in ("that", "which") and after in ("parked", "is", "was", "sits"):
            return ObjMention(ObjectClass.CAR, j, j, "car", False)
        last = span[-1]
        if self.semantic is not None and _unknown_word(last):
            cls = self.semantic.classify(last)
            if cls is not None:
                return ObjMention(cls, j - 1, j - 1, last, last.endswith("s"))
        return None

    # --- colours of the target ----------------------------------------------------------------

    def target_groups(self, t: ObjMention) -> list[ColorGroup]:
        a, b = _sentence_of(self.sents, t.start)
        found = phrase_colors(self.words, t, a, b, self.heads - {t.head})
        if found and all(g.part == "unattached" for g in found):
            found = []
        found += self._predicates(t)
        found += self._owned_parts(t, found)
        if count_of(self.words, t, a) > 1 or t.plural:
            found += self._members(t)
        return found

    def _owned_parts(self, t: ObjMention, already: list[ColorGroup]) -> list[ColorGroup]:
        """Part colours said of the target away from its phrase: "It has a red roof.", "the house
        on Selly Street that has a brown roof", "..., the 4th house from Tudor Lane, with a grey roof"."""
        w = self.words
        seen = {(g.start, g.end) for g in already}
        out: list[ColorGroup] = []
        for a, b in self.sents:
            for g in groups(w, a, b):
                # A wall said of the target away from its phrase is often a garden wall: not its colour.
                if g.part in (None, "unattached", "wall") or (g.start, g.end) in seen:
                    continue
                owner = self._owner(a, g.start)
                if owner is not None and owner.head == t.head:
                    out.append(g)
        return out

    def _owner(self, a: int, i: int) -> ObjMention | None:
        """Whose part a colour group at ``i`` describes: the object of the sentence's "it has ...", or
        the nearest object mentioned before it (landmarks are not objects), unless it sits in the
        pre-modifiers of another mention (a car's "black roof" in "a blue car with a black roof")."""
        w = self.words
        if w[a : a + 2] in (["it", "has"], ["it", "is"], ["its", "roof"]) or w[a : a + 3] == ["it", "also", "has"]:
            return self._target_cache
        before = [o for o in self.objs if a <= o.head < i]
        if not before:
            return None
        owner = before[-1]
        between = w[owner.head + 1 : i]
        if any(x in (".", ";") for x in between):
            return None
        return owner

    def _predicates(self, t: ObjMention) -> list[ColorGroup]:
        """ "It is white", "The other building is brown", "One of the buildings is reddish"."""
        w = self.words
        out: list[ColorGroup] = []
        family = _family(t.cls)
        for a, b in self.sents:
            for j in range(a, b):
                if w[j] not in ("is", "are"):
                    continue
                if not self._subject_is_target(a, j, t, family):
                    continue
                k = j + 1
                while k < b and w[k] in ("a", "an", "mostly", "all", "mainly", "painted", "entirely"):
                    k += 1
                for g in groups(w, k, min(b, k + 8)):
                    if g.start != k:
                        break
                    nxt = w[g.end] if g.end < b else ""
                    if g.part is None and (not nxt or lemma(nxt) not in NOUNS or NOUNS[lemma(nxt)] in family):
                        out.append(g)
                    break
        return out

    def _subject_is_target(self, a: int, j: int, t: ObjMention, family: frozenset[ObjectClass]) -> bool:
        w = self.words
        start = a
        for k in range(j - 1, a - 1, -1):
            if w[k] in (",", "and"):
                start = k + 1
                break
        subj = w[start:j]
        if subj == ["it"]:
            return True
        if not subj or len(subj) > 4:
            return False
        base = lemma(subj[-1])
        if base not in NOUNS or NOUNS[base] not in family:
            return False
        rest = subj[:-1]
        return all(x in DETERMINERS or x in ("other", "one", "of", "target") for x in rest)

    def _members(self, t: ObjMention) -> list[ColorGroup]:
        """Colours of the members a plural target lists ("two houses, one white house ...", "and a
        red building"); "next to another car" is a neighbour, not a member."""
        w = self.words
        family = _family(t.cls)
        out: list[ColorGroup] = []
        for o in self.objs:
            if o.start <= t.head or o.cls not in family:
                continue
            e = o.start - 1
            while e >= 0 and o.start - e <= 8 and w[e] not in _ENUMERATORS:
                e -= 1
            if e < 0 or o.start - e > 8 or w[e] not in _ENUMERATORS:
                continue
            if w[e] in ("a", "an") and (e == 0 or w[e - 1] != "and"):
                continue
            lead = e - 1 if w[e] in ("a", "an", "other") else e
            while lead > 0 and w[lead - 1] in ("the", "and"):
                lead -= 1
            joined = w[e] in ("a", "an") and w[e - 1] == "and"
            if lead > 0 and w[lead - 1] not in (",", ".") and not joined:
                continue
            if any(x in LEFT_BOUNDARY for x in w[e + 1 : o.start]):
                continue
            self.members.add(o.head)
            out.extend(g for g in groups(w, e + 1, o.start) if g.part is None or g.part == "wall")
        return out

    # --- attributes -------------------------------------------------------------------------

    def attributes(self, t: ObjMention, roof: Sequence[Color]) -> dict[str, str]:
        w = self.words
        a, _ = _sentence_of(self.sents, t.start)
        p = premodifier_start(w, t, a, self.heads - {t.head})
        mods = w[p : t.start]
        out: dict[str, str] = {}
        if roof:
            out["roof"] = ",".join(c.value for c in roof)
        for m in mods:
            if m in SIZE_WORDS and "size" not in out:
                out["size"] = SIZE_WORDS[m]
            if m in SHAPE_WORDS and "shape" not in out:
                out["shape"] = SHAPE_WORDS[m]
        text = " ".join(mods)
        if re.search(r"\bl ?- ?shaped\b", text):
            out["shape"] = "l_shaped"
        if t.lemma != t.cls.value and t.lemma in NOUNS:
            out["kind"] = t.lemma
        n = count_of(w, t, a)
        if n > 1:
            out["count"] = str(n)
        return out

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
            a, _ = _sentence_of(self.sents, o.start)
            if a != last_sentence:
                last_rel, last_sentence = None, a
            p = premodifier_start(w, o, a, self.heads - {o.head})
            q = p
            while q < o.start and w[q] in ("and", ",", "or"):
                q += 1
            rel = cue_before(w, p, a) if q == p else None
            if rel is None and "and" in w[p:q] and last_rel is Relation.BETWEEN:
                rel = Relation.BETWEEN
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
                a, _ = _sentence_of(self.sents, m.start)
                if cue_before(self.words, m.start, a) is Relation.ON_ROAD and Relation.ON_ROAD not in found:
                    found.append(Relation.ON_ROAD)
        return found[:32]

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
            if self.roads.get(name, False) and before[-1:] and before[-1] in ("on", "along", "off", "onto", "down"):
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
        a, _ = _sentence_of(self.sents, m.start)
        return cue_before(self.words, m.start, a), side_before(self.words, m.start, a)

    def roles(self) -> dict[str, LandmarkRole]:
        sentence = {m.start: _sentence_of(self.sents, m.start) for m in self.mentions}
        return {r.name: r for r in landmark_roles(self.words, self.mentions, sentence, self.roads)}

    def counts(self, primary: str | None, roles: dict[str, LandmarkRole]) -> Counts:
        starts = {m.start: m.name for m in self.mentions}
        origin = next(
            (r.name for r in roles.values() if r.name != primary and r.has(Role.CORNER)),
            None,
        )
        return find_counts(self.words, starts.get, origin)

    def driveway(self, t: ObjMention | None) -> bool:
        """A vehicle "in a driveway" / "in front of a house" (not on the road, not in a lot)."""
        if t is None or t.cls not in VEHICLE_CLASSES:
            return False
        if "driveway" in self.words or "driveways" in self.words:
            return True
        return any(
            o.cls is ObjectClass.BUILDING
            and o.head != t.head
            and cue_before(self.words, o.start, _sentence_of(self.sents, o.start)[0]) is Relation.IN_FRONT_OF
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
        target_sentence = _sentence_of(self.sents, t.start)
        out: list[tuple[ObjectClass, Color | None]] = []
        for o in self.objs:
            if o.head == t.head or o.cls not in VEHICLE_CLASSES:
                continue
            a, b = _sentence_of(self.sents, o.start)
            said = w[a:b]
            if "driveway" not in said and "driveways" not in said and not _in_front_of_it(said):
                continue
            about_it = said[:1] in (["it"], ["its"]) or said[:2] in (["there", "is"], ["there", "are"])
            if (a, b) != target_sentence and not about_it:
                continue
            p = premodifier_start(w, o, a, self.heads - {o.head})
            colours = body_colors(groups(w, p, o.start))
            out.append((o.cls, colours[0] if colours else None))
        return tuple(out[:2])

    def lot_surrounding(self, t: ObjMention | None) -> bool:
        """A vehicle "in a parking lot" that names no landmark for the lot."""
        if t is None or t.cls not in VEHICLE_CLASSES:
            return False
        a, b = _sentence_of(self.sents, t.start)
        return any(
            o.cls is ObjectClass.PARKING_LOT
            and a <= o.start < b
            and cue_before(self.words, premodifier_start(self.words, o, a, self.heads - {o.head}), a) is Relation.INSIDE
            for o in self.objs
        )

    # --- all together ---------------------------------------------------------------------------

    def run(self, norm: str) -> ParseDetail:
        t = self.find_target()
        self._target_cache = t
        found = self.target_groups(t) if t is not None else []
        colours = body_colors(found)[:8]
        roof = part_colors(found, "roof")[:8]
        cls = t.cls if t is not None else ObjectClass.OTHER
        attrs = self.attributes(t, roof) if t is not None else {}
        names = self.landmark_order()
        roles = self.roles()
        primary = self.primary(names, roles)
        rel, side = self.primary_cues(primary)
        surroundings = self.surroundings(t)
        counts = self.counts(primary, roles)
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
            roles=tuple(roles[n] for n in names if n in roles),
            row=counts.row,
            driveway=driveway,
            in_lot=self.in_lot(t, roles),
            in_a_lot=self.lot_surrounding(t),
            has=self.has(t),
        )
        parsed = ParsedInstruction(
            target=TargetSpec(object_class=cls, colors=colours, attributes=attrs),
            landmarks=names,
            primary_landmark=primary,
            surroundings=surroundings,
            relations=self.relations(),
            op_chain=build_chain(spec),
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
        )


def _in_front_of_it(words: Sequence[str]) -> bool:
    return any(list(words[i : i + 4]) == ["in", "front", "of", "it"] for i in range(len(words)))


def _role_score(role: LandmarkRole | None, before: Sequence[str], road: bool) -> float:
    """How much a landmark's roles make it the anchor: a place the target is across from, next to, in
    front of, behind or on a side of (+1; a road so named stays behind the road the target is on);
    the second road of "the corner with X" (−1) and what a count starts from (−2) are references."""
    if role is None:
        return 0.0
    score = 0.0
    relational = role.roles & {Role.ACROSS, Role.NEXT_TO, Role.IN_FRONT, Role.BEHIND} or role.has(Role.SIDE)
    if relational and not road:
        score += 1.0
    if role.has(Role.CORNER) and before[-1:] == ["with"]:
        score -= 1.0
    if role.has(Role.FROM) and role.has(Role.CORNER) and not role.has(Role.ON):
        score -= 2.0
    return score


def _before_skipping_dets(words: Sequence[str], index: int, n: int) -> list[str]:
    """Up to ``n`` words before ``index``, determiners in front of the mention skipped."""
    j = index
    while j > 0 and words[j - 1] in DETERMINERS:
        j -= 1
    return list(words[max(0, j - n) : j])


def _after_intro(words: Sequence[str], a: int, b: int) -> int | None:
    for pattern in INTRO_PATTERNS:
        n = len(pattern)
        if a + n <= b and tuple(words[a : a + n]) == pattern:
            return a + n
    return None


def _family(cls: ObjectClass) -> frozenset[ObjectClass]:
    return VEHICLE_CLASSES if cls in VEHICLE_CLASSES else frozenset({cls})


_ENUMERATORS = frozenset({"one", "another", "other", "a", "an"})

_KNOWN = (
    set(NOUNS)
    | set(PARTS)
    | set(COLORS)
    | set(ISH)
    | LIGHTER
    | DARKER
    | COLOR_FILLERS
    | COLOR_JOINERS
    | DETERMINERS
    | set(NUMBER_WORDS)
    | set(ORDINALS)
    | set(SIZE_WORDS)
    | set(SHAPE_WORDS)
)


def _unknown_word(word: str) -> bool:
    return word.isalpha() and len(word) >= 3 and word not in _KNOWN and lemma(word) not in NOUNS
