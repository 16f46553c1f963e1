"""The CityNav / CityRefer loader (``citynav`` dataset): the reference layout, validated.

Reads ``cityrefer/objects.json``, ``cityrefer/processed_descriptions.json`` (optional),
``citynav/citynav_<split>[_<difficulty>].json`` and per map ``rgbd/<map>.png`` with its
georeference, one of

- ``rgbd/<map>.json``: this project's format, written by the generator;
- the release as shipped: the tags of the height GeoTIFF ``rgbd/<map>.tif`` give the bounds (see
  :mod:`~services.simulator.datasets.geotiff`); the ground level is the map's entry of
  ``citynav_map_metadata.json`` when that optional file has one, else a low percentile of the
  height cells (a log line says which). When both the metadata and the tags give bounds they must
  agree within :data:`BOUNDS_TOLERANCE_PX` pixels;
- no GeoTIFF: the map's entry of ``citynav_map_metadata.json`` (bounds and ground level).

The orthophoto scale comes from the PNG size. Every record and field is validated; a broken one is
a :class:`~shared.errors.DatasetError` naming the file, the record and the field, and an episode
whose start or target lies outside its map is one too.

Conventions taken from the reference code (see ../shared/reference/geonav-citynav-facts.md §1):
map name ``<area>_block_<block>``; episode key (map, ``object_ids[0]``, ``ann_ids[0]``); the start
pose is ``trajectory[0]`` with z fixed to ground + 50 m (``fix_altitude``); the target is the
CityRefer object's ``position``; duplicate landmark names keep the largest polygon; a difficulty is
the file suffix, or the start distance bin when there are no per-difficulty files.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ValidationError

from services.simulator.datasets.files import png_size, read_image, read_json, rel, safe_child, safe_name
from services.simulator.datasets.geotiff import (
    GROUND_PERCENTILE,
    GeoTiff,
    ground_from_height,
    read_georeference,
    read_height,
    valid_cells,
)
from services.simulator.datasets.records import (
    GeoreferenceRecord,
    ObjectRecord,
    ProcessedDescriptionRecord,
    TrajectoryRecord,
)
from services.simulator.world import (
    DATASETS,
    Dataset,
    DatasetEpisode,
    GroundTruthObject,
    RGBRaster,
    World,
    class_of,
    landmarks_from_objects,
)
from shared.errors import DatasetError, NotFound
from shared.geometry import Bounds, Point2D, Pose4D
from shared.schemas.actions import DEFAULT_ALTITUDE_M
from shared.schemas.episode import dataset_episode_id
from shared.schemas.priors import Landmark
from shared.schemas.vocab import Difficulty, Split, difficulty_of
from shared.settings import SimulatorSettings

log = logging.getLogger("geonav.simulator.citynav")

SPLIT_STEMS: dict[Split, tuple[str, ...]] = {
    Split.TRAIN: ("train_seen", "train"),
    Split.VAL_SEEN: ("val_seen",),
    Split.VAL_UNSEEN: ("val_unseen",),
    Split.TEST_UNSEEN: ("test_unseen",),
}
METADATA_FILE = "citynav_map_metadata.json"
#: How far (in raster pixels) metadata bounds may lie from the GeoTIFF's before they contradict.
BOUNDS_TOLERANCE_PX = 2.0
_MAP_RE = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]{0,127}$")


def _validate(model: type[BaseModel], data: Any, file: str, record: str) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        field = ".".join(str(p) for p in e["loc"]) or None
        raise DatasetError(file, e["msg"], record=record, field=field) from None


def _map_name(name: object, file: str, record: str) -> str:
    if not isinstance(name, str) or not _MAP_RE.fullmatch(name) or ".." in name:
        raise DatasetError(file, f"invalid map name {str(name)[:60]!r}", record=record, field="map_name")
    return name


def _to_object(rec: ObjectRecord) -> GroundTruthObject:
    x, y, z = rec.position
    dx, dy, dz = rec.dimension
    if rec.contour and len(rec.contour) >= 3:
        poly = tuple(Point2D(p[0], p[1]) for p in rec.contour)
    else:  # CityRefer's bbox_corners: axis aligned, position ± dimension / 2
        hx, hy = dx / 2.0, dy / 2.0
        poly = (Point2D(x - hx, y - hy), Point2D(x + hx, y - hy), Point2D(x + hx, y + hy), Point2D(x - hx, y + hy))
    return GroundTruthObject(
        id=rec.id,
        object_class=class_of(rec.object_type),
        object_type=rec.object_type,
        position=Point2D(x, y),
        z=z,
        dimensions=(dx, dy, dz),
        polygon=poly,
        name=rec.name.strip(),
        yaw=rec.yaw,
        category=rec.category,
        attributes=dict(rec.attributes),
    )


@dataclass(frozen=True, slots=True)
class HeightRaster:
    """Where a map's heights are: a uint16 PNG (``scale_m`` per unit, above ground) or a GeoTIFF (absolute z)."""

    path: Path
    scale_m: float = 1.0
    geotiff: GeoTiff | None = None


