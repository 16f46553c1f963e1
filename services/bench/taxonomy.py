"""Why an episode failed: a failure taxonomy computed by the evaluator (ground truth allowed here).

Modes, in the order they are checked (the first that applies wins):
- ``run_error``          the episode did not finish (an error in the stack);
- ``wrong_landmark``     the parse anchored on a landmark the description is not about;
- ``search_missed``      the target never came into the camera's view;
- ``perception_missed``  it was in view but no scene-graph node of a compatible class is near it;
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

from shared.schemas import SUCCESS_DISTANCE_M

MODES = (
    "run_error",
    "wrong_landmark",
    "search_missed",
    "perception_missed",
    "wrong_node",
    "controller",
    "other",
)
COMPATIBLE = {"car": {"car", "van_truck"}, "van_truck": {"car", "van_truck"}}
NODE_NEAR_M = 4.0


@dataclass(frozen=True)
class Truth:
    position: tuple[float, float]
    object_class: str
    landmarks: tuple[str, ...]
    ground_level: float


class GroundTruth:
    """Targets and description landmarks of a CityNav-layout dataset directory."""

    def __init__(self, world: Path) -> None:
        self._objects = json.loads((world / "cityrefer" / "objects.json").read_text())
        self._desc = json.loads((world / "cityrefer" / "processed_descriptions.json").read_text())
        self._ground: dict[str, float] = {}
        for meta in (world / "rgbd").glob("*.json"):
            try:
                self._ground[meta.stem] = float(json.loads(meta.read_text()).get("ground_level", 0.0))
            except (ValueError, TypeError):
                continue

    def of(self, dataset_episode: str) -> Truth:
        map_name, obj, desc = dataset_episode.split(":")
        o = self._objects[map_name][obj]
        d = self._desc[map_name][obj][int(desc)]
        return Truth(
            position=(float(o["position"][0]), float(o["position"][1])),
            object_class=str(o.get("category") or o.get("object_type", "")).lower(),
            landmarks=tuple(d.get("landmarks", [])),
            ground_level=self._ground.get(map_name, 0.0),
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
    gt_landmarks = {n.lower() for n in truth.landmarks}
    if gt_landmarks and (primary is None or primary.lower() not in gt_landmarks):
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
    if math.dist(chosen, truth.position) > SUCCESS_DISTANCE_M:
        return "wrong_node"
    return "controller"


def _half_size(node: dict[str, Any]) -> float:
    b = node.get("bbox") or [0, 0, 0, 0]
    return 0.5 * float(max(b[2] - b[0], b[3] - b[1]))
