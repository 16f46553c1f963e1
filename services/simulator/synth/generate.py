"""The synthetic dataset: blocks (layout → orthophoto → descriptions → episodes) built in memory.

``SyntheticDataset(seed=N, blocks=K)`` is the ``synthetic`` implementation of
:class:`~services.simulator.world.Dataset`; :func:`services.simulator.datasets.writer.write_dataset`
writes it in the CityNav layout, which the ``citynav`` loader reads back with no special case.

Splits: with more than one block, the last ⌊K/2⌋ blocks are *unseen* (never in ``train``): they feed
``val_unseen`` and ``test_unseen`` (alternating blocks, or alternating targets when there is one
unseen block). The seen blocks' targets go to ``train`` (3 in 4) and ``val_seen``. Difficulty is set
by the start→target distance (ARCHITECTURE §3): the generator picks the bin first (uniformly), then a
start at a distance in that bin, 50 m above ground, heading a multiple of 30°, inside the bounds.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from shapely import Polygon, STRtree
from shapely.ops import unary_union

from services.simulator.synth.checker import GroundTruth
from services.simulator.synth.combos import Combination
from services.simulator.synth.describe import Describer, Description, group_of
from services.simulator.synth.family import family_named
from services.simulator.synth.names import NamePool
from services.simulator.synth.paint import paint_scene
from services.simulator.synth.scene import Scene
from services.simulator.synth.sizes import SizeTable, default_sizes_path, load_sizes
from services.simulator.synth.styles import style_named
from services.simulator.synth.voices import voice_named
from services.simulator.teacher import reference_length
from services.simulator.world import (
    DATASETS,
    Dataset,
    DatasetEpisode,
    GroundTruthObject,
    RGBRaster,
    World,
    landmarks_from_objects,
)
from shared.errors import InvalidInput, NotFound
from shared.geometry import Bounds, Point2D, Pose4D, wrap_angle
from shared.schemas.actions import DEFAULT_ALTITUDE_M
from shared.schemas.episode import dataset_episode_id
from shared.schemas.priors import Landmark
from shared.schemas.vocab import Difficulty, ObjectClass, Split, difficulty_of
from shared.settings import SimulatorSettings

log = logging.getLogger("geonav.simulator.synth")

AREA = "synthetic"
HEIGHT_PPM = 1.0
#: Targets per block by class (CityNav's target classes).
QUOTAS = {ObjectClass.CAR: 16, ObjectClass.VAN_TRUCK: 6, ObjectClass.BUILDING: 17, ObjectClass.PARKING_LOT: 6}
DISTANCE_BINS = {Difficulty.EASY: (40.0, 119.0), Difficulty.MEDIUM: (121.0, 179.0), Difficulty.HARD: (181.0, 260.0)}
START_MARGIN_M = 10.0

Progress = Callable[[str], None]


def map_name(index: int) -> str:
    return f"{AREA}_block_{index}"


def block_bounds(index: int, blocks: int, size_m: float) -> Bounds:
    cols = math.ceil(math.sqrt(blocks))
    col, row = index % cols, index // cols
    return Bounds(col * size_m, row * size_m, (col + 1) * size_m, (row + 1) * size_m)


def block_roles(blocks: int) -> list[str]:
    """``seen``, ``val_unseen``, ``test_unseen`` or ``unseen`` (both) per block index."""
    if blocks == 1:
        return ["seen"]
    n_unseen = max(1, blocks // 2)
    roles = ["seen"] * (blocks - n_unseen)
    if n_unseen == 1:
        return [*roles, "unseen"]
    return roles + ["val_unseen" if i % 2 == 0 else "test_unseen" for i in range(n_unseen)]


@dataclass
class SyntheticBlock:
    index: int
    scene: Scene
    raster: RGBRaster
    height_cm: NDArray[np.uint16]
    objects: list[GroundTruthObject]
    descriptions: dict[int, list[Description]] = field(default_factory=dict)
    episodes: list[DatasetEpisode] = field(default_factory=list)


class SyntheticWorld(World):
    def __init__(self, block: SyntheticBlock, ppm: float) -> None:
        self._b = block
        self._ppm = ppm
        self._landmarks = landmarks_from_objects(block.objects)

    @property
    def name(self) -> str:
        return self._b.scene.map_name

    @property
    def bounds(self) -> Bounds:
        return self._b.scene.bounds

    @property
    def ground_level(self) -> float:
        return self._b.scene.ground_level

    @property
    def ppm(self) -> float:
        return self._ppm

    def raster(self) -> RGBRaster:
        return self._b.raster

    @property
    def objects(self) -> Sequence[GroundTruthObject]:
        return self._b.objects

    @property
    def landmarks(self) -> Sequence[Landmark]:
        return self._landmarks

    def height(self) -> NDArray[np.float32] | None:
        h = cv2.resize(
            self._b.height_cm, (self._b.raster.shape[1], self._b.raster.shape[0]), interpolation=cv2.INTER_NEAREST
        )
        return np.asarray(h, dtype=np.float32) / 100.0


def _height_map(scene: Scene) -> NDArray[np.uint16]:
    """Height above ground in centimetres at 1 px/m (buildings, vehicles, trees; the tallest wins)."""
    b = scene.bounds
    w, h = round(b.width * HEIGHT_PPM), round(b.height * HEIGHT_PPM)
    out = np.zeros((h, w), np.uint16)
    solid = [o for o in scene.objects if o.height > 0.5]
    for o in sorted(solid, key=lambda o: (o.height, o.id)):
        pts = np.array([[(x - b.x_min) * HEIGHT_PPM * 8, (b.y_max - y) * HEIGHT_PPM * 8] for x, y in o.polygon])
        cv2.fillPoly(out, [np.round(pts).astype(np.int32)], min(65535, round(o.height * 100)), shift=3)
    return out


def _tree_cover(scene: Scene) -> None:
    """``tree_cover``: the share of each vehicle's and building's footprint under a tree canopy (> 1 %)."""
    trees = [Polygon(o.polygon) for o in scene.objects if o.object_class is ObjectClass.TREE_VEGETATION]
    if not trees:
        return
    index = STRtree(trees)
    for o in scene.objects:
        if o.object_class not in (ObjectClass.CAR, ObjectClass.VAN_TRUCK, ObjectClass.BUILDING):
            continue
        shape = Polygon(o.polygon)
        hits = index.query(shape, predicate="intersects")
        if len(hits) == 0:
            continue
        covered = unary_union([trees[int(i)] for i in hits]).intersection(shape).area / max(shape.area, 1e-9)
        if covered > 0.01:
            o.attributes["tree_cover"] = round(float(covered), 2)


def _start_pose(
    rng: np.random.Generator, target: Point2D, bounds: Bounds, ground: float, want: Difficulty
) -> tuple[Pose4D, Difficulty] | None:
    order = [want] + [d for d in Difficulty if d is not want]
    inner = Bounds(
        bounds.x_min + START_MARGIN_M,
        bounds.y_min + START_MARGIN_M,
        bounds.x_max - START_MARGIN_M,
        bounds.y_max - START_MARGIN_M,
    )
    for diff in order:
        lo, hi = DISTANCE_BINS[diff]
        for _ in range(60):
            d = float(rng.uniform(lo, hi))
            a = float(rng.uniform(-math.pi, math.pi))
            x, y = target.x + d * math.cos(a), target.y + d * math.sin(a)
            if inner.contains(x, y):
                yaw = wrap_angle(math.radians(30.0 * int(rng.integers(12))))
                pose = Pose4D(round(x, 3), round(y, 3), round(ground + DEFAULT_ALTITUDE_M, 3), round(yaw, 6))
                return pose, difficulty_of(math.hypot(pose.x - target.x, pose.y - target.y))
    return None


def _candidates(objects: list[GroundTruthObject]) -> dict[ObjectClass, list[GroundTruthObject]]:
    out: dict[ObjectClass, list[GroundTruthObject]] = {c: [] for c in QUOTAS}
    for o in objects:
        hidden = float(o.attributes.get("tree_cover", 0.0)) > 0.5  # a person could not point at it either
        if not o.name and not hidden and group_of(o) is not None and o.object_class in out:
            out[o.object_class].append(o)
    return out


def build_block(
    seed: int,
    index: int,
    blocks: int,
    size_m: float,
    ppm: float,
    names: NamePool,
    sizes: SizeTable,
    role: str,
    combo: Combination,
) -> SyntheticBlock:
    """One block: layout, orthophoto, height map, descriptions and episodes."""
    rng = np.random.default_rng([seed, index, 1])
    bounds = block_bounds(index, blocks, size_m)
    scene = Scene(map_name(index), bounds, round(float(rng.uniform(4.0, 40.0)), 3))
    family_named(combo.family)(rng, scene, names, sizes).build()
    _tree_cover(scene)
    raster = paint_scene(scene, ppm, seed * 1000 + index, style_named(combo.style))
    objects = scene.ground_truth()
    block = SyntheticBlock(index, scene, raster, _height_map(scene), objects)
    gt = GroundTruth(objects)
    drng = np.random.default_rng([seed, index, 2])
    describer = Describer(gt, bounds, drng, voice_named(combo.voice))
    for cls, cands in _candidates(objects).items():
        picked = 0
        for i in [int(k) for k in drng.permutation(len(cands))]:
            if picked >= QUOTAS[cls]:
                break
            descs = describer.describe(cands[i], 2 if drng.random() < 0.3 else 1)
            if descs:
                block.descriptions[cands[i].id] = descs
                picked += 1
    _episodes(block, drng, role)
    return block


def _episodes(block: SyntheticBlock, rng: np.random.Generator, role: str) -> None:
    scene = block.scene
    by_id = {o.id: o for o in block.objects}
    for n, obj_id in enumerate(sorted(block.descriptions)):
        target = by_id[obj_id].position
        if role == "seen":
            split = Split.TRAIN if rng.random() < 0.75 else Split.VAL_SEEN
        elif role == "unseen":
            split = Split.VAL_UNSEEN if n % 2 == 0 else Split.TEST_UNSEEN
        else:
            split = Split(role)
        for desc_id, desc in enumerate(block.descriptions[obj_id]):
            want = list(Difficulty)[int(rng.integers(3))]
            start = _start_pose(rng, target, scene.bounds, scene.ground_level, want)
            if start is None:
                continue
            pose, diff = start
            block.episodes.append(
                DatasetEpisode(
                    episode_id=dataset_episode_id(scene.map_name, obj_id, desc_id),
                    map_name=scene.map_name,
                    object_id=obj_id,
                    description_id=desc_id,
                    instruction=desc.text,
                    split=split,
                    difficulty=diff,
                    start_pose=pose,
                    target_position=target,
                    reference_length_m=round(reference_length(pose.xy, target), 3),
                    target_phrase=desc.target_phrase,
                    landmark_names=tuple(desc.landmarks),
                    surroundings=tuple(desc.surroundings),
                    constraints=tuple(c.to_json() for c in desc.constraints),
                )
            )


@DATASETS.register("synthetic")
class SyntheticDataset(Dataset):
    """A generated city of ``blocks`` square blocks of ``size_m`` metres at ``mpp`` metres per pixel."""

    kind = "synthetic"

    def __init__(
        self,
        seed: int = 7,
        blocks: int = 4,
        size_m: float = 400.0,
        mpp: float = 0.2,
        sizes_path: Path | str | None = "auto",
        progress: Progress | None = None,
        combo: Combination | None = None,
    ) -> None:
        self.combo = (combo or Combination()).validated()
        if not 1 <= blocks <= 64:
            raise InvalidInput(f"blocks must be in 1..64, got {blocks}")
        if not 120.0 <= size_m <= 1000.0:
            raise InvalidInput(f"size-m must be in 120..1000 metres, got {size_m:g}")
        if not 0.05 <= mpp <= 1.0:
            raise InvalidInput(f"mpp must be in 0.05..1.0 metres per pixel, got {mpp:g}")
        if seed < 0:
            raise InvalidInput(f"seed must be ≥ 0, got {seed}")
        self.seed, self.n_blocks, self.size_m, self.mpp = seed, blocks, size_m, mpp
        self.ppm = 1.0 / mpp
        path = default_sizes_path() if sizes_path == "auto" else (Path(sizes_path) if sizes_path else None)
        self.sizes = load_sizes(path)
        names = NamePool(np.random.default_rng([seed, 999]))
        roles = block_roles(blocks)
        self.blocks: list[SyntheticBlock] = []
        for i in range(blocks):
            if progress:
                progress(f"block {i + 1}/{blocks} ({map_name(i)}, {roles[i]})")
            self.blocks.append(build_block(seed, i, blocks, size_m, self.ppm, names, self.sizes, roles[i], self.combo))
        self._worlds = {b.scene.map_name: SyntheticWorld(b, self.ppm) for b in self.blocks}
        self._episodes = {e.episode_id: e for b in self.blocks for e in b.episodes}

    @classmethod
    def from_settings(cls, settings: SimulatorSettings, progress: Progress | None = None) -> SyntheticDataset:
        return cls(
            seed=settings.generate_seed,
            blocks=settings.generate_blocks,
            size_m=settings.generate_size_m,
            mpp=settings.generate_mpp,
            sizes_path=settings.sizes_csv or "auto",
            progress=progress,
            combo=Combination(settings.generate_family, settings.generate_style, settings.generate_voice),
        )

    @property
    def root(self) -> Path | None:
        return None

    def map_names(self) -> list[str]:
        return list(self._worlds)

    def world(self, map_name: str) -> World:
        try:
            return self._worlds[map_name]
        except KeyError:
            raise NotFound(f"unknown map {map_name!r}") from None

    def episodes(
        self, map_name: str | None = None, split: Split | None = None, difficulty: Difficulty | None = None
    ) -> list[DatasetEpisode]:
        return [
            e
            for e in self._episodes.values()
            if (map_name is None or e.map_name == map_name)
            and (split is None or e.split is split)
            and (difficulty is None or e.difficulty is difficulty)
        ]

    def episode(self, episode_id: str) -> DatasetEpisode:
        try:
            return self._episodes[episode_id]
        except KeyError:
            raise NotFound(f"unknown episode {episode_id!r}") from None
