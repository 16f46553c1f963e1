"""Descriptions in the style of CityNav's crowd-sourced text, each proved unique by the checker.

For a target the describer proposes constraint sets that hold for it (its class and colour plus
relations to named landmarks: roads, buildings, lots, green spaces, and to nearby vehicles), keeps
those that :func:`~services.simulator.synth.checker.singles_out` the target, and writes one with a
sentence template for exactly that set of relation kinds (the ``plain`` voice; the others compose
clauses from their phrase banks, :mod:`~services.simulator.synth.phrasing`). Words vary (synonyms, "gray"/"grey",
"car park"/"parking lot"), landmark names sometimes change case or carry a typo (still nearest to
the right name), and some texts carry a real-looking typo elsewhere. True but non-identifying
details ("near the edge of the map", "a tree next to it") are added now and then, as people do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rapidfuzz import fuzz, process, utils

from services.simulator.synth import frames, phrasing
from services.simulator.synth.checker import (
    Constraint,
    GroundTruth,
    Kind,
    holds,
    house_rank_from_corner,
    row_neighbours,
    singles_out,
)
from services.simulator.synth.palette import color_words
from services.simulator.synth.phrasing import FLAVOUR, typo_word
from services.simulator.synth.templates import (
    BUILDING_NOUNS,
    CAR_NOUNS,
    COLOR_WORDS,
    HOUSE_NOUNS,
    LOT_NOUNS,
    N_PATTERNS,
    ORDINALS,
    ORDINALS_NUM,
    TEMPLATE_INDEX,
    USED_RELATIONS,
    VAN_NOUNS,
    WAREHOUSE_NOUNS,
)
from services.simulator.synth.voices import DEFAULT_VOICE, Voice, voice_named
from services.simulator.world import GroundTruthObject
from shared.geometry import Bounds
from shared.schemas.vocab import VEHICLE_CLASSES, Color, LandmarkCategory, ObjectClass

__all__ = ["N_PATTERNS", "TEMPLATE_INDEX", "USED_RELATIONS", "Describer", "Description", "group_of"]
K = Kind
_OPPOSITE = {"east": "west", "west": "east", "north": "south", "south": "north"}


def group_of(o: GroundTruthObject) -> str | None:
    if o.object_class in VEHICLE_CLASSES:
        return "vehicle"
    if o.object_class is ObjectClass.BUILDING and o.attr("kind") in ("house", "commercial", "warehouse"):
        return "building"
    if o.object_class is ObjectClass.PARKING_LOT:
        return "lot"
    return None


@dataclass
class Description:
    text: str
    constraints: list[Constraint]
    target_phrase: str
    landmarks: list[str]
    surroundings: list[str]


class Describer:
    def __init__(self, gt: GroundTruth, bounds: Bounds, rng: np.random.Generator, voice: Voice | None = None) -> None:
        self.voice = voice or voice_named(DEFAULT_VOICE)
        #: Per-word slips draw from their own stream, so a quiet copy of the voice says the same words.
        self.slips = np.random.default_rng(int(rng.integers(2**32))) if self.voice.noise.per_word else rng
        self.gt = gt
        self.bounds = bounds
        self.rng = rng
        self.names = sorted(gt.named)
        self.roads = [o for o in gt.objects if o.object_class is ObjectClass.ROAD and o.name]
        self.places = [
            o for o in gt.objects if o.name and o.object_class is not ObjectClass.ROAD and o.name in gt.named
        ]

    # --- random helpers ------------------------------------------------------------------

    def pick(self, options: Sequence[str]) -> str:
        return options[int(self.rng.integers(len(options)))]

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    # --- proposals -----------------------------------------------------------------------

    def _base(self, o: GroundTruthObject) -> list[Constraint]:
        out = [Constraint(kind=K.CLASS, classes=(o.object_class,))]
        color = o.attr("roof_color") if o.object_class is ObjectClass.BUILDING else o.attr("color")
        if isinstance(color, str) and color:
            out.append(Constraint(kind=K.COLOR, color=Color(color)))
        return out

    def _near_places(self, o: GroundTruthObject, within: float = 45.0) -> list[GroundTruthObject]:
        shape = self.gt.shape(o)
        return [p for p in self.places if p.id != o.id and shape.distance(self.gt.shape(p)) <= within]

    def _crossing_roads(self, road: str) -> list[str]:
        return [r.name for r in self.roads if r.name != road and self.gt.junction(road, r.name) is not None]

    def _landmark_relations(self, o: GroundTruthObject) -> list[list[Constraint]]:
        sets: list[list[Constraint]] = []
        for p in self._near_places(o):
            for kind in (K.NEXT_TO, K.ACROSS_FROM, K.IN_FRONT_OF, K.BEHIND):
                c = Constraint(kind=kind, landmark=p.name)
                if holds(c, o, self.gt):
                    sets.append([c])
            for d in ("north", "south", "east", "west"):
                c = Constraint(kind=K.SIDE_OF, landmark=p.name, direction=d)
                if holds(c, o, self.gt):
                    sets.append([c])
        return sets

    def _vehicle_sets(self, o: GroundTruthObject) -> list[list[Constraint]]:
        gt = self.gt
        sets: list[list[Constraint]] = []
        parked = o.attr("parked")
        nb = row_neighbours(o, gt)
        between = (
            [Constraint(kind=K.BETWEEN, colors=tuple(Color(str(v.attr("color"))) for v in nb))] if len(nb) == 2 else []
        )
        near = [
            Constraint(kind=K.NEAR_VEHICLE, color=Color(str(v.attr("color"))), classes=(v.object_class,))
            for v in gt.vehicles
            if v.id != o.id and math.hypot(v.position.x - o.position.x, v.position.y - o.position.y) <= 6.0
        ][:2]
        if parked == "lot":
            lot_names = [lot for lot in gt.objects if lot.object_class is ObjectClass.PARKING_LOT]
            for lot in lot_names:
                if not gt.shape(lot).contains_properly(gt.shape(o).centroid):
                    continue
                name = lot.name or str(lot.attr("serves", ""))
                if name not in gt.named:
                    continue
                in_lot = Constraint(kind=K.IN_LOT, landmark=name)
                row = Constraint(
                    kind=K.ROW,
                    index=int(o.attr("row", 0)),  # type: ignore[arg-type]
                    count=int(o.attr("rows", 1)),  # type: ignore[arg-type]
                    axis=str(o.attr("row_axis", "h")),
                )
                sets += [[in_lot], [in_lot, *between]] if between else [[in_lot]]
                if int(o.attr("rows", 1)) > 1:  # type: ignore[arg-type]
                    sets.append([in_lot, row])
                    if between:
                        sets.append([in_lot, row, *between])
                    for end in ("west", "east") if o.attr("row_axis") == "h" else ("north", "south"):
                        row_list = gt.sorted_row(o, end)
                        k = next(i + 1 for i, v in enumerate(row_list) if v.id == o.id)
                        if k <= 5:
                            sets.append([in_lot, row, Constraint(kind=K.ORDINAL, index=k, direction=end)])
                sets += [[in_lot, n] for n in near]
        elif parked in ("kerb", "moving"):
            road = str(o.attr("road", ""))
            if road in gt.named:
                on = Constraint(kind=K.ON_ROAD, road=road)
                sets.append([on])
                if parked == "kerb" and between:
                    sets.append([on, *between])
                for r2 in self._crossing_roads(road):
                    c = Constraint(kind=K.CORNER, road=road, road2=r2)
                    if holds(c, o, gt):
                        sets.append([on, c])
                for rel in self._landmark_relations(o):
                    if rel[0].kind in (K.SIDE_OF, K.IN_FRONT_OF):
                        sets.append([on, *rel])
                sets += [[on, n] for n in near]
        elif parked == "driveway":
            road = str(o.attr("road", ""))
            if road in gt.named:
                dw, fr = Constraint(kind=K.IN_DRIVEWAY), Constraint(kind=K.FRONTS, road=road)
                sets.append([dw, fr])
                sets.append([dw, fr, Constraint(kind=K.ROAD_SIDE, road=road, direction=str(o.attr("road_side")))])
                sets += [[dw, fr, n] for n in near]
                for r2 in self._crossing_roads(road):
                    c = Constraint(kind=K.CORNER, road=road, road2=r2)
                    if holds(c, o, gt):
                        sets.append([dw, fr, c])
        return sets

    def _building_sets(self, o: GroundTruthObject) -> list[list[Constraint]]:
        gt = self.gt
        sets: list[list[Constraint]] = []
        road = str(o.attr("road", ""))
        if road in gt.named:
            fr = Constraint(kind=K.FRONTS, road=road)
            side = Constraint(kind=K.ROAD_SIDE, road=road, direction=str(o.attr("road_side")))
            sets.append([fr, side])
            for r2 in self._crossing_roads(road):
                k = house_rank_from_corner(o, road, r2, gt)
                if k is not None and k <= 6:
                    nth = Constraint(kind=K.NTH_FROM_CORNER, road=road, road2=r2, index=k)
                    sets += [[fr, side, nth], [fr, nth]]
                c = Constraint(kind=K.CORNER, road=road, road2=r2)
                if holds(c, o, gt):
                    sets.append([fr, c])
            for v in gt.driveway_cars.get(o.id, []):
                has = Constraint(kind=K.HAS_CAR, color=Color(str(v.attr("color"))))
                sets += [[fr, has], [fr, side, has]]
        for rel in self._landmark_relations(o):
            sets.append(rel)
            if road in gt.named and rel[0].kind in (K.NEXT_TO, K.ACROSS_FROM):
                sets.append([Constraint(kind=K.FRONTS, road=road), *rel])
        return sets

    def proposals(self, o: GroundTruthObject) -> list[list[Constraint]]:
        group = group_of(o)
        base = self._base(o)
        if group == "vehicle":
            rel = self._vehicle_sets(o)
        elif group == "building":
            rel = self._building_sets(o)
        elif group == "lot":
            rel = [r for r in self._landmark_relations(o) if len(r) == 1]
        else:
            return []
        out = []
        for r in rel:
            key = (group, frozenset(c.kind for c in r))
            if key in TEMPLATE_INDEX:
                out.append(base + r)
        return out

    def describe(self, o: GroundTruthObject, n: int) -> list[Description]:
        """Up to ``n`` descriptions of ``o`` with different constraint sets, each proved unique."""
        props = self.proposals(o)
        order = [int(i) for i in self.rng.permutation(len(props))]
        out: list[Description] = []
        seen: set[frozenset[Kind]] = set()
        for i in order:
            cs = props[i]
            kinds = frozenset(c.kind for c in cs)
            if kinds in seen or not singles_out(cs, self.gt, o.id):
                continue
            seen.add(kinds)
            out.append(self.write(o, self._generic_noun(o, cs)))
            if len(out) >= n:
                break
        return out

    def _generic_noun(self, o: GroundTruthObject, cs: list[Constraint]) -> list[Constraint]:
        """Sometimes say "vehicle" for a car or van: only when the broader class still singles it out."""
        if o.object_class not in VEHICLE_CLASSES or not self.chance(0.25):
            return cs
        broad = [
            Constraint(kind=K.CLASS, classes=(ObjectClass.CAR, ObjectClass.VAN_TRUCK)) if c.kind is K.CLASS else c
            for c in cs
        ]
        return broad if singles_out(broad, self.gt, o.id) else cs

    # --- writing -------------------------------------------------------------------------

    def write(self, o: GroundTruthObject, cs: list[Constraint]) -> Description:
        """The voice's words for a constraint set already proved to single ``o`` out."""
        group = group_of(o)
        assert group is not None
        rel = [c for c in cs if c.kind not in (K.CLASS, K.COLOR)]
        by_kind = {c.kind: c for c in cs}
        mentioned: list[str] = []
        if self.voice.name == DEFAULT_VOICE:
            tpl = TEMPLATE_INDEX[(group, frozenset(c.kind for c in rel))]
            pattern = self.pick(tpl.patterns)
            slots = self._slots(o, by_kind)
            text = pattern.format_map(slots)
        else:
            slots = self._slots(o, by_kind)
            text, mentioned = self._compose(o, group, by_kind, slots)
        text = self._flavour(o, text)
        text = self._typos(text, [v for k, v in slots.items() if k in ("L", "Lref", "R", "R2", "via")])
        landmarks: list[str] = []
        for c in rel:
            for name in (c.landmark, c.road, c.road2):
                if name and name not in landmarks:
                    landmarks.append(name)
        landmarks += [n for n in mentioned if n not in landmarks]
        return Description(text, cs, self._target_phrase(o, slots), landmarks, self._surroundings(o, by_kind))

    # --- the voices that compose clauses -------------------------------------------------

    def _compose(
        self, o: GroundTruthObject, group: str, by: dict[Kind, Constraint], s: dict[str, str]
    ) -> tuple[str, list[str]]:
        """Text in the voice's own words, and any landmark it names beyond the constraints' ones."""
        voice = self.voice.name
        s["noun"] = s["veh"] = s["bld"] = self._voice_noun(o, generic=len(by[K.CLASS].classes) > 1)
        s["lot"] = s["noun"] if group == "lot" else self.pick(phrasing.LEXICON[voice]["lot"])
        if self.voice.spelling:
            other = "gray" if self.voice.spelling == "grey" else "grey"
            for key in ("col", "between", "near", "hascar"):
                if key in s:
                    s[key] = s[key].replace(other, self.voice.spelling)
        travel = self._travel(o, by) if voice == "guide" else None
        mentioned: list[str] = []
        if travel is not None:
            via = travel.from_road
            s["hand"] = travel.hand
            s["heading"] = "" if travel.at_end else f" heading {travel.heading}"
            if via is not None:
                s["via"] = s["R2"] if K.NTH_FROM_CORNER in by else self._name(via)
                s["from"] = f" from {s['via']}"
                mentioned.append(via)
            else:
                s["from"] = f" from its {_OPPOSITE[travel.heading]} end"
        units = phrasing.units_of(frozenset(by) - {K.CLASS, K.COLOR}, o.attr("parked") == "moving", travel is not None)
        cl = phrasing.clauses(voice, units, s, self.pick)
        text = phrasing.assemble(voice, group, cl, s, self.pick)
        return text, mentioned

    def _travel(self, o: GroundTruthObject, by: dict[Kind, Constraint]) -> frames.Travel | None:
        """A direction of travel for egocentric words, only where the constraints make one exact."""
        fr = by.get(K.FRONTS)
        if fr is None or not fr.road:
            return None
        nth = by.get(K.NTH_FROM_CORNER)
        if nth is not None and nth.road2:
            return frames.towards(self.gt, o, fr.road, nth.road2)
        if K.ROAD_SIDE in by:
            pick = int(self.rng.integers(8))
            return frames.along(self.gt, o, fr.road, self._crossing_roads(fr.road), pick)
        return None

    def _voice_noun(self, o: GroundTruthObject, generic: bool) -> str:
        lex = phrasing.LEXICON[self.voice.name]
        if generic and o.object_class in VEHICLE_CLASSES:
            return "vehicle"
        if o.object_class is ObjectClass.CAR:
            return self.pick(lex["car"])
        if o.object_class is ObjectClass.VAN_TRUCK:
            return self.pick(lex["truck" if o.attr("vehicle") == "truck" else "van"])
        if o.object_class is ObjectClass.PARKING_LOT:
            return self.pick(lex["lot"])
        kind = o.attr("kind")
        if kind == "house":
            return self.pick(lex[frames.house_form(self.gt, o)] if "house" not in lex else lex["house"])
        return self.pick(lex["warehouse" if kind == "warehouse" else "commercial"])

    def _name(self, name: str) -> str:
        """A landmark name as a person types it: mostly exact, sometimes lower case or misspelt."""
        roll = self.rng.random()
        lower, tail_lower, typo, apostrophe = self.voice.noise.name
        variant = name
        if roll < lower:
            variant = name.lower()
        elif roll < tail_lower and name.endswith((" Road", " Street", " Avenue", " Lane", " Drive")):
            head, tail = name.rsplit(" ", 1)
            variant = f"{head} {tail.lower()}"
        elif roll < typo:
            variant = typo_word(name, self.slips, keep_first=True)
        elif roll < apostrophe and "'" in name:
            variant = name.replace("'", "")
        if variant != name:
            best = process.extractOne(variant, self.names, scorer=fuzz.ratio, processor=utils.default_process)
            if best is None or best[0] != name:
                return name
        return variant

    def _lref(self, lm: GroundTruthObject, name: str) -> str:
        if lm.category in (LandmarkCategory.BUILDING, LandmarkCategory.POI) and self.chance(0.5):
            return f"the {name} building"
        return name

    def _color_word(self, c: Color | None) -> str:
        return self.pick(color_words(c)) if c is not None else ""

    def _noun(self, o: GroundTruthObject, generic: bool = False) -> str:
        """A word for the object's class; "vehicle" only when ``generic`` (the text must not be vaguer
        than the constraints the checker proved)."""
        if generic and o.object_class in VEHICLE_CLASSES:
            return "vehicle"
        if o.object_class is ObjectClass.CAR:
            return self.pick(CAR_NOUNS)
        if o.object_class is ObjectClass.VAN_TRUCK:
            return self.pick(VAN_NOUNS.get(str(o.attr("vehicle", "van")), VAN_NOUNS["van"]))
        if o.object_class is ObjectClass.PARKING_LOT:
            return self.pick(LOT_NOUNS)
        kind = o.attr("kind")
        return self.pick(HOUSE_NOUNS if kind == "house" else WAREHOUSE_NOUNS if kind == "warehouse" else BUILDING_NOUNS)

    def _slots(self, o: GroundTruthObject, by: dict[Kind, Constraint]) -> dict[str, str]:
        gt = self.gt
        col = self._color_word(by[K.COLOR].color) if K.COLOR in by else ""
        noun = self._noun(o, generic=len(by[K.CLASS].classes) > 1)
        s: dict[str, str] = {"col": col, "Col": col[:1].upper() + col[1:], "lot": self.pick(LOT_NOUNS)}
        s["Lot"] = s["lot"][:1].upper() + s["lot"][1:]
        s["veh"] = s["bld"] = noun
        if o.object_class is ObjectClass.PARKING_LOT:
            s["lot"], s["Lot"] = noun, noun[:1].upper() + noun[1:]
        lm_c = next((c for c in by.values() if c.landmark), None)
        if lm_c is not None and lm_c.landmark:
            name = self._name(lm_c.landmark)
            s["L"] = name
            s["Lref"] = self._lref(gt.named[lm_c.landmark], name)
        road = next((c.road for c in by.values() if c.road), None)
        road2 = next((c.road2 for c in by.values() if c.road2), None)
        if road:
            s["R"] = self._name(road)
        if road2:
            s["R2"] = self._name(road2)
        for c in by.values():
            if c.direction and c.kind in (K.SIDE_OF, K.ROAD_SIDE):
                s["dir"] = c.direction
        if K.ROW in by:
            s["row"] = self._row_phrase(by[K.ROW])
        if K.ORDINAL in by:
            c = by[K.ORDINAL]
            idx = (c.index or 1) - 1
            s["ordw"] = self.pick((ORDINALS[idx], ORDINALS_NUM[idx]))
            s["end"] = self._end_phrase(c.direction or "west")
            s["ord"] = f"{s['ordw']} {s['end']}"
        if K.BETWEEN in by:
            nb = row_neighbours(o, gt)
            colors = [Color(str(v.attr("color"))) for v in nb]
            if colors[0] == colors[1] and nb[0].object_class is nb[1].object_class:
                s["between"] = f"two {self._color_word(colors[0])} {self._plural(nb[0])}"
            else:
                s["between"] = " and ".join(
                    f"a {self._color_word(c)} {self._noun(v)}" for c, v in zip(colors, nb, strict=True)
                )
        if K.NEAR_VEHICLE in by:
            c = by[K.NEAR_VEHICLE]
            cls_noun = "car" if c.classes == (ObjectClass.CAR,) else "van"
            s["near"] = f"a {self._color_word(c.color)} {cls_noun}"
        if K.HAS_CAR in by:
            s["hascar"] = f"a {self._color_word(by[K.HAS_CAR].color)} car"
        if K.NTH_FROM_CORNER in by:
            idx = (by[K.NTH_FROM_CORNER].index or 1) - 1
            s["k"] = self.pick((ORDINALS[idx], ORDINALS_NUM[idx]))
        parked = o.attr("parked")
        s["onroad"] = self.pick(
            ("driving on", "travelling along", "on") if parked == "moving" else ("parked on", "parked along", "on")
        )
        return s

    def _plural(self, o: GroundTruthObject) -> str:
        if o.object_class is ObjectClass.CAR:
            return "cars"
        return "trucks" if o.attr("vehicle") == "truck" else "vans"

    def _row_phrase(self, c: Constraint) -> str:
        n, k, axis = c.count or 1, c.index or 0, c.axis or "h"
        ends = (
            (("northernmost", "top"), ("southernmost", "bottom"))
            if axis == "h"
            else (
                ("westernmost", "left"),
                ("easternmost", "right"),
            )
        )
        if n == 3 and k == 1:
            return self.pick(("middle row", "centre row", "middle row"))
        if k == 0:
            return f"{self.pick(ends[0])} row"
        if k == n - 1:
            return f"{self.pick(ends[1])} row"
        frm = self.pick(("north", "top")) if axis == "h" else self.pick(("west", "left"))
        return f"{self.pick((ORDINALS[k], ORDINALS_NUM[k]))} row from the {frm}"

    def _end_phrase(self, end: str) -> str:
        words = {
            "west": ("from the left", "from the west end"),
            "east": ("from the right", "from the east end"),
            "north": ("from the top", "from the north end"),
            "south": ("from the bottom", "from the south end"),
        }
        return self.pick(words[end])

    def _target_phrase(self, o: GroundTruthObject, s: dict[str, str]) -> str:
        if o.object_class is ObjectClass.PARKING_LOT:
            return s["lot"]
        if o.object_class is ObjectClass.BUILDING:
            return f"{s['col']} roof {s['bld']}".strip()
        return f"{s['col']} {s['veh']}".strip()

    def _surroundings(self, o: GroundTruthObject, by: dict[Kind, Constraint]) -> list[str]:
        out: list[str] = []
        if K.BETWEEN in by:
            out += [
                f"{color_words(str(v.attr('color')))[0]} {'car' if v.object_class is ObjectClass.CAR else 'van'}"
                for v in row_neighbours(o, self.gt)
            ]
        near = by.get(K.NEAR_VEHICLE)
        if near is not None and near.color is not None:
            out.append(f"{color_words(near.color)[0]} {'car' if near.classes == (ObjectClass.CAR,) else 'van'}")
        if K.HAS_CAR in by and by[K.HAS_CAR].color is not None:
            out.append(f"{color_words(by[K.HAS_CAR].color)[0]} car")  # type: ignore[arg-type]
        if K.IN_LOT in by:
            out.append("parking lot")
        return out

    def _flavour(self, o: GroundTruthObject, text: str) -> str:
        key = self._flavour_key(o)
        if key is None:
            return text
        options = FLAVOUR[self.voice.name][key]
        line = options[0] if len(options) == 1 else self.pick(options)
        if self.voice.name == "rambler":
            return text + self.pick(phrasing.RAMBLER_JOINS[:2]) + line
        return text + " " + line

    def _flavour_key(self, o: GroundTruthObject) -> str | None:
        """Which true aside to add, if any (the chances are drawn in the plain writer's order)."""
        b = self.bounds
        x, y = o.position
        edge = min(x - b.x_min, b.x_max - x, y - b.y_min, b.y_max - y)
        if edge < 25.0 and self.chance(0.5):
            return "edge"
        if o.object_class is not ObjectClass.PARKING_LOT and self.chance(0.3):
            shape = self.gt.shape(o)
            for t in self.gt.objects:
                if t.object_class is ObjectClass.TREE_VEGETATION and shape.distance(self.gt.shape(t)) < 1.5:
                    return "tree"
        if o.object_class is ObjectClass.PARKING_LOT and self.chance(0.4):
            n = sum(1 for v in self.gt.vehicles if self.gt.shape(o).contains(self.gt.shape(v).centroid))
            if n >= 4:
                return "full"
        return None

    def _typos(self, text: str, names: list[str]) -> str:
        noise = self.voice.noise
        protected = {w.lower() for n in names for w in n.split()} | COLOR_WORDS
        if noise.per_word:
            text = text.lower() + ("" if self.chance(phrasing.RAMBLER_NO_STOP) else ".")
            return phrasing.slip(text, protected, noise, self.slips)
        if self.chance(noise.lower_first):
            text = text[0].lower() + text[1:]
        if not self.chance(noise.typo):
            return text
        words = text.split(" ")
        idx = [i for i, w in enumerate(words) if w.isalpha() and len(w) >= 5 and w.lower() not in protected]
        if not idx:
            return text
        i = idx[int(self.rng.integers(len(idx)))]
        words[i] = typo_word(words[i], self.rng, keep_first=True)
        return " ".join(words)
