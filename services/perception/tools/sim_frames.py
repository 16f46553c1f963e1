"""Frames and ground truth from a simulator world, for ``geonav perception eval`` and the benchmark.

This tool module is the one place perception touches the simulator's code (its CityNav loader,
teacher path and renderer), imported lazily; the service and workers never do. Frames are taken
along episode trajectories — the teacher path from the start to the target, one frame per 5 m
move — at a fixed altitude, with the heading turned 30° every frame so every orientation is
seen. The selection is deterministic: ``n`` frames spread evenly over the split's episodes.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from services.perception.evaluation import TruthObject
from shared.errors import InvalidInput
from shared.geometry import Pose4D
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import Color, ObjectClass, Split

TURN_RAD = math.radians(30.0)


@dataclass(frozen=True)
class EvalFrame:
    frame: NDArray[np.uint8]
    header: ObservationHeader
    truth: list[TruthObject]


def _colour(value: Any) -> Color | None:
    try:
        return Color(str(value)) if value else None
    except ValueError:
        return None


def truth_of(world: Any) -> list[TruthObject]:
    """The world's ground-truth objects as the evaluator sees them."""
    out = []
    for o in world.objects:
        if o.object_class is ObjectClass.OTHER or len(o.polygon) < 3:
            continue
        pts = np.asarray([(p.x, p.y) for p in o.polygon], dtype=np.float32)
        (_, _), (w, h), _ = cv2.minAreaRect(pts)
        colour = o.attributes.get("color") or o.attributes.get("roof_color")
        out.append(
            TruthObject(
                label=o.object_class,
                centroid=(float(o.position.x), float(o.position.y)),
                length_m=float(max(w, h)),
                polygon=tuple((float(p.x), float(p.y)) for p in o.polygon),
                color=_colour(colour),
                object_id=o.id,
            )
        )
    return out


def eval_frames(
    world_dir: Path, *, split: Split | None, frames: int, altitude: float = 50.0, image_size: int = 512
) -> Iterator[EvalFrame]:
    """``frames`` frames along the split's episodes (InvalidInput when there is nothing to render)."""
    from services.simulator.datasets.citynav import CityNavDataset
    from services.simulator.render import Renderer
    from services.simulator.teacher import teacher_path

    dataset = CityNavDataset(world_dir, splits=[split] if split else None)
    episodes = sorted(dataset.episodes(split=split), key=lambda e: e.episode_id)
    if not episodes:
        raise InvalidInput(f"{world_dir} has no episodes{f' in split {split.value}' if split else ''}")
    positions = [(e, k, p) for e in episodes for k, p in enumerate(teacher_path(e.start_pose.xy, e.target_position))]
    renderers: dict[str, Any] = {}
    truths: dict[str, list[TruthObject]] = {}
    for i in range(frames):
        episode, k, p = positions[(i * len(positions)) // frames % len(positions)]
        lap = (i * len(positions)) // frames // len(positions)  # more frames than positions: new headings
        world = dataset.world(episode.map_name)
        if episode.map_name not in renderers:
            renderers[episode.map_name] = Renderer(world, image_size)
            truths[episode.map_name] = truth_of(world)
        yaw = math.remainder(episode.start_pose.yaw + TURN_RAD * k + TURN_RAD / 2 * lap, 2 * math.pi)
        pose = Pose4D(p.x, p.y, world.ground_level + altitude, yaw)
        header = ObservationHeader(
            episode_id=topics_safe(episode.episode_id),
            step=min(k, 100_000),
            pose=pose,
            ground_level=world.ground_level,
            image_size=image_size,
            map_name=episode.map_name,
        )
        yield EvalFrame(renderers[episode.map_name].render(pose).copy(), header, truths[episode.map_name])


def topics_safe(episode_id: str) -> str:
    """Dataset keys (``map:object:description``) as an episode id usable in bus keys."""
    return "".join(c if c.isalnum() or c in "_.-" else "_" for c in episode_id)[:128]
