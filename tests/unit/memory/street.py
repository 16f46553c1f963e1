"""A hand-built street for the parse → chain → query tests: two crossing roads, rows of houses that
front them, a corner house, a shed, driveway and kerb cars, a named shop, a named car park with rows.

Every object is a perfect detection (its outline, class and colour), as in ``geonav bench localize``.
Layout (x east, y north; roads 8 m wide, pavements 2 m):

- Portland Lane: y 100–108 across the map; Calthorpe Place: x 100–108; Priory Avenue: x 342–350.
- North of Portland Lane, east of Calthorpe Place: a row of eight houses (9 m wide, 2 m apart,
  set back 6 m behind the pavement) counted from Calthorpe Place; the same south of it; a shed
  behind the second north house; a house fronting Calthorpe Place north of the corner.
- The One Stop (a shop) north of Portland Lane west of Calthorpe Place; Great Barr Car Park in the
  north-east with two back-to-back rows and a third row across an aisle.
"""

from __future__ import annotations

import math

from services.memory.hsg.graph import SceneGraph
from shared.geometry import Point2D
from shared.schemas import BoundsModel, Color, Detection, GeoPriors, Landmark, LandmarkCategory, ObjectClass

NORTH = math.pi / 2
ROADS = ("Portland Lane", "Calthorpe Place", "Priory Avenue")
NAMES = [*ROADS, "One Stop", "Great Barr Car Park"]
NORTH_ROOFS = [Color.GRAY, Color.RED, Color.BROWN, Color.GRAY, Color.WHITE, Color.BROWN, Color.RED, Color.GRAY]
SOUTH_ROOFS = [Color.WHITE, Color.GRAY, Color.RED, Color.WHITE, Color.GRAY, Color.GRAY, Color.BROWN, Color.WHITE]


def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _landmark(name: str, poly: list[tuple[float, float]], cat: LandmarkCategory) -> Landmark:
    return Landmark(name=name, category=cat, polygon=[Point2D(*p) for p in poly])


def priors() -> GeoPriors:
    return GeoPriors(
        map_name="street",
        bounds=BoundsModel(x_min=0, y_min=0, x_max=400, y_max=400),
        ground_level=0.0,
        landmarks=[
            _landmark("Portland Lane", box(0, 100, 400, 108), LandmarkCategory.ROAD),
            _landmark("Calthorpe Place", box(100, 0, 108, 400), LandmarkCategory.ROAD),
            _landmark("Priory Avenue", box(342, 0, 350, 400), LandmarkCategory.ROAD),
            _landmark("One Stop", box(60, 116, 90, 130), LandmarkCategory.POI),
            _landmark("Great Barr Car Park", box(150, 200, 210, 240), LandmarkCategory.PARKING_LOT),
        ],
    )


def thing(cls: ObjectClass, poly: list[tuple[float, float]], colour: Color | None, heading: float = 0.0) -> Detection:
    xs, ys = [p[0] for p in poly], [p[1] for p in poly]
    length, width = max(xs) - min(xs), max(ys) - min(ys)
    if width > length:
        length, width, heading = width, length, NORTH
    return Detection(
        label=cls,
        score=1.0,
        box_px=[0, 0, 1, 1],
        world_polygon=[Point2D(*p) for p in poly],
        centroid=Point2D(sum(xs) / len(xs), sum(ys) / len(ys)),
        color=colour,
        color_confidence=1.0 if colour else 0.0,
        length_m=length,
        width_m=width,
        heading_rad=heading,
    )


def car(x: float, y: float, colour: Color, heading: float = NORTH, cls: ObjectClass = ObjectClass.CAR) -> Detection:
    half_l, half_w = (2.3, 0.9) if cls is ObjectClass.CAR else (2.8, 1.0)
    if abs(math.sin(heading)) > 0.5:
        return thing(cls, box(x - half_w, y - half_l, x + half_w, y + half_l), colour, heading)
    return thing(cls, box(x - half_l, y - half_w, x + half_l, y + half_w), colour, heading)


