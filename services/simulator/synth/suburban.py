"""The ``suburban`` layout family: an estate of curved streets off a main road.

A main road crosses the block at an angle, with a roundabout and one arm off it. Side streets leave
it at T-junctions, some bending, some diagonal; each ends on another street, at the block edge, or
in a cul-de-sac with a turning head; one crescent leaves the main road and comes back to it. Plots
are laid along every street side (frames along the centreline, kept only where clear of all
streets): detached houses with garages, semi-detached pairs and short terraces, each with a front
garden and drive of its own depth and a back garden (sometimes a shed). Along the main road sit a
few landmarks (institutions with car parks, a shop parade, a depot with vans, a public car park)
and a green. Houses, drives and kerb cars carry the grid family's attributes (road, road side,
row, slot, house, lot…), so the describer and checker treat both families alike.
"""

from __future__ import annotations

import math

import numpy as np
from shapely import LineString, Polygon
from shapely.geometry.base import BaseGeometry

from services.simulator.synth import palette
from services.simulator.synth.family import FAMILIES
from services.simulator.synth.layout import AISLE, HALF_PI, OPPOSITE, PAVEMENT_M, BlockBuilder
from services.simulator.synth.names import NamePool
from services.simulator.synth.scene import Road, Scene, SceneObject, centreline_string
from services.simulator.synth.sizes import SizeTable
from services.simulator.synth.streets import OrientedFrame, StreetGraph, bezier, compass, frame_along, tangent
from shared.schemas.vocab import LandmarkCategory, ObjectClass


