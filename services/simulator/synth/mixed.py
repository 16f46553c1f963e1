"""The ``mixed`` layout family: a retail park and a stadium beside an estate, off a bus-lane main road.

This is the held-out family (:data:`~services.simulator.synth.combos.HELD_OUT`): nothing is tuned on
it. A main road with painted bus lanes crosses the block at an angle, with a roundabout. On one
side of it (the retail side) a retail park and a stadium stand side by side along the road. The
retail park is laid the way they are built: an access road from the roundabout between two large
shared car parks of many rows, a row of big-box stores behind them, each with a service yard of
vans and lorries off a service road at the back, a petrol station and a drive-through at the road
end. The stadium sits behind its own car park. The rest of the block is estate housing, streets
and plots as in :mod:`~services.simulator.synth.suburban`, with a school, a parade and a pub.
"""

from __future__ import annotations

import math

import numpy as np
from shapely import LineString
from shapely.ops import unary_union

from services.simulator.synth import palette
from services.simulator.synth.estate import PITCH_M
from services.simulator.synth.family import FAMILIES
from services.simulator.synth.layout import AISLE, BAY_D, BAY_W, HALF_PI, lot_rows
from services.simulator.synth.names import NamePool
from services.simulator.synth.scene import Road, Scene, SceneObject
from services.simulator.synth.sizes import SizeTable
from services.simulator.synth.streets import OrientedFrame, frame_along, tangent
from services.simulator.synth.suburban import SuburbanBuilder
from shared.schemas.vocab import LandmarkCategory, ObjectClass

MAX_ROWS = 8
STORE_DEPTH_M = (34.0, 42.0)
YARD_DEPTH_M = 2 * AISLE + 9.0
#: The stretch of its frontage the stadium's bowl stands on (the car park runs the whole frontage
#: where the block edge leaves room): the low end or the high end.
STADIUM_ENDS = (("lo", (0.0, 0.7)), ("hi", (0.3, 1.0)))


