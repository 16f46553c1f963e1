"""A road's centre line, recovered from its polygon, and where a point stands along and beside it.

The map gives a road as a polygon only (a carriageway of roughly constant width, straight or
curved). An egocentric count — "the 2nd house on your left as you come from X" — needs the road's
direction at each house, so the centre line is taken as the longest path through the polygon's
chordal axis (a medial axis from the constrained Delaunay triangles of its outline), with the short
spurs into the corners of its flat ends cut off and its ends carried on to the outline. A straight
road, or a polygon that is not line-like (a square, a ring), keeps its long axis. Landmarks do not
change, so the line is cached per outline.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from numpy.typing import NDArray

#: The outline is densified to points this fraction of the road's width apart.
DENSIFY = 0.5
#: An end segment of the path shorter than this many widths is a spur into a corner: cut.
SPUR_WIDTHS = 1.0
#: A polygon filling this share of its minimum rotated rectangle is straight: its long axis is the line.
RECTANGULAR = 0.95
#: A centre line this long (squared, over the area: length over width) or longer is a road's.
LINE_LIKE = 3.0
#: The tangent at a point is read over this many metres either side of its foot on the line.
TANGENT_M = 2.0


@dataclass(frozen=True, slots=True)
class Placement:
    """Where a point stands relative to a centre line."""

    s: float  # arc length of its foot on the line (m)
    offset: float  # signed distance from the line, > 0 on the left of the line's own direction
    tangent: tuple[float, float]  # unit direction of the line at the foot


def spine(geom: shapely.Geometry) -> shapely.LineString:
    """The centre line of a road polygon (see the module docstring)."""
    if not isinstance(geom, shapely.Polygon):
        geom = max(shapely.get_parts(geom), key=lambda g: float(g.area), default=shapely.Polygon())
    if geom.is_empty:
        return shapely.LineString()
    coords = np.asarray(shapely.get_coordinates(geom.exterior), dtype=np.float64)
    return _spine(coords.tobytes())


@lru_cache(maxsize=1024)
def _spine(outline: bytes) -> shapely.LineString:
    coords = np.frombuffer(outline, dtype=np.float64).reshape(-1, 2)
    poly = shapely.Polygon(coords)
    width = 2.0 * float(poly.area) / max(float(poly.length), 1e-9)
    if float(poly.area) >= RECTANGULAR * float(shapely.minimum_rotated_rectangle(poly).area):
        return _long_axis(poly)  # a straight road (or not a road at all): its long axis
    path = _medial_path(poly, width)
    if path is None or len(path) < 2:
        return _long_axis(poly)
    line = shapely.LineString(path).simplify(width / 4.0)
    pts = np.asarray(shapely.get_coordinates(line), dtype=np.float64)
    pts = _cut_spurs(pts, SPUR_WIDTHS * width)
    pts = np.vstack([_to_edge(poly, pts[1], pts[0], width), pts[1:-1], _to_edge(poly, pts[-2], pts[-1], width)])
    line = shapely.LineString(pts)
    if float(line.length) ** 2 < LINE_LIKE * float(poly.area):
        return _long_axis(poly)  # a blob, not a carriageway
    return line


def _medial_path(poly: shapely.Polygon, width: float) -> NDArray[np.float64] | None:
    """The longest shortest path through the chordal axis of the polygon (the densified outline's
    constrained Delaunay triangles, the midpoints of their inner edges joined across each one)."""
    dense = shapely.segmentize(poly, max(DENSIFY * width, 0.25))
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(dense))
    if len(tris) < 2:
        return None
    corners = np.asarray(shapely.get_coordinates(tris), dtype=np.float64).reshape(-1, 4, 2)[:, :3]
    keys = np.round(corners, 6)
    count: dict[tuple[float, ...], int] = {}
    edges_of: list[list[tuple[tuple[float, ...], NDArray[np.float64]]]] = []
    for t, k in zip(corners, keys, strict=True):
        mine: list[tuple[tuple[float, ...], NDArray[np.float64]]] = []
        for i, j in ((0, 1), (1, 2), (2, 0)):
            a, b = sorted(((float(k[i][0]), float(k[i][1])), (float(k[j][0]), float(k[j][1]))))
            flat = (*a, *b)
            count[flat] = count.get(flat, 0) + 1
            mine.append((flat, (t[i] + t[j]) / 2.0))
        edges_of.append(mine)
    adj: dict[int, list[tuple[int, float]]] = {}
    points: list[NDArray[np.float64]] = []
    ids: dict[tuple[float, ...], int] = {}

    def node(key: tuple[float, ...], xy: NDArray[np.float64]) -> int:
        if key not in ids:
            ids[key] = len(points)
            points.append(xy)
            adj[ids[key]] = []
        return ids[key]

    for t, mine in zip(corners, edges_of, strict=True):
        inner = [node(key, mid) for key, mid in mine if count[key] > 1]
        if len(inner) == 2:
            pairs = [(inner[0], inner[1])]
        else:  # an end (one inner edge) or a fork (three): through the triangle's centroid
            centre = node((float(len(points)),), t.mean(axis=0))  # a key no edge (four numbers) has
            pairs = [(i, centre) for i in inner]
        for u, v in pairs:
            w = float(np.hypot(*(points[u] - points[v])))
            adj[u].append((v, w))
            adj[v].append((u, w))
    if not adj:
        return None
    far, _ = _farthest(adj, 0)
    other, prev = _farthest(adj, far)
    path = [other]
    while path[-1] != far:
        path.append(prev[path[-1]])
    return np.asarray([points[i] for i in path], dtype=np.float64)


def _farthest(adj: dict[int, list[tuple[int, float]]], src: int) -> tuple[int, dict[int, int]]:
    """The node farthest from ``src`` along the graph (Dijkstra) and the predecessor of each node."""
    dist = {src: 0.0}
    prev: dict[int, int] = {}
    heap = [(0.0, src)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v, w in adj[u]:
            if d + w < dist.get(v, math.inf):
                dist[v], prev[v] = d + w, u
                heapq.heappush(heap, (d + w, v))
    return max(dist, key=lambda k: (dist[k], -k)), prev


def _cut_spurs(pts: NDArray[np.float64], spur: float) -> NDArray[np.float64]:
    """Drop a first or last segment shorter than ``spur`` (the medial axis runs into a corner)."""
    if len(pts) > 2 and float(np.hypot(*(pts[1] - pts[0]))) < spur:
        pts = pts[1:]
    if len(pts) > 2 and float(np.hypot(*(pts[-1] - pts[-2]))) < spur:
        pts = pts[:-1]
    return pts


def _to_edge(
    poly: shapely.Polygon, before: NDArray[np.float64], end: NDArray[np.float64], width: float
) -> NDArray[np.float64]:
    """``end`` carried on in the direction from ``before`` to the polygon's outline (the road's end)."""
    d = end - before
    n = float(np.hypot(*d))
    if n < 1e-9:
        return end
    ray = shapely.LineString([end, end + d / n * 2.0 * width])
    p = shapely.Point(end)
    parts = [g for g in shapely.get_parts(shapely.intersection(ray, poly)) if float(g.distance(p)) < 1e-6]
    if not parts or not isinstance(parts[0], shapely.LineString):
        return end
    xy = np.asarray(shapely.get_coordinates(parts[0]), dtype=np.float64)
    far: NDArray[np.float64] = xy[int(np.argmax(np.hypot(*(xy - end).T)))]
    return far


def _long_axis(poly: shapely.Polygon) -> shapely.LineString:
    rect = shapely.minimum_rotated_rectangle(poly)
    c = np.asarray(shapely.get_coordinates(rect), dtype=np.float64)[:4]
    if len(c) < 4:
        x, y = poly.centroid.x, poly.centroid.y
        return shapely.LineString([(x - 0.5, y), (x + 0.5, y)])
    e1, e2 = c[1] - c[0], c[2] - c[1]
    if np.hypot(*e1) < np.hypot(*e2):
        e1, e2 = e2, e1
    mid = c.mean(axis=0)
    return shapely.LineString([mid - e1 / 2.0, mid + e1 / 2.0])


def place(line: shapely.LineString, point: tuple[float, float]) -> Placement:
    """The foot of ``point`` on ``line``, its signed offset and the line's direction there."""
    p = shapely.Point(point)
    s = float(line.project(p))
    length = float(line.length)
    a = line.interpolate(max(s - TANGENT_M, 0.0))
    b = line.interpolate(min(s + TANGENT_M, length))
    tx, ty = b.x - a.x, b.y - a.y
    n = math.hypot(tx, ty)
    tx, ty = (tx / n, ty / n) if n > 1e-9 else (1.0, 0.0)
    f = line.interpolate(s)
    offset = tx * (point[1] - f.y) - ty * (point[0] - f.x)
    return Placement(s, float(offset), (tx, ty))


