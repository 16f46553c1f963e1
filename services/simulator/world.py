"""Worlds and datasets: the simulator's view of a city block and of the episodes set in it.

A :class:`World` is one map (a CityNav "block"): its frame (bounds, ground level, raster scale), the
RGB orthophoto the renderer crops, the named landmarks the agent gets as priors, and the
ground-truth objects the evaluator and the description checker use. A :class:`Dataset` is a set
of worlds plus episodes per split and difficulty. Implementations register by name in
:data:`DATASETS` (``citynav`` reads the CityNav file layout; ``synthetic`` generates in memory), so
configuration picks one without ``if kind == ...`` chains.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shared.errors import NotFound
from shared.geometry import Bounds, Point2D, Pose4D, polygon_area
from shared.registry import Registry
from shared.schemas.priors import BoundsModel, GeoPriors, Landmark
from shared.schemas.vocab import Difficulty, LandmarkCategory, ObjectClass, Split
from shared.settings import SimulatorSettings

AttrValue = str | int | float | bool
RGBRaster = NDArray[np.uint8]

#: Raw CityRefer/synthetic ``object_type`` (lower case) → the stack's object class.
OBJECT_TYPE_CLASSES: dict[str, ObjectClass] = {
    "building": ObjectClass.BUILDING,
    "car": ObjectClass.CAR,
    "van": ObjectClass.VAN_TRUCK,
    "truck": ObjectClass.VAN_TRUCK,
    "parking": ObjectClass.PARKING_LOT,
    "ground": ObjectClass.GROUND,
    "trafficroad": ObjectClass.ROAD,
    "road": ObjectClass.ROAD,
    "vegetation": ObjectClass.TREE_VEGETATION,
    "tree": ObjectClass.TREE_VEGETATION,
}

#: Raw ``object_type`` → landmark category, for datasets that do not carry one.
OBJECT_TYPE_CATEGORIES: dict[str, LandmarkCategory] = {
    "trafficroad": LandmarkCategory.ROAD,
    "road": LandmarkCategory.ROAD,
    "building": LandmarkCategory.BUILDING,
    "parking": LandmarkCategory.PARKING_LOT,
    "ground": LandmarkCategory.GREEN_SPACE,
}


def class_of(object_type: str) -> ObjectClass:
    return OBJECT_TYPE_CLASSES.get(object_type.strip().lower(), ObjectClass.OTHER)


def category_of(object_type: str) -> LandmarkCategory:
    return OBJECT_TYPE_CATEGORIES.get(object_type.strip().lower(), LandmarkCategory.OTHER)


@dataclass(frozen=True, slots=True)
class GroundTruthObject:
    """One entity of a map: a landmark (``name`` set) or an unnamed object (a car, a house, a lot)."""

    id: int
    object_class: ObjectClass
    object_type: str
    position: Point2D
    z: float
    dimensions: tuple[float, float, float]
    polygon: tuple[Point2D, ...]
    name: str = ""
    yaw: float = 0.0
    category: LandmarkCategory | None = None
    attributes: Mapping[str, AttrValue] = field(default_factory=dict)

    @property
    def is_landmark(self) -> bool:
        return bool(self.name)

    def attr(self, key: str, default: AttrValue | None = None) -> AttrValue | None:
        return self.attributes.get(key, default)


def landmarks_from_objects(objects: Sequence[GroundTruthObject]) -> list[Landmark]:
    """One landmark per name: duplicates keep the largest-area polygon (CityNav's de-duplication)."""
    best: dict[str, GroundTruthObject] = {}
    for o in objects:
        if not o.name or len(o.polygon) < 3:
            continue
        cur = best.get(o.name)
        if cur is None or polygon_area(o.polygon) > polygon_area(cur.polygon):
            best[o.name] = o
    return [
        Landmark(
            name=o.name,
            category=o.category or category_of(o.object_type),
            object_type=o.object_type[:100],
            polygon=list(o.polygon),
        )
        for o in sorted(best.values(), key=lambda x: x.id)
    ]


class World(ABC):
    """One map: frame, orthophoto, landmarks and ground truth."""

    @property
    @abstractmethod
    def name(self) -> str: ...

    @property
    @abstractmethod
    def bounds(self) -> Bounds: ...

    @property
    @abstractmethod
    def ground_level(self) -> float:
        """Absolute terrain z (metres); altitude = z − ground level."""

    @property
    @abstractmethod
    def ppm(self) -> float:
        """Raster pixels per metre (raster pixel (col, row) is centred at x_min + col/ppm, y_max − row/ppm)."""

    @property
    def mpp(self) -> float:
        return 1.0 / self.ppm

    @abstractmethod
    def raster(self) -> RGBRaster:
        """The H×W×3 uint8 RGB orthophoto, row 0 at y_max (north up)."""

    @property
    @abstractmethod
    def objects(self) -> Sequence[GroundTruthObject]:
        """Every entity of the map, landmarks included."""

    @property
    @abstractmethod
    def landmarks(self) -> Sequence[Landmark]:
        """Named places, one per name (duplicates resolved by the implementation)."""

    def object(self, object_id: int) -> GroundTruthObject:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise NotFound(f"map {self.name} has no object {object_id}")

    def height(self) -> NDArray[np.float32] | None:
        """Height above ground (metres) on the raster grid, when the dataset has one."""
        return None

    def priors(self) -> GeoPriors:
        return GeoPriors(
            map_name=self.name,
            bounds=BoundsModel.of(self.bounds),
            ground_level=self.ground_level,
            landmarks=list(self.landmarks),
        )


@dataclass(frozen=True, slots=True)
class DatasetEpisode:
    """A task of the dataset: the CityNav key, the text, the start and the ground-truth goal."""

    episode_id: str  # "<map>:<object_id>:<description_id>"
    map_name: str
    object_id: int
    description_id: int
    instruction: str
    split: Split
    difficulty: Difficulty
    start_pose: Pose4D
    target_position: Point2D
    reference_length_m: float | None = None  # teacher path length L*; computed on demand when absent
    target_phrase: str = ""
    landmark_names: tuple[str, ...] = ()
    surroundings: tuple[str, ...] = ()
    constraints: tuple[Mapping[str, Any], ...] = ()  # synthetic datasets: the checked referring constraints


class Dataset(ABC):
    """Maps and episodes; ``root`` is where it was read from (None when built in memory)."""

    kind: str = "dataset"

    @classmethod
    @abstractmethod
    def from_settings(cls, settings: SimulatorSettings, progress: Callable[[str], None] | None = None) -> Dataset:
        """Build the dataset the service settings describe (may generate; slow, run it off the loop)."""

    @property
    @abstractmethod
    def root(self) -> Path | None: ...

    @abstractmethod
    def map_names(self) -> list[str]: ...

    @abstractmethod
    def world(self, map_name: str) -> World:
        """The world of a map; :class:`NotFound` for an unknown name."""

    @abstractmethod
    def episodes(
        self, map_name: str | None = None, split: Split | None = None, difficulty: Difficulty | None = None
    ) -> list[DatasetEpisode]: ...

    @abstractmethod
    def episode(self, episode_id: str) -> DatasetEpisode:
        """One episode by its CityNav key; :class:`NotFound` when absent."""

    def worlds(self) -> Iterator[World]:
        for name in self.map_names():
            yield self.world(name)


DATASETS: Registry[Dataset] = Registry("dataset", Dataset)
