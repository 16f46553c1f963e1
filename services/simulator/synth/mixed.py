"""The ``mixed`` layout family: a retail park and a stadium beside an estate, off a bus-lane main road.

This is the held-out family (:data:`~services.simulator.synth.combos.HELD_OUT`): nothing is tuned on
it. A main road with painted bus lanes crosses the block at an angle, with a roundabout; service
roads leave the roundabout and the main road on one side into the retail park, where big-box stores
stand at the street's angle behind rotated car parks with rows of cars, beside a stadium with its
own car park, a depot yard of vans and a public car park. The other side is a suburban estate
(streets and plots as in :mod:`~services.simulator.synth.suburban`).
"""

from __future__ import annotations

import math

from shapely import LineString

from services.simulator.synth import palette
from services.simulator.synth.family import FAMILIES
from services.simulator.synth.scene import Road, Scene
from services.simulator.synth.suburban import SuburbanBuilder
from shared.schemas.vocab import LandmarkCategory, ObjectClass


@FAMILIES.register("mixed")
class MixedBuilder(SuburbanBuilder):
    """Retail park + estate: service roads, big boxes, rotated lots, a stadium, houses across the road."""

    def build(self) -> Scene:
        self._streets()
        self._register_roads()
        self._landmarks()
        for road in self.graph.roads:
            if road.kind == "street" and not road.main:
                for side in (1.0, -1.0):
                    self._house_rows(road, side)
                self._kerb_row(road, 1.0)
                self._kerb_row(road, -1.0)
                self._verge_trees(road)
            if road.kind in ("street", "service"):
                self._moving(road)
        return self.scene

    def _streets(self) -> None:
        g = self.graph
        main = g.add(Road.polyline(self.names.road(True), self._main_line(0.03), self.u(13.0, 14.0), main=True))
        line = LineString(main.line())
        s_rb = line.length * self.u(0.4, 0.6)
        rb = line.interpolate(s_rb)
        stem = self.names.road(False).split(" ")[0]
        g.add(Road.roundabout(f"{stem} Roundabout", float(rb.x), float(rb.y), self.u(15.0, 18.0), 8.5))
        self.retail_side = 1.0 if self.chance(0.5) else -1.0
        for s, angle in (
            (s_rb, 0.0),
            (s_rb + self.u(90.0, 130.0), self.u(-0.3, 0.3)),
            (s_rb - self.u(90.0, 130.0), 0.2),
        ):
            if 30.0 < s < line.length - 30.0:
                road = self._spur(main, s, self.retail_side, (140.0, 220.0), self.u(7.5, 8.5), angle=angle)
                if road is not None:
                    road.kind = "service"
        s = self.u(30.0, 60.0)
        while s < line.length - 30.0:
            if abs(s - s_rb) > 50.0:
                self._spur(main, s, -self.retail_side, (90.0, 200.0), self.u(7.0, 8.5), angle=self.u(-0.3, 0.3))
            s += self.u(70.0, 100.0)
        self._bus_main = main

    def _register_roads(self) -> None:
        super()._register_roads()
        obj = self._bus_main.obj
        if obj is not None:
            obj.style["bus_lane"] = True
            obj.attributes["bus_lane"] = True

    def _landmarks(self) -> None:
        service = [r for r in self.graph.roads if r.kind == "service"]
        main = [r for r in self.graph.roads if r.main]
        retail = service or main
        for _ in range(int(self.rng.integers(4, 6))):
            self._store(retail)
        self._stadium(retail + main)
        self._depot(retail + main)
        self._car_park(retail + main)
        self._institution(main)
        self._parade(main)

    def _store(self, roads: list[Road]) -> None:
        """A big-box store set back behind its own car park (rows of bays facing the store)."""
        found = self._find_site(roads, self.u(60.0, 95.0), self.u(62.0, 80.0), tries=60)
        if found is None:
            return
        f, road = found
        self._ground(f)
        bw = self.u(28.0, 40.0)
        name = self.names.company()
        lm = self._building(
            f,
            road,
            (4.0, f.length - 4.0, f.depth - 3.0 - bw, f.depth - 3.0),
            self.u(8.0, 12.0),
            "landmark",
            name,
            LandmarkCategory.BUILDING,
        )
        self._parking_lot(f, 2.0, f.length - 2.0, 2.0, f.depth - bw - 7.0, name, "front", lm=lm)

    def _stadium(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(120.0, 150.0), self.u(95.0, 120.0))
        if found is None:
            return
        f, road = found
        self._ground(f)
        a, b = self.u(42.0, 52.0), self.u(32.0, 40.0)
        cu, cv = f.length * 0.62, f.depth / 2.0
        ring = [f.world(cu + a * math.cos(t), cv + b * math.sin(t)) for t in (2 * math.pi * k / 40 for k in range(40))]
        name = self.names.institution().split(" ")[0] + " Stadium"
        stadium = self.add(
            ObjectClass.BUILDING,
            "Building",
            ring,
            self.u(16.0, 24.0),
            name=name,
            category=LandmarkCategory.BUILDING,
            attributes={
                "kind": "landmark",
                "roof_color": palette.pick(self.rng, palette.FLAT_ROOFS).value,
                "roof_shape": "flat",
                "road": road.name,
                "facing": f.facing,
                "facing_yaw": round(f.facing_yaw, 4),
            },
        )
        lot_u1 = cu - a - 6.0
        if lot_u1 > 25.0:
            self._parking_lot(f, 2.0, lot_u1, 2.0, f.depth - 2.0, name, "beside", lm=stadium)
