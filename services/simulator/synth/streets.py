"""Street graphs for the non-grid families: curved centrelines, junctions, and frames along them.

A :class:`StreetGraph` holds :class:`~services.simulator.synth.scene.Road` polylines whose ends are
junction nodes (a T-junction ends a street on another street's centreline; a cul-de-sac ends in a
turning head; a street that leaves the map runs on off it). Plots are not cut from a lattice: an
:class:`OrientedFrame` is laid along a street at some arc length, on one side, behind the pavement,
and a plot is kept only where it is clear of every street (and of plots already placed).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from shapely import LineString, Point, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from services.simulator.synth.layout import PAVEMENT_M, Frame
from services.simulator.synth.scene import Box, Road
from shared.geometry import Bounds

COMPASS = ("east", "north", "west", "south")
SIDE_LETTER = {"north": "n", "south": "s", "east": "e", "west": "w"}


def compass(dx: float, dy: float) -> str:
    """The compass direction nearest to the vector (dx, dy)."""
    k = round(math.atan2(dy, dx) / (math.pi / 2.0)) % 4
    return COMPASS[k]


def bezier(
    p0: tuple[float, float], c: list[tuple[float, float]], p1: tuple[float, float], n: int = 24
) -> list[tuple[float, float]]:
    """Points on the Bézier curve from ``p0`` through control points ``c`` to ``p1``."""
    ctrl = [p0, *c, p1]
    out = []
    for i in range(n + 1):
        t = i / n
        pts = list(ctrl)
        while len(pts) > 1:
            pts = [((1 - t) * a[0] + t * b[0], (1 - t) * a[1] + t * b[1]) for a, b in itertools.pairwise(pts)]
        out.append(pts[0])
    return out


@dataclass(frozen=True)
class OrientedFrame(Frame):
    """A plot's frame beside a street: u along the street (from ``origin``), v away from it.

    ``x0..y1`` (the axis-aligned :class:`Frame` fields) hold the plot's extent in world metres.
    """

    ox: float = 0.0
    oy: float = 0.0
    theta: float = 0.0  # world heading of +u
    flip: float = 1.0  # +1: v is the left normal of +u, -1: the right normal
    plot_len: float = 0.0
    plot_depth: float = 0.0

    @property
    def length(self) -> float:
        return self.plot_len

    @property
    def depth(self) -> float:
        return self.plot_depth

    @property
    def yaw(self) -> float:
        return self.theta

    @property
    def normal(self) -> tuple[float, float]:
        return -math.sin(self.theta) * self.flip, math.cos(self.theta) * self.flip

    @property
    def facing(self) -> str:
        nx, ny = self.normal
        return compass(-nx, -ny)

    @property
    def facing_yaw(self) -> float:
        nx, ny = self.normal
        return math.atan2(-ny, -nx)

    def world(self, u: float, v: float) -> tuple[float, float]:
        c, s = math.cos(self.theta), math.sin(self.theta)
        nx, ny = self.normal
        return self.ox + u * c + v * nx, self.oy + u * s + v * ny

    def box(self, u0: float, u1: float, v0: float, v1: float) -> Box:
        cx, cy = self.world((u0 + u1) / 2.0, (v0 + v1) / 2.0)
        return Box(cx, cy, abs(u1 - u0), abs(v1 - v0), self.theta)

    def polygon(self, u0: float, u1: float, v0: float, v1: float) -> Polygon:
        return Polygon(self.box(u0, u1, v0, v1).corners())


def tangent(line: LineString, s: float) -> tuple[float, float]:
    a, b = line.interpolate(max(0.0, s - 1.0)), line.interpolate(min(line.length, s + 1.0))
    dx, dy = float(b.x - a.x), float(b.y - a.y)
    n = math.hypot(dx, dy) or 1.0
    return dx / n, dy / n


def frame_along(road: Road, s_mid: float, side: float, length: float, depth: float, back: float = 0.0) -> OrientedFrame:
    """The frame of a ``length`` × ``depth`` plot centred at arc length ``s_mid`` on ``side`` (+1 left)."""
    line = LineString(road.line())
    p = line.interpolate(s_mid)
    tx, ty = tangent(line, s_mid)
    nx, ny = -ty * side, tx * side
    off = road.half() + PAVEMENT_M + back
    ox, oy = float(p.x) + nx * off - tx * length / 2.0, float(p.y) + ny * off - ty * length / 2.0
    f = OrientedFrame("n", 0.0, 0.0, 0.0, 0.0, ox, oy, math.atan2(ty, tx), side, length, depth)
    letter = SIDE_LETTER[f.facing]
    return OrientedFrame(letter, ox, oy, ox, oy, ox, oy, f.theta, side, length, depth)


@dataclass
class StreetGraph:
    """The block's streets; ``nodes`` are junctions and street ends, each road knows its two ends."""

    bounds: Bounds
    roads: list[Road] = field(default_factory=list)
    nodes: list[tuple[float, float]] = field(default_factory=list)

    def add(self, road: Road) -> Road:
        self.roads.append(road)
        line = road.line()
        for p in (line[0], line[-1]):
            if all(math.hypot(p[0] - q[0], p[1] - q[1]) > 1.0 for q in self.nodes):
                self.nodes.append(p)
        return road

    def footprints(self, extra: float = 0.0, skip: Road | None = None) -> BaseGeometry:
        shapes = [r.footprint(extra) for r in self.roads if r is not skip]
        return unary_union(shapes) if shapes else Polygon()

    def inner(self, margin: float) -> Polygon:
        b = self.bounds
        return box(b.x_min + margin, b.y_min + margin, b.x_max - margin, b.y_max - margin)

    def route(
        self, pts: list[tuple[float, float]], parent: Road | None, clearance: float
    ) -> tuple[list[tuple[float, float]], str]:
        """A new street's centreline cut where it meets the network: (points, how it ends).

        It ends ``tee`` on the first street it reaches, ``edge`` where it leaves the block, or
        ``head`` (a cul-de-sac) before it comes within ``clearance`` of a street it does not reach.
        """
        line = LineString(pts)
        others = [r for r in self.roads if r is not parent and r.kind != "roundabout"]
        cut, end = line.length, "head"
        for r in others:
            inter = line.intersection(LineString(r.line()))
            if not inter.is_empty:
                s = min(float(line.project(Point(c))) for c in _points(inter))
                if 15.0 < s < cut:
                    cut, end = s, "tee"
        inside = self.inner(1.0)
        s = 15.0
        near = unary_union([r.footprint() for r in others]) if others else Polygon()
        while s < cut:
            p = line.interpolate(s)
            if not inside.contains(p):
                return cut_at(line, s), "edge"
            if end == "tee" and s > cut - clearance - 15.0:
                break
            if near.distance(p) < clearance:
                return cut_at(line, max(0.0, s - 12.0)), "head"
            s += 4.0
        return cut_at(line, cut), end


def _points(geom: BaseGeometry) -> list[tuple[float, float]]:
    if isinstance(geom, Point):
        return [(float(geom.x), float(geom.y))]
    out: list[tuple[float, float]] = []
    for g in getattr(geom, "geoms", []):
        out.extend(_points(g))
    if isinstance(geom, LineString):
        out.extend((float(x), float(y)) for x, y in geom.coords)
    return out


def cut_at(line: LineString, s: float) -> list[tuple[float, float]]:
    """The line's points up to arc length ``s`` (and the point at ``s``)."""
    out: list[tuple[float, float]] = []
    for x, y in line.coords:
        if float(line.project(Point(x, y))) < s - 0.5:
            out.append((float(x), float(y)))
    end = line.interpolate(s)
    out.append((float(end.x), float(end.y)))
    return out