class CityNavWorld(World):
    """One map of a CityNav-layout dataset; the raster is read on first use and kept."""

    def __init__(
        self,
        root: Path,
        name: str,
        bounds: Bounds,
        ground_level: float,
        ppm: float,
        image: Path,
        objects: list[GroundTruthObject],
        height: HeightRaster | None = None,
    ) -> None:
        self._root = root
        self._name = name
        self._bounds = bounds
        self._ground = ground_level
        self._ppm = ppm
        self._image = image
        self._objects = objects
        self._landmarks = landmarks_from_objects(objects)
        self._raster: RGBRaster | None = None
        self._height_spec = height
        self._by_id = {o.id: o for o in objects}

    @property
    def name(self) -> str:
        return self._name

    @property
    def bounds(self) -> Bounds:
        return self._bounds

    @property
    def ground_level(self) -> float:
        return self._ground

    @property
    def ppm(self) -> float:
        return self._ppm

    @property
    def objects(self) -> Sequence[GroundTruthObject]:
        return self._objects

    @property
    def landmarks(self) -> Sequence[Landmark]:
        return self._landmarks

    @property
    def loaded(self) -> bool:
        return self._raster is not None

    def object(self, object_id: int) -> GroundTruthObject:
        try:
            return self._by_id[object_id]
        except KeyError:
            raise NotFound(f"map {self._name} has no object {object_id}") from None

    def raster(self) -> RGBRaster:
        if self._raster is None:
            img = read_image(self._image, self._root)
            expect_w, expect_h = self._bounds.width * self._ppm, self._bounds.height * self._ppm
            if abs(img.shape[1] - expect_w) > 2 or abs(img.shape[0] - expect_h) > 2:
                raise DatasetError(
                    rel(self._root, self._image),
                    f"is {img.shape[1]}×{img.shape[0]} px, the georeference expects "
                    f"{expect_w:.0f}×{expect_h:.0f} ({self._ppm:g} px/m)",
                )
            self._raster = np.ascontiguousarray(img, dtype=np.uint8)
        return self._raster

    def height(self) -> NDArray[np.float32] | None:
        """Height above ground (m); GeoTIFF z minus the ground level, nodata cells 0."""
        spec = self._height_spec
        if spec is None:
            return None
        if spec.geotiff is not None:
            z = read_height(spec.path, self._root)
            above = np.where(valid_cells(z, spec.geotiff.nodata), z - self._ground, 0.0)
            return np.asarray(np.maximum(above, 0.0), dtype=np.float32)
        img = read_image(spec.path, self._root, unchanged=True)
        if img.ndim != 2:
            raise DatasetError(rel(self._root, spec.path), "height raster must have one channel")
        return np.asarray(img, dtype=np.float32) * spec.scale_m


