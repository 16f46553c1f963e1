"""The ``suburban`` layout family: a dense estate of curved streets either side of a main road.

A main road crosses the block at an angle, with a roundabout and an arm off it. Residential
streets run beside it, one every two plot depths, so back gardens meet back gardens; connecting
roads cross them to the block edge (straight through, or staggered into T-junctions), so the
streets form loops, and a close ends in a turning head where a street has room behind it. Plots
line every street side (:class:`~services.simulator.synth.estate.EstateBuilder`): detached houses
with garages, semi-detached pairs and terraces, each with a front garden and drive and a back
garden (sometimes a shed). The named places a description can lean on are laid first: a
supermarket and a shop parade with car parks on the main road, a primary school with its playing
field and car park, a pub, an institution (church, library, surgery…) with its car park, a depot
with its yard, a public car park and a park.
"""

from __future__ import annotations

import math

import numpy as np
from shapely import LineString

from services.simulator.synth.estate import PITCH_M, EstateBuilder
from services.simulator.synth.family import FAMILIES
from services.simulator.synth.layout import AISLE, HALF_PI
from services.simulator.synth.names import NamePool
from services.simulator.synth.scene import Road, Scene
from services.simulator.synth.sizes import SizeTable
from services.simulator.synth.streets import OrientedFrame, bezier, tangent
from shared.schemas.vocab import LandmarkCategory, ObjectClass


