"""Episode measures as habitat-style :class:`Measure` objects (ARCHITECTURE §3; docs/metrics.md).

Every measure sees the true trajectory (start pose first, then one pose per step; GPS noise only
affects what the agent is told) and declares the measures it depends on, which must come earlier
in the :class:`Measurements` list (habitat's ``check_measure_dependencies``):

- ``distance_to_goal``: 2D distance from each pose to the target (start included); NE = the last.
- ``path_length``: L, the sum of 2D distances between consecutive poses *including the first move*
  from the start (the reference code omits it).
- ``oracle_success``: some pose, *start included*, within the success distance (20 m) — the
  reference code's pose log lacks the start.
- ``success``: the episode is over (STOP or the step limit) and NE ≤ 20 m (≤, in 2D).
- ``spl``: S · L*/max(L, L*) with L* the episode's reference length (the teacher path); when
  L* = 0 (the start is already at the target) SPL = S.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, TypeVar

from shared.errors import ConfigError
from shared.geometry import Point2D, Pose4D
from shared.registry import Registry
from shared.schemas.actions import SUCCESS_DISTANCE_M
from shared.schemas.episode import EpisodeMetrics


@dataclass
class EpisodeTrack:
    """What measures read: the target, L*, and the true poses so far."""

    target: Point2D
    reference_length: float
    poses: list[Pose4D] = field(default_factory=list)
    done: bool = False
    stopped: bool = False
    success_distance: float = SUCCESS_DISTANCE_M

    @property
    def steps(self) -> int:
        return max(0, len(self.poses) - 1)


M = TypeVar("M", bound="Measure")


class Measure(ABC):
    uuid: ClassVar[str]
    dependencies: ClassVar[tuple[str, ...]] = ()

    def __init__(self) -> None:
        self.metric: float = 0.0

    @abstractmethod
    def reset(self, track: EpisodeTrack, m: Measurements) -> None: ...

    @abstractmethod
    def update(self, track: EpisodeTrack, m: Measurements) -> None:
        """Called after every new pose (and once more when the episode ends)."""


MEASURES: Registry[Measure] = Registry("measure", Measure)


def _d(p: Pose4D, t: Point2D) -> float:
    return math.hypot(p.x - t.x, p.y - t.y)


@MEASURES.register("distance_to_goal")
class DistanceToGoal(Measure):
    uuid = "distance_to_goal"

    def __init__(self) -> None:
        super().__init__()
        self.history: list[float] = []

    def reset(self, track: EpisodeTrack, m: Measurements) -> None:
        self.history = [_d(p, track.target) for p in track.poses]
        self.metric = self.history[-1] if self.history else math.inf

    def update(self, track: EpisodeTrack, m: Measurements) -> None:
        while len(self.history) < len(track.poses):
            self.history.append(_d(track.poses[len(self.history)], track.target))
        self.metric = self.history[-1]


@MEASURES.register("path_length")
class PathLength(Measure):
    uuid = "path_length"

    def __init__(self) -> None:
        super().__init__()
        self._seen = 0

    def reset(self, track: EpisodeTrack, m: Measurements) -> None:
        self.metric, self._seen = 0.0, 0
        self.update(track, m)

    def update(self, track: EpisodeTrack, m: Measurements) -> None:
        poses = track.poses
        for i in range(max(1, self._seen), len(poses)):
            self.metric += math.hypot(poses[i].x - poses[i - 1].x, poses[i].y - poses[i - 1].y)
        self._seen = len(poses)


@MEASURES.register("oracle_success")
class OracleSuccess(Measure):
    uuid = "oracle_success"
    dependencies = ("distance_to_goal",)

    def reset(self, track: EpisodeTrack, m: Measurements) -> None:
        self.update(track, m)

    def update(self, track: EpisodeTrack, m: Measurements) -> None:
        hist = m.get(DistanceToGoal).history
        self.metric = 1.0 if hist and min(hist) <= track.success_distance else 0.0


@MEASURES.register("success")
class Success(Measure):
    uuid = "success"
    dependencies = ("distance_to_goal",)

    def reset(self, track: EpisodeTrack, m: Measurements) -> None:
        self.update(track, m)

    def update(self, track: EpisodeTrack, m: Measurements) -> None:
        self.metric = 1.0 if track.done and m.get(DistanceToGoal).metric <= track.success_distance else 0.0


@MEASURES.register("spl")
class SPL(Measure):
    uuid = "spl"
    dependencies = ("success", "path_length")

    def reset(self, track: EpisodeTrack, m: Measurements) -> None:
        self.update(track, m)

    def update(self, track: EpisodeTrack, m: Measurements) -> None:
        s = m.get(Success).metric
        lstar = track.reference_length
        length = m.get(PathLength).metric
        self.metric = s if lstar <= 0.0 else s * lstar / max(length, lstar)


DEFAULT_MEASURES = ("distance_to_goal", "path_length", "oracle_success", "success", "spl")


class Measurements:
    """An ordered set of measures with checked dependencies."""

    def __init__(self, names: Sequence[str] = DEFAULT_MEASURES) -> None:
        self._items: dict[str, Measure] = {}
        for name in names:
            cls = MEASURES.get(name)
            missing = [d for d in cls.dependencies if d not in self._items]
            if missing:
                raise ConfigError(f"measure {name!r} needs {', '.join(missing)} listed before it")
            self._items[cls.uuid] = cls()

    def get(self, cls: type[M]) -> M:
        item = self._items.get(cls.uuid)
        if not isinstance(item, cls):
            raise ConfigError(f"measure {cls.uuid!r} is not configured")
        return item

    def reset(self, track: EpisodeTrack) -> None:
        for m in self._items.values():
            m.reset(track, self)

    def update(self, track: EpisodeTrack) -> None:
        for m in self._items.values():
            m.update(track, self)

    def metrics(self, track: EpisodeTrack) -> EpisodeMetrics:
        dist = self.get(DistanceToGoal)
        return EpisodeMetrics(
            ne=dist.metric,
            success=self.get(Success).metric > 0.5,
            oracle_success=self.get(OracleSuccess).metric > 0.5,
            spl=min(1.0, max(0.0, self.get(SPL).metric)),
            path_length=self.get(PathLength).metric,
            reference_length=track.reference_length,
            steps=track.steps,
            stopped=track.stopped,
            done=track.done,
            start_distance=dist.history[0] if dist.history else 0.0,
            distances=[round(d, 3) for d in dist.history],
        )