@DATASETS.register("citynav")
class CityNavDataset(Dataset):
    kind = "citynav"

    def __init__(self, root: Path, *, splits: Sequence[Split] | None = None, metadata_file: Path | None = None) -> None:
        if not root.is_dir():
            raise DatasetError(str(root), "dataset directory does not exist")
        self._root = root
        objects = self._read_objects()
        processed = self._read_processed()
        self._worlds = self._read_worlds(objects, metadata_file)
        self._episodes: dict[str, DatasetEpisode] = {}
        for split in splits or list(Split):
            self._read_split(split, objects, processed)

    @classmethod
    def from_settings(
        cls, settings: SimulatorSettings, progress: Callable[[str], None] | None = None
    ) -> CityNavDataset:
        """Read ``world_dir``; generate a synthetic world into it first when it is absent."""
        root = settings.resolved_world_dir()
        if not root.exists() and settings.generate_if_missing:
            from services.simulator.datasets.writer import write_dataset
            from services.simulator.synth.generate import SyntheticDataset

            log.info(
                "no world at %s: generating one (seed %d, %d blocks)",
                root,
                settings.generate_seed,
                settings.generate_blocks,
            )
            synth = SyntheticDataset.from_settings(settings, progress)
            root.parent.mkdir(parents=True, exist_ok=True)
            write_dataset(synth, root, progress=progress)
        return cls(root, metadata_file=settings.metadata_file)

    @property
    def root(self) -> Path | None:
        return self._root

    # --- reading -------------------------------------------------------------------------

    def _read_objects(self) -> dict[str, dict[int, GroundTruthObject]]:
        path = self._root / "cityrefer" / "objects.json"
        file = rel(self._root, path)
        data = read_json(path, self._root)
        if not isinstance(data, dict):
            raise DatasetError(file, "expected an object {map_name: {object_id: object}}")
        out: dict[str, dict[int, GroundTruthObject]] = {}
        for map_name, objs in data.items():
            name = _map_name(map_name, file, str(map_name))
            if not isinstance(objs, dict):
                raise DatasetError(file, "expected an object {object_id: object}", record=name)
            per: dict[int, GroundTruthObject] = {}
            for key, raw in objs.items():
                rec = _validate(ObjectRecord, raw, file, f"{name}/{key}")
                if str(rec.id) != str(key):
                    raise DatasetError(file, f"id {rec.id} does not match its key", record=f"{name}/{key}", field="id")
                per[rec.id] = _to_object(rec)
            out[name] = per
        return out

    def _read_processed(self) -> dict[str, dict[int, list[ProcessedDescriptionRecord]]]:
        path = self._root / "cityrefer" / "processed_descriptions.json"
        if not path.exists():
            return {}
        file = rel(self._root, path)
        data = read_json(path, self._root)
        if not isinstance(data, dict):
            raise DatasetError(file, "expected an object {map_name: {object_id: [description, ...]}}")
        out: dict[str, dict[int, list[ProcessedDescriptionRecord]]] = {}
        for map_name, objs in data.items():
            if not isinstance(objs, dict):
                raise DatasetError(file, "expected an object", record=str(map_name))
            per: dict[int, list[ProcessedDescriptionRecord]] = {}
            for key, items in objs.items():
                if not isinstance(items, list) or not str(key).lstrip("-").isdigit():
                    raise DatasetError(file, "expected a list of descriptions", record=f"{map_name}/{key}")
                per[int(key)] = [
                    _validate(ProcessedDescriptionRecord, it, file, f"{map_name}/{key}/{i}")
                    for i, it in enumerate(items)
                ]
            out[str(map_name)] = per
        return out

    def _read_worlds(
        self, objects: dict[str, dict[int, GroundTruthObject]], metadata_file: Path | None
    ) -> dict[str, CityNavWorld]:
        rgbd = self._root / "rgbd"
        meta: tuple[str, dict[str, tuple[Bounds, float]]] | None = None
        worlds: dict[str, CityNavWorld] = {}
        for name in sorted(objects):
            png = safe_child(rgbd, f"{name}.png")
            if not png.exists():
                log.info("map %s has no orthophoto %s; skipped", name, rel(self._root, png))
                continue
            georef = safe_child(rgbd, f"{name}.json")
            objs = list(objects[name].values())
            if georef.exists():
                file = rel(self._root, georef)
                g = _validate(GeoreferenceRecord, read_json(georef, self._root), file, name)
                bounds = Bounds(g.bounds.x_min, g.bounds.y_min, g.bounds.x_max, g.bounds.y_max)
                _check_bounds(bounds, file, name)
                image = _local(rgbd, g.image, file, name, "image")
                height = None
                if g.height is not None:
                    height = HeightRaster(_local(rgbd, g.height.file, file, name, "height.file"), g.height.scale_m)
                worlds[name] = CityNavWorld(self._root, name, bounds, g.ground_level, g.ppm, image, objs, height)
                continue
            if meta is None:
                meta = self._read_metadata(metadata_file)
            worlds[name] = self._release_world(name, png, objs, *meta)
        return worlds

    def _release_world(
        self,
        name: str,
        png: Path,
        objs: list[GroundTruthObject],
        meta_file: str,
        meta: dict[str, tuple[Bounds, float]],
    ) -> CityNavWorld:
        """A map as the release ships it: ``<map>.png`` + ``<map>.tif``, metadata entry optional."""
        tif = safe_child(self._root / "rgbd", f"{name}.tif")
        entry = meta.get(name)
        if not tif.exists() and entry is None:
            raise DatasetError(
                rel(self._root, tif),
                f"file is missing: map {name} has no georeference (no rgbd/{name}.json, no {meta_file} entry)",
            )
        geo = read_georeference(tif, self._root) if tif.exists() else None
        if geo is None:
            assert entry is not None
            bounds, ground = entry
            log.info("map %s: bounds and ground level %.2f m from %s (no GeoTIFF)", name, ground, meta_file)
        else:
            bounds = geo.bounds
            _check_bounds(bounds, geo.file, name)
            if entry is not None:
                _check_agree(entry[0], geo, meta_file, name)
                ground = entry[1]
                log.info("map %s: bounds from %s tags, ground level %.2f m from %s", name, geo.file, ground, meta_file)
            else:
                ground = ground_from_height(read_height(tif, self._root), geo)
                log.info(
                    "map %s: bounds from %s tags, ground level %.2f m from its height cells "
                    "(percentile %g of the valid cells; no %s entry)",
                    name,
                    geo.file,
                    ground,
                    GROUND_PERCENTILE,
                    meta_file,
                )
        width, height_px = png_size(png, self._root)
        ppm = width / bounds.width
        if abs(height_px - bounds.height * ppm) > BOUNDS_TOLERANCE_PX:
            raise DatasetError(
                rel(self._root, png),
                f"is {width}×{height_px} px, the georeference ({bounds.width:.1f}×{bounds.height:.1f} m) "
                f"expects {width}×{bounds.height * ppm:.0f}",
            )
        spec = HeightRaster(tif, 1.0, geo) if geo is not None else None
        return CityNavWorld(self._root, name, bounds, ground, ppm, png, objs, spec)

    def _read_metadata(self, metadata_file: Path | None) -> tuple[str, dict[str, tuple[Bounds, float]]]:
        """(file name, entries) of the metadata file; none when the default one is absent (it is optional)."""
        path = metadata_file or self._root / METADATA_FILE
        file = rel(self._root, path)
        if metadata_file is None and not path.exists():
            return file, {}
        data = read_json(path, self._root)
        maps = data.get("maps") if isinstance(data, dict) else None
        if not isinstance(maps, dict):
            raise DatasetError(file, "expected {'maps': {map_name: {ground_level_m, bounds_m}}}")
        out: dict[str, tuple[Bounds, float]] = {}
        for name, entry in maps.items():
            try:
                b = entry["bounds_m"]
                bounds = Bounds(float(b["x_min"]), float(b["y_min"]), float(b["x_max"]), float(b["y_max"]))
                ground = float(entry["ground_level_m"])
            except (KeyError, TypeError, ValueError):
                raise DatasetError(file, "needs bounds_m {x_min..y_max} and ground_level_m", record=str(name)) from None
            _check_bounds(bounds, file, str(name))
            if not math.isfinite(ground):
                raise DatasetError(file, "must be a finite number", record=str(name), field="ground_level_m")
            out[str(name)] = (bounds, ground)
        return file, out

    def _difficulties(self, stem: str) -> dict[str, Difficulty]:
        out: dict[str, Difficulty] = {}
        for diff in Difficulty:
            path = self._root / "citynav" / f"citynav_{stem}_{diff.value}.json"
            if not path.exists():
                continue
            file = rel(self._root, path)
            data = read_json(path, self._root)
            if not isinstance(data, list):
                raise DatasetError(file, "expected a list of trajectories")
            for i, raw in enumerate(data):
                rec = _validate(TrajectoryRecord, raw, file, str(i))
                out[dataset_episode_id(rec.map_name, rec.object_ids[0], rec.ann_ids[0])] = diff
        return out

    def _read_split(
        self,
        split: Split,
        objects: dict[str, dict[int, GroundTruthObject]],
        processed: dict[str, dict[int, list[ProcessedDescriptionRecord]]],
    ) -> None:
        stem = next((s for s in SPLIT_STEMS[split] if (self._root / "citynav" / f"citynav_{s}.json").exists()), None)
        if stem is None:
            return
        path = self._root / "citynav" / f"citynav_{stem}.json"
        file = rel(self._root, path)
        data = read_json(path, self._root)
        if not isinstance(data, list):
            raise DatasetError(file, "expected a list of trajectories")
        diffs = self._difficulties(stem)
        for i, raw in enumerate(data):
            rec: TrajectoryRecord = _validate(TrajectoryRecord, raw, file, str(i))
            name = _map_name(rec.map_name, file, str(i))
            world = self._worlds.get(name)
            if world is None:
                continue
            obj_id, desc_id = rec.object_ids[0], rec.ann_ids[0]
            target = objects[name].get(obj_id)
            if target is None:
                raise DatasetError(file, f"object {obj_id} is not in {name}", record=str(i), field="object_ids")
            key = dataset_episode_id(name, obj_id, desc_id)
            if key in self._episodes:
                continue
            x, y, yaw = rec.start_xy_yaw()
            _check_inside(world, x, y, file, str(i), "trajectory", "start")
            _check_inside(world, target.position.x, target.position.y, file, str(i), "object_ids", f"target {obj_id}")
            start = Pose4D(x, y, world.ground_level + DEFAULT_ALTITUDE_M, yaw)
            dist = math.hypot(x - target.position.x, y - target.position.y)
            pd = processed.get(name, {}).get(obj_id, [])
            desc = pd[desc_id] if 0 <= desc_id < len(pd) else None
            self._episodes[key] = DatasetEpisode(
                episode_id=key,
                map_name=name,
                object_id=obj_id,
                description_id=desc_id,
                instruction=rec.descriptions[0],
                split=split,
                difficulty=diffs.get(key, difficulty_of(dist)),
                start_pose=start,
                target_position=target.position,
                reference_length_m=rec.reference_length_m,
                target_phrase=desc.target if desc else "",
                landmark_names=tuple(desc.landmarks) if desc else (),
                surroundings=tuple(desc.surroundings) if desc else (),
                constraints=tuple(desc.constraints) if desc else (),
            )

    # --- Dataset -------------------------------------------------------------------------

    def map_names(self) -> list[str]:
        return list(self._worlds)

    def world(self, map_name: str) -> CityNavWorld:
        try:
            return self._worlds[map_name]
        except KeyError:
            raise NotFound(f"unknown map {map_name[:80]!r}") from None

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
            raise NotFound(f"unknown episode {episode_id[:120]!r}") from None