@FAMILIES.register("suburban")
class SuburbanBuilder(EstateBuilder):
    """Streets as a graph of polylines; plots along them; the grid family's object vocabulary."""

    def __init__(self, rng: np.random.Generator, scene: Scene, names: NamePool, sizes: SizeTable) -> None:
        super().__init__(rng, scene, names, sizes)
        self._stems: list[str] = []

    def build(self) -> Scene:
        self._streets()
        self._register_roads()
        self._landmarks()
        self._houses_and_life([r for r in self.graph.roads if r.kind == "street"])
        return self.scene

    def _houses_and_life(self, streets: list[Road]) -> None:
        for road in streets:
            for side in (1.0, -1.0):
                self._house_rows(road, side)
        for road in streets:
            self._street_life(road, kerb=not road.main)

    # --- streets -----------------------------------------------------------------------------

    def _streets(self) -> None:
        g = self.graph
        main = self._main_road(self.u(12.0, 14.0))
        line = LineString(main.line())
        s_rb = line.length * self.u(0.38, 0.62)
        rb = line.interpolate(s_rb)
        stem = self.names.road(False).split(" ")[0]
        g.add(Road.roundabout(f"{stem} Roundabout", float(rb.x), float(rb.y), self.u(13.0, 16.0), 8.0))
        arm = 1.0 if self.chance(0.5) else -1.0
        for side in (1.0, -1.0):
            parallels = self._parallels(side, self.u(*PITCH_M))
            if side == arm:
                tx, ty = tangent(line, s_rb)
                self._straight((float(rb.x), float(rb.y)), math.atan2(tx * side, -ty * side), None)
            lo, hi = (s_rb + 60.0, line.length) if self.chance(0.5) else (0.0, s_rb - 60.0)
            self._connectors(main, side, parallels, 0.0 if side != arm else lo, line.length if side != arm else hi)
        self._closes()

    def _closes(self) -> None:
        """A cul-de-sac off a street wherever there is a deep enough stretch of nothing behind it."""
        for road in [r for r in self.graph.roads if r.kind == "street" and not r.main]:
            total = LineString(road.line()).length
            for _ in range(2):
                if total > 140.0 and self.chance(0.6):
                    self._spur(road, total * self.u(0.3, 0.7), 1.0 if self.chance(0.5) else -1.0)

    def _spur(self, parent: Road, s: float, side: float) -> Road | None:
        pline = LineString(parent.line())
        p = pline.interpolate(s)
        tx, ty = tangent(pline, s)
        a = math.atan2(tx * side, -ty * side) + self.u(-0.2, 0.2)
        n = self.u(60.0, 110.0)
        bend = self.u(-0.2, 0.2) * n
        d = (math.cos(a), math.sin(a))
        start = (float(p.x), float(p.y))
        mid = (start[0] + d[0] * n / 2 - d[1] * bend, start[1] + d[1] * n / 2 + d[0] * bend)
        pts = bezier(start, [mid], (start[0] + d[0] * n, start[1] + d[1] * n), 20)
        pts, end = self.graph.route(pts, parent, clearance=40.0)
        if end != "head" or LineString(pts).length < 50.0:
            return None
        road = Road.polyline(self.names.road(False).rsplit(" ", 1)[0] + " Close", pts, self.u(6.5, 7.5))
        road.head = self.u(8.5, 10.5)
        return self.graph.add(road)

    # --- landmarks ---------------------------------------------------------------------------

    def _stem(self) -> str:
        """A street name's first word not yet lent to a place (the school and pub take local names)."""
        for r in self.graph.roads:
            stem = r.name.split(" ")[0]
            if r.kind == "street" and not r.main and stem not in self._stems:
                self._stems.append(stem)
                return stem
        return self.names.road(False).split(" ")[0]

    def _landmarks(self) -> None:
        streets = [r for r in self.graph.roads if r.kind == "street"]
        main = [r for r in streets if r.main]
        side = [r for r in streets if not r.main] or main
        self._school(side + main)
        self._supermarket(main + side)
        self._parade(main)
        self._pub(main + side)
        self._institution(side + main)
        self._institution(side)
        self._institution(side)
        self._depot(side + main)
        self._car_park(main + side)
        self._green(side)

    def _supermarket(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(85.0, 110.0), self.u(62.0, 75.0), 48.0)
        if found is None:
            return
        f, road = found
        self._ground(f)
        bw = self.u(22.0, 28.0)
        name = self.names.shop()
        lm = self._building(
            f,
            road,
            (6.0, f.length - 6.0, f.depth - 2.0 - bw, f.depth - 2.0),
            self.u(7.0, 10.0),
            "landmark",
            name,
            LandmarkCategory.POI,
        )
        self._parking_lot(f, 3.0, f.length - 3.0, 2.0, f.depth - bw - 5.0, name, "front", lm=lm)

    def _school(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(100.0, 130.0), self.u(60.0, 75.0), 46.0, tries=80)
        if found is None:
            return
        f, road = found
        name = f"{self._stem()} Primary School"
        at_lo = self.chance(0.5)
        bl, bw = self.u(36.0, 46.0), self.u(14.0, 18.0)
        u0 = 3.0 if at_lo else f.length - 3.0 - bl
        lm = self._building(
            f, road, (u0, u0 + bl, 5.0, 5.0 + bw), self.u(6.0, 9.0), "landmark", name, LandmarkCategory.BUILDING
        )
        self.add(ObjectClass.OTHER, "Hardstanding", f.box(u0, u0 + bl, 5.0 + bw, f.depth - 1.0), 0.0, decor=True)
        fu0, fu1 = (u0 + bl + 3.0, f.length - 1.0) if at_lo else (1.0, u0 - 3.0)
        field = self.add(
            ObjectClass.GROUND,
            "Ground",
            f.box(fu0, fu1, 1.0, f.depth - 1.0).corners(),
            0.05,
            attributes={"kind": "playing_field"},
        )
        field.style["paths"] = []
        self._parking_lot(f, u0, u0 + bl, 5.0 + bw + 2.0, f.depth - 1.0, name, "behind", lm=lm)

    def _pub(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(55.0, 65.0), self.u(40.0, 48.0), 30.0)
        if found is None:
            return
        f, road = found
        self._ground(f)
        name = f"The {self._stem()} Arms"
        bl = self.u(16.0, 22.0)
        rect = (3.0, 3.0 + bl, 4.0, 16.0)
        lm = self._building(f, road, rect, self.u(6.0, 8.0), "landmark", name, LandmarkCategory.POI, roof="hip")
        self._parking_lot(f, 3.0 + bl + 3.0, f.length - 2.0, 2.0, f.depth - 2.0, name, "beside", lm=lm)
        self._tree(*f.world(3.0 + bl / 2.0, f.depth - 6.0), self.u(3.0, 4.5))

    def _institution(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(70.0, 90.0), self.u(45.0, 55.0), 38.0)
        if found is None:
            return
        f, road = found
        self._ground(f)
        bl, bw = self.u(24.0, 32.0), self.u(14.0, 20.0)
        at_lo = self.chance(0.5)
        u0 = 3.0 if at_lo else f.length - 3.0 - bl
        name = self.names.institution()
        lm = self._building(
            f, road, (u0, u0 + bl, 6.0, 6.0 + bw), self.u(7.0, 14.0), "landmark", name, LandmarkCategory.BUILDING
        )
        lu0 = u0 + bl + 5.0 if at_lo else 3.0
        lu1 = f.length - 3.0 if at_lo else u0 - 5.0
        self._parking_lot(f, lu0, lu1, 2.0, f.depth - 3.0, name, "beside", lm=lm)

    def _parade(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(60.0, 80.0), 40.0, 36.0)
        if found is None:
            return
        f, road = found
        self._ground(f)
        pos, first = 2.0, None
        while pos + 9.0 < f.length - 2.0:
            w = self.u(8.0, 11.0)
            named = first is None
            shop = self._building(
                f,
                road,
                (pos, pos + w, 23.0, min(35.0, f.depth - 1.0)),
                self.u(5.0, 7.0),
                "shop" if named else "commercial",
                self.names.shop() if named else "",
                LandmarkCategory.POI if named else None,
            )
            first = first or shop
            pos += w + 0.2
        if first is not None:
            self._parking_lot(f, 2.0, f.length - 2.0, 2.0, 21.0, first.name, "front", lm=first)

    def _car_park(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(50.0, 70.0), self.u(30.0, 40.0), 26.0)
        if found is not None:
            f, _ = found
            self._parking_lot(f, 1.0, f.length - 1.0, 1.0, f.depth - 1.0, self.names.car_park(), "public", lm=None)

    def _depot(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(70.0, 90.0), self.u(45.0, 55.0), 40.0)
        if found is None:
            return
        f, road = found
        self._ground(f)
        bl, bw = self.u(30.0, 40.0), self.u(20.0, 26.0)
        name = self.names.company()
        wh = self._building(
            f,
            road,
            (3.0, 3.0 + bl, f.depth - 3.0 - bw, f.depth - 3.0),
            self.u(8.0, 12.0),
            "warehouse",
            name,
            LandmarkCategory.BUILDING,
            roof="corrugated",
        )
        self._yard(f, 3.0 + bl + 5.0, f.length - 3.0, 3.0, name or f"warehouse {wh.id}")

    def _yard(self, f: OrientedFrame, y0: float, y1: float, v0: float, serves: str) -> None:
        """A gravel yard with one row of vans and lorries (a depot's, or a store's service yard)."""
        if y1 - y0 < 12.0:
            return
        yard = self.add(
            ObjectClass.PARKING_LOT,
            "Parking",
            f.box(y0, y1, v0, v0 + 2 * AISLE + 9.0),
            0.05,
            attributes={"serves": serves, "where": "yard", "rows": 1},
            style={"yard": True},
        )
        axis = "h" if f.side in ("n", "s") else "v"
        pos, slot = y0 + 2.0, 0
        while pos + 3.4 < y1 - 1.0:
            if self.chance(0.75):
                attrs: dict[str, str | int | float | bool] = {
                    "parked": "lot",
                    "lot": yard.id,
                    "row_id": f"lot{yard.id}:r0",
                    "row": 0,
                    "rows": 1,
                    "row_axis": axis,
                    "slot": slot,
                }
                self._vehicle(f, pos + 1.7, v0 + AISLE + 4.5, f.yaw + HALF_PI, attrs, van_p=0.8, max_len=9.0)
            pos += 3.4
            slot += 1

    def _green(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(70.0, 100.0), self.u(50.0, 65.0), 40.0)
        if found is None:
            return
        f, _ = found
        park = self.add(
            ObjectClass.GROUND,
            "Ground",
            f.box(1.0, f.length - 1.0, 1.0, f.depth - 1.0).corners(),
            0.05,
            name=self.names.park(),
            category=LandmarkCategory.GREEN_SPACE,
            attributes={"kind": "park"},
        )
        park.style["paths"] = [
            [
                f.world(2.0, self.u(0.2, 0.8) * f.depth),
                f.world(self.u(0.3, 0.7) * f.length, self.u(0.3, 0.7) * f.depth),
                f.world(f.length - 2.0, self.u(0.2, 0.8) * f.depth),
            ]
        ]
        for _ in range(int(self.rng.integers(12, 26))):
            self._tree(*f.world(self.u(5.0, f.length - 5.0), self.u(5.0, f.depth - 5.0)), self.u(2.5, 5.0))
