"""Hand-built scenes for the memory tests (world rectangles → detections like perception's)."""

from __future__ import annotations

import math

from services.memory.hsg.graph import SceneGraph
from services.memory.toyscene import CAR_LENGTH, CAR_WIDTH, TruthObject, detect, rectangle
from shared.geometry import Point2D, Pose4D
from shared.schemas import BoundsModel, Color, Detection, GeoPriors, Landmark, LandmarkCategory, ObjectClass

NORTH = math.pi / 2


def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def landmark(name: str, polygon, category=LandmarkCategory.BUILDING, object_type: str = "") -> Landmark:
    return Landmark(name=name, category=category, object_type=object_type, polygon=polygon)


def priors(*landmarks: Landmark, size: float = 400.0, name: str = "test_block") -> GeoPriors:
    return GeoPriors(
        map_name=name,
        bounds=BoundsModel(x_min=0, y_min=0, x_max=size, y_max=size),
        ground_level=0.0,
        landmarks=list(landmarks),
    )


def car(
    x: float,
    y: float,
    color: Color | None = Color.WHITE,
    *,
    heading: float = NORTH,
    score: float = 0.9,
    cls: ObjectClass = ObjectClass.CAR,
    length: float = CAR_LENGTH,
    width: float = CAR_WIDTH,
    embedding: list[float] | None = None,
) -> Detection:
    """A detection of an oriented rectangle given directly in world metres."""
    return Detection(
        label=cls,
        score=score,
        box_px=[0, 0, 1, 1],
        world_polygon=[Point2D(*p) for p in rectangle((x, y), length, width, heading)],
        centroid=Point2D(x, y),
        color=color,
        color_confidence=0.8 if color else 0.0,
        length_m=length,
        width_m=width,
        heading_rad=(heading + math.pi / 2) % math.pi - math.pi / 2,
        embedding=embedding or [],
    )


def truth_car(key: str, x: float, y: float, color: Color = Color.WHITE, heading: float = NORTH) -> TruthObject:
    return TruthObject(key, ObjectClass.CAR, (x, y), CAR_LENGTH, CAR_WIDTH, heading, color)


def seen(objects: list[TruthObject], pose: Pose4D, image_size: int = 512) -> list[Detection]:
    return detect(objects, pose, 0.0, image_size)


def graph_with(landmarks: list[Landmark], detections: list[Detection], step: int = 0) -> SceneGraph:
    g = SceneGraph(priors(*landmarks))
    g.apply(detections, step)
    return g


def relations(g: SceneGraph, source: str, target: str) -> set[str]:
    return {rel.value for rel, targets in g.edges.out.get(source, {}).items() if target in targets}