def _local(folder: Path, name: str, file: str, record: str, field: str) -> Path:
    """A file named in a dataset file, which must stay inside ``folder``."""
    try:
        return safe_child(folder, safe_name(name))
    except NotFound:
        raise DatasetError(file, f"{name[:80]!r} is not a plain file name", record=record, field=field) from None


def _check_bounds(b: Bounds, file: str, record: str) -> None:
    if not all(math.isfinite(v) for v in b) or b.x_max <= b.x_min or b.y_max <= b.y_min:
        raise DatasetError(file, "bounds need finite x_min < x_max and y_min < y_max", record=record, field="bounds")


def _check_agree(meta: Bounds, geo: GeoTiff, meta_file: str, record: str) -> None:
    """Metadata bounds within :data:`BOUNDS_TOLERANCE_PX` pixels of the GeoTIFF's, else a one-line error."""
    for field in Bounds._fields:
        a, b = getattr(meta, field), getattr(geo.bounds, field)
        if abs(a - b) > BOUNDS_TOLERANCE_PX * geo.mpp:
            raise DatasetError(
                meta_file,
                f"{a:.3f} contradicts {b:.3f} from the tags of {geo.file} "
                f"(more than {BOUNDS_TOLERANCE_PX:g} px of {geo.mpp:g} m apart)",
                record=record,
                field=f"bounds_m.{field}",
            )


def _check_inside(world: World, x: float, y: float, file: str, record: str, field: str, what: str) -> None:
    """A start or target on the map (a pixel of slack at the edges), else an error naming the record."""
    b, slack = world.bounds, 1.0 / world.ppm
    if not (b.x_min - slack <= x <= b.x_max + slack and b.y_min - slack <= y <= b.y_max + slack):
        raise DatasetError(
            file,
            f"{what} ({x:.1f}, {y:.1f}) lies outside map {world.name} "
            f"(x {b.x_min:.1f}..{b.x_max:.1f}, y {b.y_min:.1f}..{b.y_max:.1f})",
            record=record,
            field=field,
        )
