"""The HSG's node-link JSON: a golden file for a fixed scene, and lossless round trips.

Regenerate the golden file after an intended change with ``GEONAV_REGEN_GOLDEN=1``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import networkx as nx

from services.memory.hsg.graph import SceneGraph, view_from_networkx, view_to_networkx
from shared.geometry import Pose4D
from shared.schemas import Color, LandmarkCategory
from shared.schemas.memory import SceneGraphView
from tests.unit.memory.helpers import box, landmark, priors, seen, truth_car

GOLDEN = Path(__file__).resolve().parents[2] / "fixtures" / "memory" / "hsg_small.json"


def small_graph() -> SceneGraph:
    p = priors(
        landmark("Police Lot", box(100, 100, 130, 130), LandmarkCategory.PARKING_LOT, "Parking"),
        landmark("Davey Road", box(80, 90, 200, 96), LandmarkCategory.ROAD, "TrafficRoad"),
        landmark("Custody Suite", box(140, 100, 170, 125), LandmarkCategory.BUILDING, "Building"),
        size=300,
        name="golden_block",
    )
    colours = [Color.WHITE, Color.RED, Color.DARK_RED, Color.GRAY]
    cars = [truth_car(f"n{k}", 104 + 2.7 * k, 124, colours[k]) for k in range(4)]
    cars += [truth_car(f"s{k}", 104 + 2.7 * k, 108, colours[::-1][k]) for k in range(4)]
    cars.append(truth_car("road", 150, 93, Color.BLUE, heading=0.0))
    g = SceneGraph(p)
    for step, pose in enumerate(
        (Pose4D(115, 115, 40, math.pi / 2), Pose4D(125, 110, 45, 0.5), Pose4D(140, 105, 50, 2.0))
    ):
        g.apply(seen(cars, pose), step)
    return g


def _close(a: object, b: object, path: str = "") -> None:
    if isinstance(a, float) or isinstance(b, float):
        assert math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-7), f"{path}: {a} != {b}"
    elif isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), f"{path}: {len(a)} != {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def test_the_hsg_of_a_fixed_scene_matches_the_golden_file():
    view = small_graph().view("golden", polygons=True)
    data = view.json_dict()
    if os.environ.get("GEONAV_REGEN_GOLDEN") == "1" or not GOLDEN.exists():
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    _close(data, json.loads(GOLDEN.read_text()))
    assert view.counts["object"] == 9  # nine cars, nine nodes


def test_the_golden_file_parses_back_losslessly():
    text = GOLDEN.read_text()
    view = SceneGraphView.model_validate_json(text)
    assert view.json_dict() == json.loads(text)


def test_node_link_round_trip_through_networkx():
    view = small_graph().view("golden", polygons=True, embeddings=True)
    g = view_to_networkx(view)
    assert g.number_of_nodes() == len(view.nodes) and g.number_of_edges() == len(view.edges)
    assert view_from_networkx(g) == view
    again = nx.node_link_graph(nx.node_link_data(g, edges="edges"), edges="edges", multigraph=True, directed=True)
    assert view_from_networkx(again) == view
    # graph algorithms work on it: every object is reachable from the block
    reach = nx.descendants(g, "block")
    assert all(n.id in reach for n in view.nodes if n.layer.value == "object")
