"""Why an episode failed: a failure taxonomy computed by the evaluator (ground truth allowed here).

Landmarks are compared through the parser's own grounding (:class:`LandmarkGrounder`), so a parse that
repairs "Walsell Road" to the map's "Walsall Road" is not counted as a wrong landmark; the ground level
of each map is the one the CityNav loader reads (metadata file, else the height raster), so camera
footprints are those the simulator flew.

Modes, in the order they are checked (the first that applies wins):
- ``run_error``          the episode did not finish (an error in the stack);
- ``wrong_landmark``     the parse anchored on a landmark the description is not about;
- ``search_missed``      the target never came into the camera's view;
- ``perception_missed``  it was in view but no scene-graph node of a compatible class is near it;
- ``colour_filtered``    a node for it exists, but with none of the colours the parse asked for, and
                         Localize chose another (a misread colour, or a colour word the text did not say);
- ``counted_wrong``      the chain counts (an ordinal) and Localize chose another object of the target's
                         class close by (a neighbour in the row: a miscount, not a wrong place);
- ``relation_dropped``   the parse found a relation the chain could not carry (its ``unused`` list);
- ``wrong_node``         a node for it exists, but Localize chose another one (query/relations);
- ``controller``         Localize chose a point near the target but the UAV did not stop within 20 m;
- ``other``              none of the above explains it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from services.reasoner.parsing.landmarks import LandmarkGrounder
from shared.schemas import SUCCESS_DISTANCE_M

MODES = (
    "run_error",
    "wrong_landmark",
    "search_missed",
    "perception_missed",
    "colour_filtered",
    "counted_wrong",
    "relation_dropped",
    "wrong_node",
    "controller",
    "other",
)
COMPATIBLE = {"car": {"car", "van_truck"}, "van_truck": {"car", "van_truck"}}
NODE_NEAR_M = 4.0
#: A chosen object of the target's class this close to it, after a count, is a neighbour in its row.
MISCOUNT_M = 30.0


@dataclass(frozen=True)
class Truth:
    position: tuple[float, float]
    object_class: str
    landmarks: tuple[str, ...]
    ground_level: float
    grounder: LandmarkGrounder | None = None

    def is_landmark(self, name: str | None) -> bool:
        """Whether ``name`` (the parse's primary landmark) is one the description is about."""
        if name is None:
            return False
        resolve = self.grounder.resolve if self.grounder is not None else (lambda n: n)
        want = {(resolve(n) or n).lower() for n in self.landmarks}
        return (resolve(name) or name).lower() in want


class GroundTruth:
    """Targets and description landmarks of a CityNav-layout dataset directory."""

    def __init__(self, world: Path) -> None:
        from services.simulator.datasets.citynav import CityNavDataset

        self._objects = json.loads((world / "cityrefer" / "objects.json").read_text())
        self._desc = json.loads((world / "cityrefer" / "processed_descriptions.json").read_text())
        self._dataset = CityNavDataset(world)
        self._ground: dict[str, float] = {}
        self._grounders: dict[str, LandmarkGrounder] = {}

    def _map(self, map_name: str) -> tuple[float, LandmarkGrounder]:
        if map_name not in self._ground:
            world = self._dataset.world(map_name)
            self._ground[map_name] = world.ground_level
            self._grounders[map_name] = LandmarkGrounder([lm.name for lm in world.landmarks])
        return self._ground[map_name], self._grounders[map_name]

    def of(self, dataset_episode: str) -> Truth:
        map_name, obj, desc = dataset_episode.split(":")
        o = self._objects[map_name][obj]
        d = self._desc[map_name][obj][int(desc)]
        ground, grounder = self._map(map_name)
        return Truth(
            position=(float(o["position"][0]), float(o["position"][1])),
            object_class=str(o.get("category") or o.get("object_type", "")).lower(),
            landmarks=tuple(d.get("landmarks", [])),
            ground_level=ground,
            grounder=grounder,
        )


def in_view(pose: list[float], target: tuple[float, float], ground_level: float) -> bool:
    h = pose[2] - ground_level
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    c, s = math.cos(pose[3]), math.sin(pose[3])
    return abs(dx * c + dy * s) <= h and abs(-dx * s + dy * c) <= h


def classify(
    truth: Truth,
    *,
    view: dict[str, Any] | None,
    trace: dict[str, Any] | None,
    trajectory: dict[str, Any] | None,
    hsg: dict[str, Any] | None,
) -> str:
    """The failure mode of one unsuccessful episode."""
    if view is None or view.get("status") != "finished" or not view.get("metrics"):
        return "run_error"
    entries = (trace or {}).get("entries", [])
    parsed = next((e["data"].get("parsed") for e in entries if e["kind"] == "plan"), None) or {}
    primary = parsed.get("primary_landmark") or (parsed.get("landmarks") or [None])[0]
    if truth.landmarks and not truth.is_landmark(primary):
        return "wrong_landmark"
    poses = [p["pose"] for p in (trajectory or {}).get("points", [])]
    if not any(in_view(p, truth.position, truth.ground_level) for p in poses):
        return "search_missed"
    wanted = COMPATIBLE.get(truth.object_class, {truth.object_class})
    near = [
        n
        for n in (hsg or {}).get("nodes", [])
        if n.get("layer") == "object"
        and n.get("object_type") in wanted
        and math.dist(n["position"], truth.position) <= max(NODE_NEAR_M, _half_size(n))
    ]
    if not near:
        return "perception_missed"
    localize = next((e["data"] for e in reversed(entries) if e["kind"] == "decision" and "target" in e["data"]), None)
    if localize is None:
        return "other"
    chosen = tuple(localize["target"])
    if math.dist(chosen, truth.position) <= SUCCESS_DISTANCE_M:
        return "controller"
    return _why_wrong_node(truth, parsed, near, chosen)


def _why_wrong_node(truth: Truth, parsed: dict[str, Any], near: list[dict[str, Any]], chosen: tuple[float, ...]) -> str:
    wanted_colours = {str(c) for c in (parsed.get("target") or {}).get("colors", [])}
    if wanted_colours and not any(n.get("color") in wanted_colours for n in near):
        return "colour_filtered"
    counts = any(op.get("method") == "select_ordinal" for op in parsed.get("op_chain") or [])
    if counts and math.dist(chosen, truth.position) <= MISCOUNT_M:
        return "counted_wrong"
    if parsed.get("unused"):
        return "relation_dropped"
    return "wrong_node"


def _half_size(node: dict[str, Any]) -> float:
    b = node.get("bbox") or [0, 0, 0, 0]
    return 0.5 * float(max(b[2] - b[0], b[3] - b[1]))