@FAMILIES.register("mixed")
class MixedBuilder(SuburbanBuilder):
    """Retail park + stadium on one side of a bus-lane main road, an estate filling the rest."""

    def __init__(self, rng: np.random.Generator, scene: Scene, names: NamePool, sizes: SizeTable) -> None:
        super().__init__(rng, scene, names, sizes)
        self.retail_side = 1.0 if self.chance(0.5) else -1.0
        self._sites: list[tuple[str, OrientedFrame]] = []
        self._u_acc = 0.0  # where the access road leaves the retail park's frontage
        self._stadium_end = "lo"
        self._rear: tuple[Road | None, float] = (None, 1.0)  # the service road behind the stores, its outer side

    def build(self) -> Scene:
        main = self._layout_streets()
        self._register_roads()
        if main.obj is not None:
            main.obj.style["bus_lane"] = True
            main.obj.attributes["bus_lane"] = True
        for kind, f in self._sites:
            back = f.depth - 14.0 if kind == "retail" else f.depth + 0.5  # houses may face the service road
            self.plots_occ.add(f.polygon(-0.5, f.length + 0.5, 0.0, back).intersection(self.graph.inner(1.0)))
            if kind == "retail":
                self._retail_park(f, main)
            else:
                self._stadium(f, main)
        self._estate_landmarks()
        self._houses_and_life([r for r in self.graph.roads if r.kind == "street" and not r.main])
        for side in (1.0, -1.0):
            self._house_rows(main, side)
        rear, outer = self._rear
        if rear is not None:  # houses across the service road from the yards, backing onto what is behind
            self._house_rows(rear, outer)
        self._street_life(main, kerb=False)
        for road in self.graph.roads:
            if road.kind == "service":
                self._moving(road)
        return self.scene

    # --- streets -----------------------------------------------------------------------------

    def _layout_streets(self) -> Road:
        g = self.graph
        main = self._main_road(self.u(13.0, 14.0), 0.03)
        line = LineString(main.line())
        total, side = line.length, self.retail_side
        ls = self.u(140.0, 165.0)
        lr = min(self.u(190.0, 230.0), total - ls - 30.0)
        want = self.u(150.0, 170.0)
        plans = {sd: self._frontage(main, sd, lr, want, None, leave=ls + 6.0) for sd in (side, -side)}
        if plans[-side][1] > plans[side][1] + 10.0:  # the retail park takes the side with room for it
            side = self.retail_side = -side
        s_r, room_r = plans[side]
        ends = {end: self._frontage(main, side, ls, want, (s_r, s_r + lr), part=part) for end, part in STADIUM_ENDS}
        self._stadium_end = max(ends, key=lambda e: ends[e][1])
        s_s, room_s = ends[self._stadium_end]
        u_acc = lr * self.u(0.42, 0.58)
        rb = line.interpolate(s_r + u_acc)
        stem = self.names.road(False).split(" ")[0]
        g.add(Road.roundabout(f"{stem} Roundabout", float(rb.x), float(rb.y), self.u(15.0, 18.0), 8.5))
        # Where the block ends close behind them, the sites run on to the edge (bigger boxes, more ground).
        depth = room_r - 2.0 if room_r - want < 60.0 else want
        f_r = frame_along(main, s_r + lr / 2.0, side, lr, depth, back=0.3)
        # Where the block ends close behind it, the stadium's ground runs on to the edge.
        depth_s = room_s - 2.0 if room_s - depth < 80.0 else depth
        f_s = frame_along(main, s_s + ls / 2.0, side, ls, depth_s, back=0.3)
        self._sites = [("retail", f_r), ("stadium", f_s)]
        # The access road from the roundabout, and the service road behind the stores.
        v_back = depth - 8.0
        acc = Road.polyline(self.names.road(False), [(float(rb.x), float(rb.y)), f_r.world(u_acc, v_back)], 8.0)
        acc.kind = "service"
        g.add(acc)
        rear = Road.polyline(self.names.road(False), [f_r.world(6.0, v_back), f_r.world(lr - 6.0, v_back)], 7.0)
        rear.kind = "service"
        g.add(rear)
        self._u_acc = u_acc
        self._rear = (rear, f_r.flip)
        # The estate: across the road from the start, and behind the retail park where the block goes on.
        tx, ty = tangent(line, s_r + u_acc)
        self._straight((float(rb.x), float(rb.y)), math.atan2(-tx * side, ty * side), None)
        estate = self._parallels(-side, self.u(*PITCH_M))
        self._connectors(main, -side, estate, 0.0, total)
        self.keep_out = unary_union([f.polygon(0.0, f.length, 0.0, f.depth + 34.0) for _, f in self._sites])
        for road in (acc, rear):
            self.keep_out = self.keep_out.union(road.footprint(30.0))
        retail = self._parallels(side, self.u(*PITCH_M))
        self._connectors(main, side, retail, 0.0, total)
        return main

    def _frontage(
        self,
        main: Road,
        side: float,
        length: float,
        want: float,
        avoid: tuple[float, float] | None,
        leave: float = 0.0,
        part: tuple[float, float] = (0.0, 1.0),
    ) -> tuple[float, float]:
        """Where on ``side`` a ``length`` m frontage runs deepest: (start, depth).

        It keeps clear of ``avoid`` (another site's stretch) and leaves ``leave`` m free at one end;
        the depth is measured over the ``part`` of the frontage (fractions of its length).
        """
        total = LineString(main.line()).length
        best = (10.0, 0.0)
        s = 10.0
        while s + length <= total - 10.0:
            clear = avoid is None or s + length + 6.0 <= avoid[0] or s >= avoid[1] + 6.0
            room = s >= 10.0 + leave or s + length + leave <= total - 10.0
            if clear and room:
                f = frame_along(main, s + length / 2.0, side, length, want + 100.0, back=0.3)
                depth = self.edge_occ.clear_depth(f, part[0] * length, part[1] * length, 0.0, want + 100.0)
                if depth > best[1] + 0.5:
                    best = (s, depth)
            s += 6.0
        return best

    # --- the retail park ---------------------------------------------------------------------

    def _retail_park(self, f: OrientedFrame, main: Road) -> None:
        ua = self._u_acc
        for u0, u1 in ((0.5, ua - 6.0), (ua + 6.0, f.length - 0.5)):  # paved up to the service roads
            self.add(ObjectClass.OTHER, "Hardstanding", f.box(u0, u1, 0.5, f.depth - 14.0), 0.0, decor=True)
        v_store1 = f.depth - 8.0 - 6.0 - YARD_DEPTH_M - 1.0
        lot_end = 2.0 + self._lot_depth(MAX_ROWS) + 6.0
        v_store0 = v_store1 - min(STORE_DEPTH_M[1] + 30.0, max(self.u(*STORE_DEPTH_M), v_store1 - lot_end))
        n_rows = MAX_ROWS
        while n_rows > 2 and 2.0 + self._lot_depth(n_rows) > v_store0 - 5.0:
            n_rows -= 1
        stores = self._store_row(f, main, 4.0, ua - 10.0, v_store0, v_store1)
        stores += self._store_row(f, main, ua + 10.0, f.length - 4.0, v_store0, v_store1)
        for store, u0, u1 in stores:
            self._yard(f, u0 + 1.0, u1 - 1.0, v_store1 + 1.5, store.name)
        left = max((s for s in stores if s[2] <= ua), key=lambda s: s[2] - s[1], default=None)
        right = max((s for s in stores if s[1] >= ua), key=lambda s: s[2] - s[1], default=None)
        end_lo = self.chance(0.5)  # which end of the road frontage gets the petrol station
        pet0, pet1 = (2.0, 42.0) if end_lo else (f.length - 42.0, f.length - 2.0)
        if left is not None:
            lo = 46.0 if end_lo else 4.0
            self._big_lot(f, lo, ua - 8.0, 2.0, n_rows, left[0].name)
        if right is not None:
            hi = f.length - 46.0 if not end_lo else f.length - 4.0
            self._big_lot(f, ua + 8.0, hi, 2.0, n_rows, right[0].name)
        self._petrol_station(f, main, pet0, pet1)
        self._drive_through(f, main, pet0, pet1, 38.0, v_store0 - 4.0)

    def _store_row(
        self, f: OrientedFrame, main: Road, u0: float, u1: float, v0: float, v1: float
    ) -> list[tuple[SceneObject, float, float]]:
        out: list[tuple[SceneObject, float, float]] = []
        room = u1 - u0
        n = max(1, min(3, int(room // 38.0)))
        widths = [self.u(0.8, 1.2) for _ in range(n)]
        scale = (room - 1.0 * (n - 1)) / sum(widths)
        pos = u0
        for share in widths:
            w = share * scale
            name = self.names.shop()
            store = self._building(
                f, main, (pos, pos + w, v0, v1), self.u(8.0, 12.0), "landmark", name, LandmarkCategory.POI
            )
            out.append((store, pos, pos + w))
            pos += w + 1.0
        return out

    def _big_lot(self, f: OrientedFrame, u0: float, u1: float, v0: float, n_rows: int, serves: str) -> None:
        """A shared car park of ``n_rows`` rows (back-to-back pairs between aisles) in front of the stores."""
        if u1 - u0 < 20.0:
            return
        lot = self.add(
            ObjectClass.PARKING_LOT,
            "Parking",
            f.box(u0, u1, v0, v0 + self._lot_depth(n_rows)),
            0.05,
            attributes={"serves": serves, "where": "front", "rows": n_rows},
        )
        bands, axis, rank = lot_rows(f, v0, n_rows)
        occupancy = self.u(0.35, 0.8)
        bays: list[list[tuple[float, float]]] = []
        for i, (a, b) in enumerate(bands):
            for k in range(int((u1 - u0 - 2.0) // BAY_W)):
                bu0 = u0 + 1.0 + k * BAY_W
                bays.append(f.box(bu0, bu0 + BAY_W, v0 + a, v0 + b).corners())
                if not self.chance(occupancy):
                    continue
                attrs: dict[str, str | int | float | bool] = {
                    "parked": "lot",
                    "lot": lot.id,
                    "row_id": f"lot{lot.id}:r{rank[i]}",
                    "row": rank[i],
                    "rows": n_rows,
                    "row_axis": axis,
                    "slot": k,
                }
                yaw = f.yaw + HALF_PI + (math.pi if self.chance(0.5) else 0.0) + self.u(-0.05, 0.05)
                u, vv = bu0 + BAY_W / 2.0 + self.u(-0.15, 0.15), v0 + (a + b) / 2.0 + self.u(-0.2, 0.2)
                self._vehicle(f, u, vv, yaw, attrs, van_p=0.08, max_len=BAY_D - 0.3)
        lot.style["bays"] = bays

    def _petrol_station(self, f: OrientedFrame, main: Road, u0: float, u1: float) -> None:
        """A forecourt with a pump canopy and a kiosk shop, cars at the pumps."""
        self.add(ObjectClass.OTHER, "Hardstanding", f.box(u0, u1, 1.0, 34.0), 0.0, decor=True)
        name = f"{main.name.split(' ')[0]} Service Station"
        mid = (u0 + u1) / 2.0
        self._building(f, main, (mid - 12.0, mid + 12.0, 8.0, 20.0), 5.0, "canopy")
        self._building(f, main, (u0 + 4.0, u1 - 4.0, 25.0, 33.0), 4.0, "landmark", name, LandmarkCategory.POI)
        for k in range(4):
            if self.chance(0.6):
                u = mid - 9.0 + k * 6.0
                attrs: dict[str, str | int | float | bool] = {"parked": "forecourt", "slot": k}
                self._vehicle(f, u, 14.0 + self.u(-2.0, 2.0), f.yaw + HALF_PI, attrs, van_p=0.15, max_len=5.0)

    def _drive_through(self, f: OrientedFrame, main: Road, u0: float, u1: float, v0: float, v1: float) -> None:
        """A drive-through restaurant behind the forecourt: the lane round it and a small car park."""
        if v1 - v0 < 30.0:
            return
        name = self.names.shop()
        bu0, bu1 = u0 + 3.0, u0 + 14.0
        lm = self._building(f, main, (bu0, bu1, v0 + 8.0, v0 + 18.0), 4.5, "landmark", name, LandmarkCategory.POI)
        for rect in ((u0 + 2.0, u1 - 2.0, v0 + 2.0, v0 + 6.0), (u0 + 2.0, u0 + 6.0, v0 + 2.0, v0 + 24.0)):
            self.add(ObjectClass.OTHER, "Driveway", f.box(*rect), 0.05, decor=True)
        self._parking_lot(f, bu1 + 2.0, u1 - 1.0, v0 + 7.0, v1, name, "beside", lm=lm)

    # --- the stadium -------------------------------------------------------------------------

    def _stadium(self, f: OrientedFrame, main: Road) -> None:
        lo, hi = dict(STADIUM_ENDS)[self._stadium_end]
        u_lo, u_hi = lo * f.length, hi * f.length
        pad = self._free_span(f, 1.0, f.length - 1.0, 0.5, f.depth - 0.5)
        if pad is not None:
            self.add(ObjectClass.OTHER, "Hardstanding", f.box(pad[0], pad[1], 0.5, f.depth - 0.5), 0.0, decor=True)
        a = min(self.u(44.0, 52.0), (u_hi - u_lo) / 2.0 - 4.0)
        b = min(self.u(33.0, 38.0), a * 0.8)
        cu, cv = (u_lo + u_hi) / 2.0, f.depth - b - 5.0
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
                "road": main.name,
                "facing": f.facing,
                "facing_yaw": round(f.facing_yaw, 4),
            },
        )
        n_rows = MAX_ROWS
        while n_rows > 2 and 2.0 + self._lot_depth(n_rows) > cv - b - 6.0:
            n_rows -= 1
        span = self._free_span(f, 3.0, f.length - 3.0, 2.0, 2.0 + self._lot_depth(n_rows))
        if span is not None:
            self._big_lot(f, span[0], span[1], 2.0, n_rows, stadium.name)
        for k in range(int(self.rng.integers(6, 14))):
            t = 2 * math.pi * k / 14 + self.u(-0.1, 0.1)
            self._tree(*f.world(cu + (a + 3.5) * math.cos(t), cv + (b + 3.5) * math.sin(t)), self.u(2.0, 3.2))

    def _free_span(self, f: OrientedFrame, u0: float, u1: float, v0: float, v1: float) -> tuple[float, float] | None:
        """``u0..u1`` shortened at either end until the rectangle to ``v1`` stays inside the block."""
        while u1 - u0 > 20.0 and not self.edge_occ.free(f.polygon(u0, u1, v0, v1)):
            lo_free = self.edge_occ.free(f.polygon(u0, u0 + 3.0, v0, v1))
            u0, u1 = (u0, u1 - 3.0) if lo_free else (u0 + 3.0, u1)
        return (u0, u1) if u1 - u0 > 20.0 else None

    # --- the estate's own places -------------------------------------------------------------

    def _estate_landmarks(self) -> None:
        streets = [r for r in self.graph.roads if r.kind == "street" and not r.main]
        self._school(streets)
        self._parade(streets)
        self._pub(streets)
        self._depot(streets)
        self._institution(streets)