def junction_span(line: shapely.LineString, other: shapely.Geometry) -> tuple[float, float]:
    """The stretch of ``line`` (arc lengths) that lies in ``other`` where they meet; where they do
    not meet, the foot of the nearest point of ``other`` (a zero-length stretch)."""
    cut = shapely.intersection(line, other)
    parts = [g for g in shapely.get_parts(cut) if not g.is_empty]
    if not parts:
        (x, y), _ = shapely.get_coordinates(shapely.shortest_line(line, other))
        s = float(line.project(shapely.Point(x, y)))
        return s, s
    spans = []
    for g in parts:
        ss = [float(line.project(shapely.Point(xy))) for xy in shapely.get_coordinates(g)]
        spans.append((min(ss), max(ss)))
    return max(spans, key=lambda sp: (sp[1] - sp[0], -sp[0]))


def road_ends(geom: shapely.Geometry, others: shapely.Geometry | None) -> tuple[list[tuple[float, float]], bool]:
    """The ends of a road's centre line that are dead ends (no other road within a width of them),
    and True; when it has none (both ends meet roads), both ends and False."""
    line = spine(geom)
    if line.is_empty:
        return [], False
    coords = shapely.get_coordinates(line)
    ends = [(float(coords[0][0]), float(coords[0][1])), (float(coords[-1][0]), float(coords[-1][1]))]
    width = 2.0 * float(geom.area) / max(float(geom.length), 1e-9)
    if others is None or others.is_empty:
        return ends, True
    dead = [p for p in ends if float(others.distance(shapely.Point(p))) > width]
    return (dead, True) if dead else (ends, False)
