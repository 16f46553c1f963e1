"""Block layout: a UK-style urban block as a :class:`Scene` (roads, plots, buildings, lots, vehicles, trees).

The block is cut by a grid of named through-roads into cells. Each cell gets a land use:

- residential: rows of houses facing each adjoining road, with front gardens, driveways (0–2 cars),
  back gardens with sheds and trees, an occasional corner shop; cars parked along the kerb;
- commercial: a named landmark building facing the road with its parking lot (rows of marked bays,
  partly occupied) beside or behind it, plus unnamed shops/offices; sometimes a named public car park;
- industrial: a warehouse (often a named company) with a yard of vans and trucks;
- park: a named green space with paths, trees and a pavilion.

Moving traffic drives on the left. Every object carries the attributes the description checker
needs (road, side, row, slot, lot, house); geometry is exact so the checker can measure it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.simulator.synth import palette
from services.simulator.synth.family import FAMILIES, LayoutFamily
from services.simulator.synth.names import NamePool
from services.simulator.synth.scene import Box, Road, Scene, SceneObject
from services.simulator.synth.sizes import LABEL_BUILDING, LABEL_CAR, LABEL_PARKING, SizeTable
from shared.geometry import Bounds
from shared.schemas.vocab import Color, LandmarkCategory, ObjectClass

PAVEMENT_M = 2.0
BAY_W = 2.6
BAY_D = 5.0
AISLE = 6.5
HALF_PI = math.pi / 2.0
SIDES = ("n", "s", "e", "w")
SIDE_COMPASS = {"n": "north", "s": "south", "e": "east", "w": "west"}
OPPOSITE = {"north": "south", "south": "north", "east": "west", "west": "east"}


@dataclass
class Cell:
    """A rectangle between roads; ``roads`` maps a side to the road along it (absent: block edge)."""

    index: int
    x0: float
    y0: float
    x1: float
    y1: float
    roads: dict[str, Road] = field(default_factory=dict)
    use: str = "residential"


@dataclass(frozen=True)
class Frame:
    """Local coordinates of a cell seen from one of its roads: u along the road, v away from it."""

    side: str
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def length(self) -> float:
        return self.x1 - self.x0 if self.side in ("n", "s") else self.y1 - self.y0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0 if self.side in ("n", "s") else self.x1 - self.x0

    @property
    def yaw(self) -> float:
        """World heading of +u."""
        return 0.0 if self.side in ("n", "s") else HALF_PI

    @property
    def facing(self) -> str:
        return SIDE_COMPASS[self.side]

    def world(self, u: float, v: float) -> tuple[float, float]:
        if self.side == "n":
            return self.x0 + u, self.y1 - v
        if self.side == "s":
            return self.x0 + u, self.y0 + v
        if self.side == "e":
            return self.x1 - v, self.y0 + u
        return self.x0 + v, self.y0 + u

    def box(self, u0: float, u1: float, v0: float, v1: float) -> Box:
        cx, cy = self.world((u0 + u1) / 2.0, (v0 + v1) / 2.0)
        return Box(cx, cy, abs(u1 - u0), abs(v1 - v0), self.yaw)


@FAMILIES.register("grid")
class BlockBuilder(LayoutFamily):
    """The ``grid`` family: straight through-roads cut the block into rectangular cells."""

    def __init__(self, rng: np.random.Generator, scene: Scene, names: NamePool, sizes: SizeTable) -> None:
        super().__init__(rng, scene, names, sizes)
        self.b: Bounds = scene.bounds
        self._row_seq = 0

    # --- helpers --------------------------------------------------------------------------

    def u(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def add(
        self,
        cls: ObjectClass,
        object_type: str,
        box_or_poly: Box | list[tuple[float, float]],
        height: float,
        *,
        name: str = "",
        category: LandmarkCategory | None = None,
        attributes: dict[str, str | int | float | bool] | None = None,
        style: dict[str, object] | None = None,
        decor: bool = False,
    ) -> SceneObject:
        if isinstance(box_or_poly, Box):
            poly, yaw = box_or_poly.corners(), box_or_poly.yaw
        else:
            poly, yaw = box_or_poly, 0.0
        obj = SceneObject(
            object_class=cls,
            object_type=object_type,
            polygon=poly,
            height=height,
            name=name,
            category=category,
            yaw=yaw,
            attributes=dict(attributes or {}),
            style=dict(style or {}),
        )
        return self.scene.add_decor(obj) if decor else self.scene.add(obj)

    def new_row(self, prefix: str) -> str:
        self._row_seq += 1
        return f"{prefix}{self._row_seq}"

    # --- block ---------------------------------------------------------------------------

    def build(self) -> Scene:
        self._roads()
        cells = self._cells()
        self._assign_uses(cells)
        builders = {
            "residential": self._residential,
            "commercial": self._commercial,
            "industrial": self._industrial,
            "park": self._park,
        }
        for cell in cells:
            builders[cell.use](cell)
        for road in self.scene.roads:
            self._traffic(road)
            self._street_trees(road)
        return self.scene

    def _roads(self) -> None:
        b = self.b
        extent = min(b.width, b.height)
        n = 3 if extent >= 360 else 2 if extent >= 240 else 1
        main_axis = "h" if self.chance(0.5) else "v"
        for axis in ("h", "v"):
            lo, hi = (b.y_min, b.y_max) if axis == "h" else (b.x_min, b.x_max)
            span = hi - lo
            for i in range(n):
                center = lo + span * (i + 1) / (n + 1) + self.u(-0.06, 0.06) * span
                main = axis == main_axis and i == 0
                width = self.u(12.0, 14.0) if main else self.u(7.5, 9.0)
                along = (b.x_min, b.x_max) if axis == "h" else (b.y_min, b.y_max)
                road = Road(self.names.road(main), axis, center, width, along[0], along[1], main)
                if axis == "h":
                    box = Box.from_extent(along[0], center - width / 2, along[1], center + width / 2)
                else:
                    box = Box(center, (along[0] + along[1]) / 2, along[1] - along[0], width, HALF_PI)
                road.obj = self.add(
                    ObjectClass.ROAD,
                    "TrafficRoad",
                    box,
                    0.1,
                    name=road.name,
                    category=LandmarkCategory.ROAD,
                    attributes={"axis": axis, "center": round(center, 3), "width": round(width, 3)},
                    style={"main": main},
                )
                self.scene.roads.append(road)

    def _cells(self) -> list[Cell]:
        b = self.b
        h = sorted((r for r in self.scene.roads if r.axis == "h"), key=lambda r: r.center)
        v = sorted((r for r in self.scene.roads if r.axis == "v"), key=lambda r: r.center)

        def cuts(roads: list[Road], lo: float, hi: float) -> list[tuple[float, float, Road | None, Road | None]]:
            out: list[tuple[float, float, Road | None, Road | None]] = []
            start, prev = lo, None
            for r in roads:
                out.append((start, r.center - r.half() - PAVEMENT_M, prev, r))
                start, prev = r.center + r.half() + PAVEMENT_M, r
            out.append((start, hi, prev, None))
            return out

        cells: list[Cell] = []
        for y0, y1, south, north in cuts(h, b.y_min, b.y_max):
            for x0, x1, west, east in cuts(v, b.x_min, b.x_max):
                cell = Cell(len(cells), x0, y0, x1, y1)
                for side, road in (("n", north), ("s", south), ("e", east), ("w", west)):
                    if road is not None:
                        cell.roads[side] = road
                cells.append(cell)
        return cells

    def _assign_uses(self, cells: list[Cell]) -> None:
        order = [int(i) for i in self.rng.permutation(len(cells))]
        on_main = [i for i in order if any(r.main for r in cells[i].roads.values())]
        rest = [i for i in order if i not in on_main]
        wanted = ["commercial", "commercial", "industrial", "park"] if len(cells) >= 6 else ["commercial", "park"]
        if len(cells) >= 12:
            wanted += ["commercial", "industrial" if self.chance(0.5) else "park"]
        queue = on_main + rest
        for use in wanted:
            pool = queue if use != "park" else [i for i in queue if i not in on_main] or queue
            idx = pool[0]
            cells[idx].use = use
            queue.remove(idx)

    # --- residential -----------------------------------------------------------------------

    def _residential(self, cell: Cell) -> None:
        depth_ns = cell.y1 - cell.y0
        depth_ew = cell.x1 - cell.x0
        d_ns = min(46.0, depth_ns / 2.0 - 0.5)
        d_ew = min(46.0, depth_ew / 2.0 - 0.5)
        has = set(cell.roads)
        corner_shop_done = not self.chance(0.5)
        # Sides on the block edge get houses too: the map cuts through the city, their road is off-map.
        for side in SIDES:
            frame = Frame(side, cell.x0, cell.y0, cell.x1, cell.y1)
            if side in ("n", "s"):
                start, end, depth = 0.0, frame.length, d_ns
            else:
                start, end, depth = d_ns, frame.length - d_ns, d_ew
            if depth < 14.0 or end - start < 12.0:
                continue
            road = cell.roads.get(side)
            shop_at = None
            if road is not None and not corner_shop_done and side in ("n", "s") and ({"e", "w"} & has):
                shop_at = "lo" if "w" in has else "hi"
                corner_shop_done = True
            self._house_row(frame, road, start, end, depth, shop_at)
            if road is not None:
                self._kerb_parking(frame, road, start, end)
        self._garden_fill(cell)

    def _house_row(
        self, frame: Frame, road: Road | None, start: float, end: float, depth: float, shop_at: str | None
    ) -> None:
        terrace = self.chance(0.3)
        roof_shape = "gable" if self.chance(0.7) else "hip"
        pos = start + 1.5
        idx = 0
        if shop_at == "lo" and road is not None:
            pos = self._corner_shop(frame, road, pos, depth)
        limit = end - 1.5
        if shop_at == "hi":
            limit = end - 16.0
        while pos + 7.0 <= limit:
            width = self.u(5.8, 7.2) if terrace else self.u(8.0, 12.0)
            if pos + width > limit:
                break
            gap = self.u(0.0, 0.4) if terrace else self.u(1.2, 3.4)
            self._house(frame, road, pos, pos + width, gap, depth, idx, roof_shape if terrace else None)
            pos += width
            idx += 1
        if shop_at == "hi" and road is not None:
            self._corner_shop(frame, road, end - 14.5, depth)

    def _house(
        self,
        frame: Frame,
        road: Road | None,
        u0: float,
        u1: float,
        gap: float,
        depth: float,
        idx: int,
        roof_shape: str | None,
    ) -> None:
        setback = self.u(5.2, 7.5)
        hd = self.u(7.5, 10.5)
        hu0, hu1 = u0 + gap / 2.0, u1 - gap / 2.0
        roof = palette.pick(self.rng, palette.HOUSE_ROOFS)
        house = self.add(
            ObjectClass.BUILDING,
            "Building",
            frame.box(hu0, hu1, setback, setback + hd),
            self.u(6.0, 9.5),
            attributes={
                "kind": "house",
                "roof_color": roof.value,
                "roof_shape": roof_shape or ("gable" if self.chance(0.65) else "hip"),
                "road": road.name if road else "",
                "road_side": OPPOSITE[frame.facing] if road else "",
                "facing": frame.facing,
                "plot": idx,
            },
            style={"ridge_along_u": True, "frame_yaw": frame.yaw},
        )
        # Front garden with a driveway strip at one end; a fenced back garden with a patio.
        self.add(ObjectClass.OTHER, "FrontGarden", frame.box(u0, u1, 0.0, setback), 0.0, decor=True)
        self.add(ObjectClass.OTHER, "Garden", frame.box(u0, u1, setback + hd, depth), 0.0, decor=True)
        self.add(ObjectClass.OTHER, "Patio", frame.box(hu0, hu1, setback + hd, setback + hd + 2.5), 0.0, decor=True)
        left = self.chance(0.5)
        dw = 3.0
        du0, du1 = (u0 + 0.3, u0 + 0.3 + dw) if left else (u1 - 0.3 - dw, u1 - 0.3)
        self.add(ObjectClass.OTHER, "Driveway", frame.box(du0, du1, 0.2, setback - 0.2), 0.05, decor=True)
        n_cars = int(self.rng.choice(3, p=[0.35, 0.47, 0.18])) if road is not None else 0
        slots = [(du0 + du1) / 2.0]
        if n_cars == 2:
            other = du1 + 1.6 if left else du0 - 1.6
            if hu0 < other < hu1:
                slots.append(other)
        for k, cu in enumerate(slots[:n_cars]):
            self._vehicle(
                frame,
                cu,
                setback / 2.0,
                frame.yaw + HALF_PI + (math.pi if self.chance(0.5) else 0.0),
                {
                    "parked": "driveway",
                    "house": house.id,
                    "road": road.name if road else "",
                    "road_side": OPPOSITE[frame.facing] if road else "",
                    "slot": k,
                },
                van_p=0.12,
                max_len=setback - 0.4,
            )
        # Back garden: a shed and a tree sometimes.
        back0, back1 = setback + hd + 1.0, depth - 0.5
        if back1 - back0 > 6.0 and self.chance(0.3):
            su = self.u(hu0 + 0.5, max(hu0 + 0.6, hu1 - 3.0))
            sv = self.u(back0 + 2.0, max(back0 + 2.1, back1 - 3.0))
            roof_c = Color.GREEN if self.chance(0.3) else Color.GRAY
            self.add(
                ObjectClass.BUILDING,
                "Building",
                frame.box(su, su + 2.4, sv, sv + 2.0),
                2.2,
                attributes={"kind": "shed", "roof_color": roof_c.value, "roof_shape": "flat", "road": ""},
            )
        if back1 - back0 > 5.0 and self.chance(0.45):
            tu = self.u(u0 + 2.0, max(u0 + 2.1, u1 - 2.0))
            tv = self.u(back0 + 2.5, max(back0 + 2.6, back1 - 1.0))
            self._tree(*frame.world(tu, tv), self.u(1.8, 3.6))

    def _corner_shop(self, frame: Frame, road: Road, pos: float, depth: float) -> float:
        width = 13.0
        self.add(
            ObjectClass.BUILDING,
            "Building",
            frame.box(pos, pos + width, 3.0, min(depth - 2.0, 15.0)),
            self.u(5.0, 7.0),
            name=self.names.shop(),
            category=LandmarkCategory.POI,
            attributes={
                "kind": "shop",
                "roof_color": palette.pick(self.rng, palette.FLAT_ROOFS).value,
                "roof_shape": "flat",
                "road": road.name,
                "road_side": OPPOSITE[frame.facing],
                "facing": frame.facing,
            },
        )
        return pos + width + 1.0

    def _garden_fill(self, cell: Cell) -> None:
        """Trees in the middle of a residential cell (the back-garden core)."""
        cx, cy = (cell.x0 + cell.x1) / 2.0, (cell.y0 + cell.y1) / 2.0
        rx, ry = max(0.0, (cell.x1 - cell.x0) / 2.0 - 47.0), max(0.0, (cell.y1 - cell.y0) / 2.0 - 47.0)
        if rx < 4.0 or ry < 4.0:
            return
        for _ in range(int(self.rng.integers(2, 7))):
            self._tree(cx + self.u(-rx, rx), cy + self.u(-ry, ry), self.u(2.5, 4.5))

    def _kerb_parking(self, frame: Frame, road: Road, start: float, end: float) -> None:
        if road.main:
            return
        row = self.new_row("kerb")
        # Lane centre on the cell's side of the road, 1.1 m from the kerb (in −v, i.e. towards the road).
        v = -(PAVEMENT_M + 1.1)
        pos = start + 9.0
        slot = 0
        yaw = frame.yaw + (math.pi if self.chance(0.5) else 0.0)
        while pos < end - 9.0:
            length = self.u(5.6, 7.5)
            if self.chance(0.42):
                self._vehicle(
                    frame,
                    pos + length / 2.0,
                    v,
                    yaw + self.u(-0.03, 0.03),
                    {
                        "parked": "kerb",
                        "road": road.name,
                        "road_side": OPPOSITE[frame.facing],
                        "row_id": row,
                        "row_axis": "h" if frame.side in ("n", "s") else "v",
                        "slot": slot,
                    },
                    van_p=0.1,
                    max_len=length - 0.6,
                )
            pos += length
            slot += 1

    # --- vehicles and trees ---------------------------------------------------------------------

    def _vehicle(
        self,
        frame: Frame | None,
        u: float,
        v: float,
        yaw: float,
        attributes: dict[str, str | int | float | bool],
        *,
        van_p: float = 0.1,
        max_len: float = 12.0,
        world_xy: tuple[float, float] | None = None,
    ) -> SceneObject:
        roll = self.rng.random()
        if roll < van_p * 0.25 and max_len >= 7.5:
            kind, long_range, width, height = "Truck", (7.5, min(12.0, max_len)), self.u(2.4, 2.55), self.u(3.0, 3.8)
        elif roll < van_p and max_len >= 5.2:
            kind, long_range, width, height = "Van", (5.0, min(6.6, max_len)), self.u(1.95, 2.2), self.u(2.2, 2.6)
        else:
            kind, long_range, width, height = "Car", (3.6, min(5.1, max(3.7, max_len))), 0.0, self.u(1.35, 1.6)
        length, _, _ = self.sizes.sample(self.rng, LABEL_CAR, long_range)
        if kind == "Car":
            width = length * self.u(0.38, 0.42)
        table = palette.CAR_COLORS if kind == "Car" else palette.VAN_COLORS
        color = palette.pick(self.rng, table)
        cx, cy = world_xy if world_xy is not None else (frame.world(u, v) if frame else (u, v))
        cls = ObjectClass.CAR if kind == "Car" else ObjectClass.VAN_TRUCK
        attrs: dict[str, str | int | float | bool] = {"color": color.value, **attributes}
        if kind != "Car":
            attrs["vehicle"] = kind.lower()
        return self.add(cls, kind, Box(cx, cy, length, width, yaw), height, attributes=attrs)

    def _tree(self, x: float, y: float, radius: float) -> SceneObject:
        n = 14
        pts = []
        for i in range(n):
            a = 2 * math.pi * i / n
            r = radius * self.u(0.82, 1.08)
            pts.append((x + r * math.cos(a), y + r * math.sin(a)))
        return self.add(
            ObjectClass.TREE_VEGETATION,
            "Vegetation",
            pts,
            self.u(5.0, 13.0),
            attributes={"radius": round(radius, 2)},
            style={"center": (x, y), "radius": radius},
        )

    # --- commercial ---------------------------------------------------------------------------

    def _front_frame(self, cell: Cell) -> tuple[Frame, Road]:
        sides = sorted(cell.roads, key=lambda s: (not cell.roads[s].main, SIDES.index(s)))
        side = sides[0]
        return Frame(side, cell.x0, cell.y0, cell.x1, cell.y1), cell.roads[side]

    def _hardstanding(self, cell: Cell) -> None:
        self.add(
            ObjectClass.OTHER,
            "Hardstanding",
            Box.from_extent(cell.x0 + 1.0, cell.y0 + 1.0, cell.x1 - 1.0, cell.y1 - 1.0),
            0.0,
            decor=True,
        )

    def _commercial(self, cell: Cell) -> None:
        frame, road = self._front_frame(cell)
        if frame.length < 40 or frame.depth < 40:
            self._residential(cell)
            return
        self._hardstanding(cell)
        if self.chance(0.3):
            self._public_car_park(cell, frame, road)
            return
        long_max = min(60.0, frame.length * 0.45)
        bl, bw, bh = self.sizes.sample(self.rng, LABEL_BUILDING, (20.0, long_max))
        bw = float(np.clip(bw, 12.0, min(40.0, frame.depth * 0.45)))
        setback = self.u(6.0, 12.0)
        at_lo = self.chance(0.5)
        u0 = 4.0 if at_lo else frame.length - 4.0 - bl
        name = self.names.institution()
        landmark = self.add(
            ObjectClass.BUILDING,
            "Building",
            frame.box(u0, u0 + bl, setback, setback + bw),
            float(np.clip(bh, 6.0, 22.0)),
            name=name,
            category=LandmarkCategory.BUILDING,
            attributes={
                "kind": "landmark",
                "roof_color": palette.pick(self.rng, palette.FLAT_ROOFS).value,
                "roof_shape": "flat",
                "road": road.name,
                "road_side": OPPOSITE[frame.facing],
                "facing": frame.facing,
            },
        )
        used: list[tuple[float, float, float, float]] = [(u0, u0 + bl, setback, setback + bw)]
        free_u = frame.length - bl - 14.0
        lot_len_long = self.sizes.sample(self.rng, LABEL_PARKING, (25.0, 75.0))[0]
        if free_u >= 30.0:  # beside the building
            lot_len = min(free_u, max(30.0, lot_len_long))
            lu0 = u0 + bl + 6.0 if at_lo else u0 - 6.0 - lot_len
            ext = self._parking_lot(frame, lu0, lu0 + lot_len, 3.0, frame.depth - 6.0, name, "beside", lm=landmark)
        else:  # behind it
            lu0 = max(3.0, u0 - 5.0)
            lot_len = min(frame.length - lu0 - 3.0, bl + 20.0)
            ext = self._parking_lot(
                frame, lu0, lu0 + lot_len, setback + bw + 5.0, frame.depth - 3.0, name, "behind", lm=landmark
            )
        if ext is not None:
            used.append(ext)
        self._fillers(frame, used, road, count=int(self.rng.integers(3, 7)))

    def _public_car_park(self, cell: Cell, frame: Frame, road: Road) -> None:
        name = self.names.car_park()
        lot_len = min(frame.length - 10.0, self.u(50.0, 90.0))
        u0 = self.u(4.0, max(4.1, frame.length - lot_len - 4.0))
        ext = self._parking_lot(frame, u0, u0 + lot_len, 3.0, frame.depth - 6.0, name, "public", lm=None)
        used = [ext] if ext else []
        self._fillers(frame, used, road, count=int(self.rng.integers(3, 7)))

    def _parking_lot(
        self,
        frame: Frame,
        u0: float,
        u1: float,
        v0: float,
        v_max: float,
        serves: str,
        where: str,
        lm: SceneObject | None,
    ) -> tuple[float, float, float, float] | None:
        """A lot with rows of bays parallel to the road; named when public, else it serves ``serves``."""
        avail = v_max - v0
        if avail < 17.0 or u1 - u0 < 20.0:
            return None
        max_rows = 2
        while max_rows < 4 and self._lot_depth(max_rows + 1) <= avail:
            max_rows += 1
        n_rows = int(self.rng.integers(2, max_rows + 1)) if max_rows > 2 else 2
        if self._lot_depth(n_rows) > avail:
            n_rows = 1
        depth = self._lot_depth(n_rows)
        v1 = v0 + depth
        public = lm is None
        lot = self.add(
            ObjectClass.PARKING_LOT,
            "Parking",
            frame.box(u0, u1, v0, v1),
            0.05,
            name=serves if public else "",
            category=LandmarkCategory.PARKING_LOT if public else None,
            attributes={"serves": serves, "where": where, "rows": n_rows},
        )
        bands, axis, rank = lot_rows(frame, v0, n_rows)
        n_bays = int((u1 - u0 - 2.0) // BAY_W)
        occupancy = self.u(0.35, 0.85)
        bays_geom: list[list[tuple[float, float]]] = []
        for i, (a, b) in enumerate(bands):
            row_id = f"lot{lot.id}:r{rank[i]}"
            for k in range(n_bays):
                bu0 = u0 + 1.0 + k * BAY_W
                bays_geom.append(frame.box(bu0, bu0 + BAY_W, v0 + a, v0 + b).corners())
                if not self.chance(occupancy):
                    continue
                self._vehicle(
                    frame,
                    bu0 + BAY_W / 2.0 + self.u(-0.15, 0.15),
                    v0 + (a + b) / 2.0 + self.u(-0.2, 0.2),
                    frame.yaw + HALF_PI + (math.pi if self.chance(0.5) else 0.0) + self.u(-0.05, 0.05),
                    {
                        "parked": "lot",
                        "lot": lot.id,
                        "row_id": row_id,
                        "row": rank[i],
                        "rows": n_rows,
                        "row_axis": axis,
                        "slot": k,
                    },
                    van_p=0.08,
                    max_len=BAY_D - 0.3,
                )
        lot.style["bays"] = bays_geom
        return (u0, u1, v0, v1)

    @staticmethod
    def _lot_depth(n_rows: int) -> float:
        aisles = 1 + (n_rows + 1) // 2
        return n_rows * BAY_D + aisles * AISLE

    def _fillers(self, frame: Frame, used: list[tuple[float, float, float, float]], road: Road, count: int) -> None:
        """Unnamed shops/offices (and now and then a named shop) in the free parts of a cell."""
        placed = 0
        for _ in range(40):
            if placed >= count:
                break
            bl, bw, bh = self.sizes.sample(self.rng, LABEL_BUILDING, (10.0, 26.0))
            bw = float(np.clip(bw, 7.0, 18.0))
            u0 = self.u(3.0, max(3.1, frame.length - bl - 3.0))
            v0 = self.u(3.0, max(3.1, frame.depth - bw - 3.0))
            rect = (u0, u0 + bl, v0, v0 + bw)
            if rect[1] > frame.length - 2.0 or rect[3] > frame.depth - 2.0:
                continue
            if any(_overlaps(rect, r, 4.0) for r in used):
                continue
            used.append(rect)
            named = placed == 0 and self.chance(0.35)
            fronts = v0 < 16.0
            self.add(
                ObjectClass.BUILDING,
                "Building",
                frame.box(*rect),
                float(np.clip(bh, 4.0, 14.0)),
                name=self.names.shop() if named else "",
                category=LandmarkCategory.POI if named else None,
                attributes={
                    "kind": "shop" if named else "commercial",
                    "roof_color": palette.pick(self.rng, palette.FLAT_ROOFS).value,
                    "roof_shape": "flat",
                    "road": road.name if fronts else "",
                    "road_side": OPPOSITE[frame.facing] if fronts else "",
                    "facing": frame.facing,
                },
            )
            placed += 1
        for _ in range(int(self.rng.integers(2, 6))):
            tu, tv = self.u(2.0, frame.length - 2.0), self.u(2.0, frame.depth - 2.0)
            r = self.u(2.0, 3.5)
            if not any(_overlaps((tu - r, tu + r, tv - r, tv + r), x, 0.5) for x in used):
                self._tree(*frame.world(tu, tv), r)

    # --- industrial and park ----------------------------------------------------------------------

    def _industrial(self, cell: Cell) -> None:
        frame, road = self._front_frame(cell)
        if frame.length < 50 or frame.depth < 45:
            self._residential(cell)
            return
        self._hardstanding(cell)
        bl = min(frame.length * 0.55, self.u(40.0, 80.0))
        bw = min(frame.depth * 0.5, self.u(24.0, 45.0))
        setback = self.u(8.0, 14.0)
        at_lo = self.chance(0.5)
        u0 = 4.0 if at_lo else frame.length - 4.0 - bl
        named = self.chance(0.7)
        name = self.names.company() if named else ""
        wh = self.add(
            ObjectClass.BUILDING,
            "Building",
            frame.box(u0, u0 + bl, setback, setback + bw),
            self.u(8.0, 14.0),
            name=name,
            category=LandmarkCategory.BUILDING if named else None,
            attributes={
                "kind": "warehouse",
                "roof_color": palette.pick(self.rng, palette.INDUSTRIAL_ROOFS).value,
                "roof_shape": "corrugated",
                "road": road.name,
                "road_side": OPPOSITE[frame.facing],
                "facing": frame.facing,
            },
            style={"frame_yaw": frame.yaw},
        )
        yard_u0 = u0 + bl + 6.0 if at_lo else 4.0
        yard_u1 = frame.length - 4.0 if at_lo else u0 - 6.0
        used = [(u0, u0 + bl, setback, setback + bw)]
        serves = name or f"warehouse {wh.id}"
        if yard_u1 - yard_u0 >= 25.0:
            yard = self.add(
                ObjectClass.PARKING_LOT,
                "Parking",
                frame.box(yard_u0, yard_u1, 4.0, min(frame.depth - 4.0, 4.0 + 2 * AISLE + 2 * 9.0)),
                0.05,
                attributes={"serves": serves, "where": "yard", "rows": 1},
                style={"yard": True},
            )
            used.append((yard_u0, yard_u1, 4.0, min(frame.depth - 4.0, 4.0 + 2 * AISLE + 18.0)))
            row_id = f"lot{yard.id}:r0"
            axis = "h" if frame.side in ("n", "s") else "v"
            pos, slot = yard_u0 + 2.0, 0
            while pos + 3.4 < yard_u1 - 1.0:
                if self.chance(0.7):
                    self._vehicle(
                        frame,
                        pos + 1.7,
                        4.0 + AISLE + 4.5,
                        frame.yaw + HALF_PI,
                        {
                            "parked": "lot",
                            "lot": yard.id,
                            "row_id": row_id,
                            "row": 0,
                            "rows": 1,
                            "row_axis": axis,
                            "slot": slot,
                        },
                        van_p=0.75,
                        max_len=9.0,
                    )
                pos += 3.4
                slot += 1
        self._fillers(frame, used, road, count=int(self.rng.integers(2, 5)))

    def _park(self, cell: Cell) -> None:
        name = self.names.park()
        poly = Box.from_extent(cell.x0 + 2.0, cell.y0 + 2.0, cell.x1 - 2.0, cell.y1 - 2.0).corners()
        park = self.add(
            ObjectClass.GROUND,
            "Ground",
            poly,
            0.05,
            name=name,
            category=LandmarkCategory.GREEN_SPACE,
            attributes={"kind": "park"},
        )
        w, h = cell.x1 - cell.x0, cell.y1 - cell.y0
        paths = []
        for _ in range(int(self.rng.integers(1, 3))):
            a = (cell.x0 + 3.0, cell.y0 + self.u(0.2, 0.8) * h)
            b = (cell.x1 - 3.0, cell.y0 + self.u(0.2, 0.8) * h)
            mid = (cell.x0 + self.u(0.3, 0.7) * w, cell.y0 + self.u(0.3, 0.7) * h)
            paths.append([a, mid, b])
        park.style["paths"] = paths
        if self.chance(0.6):
            px, py = cell.x0 + self.u(0.3, 0.7) * w, cell.y0 + self.u(0.3, 0.7) * h
            park.style["pond"] = (px, py, self.u(8.0, 16.0), self.u(5.0, 10.0), self.u(0.0, math.pi))
        if self.chance(0.5):
            bx, by = cell.x0 + self.u(0.2, 0.8) * w, cell.y0 + self.u(0.2, 0.8) * h
            self.add(
                ObjectClass.BUILDING,
                "Building",
                Box(bx, by, self.u(8.0, 12.0), self.u(5.0, 7.0), 0.0),
                4.0,
                attributes={"kind": "pavilion", "roof_color": Color.GRAY.value, "roof_shape": "hip", "road": ""},
            )
        for _ in range(int(self.rng.integers(18, 40))):
            self._tree(cell.x0 + 5.0 + self.u(0, w - 10.0), cell.y0 + 5.0 + self.u(0, h - 10.0), self.u(2.5, 5.0))

    # --- roads: traffic and street trees ------------------------------------------------------------

    def _traffic(self, road: Road) -> None:
        crossings = [c for o in self.scene.roads if (c := road.crosses(o)) is not None]
        stops = sorted(c.x if road.axis == "h" else c.y for c in crossings)
        n = int(self.rng.integers(2, 7 if road.main else 4))
        placed: list[float] = []
        for _ in range(n * 4):
            if len(placed) >= n:
                break
            s = self.u(road.lo + 8.0, road.hi - 8.0)
            if any(abs(s - t) < 12.0 for t in stops) or any(abs(s - p) < 11.0 for p in placed):
                continue
            forward = self.chance(0.5)
            # Drive on the left: heading +axis keeps to the left-hand (north/west) lane.
            off = road.width / 4.0
            if road.axis == "h":
                xy = (s, road.center + (off if forward else -off))
                yaw = 0.0 if forward else math.pi
            else:
                xy = (road.center + (-off if forward else off), s)
                yaw = HALF_PI if forward else -HALF_PI
            placed.append(s)
            self._vehicle(
                None,
                0.0,
                0.0,
                yaw + self.u(-0.02, 0.02),
                {"parked": "moving", "road": road.name},
                van_p=0.2,
                max_len=12.0,
                world_xy=xy,
            )

    def _street_trees(self, road: Road) -> None:
        if road.main:
            return
        crossings = [c for o in self.scene.roads if (c := road.crosses(o)) is not None]
        stops = [c.x if road.axis == "h" else c.y for c in crossings]
        for side in (-1.0, 1.0):
            s = road.lo + self.u(5.0, 20.0)
            while s < road.hi - 5.0:
                if self.chance(0.45) and all(abs(s - t) > 14.0 for t in stops):
                    off = side * (road.half() + PAVEMENT_M * 0.6)
                    xy = (s, road.center + off) if road.axis == "h" else (road.center + off, s)
                    self._tree(xy[0], xy[1], self.u(2.4, 4.2))
                s += self.u(14.0, 28.0)


def lot_rows(frame: Frame, v0: float, n_rows: int) -> tuple[list[tuple[float, float]], str, dict[int, int]]:
    """A car park's rows as bands in v (back-to-back pairs between aisles), the rows' compass axis, and
    each band's row number in world order (north-/westernmost first, as the checker counts them)."""
    bands: list[tuple[float, float]] = []
    v = AISLE
    for i in range(n_rows):
        if i > 0 and i % 2 == 0:
            v += AISLE
        bands.append((v, v + BAY_D))
        v += BAY_D
    axis = "h" if frame.side in ("n", "s") else "v"
    centers = [frame.world(0.0, v0 + (a + b) / 2.0) for a, b in bands]
    key = [-c[1] for c in centers] if axis == "h" else [c[0] for c in centers]
    rank = {i: r for r, i in enumerate(sorted(range(n_rows), key=lambda i: key[i]))}
    return bands, axis, rank


def _overlaps(a: tuple[float, float, float, float], b: tuple[float, float, float, float], margin: float) -> bool:
    return not (a[1] + margin <= b[0] or b[1] + margin <= a[0] or a[3] + margin <= b[2] or b[3] + margin <= a[2])