def house_x(k: int) -> tuple[float, float]:
    """The k-th house (0-based) from Calthorpe Place: 9 m wide, 2 m apart, from 2 m past the pavement."""
    x0 = 108 + 2 + 2 + 11 * k
    return x0, x0 + 9


def detections() -> list[Detection]:
    out: list[Detection] = []
    for k, roof in enumerate(NORTH_ROOFS):  # front walls 6 m behind the pavement (y 116)
        x0, x1 = house_x(k)
        out.append(thing(ObjectClass.BUILDING, box(x0, 116, x1, 125), roof))
    for k, roof in enumerate(SOUTH_ROOFS):  # the first stands 1.5 m nearer the road than the others
        x0, x1 = house_x(k)
        out.append(thing(ObjectClass.BUILDING, box(x0, 83, x1, 93.5 if k == 0 else 92), roof))
    out.append(thing(ObjectClass.BUILDING, box(130, 127, 132.4, 129), Color.BROWN))  # a shed behind house 2
    out.append(thing(ObjectClass.BUILDING, box(116, 140, 125, 149), Color.BROWN))  # fronts Calthorpe Place
    # driveway cars (between a house and the road), kerb cars (on the road)
    out.append(car(113.5, 112.5, Color.RED))  # north house 0's, by the Calthorpe Place corner
    out.append(thing(ObjectClass.BUILDING, box(327, 116, 336, 125), Color.BLACK))  # a house by Priory Avenue
    out.append(car(328.5, 112.5, Color.RED))  # ... with a red car in its driveway
    out.append(car(200.0, 104.0, Color.RED, heading=0.0))  # red cars on the road: far east of the One Stop,
    out.append(car(97.0, 104.0, Color.RED, heading=0.0))  # east of it,
    out.append(car(40.0, 104.0, Color.RED, heading=0.0))  # west of it
    out.append(car(157.5, 112.5, Color.WHITE))  # north house 4's (white roof)
    out.append(car(123.2, 96.5, Color.WHITE))  # south house 1's, though south house 0 (white roof) is nearer
    out.append(car(146.0, 112.5, Color.SILVER))  # north house 3's ...
    out.append(car(146.0, 106.5, Color.WHITE, heading=0.0, cls=ObjectClass.VAN_TRUCK))  # ... a white van at the kerb
    out.append(car(168.0, 112.5, Color.SILVER))  # north house 5's; a white van 12 m away
    out.append(car(180.0, 104.0, Color.WHITE, heading=0.0, cls=ObjectClass.VAN_TRUCK))
    # the shop's sighting and a red-roofed house on each side of the road near it
    out.append(thing(ObjectClass.BUILDING, box(60, 116, 90, 130), Color.GREEN))
    out.append(thing(ObjectClass.BUILDING, box(40, 116, 52, 126), Color.RED))  # next to One Stop
    out.append(thing(ObjectClass.BUILDING, box(66, 82, 78, 92), Color.RED))  # across the road from it
    # Great Barr Car Park: rows back to back (y 232.5 / 227.5) and one across an aisle (y 216)
    out.append(thing(ObjectClass.PARKING_LOT, box(150, 200, 210, 240), None))
    for k in range(6):
        out.append(car(166 + 2.7 * k, 232.5, Color.GRAY))  # the top row starts at x 166
        out.append(car(156 + 2.7 * k, 227.5, Color.WHITE))  # the row below reaches further west
        out.append(car(153 + 2.7 * k, 216.0, Color.BLUE))
    return out


def street() -> SceneGraph:
    g = SceneGraph(priors())
    g.apply(detections(), 0)
    return g


def node_at(g: SceneGraph, x: float, y: float, cls: ObjectClass) -> str:
    """The id of the object node of class ``cls`` whose centroid is (x, y)."""
    for n in g.objects.values():
        if n.object_class is cls and math.dist(n.centroid, (x, y)) < 0.05:
            return n.id
    raise KeyError((x, y, cls))


def house(g: SceneGraph, k: int, north: bool = True) -> str:
    x0, x1 = house_x(k)
    y = 120.5 if north else (88.25 if k == 0 else 87.5)
    return node_at(g, (x0 + x1) / 2, y, ObjectClass.BUILDING)
