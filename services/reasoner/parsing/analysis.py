"""One parse after tokenising and grounding: target, surroundings, landmark roles, counts, chain.

The order matters and is kept in :meth:`Analysis.run`: the target is read first (its members are
not surroundings), the landmark roles before the primary landmark (a road a count starts from is
no anchor), the counts after the primary (a count along the road the target is on), and the chain
last, from the :class:`ChainSpec` that gathers all of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from services.reasoner.opchain import ChainSpec, LandmarkRole, Role, between_pair, build_chain
from services.reasoner.parsing.anchor import primary_cues, primary_landmark, relation_anchors
from services.reasoner.parsing.colors import body_colors, part_colors
from services.reasoner.parsing.coverage import unused_relations
from services.reasoner.parsing.detail import ParseDetail
from services.reasoner.parsing.junctions import meeting_corners
from services.reasoner.parsing.objects import ObjMention
from services.reasoner.parsing.ordinals import Counts, find_counts
from services.reasoner.parsing.relations import cue_before, relation_phrases, relation_tags
from services.reasoner.parsing.road_counts import RoadCount, road_place_count
from services.reasoner.parsing.roles import landmark_roles
from services.reasoner.parsing.scope import Scope
from services.reasoner.parsing.structure import counts_with_frames, egocentric_sides, reattach
from services.reasoner.parsing.surroundings import surroundings
from services.reasoner.parsing.target import TargetReader
from services.reasoner.parsing.vehicle_places import (
    in_a_driveway,
    in_a_named_lot,
    in_an_unnamed_lot,
    vehicles_said_of,
)
from services.reasoner.semantic import SemanticClassifier
from shared.schemas.instruction import ParsedInstruction, TargetSpec
from shared.schemas.vocab import ObjectClass, Relation


class Analysis:
    """One parse (kept as an object so each step is a small method)."""

    def __init__(self, scope: Scope, semantic: SemanticClassifier | None) -> None:
        self.scope = scope
        self.reader = TargetReader(scope.words, scope.objs, scope.sents, semantic)
        self.frame_reasons: list[str] = []

    def relations(self) -> list[Relation]:
        s = self.scope
        found = relation_tags(s.masked())
        for m in s.mentions:
            if s.roads.get(m.name):
                a, _ = s.sentence(m.start)
                if cue_before(s.words, m.start, a) is Relation.ON_ROAD and Relation.ON_ROAD not in found:
                    found.append(Relation.ON_ROAD)
        return found[:32]

    def landmark_order(self) -> list[str]:
        return list(dict.fromkeys(m.name for m in self.scope.mentions))

    def roles(self, t: ObjMention | None) -> dict[str, LandmarkRole]:
        s = self.scope
        sentence = {m.start: s.sentence(m.start) for m in s.mentions}
        found = {r.name: r for r in landmark_roles(s.words, s.mentions, sentence, s.roads)}
        found = reattach(s.words, s.mentions, s.objs, t, found, s.sentence, s.is_road)
        starts = {m.start: m.name for m in s.mentions}
        found = meeting_corners(s.words, s.mentions, found, s.is_road)
        return egocentric_sides(s.words, s.sents, starts.get, found)

    def counts(self, primary: str | None, roles: dict[str, LandmarkRole], t: ObjMention | None = None) -> Counts:
        s = self.scope
        starts = {m.start: m.name for m in s.mentions}
        anchor_road = primary if primary is not None and s.is_road(primary) else None

        def along(words: Sequence[str], default: bool = False) -> RoadCount | None:
            target = t.cls if t is not None else None
            return road_place_count(words, starts.get, s.is_road, anchor_road, s.objs, target, default)

        origin = next(
            (r.name for r in roles.values() if r.name != primary and r.has(Role.CORNER)),
            None,
        )
        masked = s.masked()  # "Hollybush Lane" is no lane of a car park
        counts, reasons = counts_with_frames(
            masked,
            s.sents,
            starts.get,
            find_counts(masked, starts.get, origin),
            origin,
            along,
            lambda words: along(words, default=True),
        )
        self.frame_reasons = reasons
        return counts

    def run(self, norm: str) -> ParseDetail:
        s, r = self.scope, self.reader
        t = r.find_target()
        r._target_cache = t
        found = r.target_groups(t) if t is not None else []
        colours = body_colors(found)[:8]
        roof = part_colors(found, "roof")[:8]
        cls = t.cls if t is not None else ObjectClass.OTHER
        attrs = r.attributes(t, roof) if t is not None else {}
        names = self.landmark_order()
        roles = self.roles(t)
        primary = primary_landmark(s, names, roles)
        rel, side = primary_cues(s, primary)
        around = surroundings(s, t, r.members)
        counts = self.counts(primary, roles, t)
        roles = _on_the_counted_road(roles, counts, s.roads)
        driveway = in_a_driveway(s, t)
        # "in front of a house" stays a neighbour beside the driveway reading: the chain says both
        # (next to a building, and between that building and its road)
        neighbours = tuple(
            (n.relation, n.object_class, n.colors[0] if n.colors else None) for n in around if n.relation is not None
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
            in_lot=in_a_named_lot(t, roles),
            in_a_lot=in_an_unnamed_lot(s, t),
            has=vehicles_said_of(s, t),
        )
        tags = self.relations()
        chain = build_chain(spec)
        unused = unused_relations(
            tags,
            chain,
            self.frame_reasons,
            anchored=primary is not None,
            also=frozenset({"between"}) if between_pair(spec) is not None else frozenset(),
            phrases=relation_phrases(s.masked()),
            anchors=relation_anchors(roles.values()),
        )
        parsed = ParsedInstruction(
            target=TargetSpec(object_class=cls, colors=colours, attributes=attrs),
            landmarks=names,
            primary_landmark=primary,
            surroundings=around,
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
