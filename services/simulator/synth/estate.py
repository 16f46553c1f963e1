"""Estate machinery shared by the non-grid families: a street network that fills the block, plots on it.

The network is laid the way interwar and post-war estates are: a main road crosses the block;
residential streets run roughly parallel to it, one every two plot depths (``PITCH_M``), so the
back gardens of one street meet those of the next; connecting roads cross them from the main road
to the block edge (some straight through, some staggered into a T), so the streets form loops.
Plots are laid along every street side and cut back where they meet a street, another plot or the
block edge (:class:`~services.simulator.synth.occupancy.Occupancy`), never skipped for a stretch.
Houses, drives and kerb cars carry the grid family's attributes (road, road side, row, slot,
house, plot…), so the describer and checker treat every family alike.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from shapely import LineString, MultiLineString
from shapely.geometry.base import BaseGeometry

from services.simulator.synth import palette
from services.simulator.synth.layout import HALF_PI, OPPOSITE, PAVEMENT_M, BlockBuilder
from services.simulator.synth.names import NamePool
from services.simulator.synth.occupancy import Occupancy
from services.simulator.synth.scene import Road, Scene, SceneObject, centreline_string
from services.simulator.synth.sizes import SizeTable
from services.simulator.synth.streets import (
    OrientedFrame,
    StreetGraph,
    bezier,
    compass,
    cut_at,
    frame_along,
    tangent,
)
from shared.schemas.vocab import LandmarkCategory, ObjectClass

#: Distance between parallel streets: two plot depths, the carriageway and both pavements.
PITCH_M = (74.0, 86.0)
MIN_PLOT_DEPTH_M = 19.0
MAX_GARDEN_M = 50.0  # long back gardens rather than strips of nothing between them


def _longest(geom: BaseGeometry) -> list[tuple[float, float]]:
    if isinstance(geom, LineString):
        return [(float(x), float(y)) for x, y in geom.coords]
    if isinstance(geom, MultiLineString) and geom.geoms:
        return _longest(max(geom.geoms, key=lambda g: g.length))
    return []


class EstateBuilder(BlockBuilder):
    """A block of streets and plots; subclasses choose the landmarks and which sides get an estate."""

    def __init__(self, rng: np.random.Generator, scene: Scene, names: NamePool, sizes: SizeTable) -> None:
        super().__init__(rng, scene, names, sizes)
        self.graph = StreetGraph(scene.bounds)
        self.streets_occ = Occupancy(scene.bounds, edges=False)  # carriageways and pavements
        self.plots_occ = Occupancy(scene.bounds)  # plots, sites and the block edge
        self.edge_occ = Occupancy(scene.bounds)  # the block edge alone
        self.main_full: list[tuple[float, float]] = []
        self.main_dir = (1.0, 0.0)
        self.keep_out: BaseGeometry | None = None  # where no street may run (a retail park, a stadium)

    # --- the main road and the streets parallel to it ----------------------------------------

    def _main_road(self, width: float, bend_frac: float = 0.06) -> Road:
        b = self.b
        cx, cy = b.x_min + b.width * self.u(0.4, 0.6), b.y_min + b.height * self.u(0.4, 0.6)
        a = self.u(-0.45, 0.45) + (HALF_PI if self.chance(0.5) else 0.0)
        reach = max(b.width, b.height)
        dx, dy = math.cos(a) * reach, math.sin(a) * reach
        bend = self.u(-bend_frac, bend_frac) * reach
        mid = (cx - dy / reach * bend, cy + dx / reach * bend)
        self.main_full = bezier((cx - dx, cy - dy), [mid], (cx + dx, cy + dy), 32)
        self.main_dir = (math.cos(a), math.sin(a))
        pts = _longest(LineString(self.main_full).intersection(self.graph.inner(0.0)))
        return self.graph.add(Road.polyline(self.names.road(True), pts, width, main=True))

    def _parallels(self, side: float, start: float) -> list[Road]:
        """Streets beside the main road on ``side`` (+1 left), one every ``PITCH_M``, from ``start`` out."""
        full = LineString(self.main_full)
        nx, ny = -self.main_dir[1] * side, self.main_dir[0] * side
        out: list[Road] = []
        d = start
        inner = self.graph.inner(0.0)
        while d < 600.0:
            off = full.offset_curve(d * side)
            if off.is_empty:
                break
            wiggle = self.u(-9.0, 9.0)
            pts = _longest(off)
            n = max(1, len(pts) - 1)
            pts = [
                (x + nx * wiggle * math.sin(math.pi * i / n), y + ny * wiggle * math.sin(math.pi * i / n))
                for i, (x, y) in enumerate(pts)
            ]
            clipped = _longest(LineString(pts).intersection(self.graph.inner(8.0)))
            if not clipped and not LineString(pts).intersects(inner):
                break
            if len(clipped) >= 2 and LineString(clipped).length > 70.0:
                clipped = _longest(LineString(pts).intersection(inner))
                out.extend(self._streets_outside(clipped))
            d += self.u(*PITCH_M)
        return out

    def _streets_outside(self, pts: list[tuple[float, float]]) -> list[Road]:
        """The street along ``pts``, or its pieces clear of ``keep_out`` (closes where it is cut)."""
        width = self.u(7.0, 8.5)
        if self.keep_out is None:
            return [self.graph.add(Road.polyline(self.names.road(False), pts, width))]
        rest = LineString(pts).difference(self.keep_out)
        out: list[Road] = []
        for piece in getattr(rest, "geoms", [rest]):
            if not isinstance(piece, LineString) or piece.length < 70.0:
                continue
            coords = [(float(x), float(y)) for x, y in piece.coords]
            if LineString([coords[0], coords[0]]).distance(self.keep_out) < 1.0:
                coords.reverse()  # the cut end last, where the turning head goes
            road = Road.polyline(self.names.road(False), coords, width)
            if LineString([coords[-1], coords[-1]]).distance(self.keep_out) < 1.0:
                road.name = road.name.rsplit(" ", 1)[0] + " Close"
                road.head = self.u(8.5, 10.0)
            out.append(self.graph.add(road))
        return out

    def _connectors(self, main: Road, side: float, parallels: list[Road], s_lo: float, s_hi: float) -> None:
        """Roads across the parallels: straight through to the edge, or staggered at the first parallel."""
        if not parallels:
            return
        line = LineString(main.line())
        s = s_lo + self.u(20.0, 60.0)
        while s < min(s_hi, line.length - 25.0):
            tx, ty = tangent(line, s)
            a = math.atan2(tx * side, -ty * side) + self.u(-0.2, 0.2)
            p = line.interpolate(s)
            start = (float(p.x), float(p.y))
            first = LineString(parallels[0].line())
            if self.chance(0.5):
                self._straight(start, a, None)
            else:
                self._straight(start, a, first)
                q = first.interpolate(first.project(p) + self.u(30.0, 45.0) * (1 if self.chance(0.5) else -1))
                if len(parallels) > 1 or self.chance(0.5):
                    self._straight((float(q.x), float(q.y)), a + self.u(-0.15, 0.15), None, skip=first)
            s += self.u(120.0, 175.0)

    def _straight(
        self, start: tuple[float, float], a: float, stop: LineString | None, skip: LineString | None = None
    ) -> Road | None:
        """A gently bent street from ``start`` at heading ``a``: to ``stop`` (a T there) or the block edge."""
        n = 600.0
        d = (math.cos(a), math.sin(a))
        bend = self.u(-0.04, 0.04) * n
        mid = (start[0] + d[0] * n / 2 - d[1] * bend, start[1] + d[1] * n / 2 + d[0] * bend)
        pts = bezier(start, [mid], (start[0] + d[0] * n, start[1] + d[1] * n), 60)
        line = LineString(pts)
        if stop is not None:
            hit = line.intersection(stop)
            if hit.is_empty:
                return None
            s_hit = min(float(line.project(g)) for g in getattr(hit, "geoms", [hit]))
            pts = cut_at(line, s_hit)
        pts = _longest(LineString(pts).intersection(self.graph.inner(0.0)))
        if len(pts) < 2 or LineString(pts).length < 40.0:
            return None
        if skip is not None and LineString(pts).distance(skip) > 1.0:
            return None
        new = LineString(pts)
        if self.keep_out is not None and new.intersects(self.keep_out):
            return None
        for r in self.graph.roads:
            if r.kind != "street":
                continue
            other = LineString(r.line())
            if other.distance(new) < 1.0:
                continue
            # Keep streets apart: no new street running within a plot depth alongside another.
            if new.buffer(24.0).intersection(other).length > 60.0:
                return None
        return self.graph.add(Road.polyline(self.names.road(False), pts, self.u(7.0, 8.5)))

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
            self.streets_occ.add(road.footprint(PAVEMENT_M))

    # --- sites -------------------------------------------------------------------------------

    def _depth_at(self, f: OrientedFrame, want: float) -> float:
        """How deep the plot of frame ``f`` may be: half-way to the street behind, cut by what is built."""
        street = self.streets_occ.clear_depth(f, 0.0, f.length, 0.0, 2.0 * MAX_GARDEN_M + 5.0)
        if street < 2.0 * MAX_GARDEN_M:
            want = street / 2.0 - 0.4
        else:  # the last street before the edge: gardens run on to the edge (the map cuts them)
            edge = self.edge_occ.clear_depth(f, 0.0, f.length, 0.0, want + 35.0)
            if edge < want + 35.0:
                want = edge
        return min(want, self.plots_occ.clear_depth(f, 0.0, f.length, 0.0, want) - 0.3)

    def _site(
        self, road: Road, s: float, side: float, length: float, depth: float, min_depth: float
    ) -> OrientedFrame | None:
        """A ``length`` × up-to-``depth`` site on ``road`` at arc length ``s``, cut back to what is free."""
        f = frame_along(road, s, side, length, depth, back=0.3)
        lim = min(
            self.streets_occ.clear_depth(f, 0.0, length, 0.0, depth),
            self.plots_occ.clear_depth(f, 0.0, length, 0.0, depth),
        )
        if lim - 0.5 < min_depth:
            return None
        f = dataclasses.replace(f, plot_depth=min(depth, lim - 0.5))
        self.plots_occ.add(f.polygon(-0.5, length + 0.5, 0.0, f.depth + 0.5))
        return f

    def _find_site(
        self, roads: list[Road], length: float, depth: float, min_depth: float, tries: int = 40
    ) -> tuple[OrientedFrame, Road] | None:
        for _ in range(tries):
            if not roads:
                return None
            road = roads[int(self.rng.integers(len(roads)))]
            total = LineString(road.line()).length
            if total < length + 20.0:
                continue
            s = self.u(length / 2.0 + 8.0, total - length / 2.0 - 8.0)
            f = self._site(road, s, 1.0 if self.chance(0.5) else -1.0, length, depth, min_depth)
            if f is not None:
                return f, road
        return None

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

    def _ground(self, f: OrientedFrame) -> None:
        self.add(ObjectClass.OTHER, "Hardstanding", f.box(0.5, f.length - 0.5, 0.5, f.depth - 0.5), 0.0, decor=True)

    # --- houses ------------------------------------------------------------------------------

    def _house_rows(self, road: Road, side: float) -> None:
        """Runs of detached, semi-detached and terraced houses along one side, plot after plot."""
        line = LineString(road.line())
        total = line.length
        end = total - (road.head + 4.0 if road.head else 3.0)
        s, idx = self.u(1.0, 4.0), 0
        want = self.u(27.0, 34.0)  # one street side shares a garden depth
        while s < end - 8.0:
            style = int(self.rng.choice(3, p=[0.35, 0.4, 0.25]))
            widths = (
                [self.u(10.0, 13.5)]
                if style == 0
                else [self.u(6.4, 8.0)] * 2
                if style == 1
                else [self.u(5.2, 6.4)] * int(self.rng.integers(4, 8))
            )
            placed = False
            for attempt in (widths, [self.u(9.0, 11.0)]):
                garage = len(attempt) == 1 and self.chance(0.4)
                run = sum(attempt) + (3.6 if garage else 0.0)
                if s + run > end:
                    continue
                f = frame_along(road, s + run / 2.0, side, run, want, back=0.3)
                front = f.polygon(0.0, run, 0.0, MIN_PLOT_DEPTH_M)
                if not (self.plots_occ.free(front) and self.streets_occ.free(front)):
                    continue  # a junction or a neighbour in the way: no need to measure
                depth = self._depth_at(f, want * self.u(0.95, 1.05))
                if depth < MIN_PLOT_DEPTH_M:
                    continue
                f = dataclasses.replace(f, plot_depth=depth)
                self.plots_occ.add(f.polygon(-0.2, run + 0.2, 0.0, depth + 0.3))
                self._run(f, road, attempt, garage, idx, 0 if len(attempt) == 1 else style)
                idx += len(attempt)
                s += run + (self.u(0.5, 2.0) if len(attempt) < 4 else self.u(1.5, 3.0))
                placed = True
                break
            if not placed:
                s += 2.5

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

    # --- vehicles and trees along streets -----------------------------------------------------

    def _street_life(self, road: Road, kerb: bool) -> None:
        if kerb:
            self._kerb_row(road, 1.0)
            self._kerb_row(road, -1.0)
        self._moving(road)
        self._verge_trees(road)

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
                yaw = heading + flip + self.u(-0.03, 0.03)
                row.append(self._vehicle(None, 0.0, 0.0, yaw, attrs, van_p=0.1, max_len=length - 0.6, world_xy=xy))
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