@FAMILIES.register("suburban")
class SuburbanBuilder(BlockBuilder):
    """Streets as a graph of polylines; plots along them; the grid family's object vocabulary."""

    def __init__(self, rng: np.random.Generator, scene: Scene, names: NamePool, sizes: SizeTable) -> None:
        super().__init__(rng, scene, names, sizes)
        self.graph = StreetGraph(scene.bounds)
        self.taken: list[BaseGeometry] = []

    # --- streets ---------------------------------------------------------------------------

    def build(self) -> Scene:
        self._streets()
        self._register_roads()
        self._landmarks()
        for road in self.graph.roads:
            if road.kind == "street":
                for side in (1.0, -1.0):
                    self._house_rows(road, side)
        for road in self.graph.roads:
            if road.kind == "street":
                if not road.main:
                    self._kerb_row(road, 1.0)
                    self._kerb_row(road, -1.0)
                self._moving(road)
                self._verge_trees(road)
        return self.scene

    def _main_line(self, width_frac: float = 0.06) -> list[tuple[float, float]]:
        b = self.b
        cx, cy = b.x_min + b.width * self.u(0.4, 0.6), b.y_min + b.height * self.u(0.4, 0.6)
        a = self.u(-0.45, 0.45) + (HALF_PI if self.chance(0.5) else 0.0)
        reach = max(b.width, b.height)
        dx, dy = math.cos(a) * reach, math.sin(a) * reach
        bend = self.u(-width_frac, width_frac) * reach
        mid = (cx - dy / reach * bend, cy + dx / reach * bend)
        pts = bezier((cx - dx, cy - dy), [mid], (cx + dx, cy + dy), 32)
        inside = self.graph.inner(0.0)
        clipped = LineString(pts).intersection(inside)
        return [(float(x), float(y)) for x, y in LineString(clipped).coords]

    def _streets(self) -> None:
        g = self.graph
        main = g.add(Road.polyline(self.names.road(True), self._main_line(), self.u(12.0, 14.0), main=True))
        line = LineString(main.line())
        s_rb = line.length * self.u(0.38, 0.62)
        rb = line.interpolate(s_rb)
        radius = self.u(13.0, 16.0)
        stem = self.names.road(False).split(" ")[0]
        g.add(Road.roundabout(f"{stem} Roundabout", float(rb.x), float(rb.y), radius, 8.0))
        side_arm = 1.0 if self.chance(0.5) else -1.0
        self._spur(main, s_rb, side_arm, (120.0, 260.0), 9.0, angle=0.0)
        self._crescent(main, s_rb, -side_arm)
        for side in (1.0, -1.0):
            s = self.u(30.0, 60.0)
            while s < line.length - 30.0:
                if abs(s - s_rb) > 55.0:
                    diagonal = self.chance(0.25)
                    angle = self.u(0.4, 0.6) * (1 if self.chance(0.5) else -1) if diagonal else self.u(-0.2, 0.2)
                    self._spur(main, s, side, (90.0, 220.0), self.u(7.0, 9.0), angle=angle)
                s += self.u(70.0, 100.0)
        # Second-order streets: a close off a side street now and then.
        for road in list(g.roads[2:]):
            if road.kind == "street" and LineString(road.line()).length > 100.0 and self.chance(0.7):
                s = LineString(road.line()).length * self.u(0.45, 0.7)
                self._spur(road, s, 1.0 if self.chance(0.5) else -1.0, (50.0, 90.0), self.u(7.0, 8.0), angle=0.0)

    def _spur(
        self, parent: Road, s: float, side: float, length: tuple[float, float], width: float, angle: float
    ) -> Road | None:
        pline = LineString(parent.line())
        p = pline.interpolate(s)
        tx, ty = tangent(pline, s)
        a = math.atan2(tx * side, -ty * side) + angle
        n = self.u(*length)
        bend = self.u(-0.22, 0.22) * n
        d = (math.cos(a), math.sin(a))
        start = (float(p.x), float(p.y))
        mid = (start[0] + d[0] * n / 2 - d[1] * bend, start[1] + d[1] * n / 2 + d[0] * bend)
        pts = bezier(start, [mid], (start[0] + d[0] * n, start[1] + d[1] * n), 20)
        pts, end = self.graph.route(pts, parent, clearance=22.0)
        if LineString(pts).length < 45.0:
            return None
        name = self.names.road(False)
        if end == "head":
            name = name.rsplit(" ", 1)[0] + " Close"
        road = Road.polyline(name, pts, width)
        road.head = 9.0 if end == "head" else 0.0
        return self.graph.add(road)

    def _crescent(self, parent: Road, s_rb: float, side: float) -> None:
        pline = LineString(parent.line())
        span = self.u(120.0, 160.0)
        for s_a in (s_rb + 45.0, s_rb - 45.0 - span):
            if s_a > 25.0 and s_a + span < pline.length - 25.0:
                break
        else:
            return
        pa, pb = pline.interpolate(s_a), pline.interpolate(s_a + span)
        tx, ty = tangent(pline, s_a + span / 2.0)
        nx, ny = -ty * side, tx * side
        depth = self.u(48.0, 62.0) * 1.33
        c1 = (float(pa.x) + nx * depth, float(pa.y) + ny * depth)
        c2 = (float(pb.x) + nx * depth, float(pb.y) + ny * depth)
        pts = bezier((float(pa.x), float(pa.y)), [c1, c2], (float(pb.x), float(pb.y)), 32)
        if not self.graph.inner(4.0).contains(LineString(pts)):
            return
        name = self.names.road(False).rsplit(" ", 1)[0] + " Crescent"
        self.graph.add(Road.polyline(name, pts, self.u(7.0, 8.0)))

    def _register_roads(self) -> None:
        for road in self.graph.roads:
            shape = road.footprint()
            attrs: dict[str, str | int | float | bool] = {"kind": road.kind, "width": round(road.width, 3)}
            if road.kind == "roundabout":
                attrs["radius"] = round(road.radius, 3)
            else:
                attrs["centreline"] = centreline_string(road.line())
            road.obj = self.add(
                ObjectClass.ROAD,
                "TrafficRoad",
                [(float(x), float(y)) for x, y in shape.exterior.coords[:-1]],
                0.1,
                name=road.name,
                category=LandmarkCategory.ROAD,
                attributes=attrs,
                style={"main": road.main, "head": road.head},
            )
            self.scene.roads.append(road)
            self.taken.append(road.footprint(PAVEMENT_M))

    # --- sites -----------------------------------------------------------------------------

    def _free(self, poly: Polygon) -> bool:
        if not self.graph.inner(1.0).contains(poly):
            return False
        return not any(poly.intersects(t) for t in self.taken)

    def _site(self, road: Road, s: float, side: float, length: float, depth: float) -> OrientedFrame | None:
        f = frame_along(road, s, side, length, depth, back=0.3)
        if not self._free(f.polygon(0.0, length, 0.0, depth)):
            return None
        self.taken.append(f.polygon(-0.5, length + 0.5, 0.0, depth + 0.5))
        return f

    def _find_site(
        self, roads: list[Road], length: float, depth: float, tries: int = 30
    ) -> tuple[OrientedFrame, Road] | None:
        for _ in range(tries):
            road = roads[int(self.rng.integers(len(roads)))]
            total = LineString(road.line()).length
            if total < length + 20.0:
                continue
            s = self.u(length / 2.0 + 8.0, total - length / 2.0 - 8.0)
            f = self._site(road, s, 1.0 if self.chance(0.5) else -1.0, length, depth)
            if f is not None:
                return f, road
        return None

    def _landmarks(self) -> None:
        streets = [r for r in self.graph.roads if r.kind == "street"]
        main = [r for r in streets if r.main]
        side = [r for r in streets if not r.main] or main
        for _ in range(2):
            self._institution(main + side)
        self._parade(main)
        self._depot(side + main)
        self._car_park(main + side)
        self._green(side + main)

    def _building(
        self,
        f: OrientedFrame,
        road: Road,
        rect: tuple[float, float, float, float],
        height: float,
        kind: str,
        name: str = "",
        category: LandmarkCategory | None = None,
        roof: str = "flat",
    ) -> SceneObject:
        table = palette.INDUSTRIAL_ROOFS if kind == "warehouse" else palette.FLAT_ROOFS
        return self.add(
            ObjectClass.BUILDING,
            "Building",
            f.box(*rect),
            height,
            name=name,
            category=category,
            attributes={
                "kind": kind,
                "roof_color": palette.pick(self.rng, table).value,
                "roof_shape": roof,
                "road": road.name,
                "road_side": OPPOSITE[f.facing],
                "facing": f.facing,
                "facing_yaw": round(f.facing_yaw, 4),
            },
            style={"frame_yaw": f.yaw},
        )

    def _institution(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(75.0, 95.0), self.u(45.0, 55.0))
        if found is None:
            return
        f, road = found
        self._ground(f)
        bl, bw = self.u(24.0, 34.0), self.u(14.0, 20.0)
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
        found = self._find_site(roads, self.u(55.0, 75.0), 40.0)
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
                (pos, pos + w, 24.0, 36.0),
                self.u(5.0, 7.0),
                "shop" if named else "commercial",
                self.names.shop() if named else "",
                LandmarkCategory.POI if named else None,
            )
            first = first or shop
            pos += w + 0.2
        if first is not None:
            self._parking_lot(f, 2.0, f.length - 2.0, 3.0, 22.0, first.name, "front", lm=first)

    def _car_park(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(50.0, 70.0), self.u(30.0, 40.0))
        if found is not None:
            f, _ = found
            self._parking_lot(f, 1.0, f.length - 1.0, 1.0, f.depth - 1.0, self.names.car_park(), "public", lm=None)

    def _depot(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(70.0, 90.0), self.u(45.0, 55.0))
        if found is None:
            return
        f, road = found
        self._ground(f)
        bl, bw = self.u(30.0, 40.0), self.u(20.0, 28.0)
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
        y0, y1 = 3.0 + bl + 5.0, f.length - 3.0
        yard = self.add(
            ObjectClass.PARKING_LOT,
            "Parking",
            f.box(y0, y1, 3.0, 3.0 + 2 * AISLE + 18.0),
            0.05,
            attributes={"serves": name or f"warehouse {wh.id}", "where": "yard", "rows": 1},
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
                self._vehicle(f, pos + 1.7, 3.0 + AISLE + 4.5, f.yaw + HALF_PI, attrs, van_p=0.8, max_len=9.0)
            pos += 3.4
            slot += 1

    def _green(self, roads: list[Road]) -> None:
        found = self._find_site(roads, self.u(70.0, 100.0), self.u(50.0, 70.0))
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

    def _ground(self, f: OrientedFrame) -> None:
        self.add(ObjectClass.OTHER, "Hardstanding", f.box(0.5, f.length - 0.5, 0.5, f.depth - 0.5), 0.0, decor=True)

    # --- houses ----------------------------------------------------------------------------

    def _house_rows(self, road: Road, side: float) -> None:
        line = LineString(road.line())
        total = line.length
        s, idx = self.u(10.0, 16.0), 0
        while s < total - 12.0:
            style = self.rng.choice(3, p=[0.45, 0.35, 0.2])
            widths = (
                [self.u(10.0, 13.5)]
                if style == 0
                else [self.u(6.4, 8.0)] * 2
                if style == 1
                else [self.u(5.2, 6.4)] * int(self.rng.integers(4, 7))
            )
            garage = style == 0 and self.chance(0.45)
            run = sum(widths) + (3.6 if garage else 0.0)
            placed = False
            for depth in (self.u(26.0, 38.0), self.u(18.0, 24.0)):
                if s + run > total - 8.0:
                    break
                f = self._site(road, s + run / 2.0, side, run, depth)
                if f is None:
                    continue
                self._run(f, road, widths, garage, idx, style)
                idx += len(widths)
                placed = True
                break
            s += run + (self.u(1.0, 3.0) if placed else 4.0)

    def _run(self, f: OrientedFrame, road: Road, widths: list[float], garage: bool, idx: int, style: int) -> None:
        roof_shape = "gable" if self.chance(0.7) else "hip"
        u = 0.0
        for k, w in enumerate(widths):
            gap = self.u(1.2, 3.0) if style == 0 else 0.0
            self._house(f, road, u, u + w, gap, f.depth, idx + k, roof_shape if style else None)
            u += w
        if garage:
            self.add(ObjectClass.OTHER, "Driveway", f.box(u + 0.2, u + 3.4, 0.2, 7.0), 0.05, decor=True)
            self.add(
                ObjectClass.BUILDING,
                "Building",
                f.box(u + 0.2, u + 3.4, 7.0, 13.0),
                2.6,
                attributes={
                    "kind": "garage",
                    "roof_color": palette.pick(self.rng, palette.FLAT_ROOFS).value,
                    "roof_shape": "flat",
                    "road": "",
                },
            )

    # --- vehicles and trees along streets ---------------------------------------------------

    def _others(self, road: Road) -> BaseGeometry:
        return self.graph.footprints(skip=road)

    def _kerb_row(self, road: Road, side: float) -> None:
        line = LineString(road.line())
        others = self._others(road)
        row: list[SceneObject] = []
        heading0 = None
        s = 10.0
        flip = math.pi if self.chance(0.5) else 0.0
        slot = 0
        end = line.length - (road.head + 10.0 if road.head else 10.0)
        while s < end:
            length = self.u(5.6, 7.5)
            p = line.interpolate(s + length / 2.0)
            tx, ty = tangent(line, s + length / 2.0)
            heading = math.atan2(ty, tx)
            turn = heading0 is not None and abs((heading - heading0 + math.pi) % (2 * math.pi) - math.pi) > 0.6
            if others.distance(p) < 10.0 or turn:
                self._close_row(row)
                row, heading0 = [], None
                s += length
                continue
            if heading0 is None:
                heading0 = heading
            if self.chance(0.42):
                nx, ny = -ty * side, tx * side
                off = road.half() - 1.1
                xy = (float(p.x) + nx * off, float(p.y) + ny * off)
                attrs: dict[str, str | int | float | bool] = {
                    "parked": "kerb",
                    "road": road.name,
                    "road_side": compass(nx, ny),
                    "slot": slot,
                }
                row.append(
                    self._vehicle(
                        None,
                        0.0,
                        0.0,
                        heading + flip + self.u(-0.03, 0.03),
                        attrs,
                        van_p=0.1,
                        max_len=length - 0.6,
                        world_xy=xy,
                    )
                )
            s += length
            slot += 1
        self._close_row(row)

    def _close_row(self, row: list[SceneObject]) -> None:
        if not row:
            return
        rid = self.new_row("kerb")
        (x0, y0), (x1, y1) = row[0].position, row[-1].position
        axis = "h" if abs(x1 - x0) >= abs(y1 - y0) else "v"
        for v in row:
            v.attributes["row_id"] = rid
            v.attributes["row_axis"] = axis

    def _moving(self, road: Road) -> None:
        line = LineString(road.line())
        others = self._others(road)
        n = int(self.rng.integers(2, 7 if road.main else 3))
        placed: list[float] = []
        for _ in range(n * 4):
            if len(placed) >= n or line.length < 30.0:
                break
            s = self.u(8.0, line.length - 8.0)
            p = line.interpolate(s)
            if others.distance(p) < 8.0 or any(abs(s - q) < 11.0 for q in placed):
                continue
            forward = self.chance(0.5)
            tx, ty = tangent(line, s)
            off = road.width / 4.0 * (1.0 if forward else -1.0)  # drive on the left
            xy = (float(p.x) - ty * off, float(p.y) + tx * off)
            yaw = math.atan2(ty, tx) + (0.0 if forward else math.pi)
            placed.append(s)
            self._vehicle(
                None, 0.0, 0.0, yaw, {"parked": "moving", "road": road.name}, van_p=0.2, max_len=12.0, world_xy=xy
            )

    def _verge_trees(self, road: Road) -> None:
        if road.main:
            return
        line = LineString(road.line())
        others = self._others(road)
        for side in (-1.0, 1.0):
            s = self.u(5.0, 20.0)
            while s < line.length - 5.0:
                p = line.interpolate(s)
                if self.chance(0.4) and others.distance(p) > 14.0:
                    tx, ty = tangent(line, s)
                    off = side * (road.half() + PAVEMENT_M * 0.6)
                    self._tree(float(p.x) - ty * off, float(p.y) + tx * off, self.u(2.4, 4.0))
                s += self.u(14.0, 28.0)
