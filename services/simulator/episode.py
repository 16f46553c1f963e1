"""A running episode: true pose, step counter, geofence, GPS noise, frame and measures.

The true pose drives the camera and the measures; the *reported* pose (true x, y plus Gaussian
GPS noise of σ metres, seeded by the episode seed; off by default) is what the agent is told in the
step result and the observation header. The frame of the current step is rendered once and kept
until the next step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.simulator.dynamics import Geofence, apply_action
from services.simulator.measures import DistanceToGoal, EpisodeTrack, Measurements
from services.simulator.render import Frame, Renderer
from services.simulator.teacher import reference_length
from services.simulator.world import World
from shared.errors import Conflict
from shared.geometry import Point2D, Pose4D
from shared.schemas.actions import Action
from shared.schemas.episode import EpisodeMetrics, EvalInfo, SimEpisodeInfo, StepResult
from shared.schemas.observation import FrameEncoding, ObservationHeader
from shared.schemas.priors import GeoPriors
from shared.schemas.vocab import Difficulty, Split


@dataclass(frozen=True)
class Task:
    """What an episode is about: where it starts, what the text says, where the goal is (if known)."""

    map_name: str
    instruction: str
    start_pose: Pose4D
    target: Point2D | None = None
    reference_length_m: float | None = None
    dataset_episode: str | None = None
    split: Split | None = None
    difficulty: Difficulty | None = None


class SimEpisode:
    def __init__(
        self,
        episode_id: str,
        world: World,
        task: Task,
        *,
        image_size: int = 512,
        max_steps: int = 200,
        gps_noise_m: float = 0.0,
        seed: int = 0,
        fence: Geofence | None = None,
        renderer: Renderer | None = None,
        run_token: str | None = None,
    ) -> None:
        self.id = episode_id
        # The orchestrator's token for this run: step and republish calls must carry it, and the
        # observations do. Kept with the episode only: the simulator keeps no episode across a
        # restart, so there is nothing of it to persist.
        self.run_token = run_token
        self.world = world
        self.task = task
        self.image_size = image_size
        self.max_steps = max_steps
        self.gps_noise_m = gps_noise_m
        self.fence = fence or Geofence(world.bounds, world.ground_level)
        self.fence.check(task.start_pose, "start pose")
        self.pose = task.start_pose
        self.step = 0
        self.done = False
        self.stopped = False
        self.fenced = False
        self.seq = 0  # observations published (republishes included)
        self.attempt = 0  # republishes of the current step
        self._rng = np.random.default_rng(seed)
        self.seed = seed
        self.reported = self._noisy(self.pose)
        if renderer is not None and (renderer.world is not world or renderer.image_size != image_size):
            raise ValueError("a shared renderer must be of the episode's world and image size")
        # Episodes of one world and size share a renderer: memory stays bounded by maps × sizes, not episodes.
        self.renderer = renderer or Renderer(world, image_size)
        self.track: EpisodeTrack | None = None
        self.measures: Measurements | None = None
        if task.target is not None:
            lstar = task.reference_length_m
            if lstar is None:
                lstar = reference_length(task.start_pose.xy, task.target)
            self.track = EpisodeTrack(task.target, lstar, [self.pose])
            self.measures = Measurements()
            self.measures.reset(self.track)

    def _noisy(self, pose: Pose4D) -> Pose4D:
        if self.gps_noise_m <= 0.0:
            return pose
        dx, dy = self._rng.normal(0.0, self.gps_noise_m, size=2)
        return Pose4D(pose.x + float(dx), pose.y + float(dy), pose.z, pose.yaw)

    # --- dynamics ----------------------------------------------------------------------------

    def apply(self, action: Action) -> None:
        """One action; :class:`Conflict` once the episode is over."""
        if self.done:
            raise Conflict(f"episode {self.id} is finished ({'stopped' if self.stopped else 'step limit'})")
        self.pose, self.fenced = apply_action(self.pose, action, self.fence)
        self.step += 1
        self.attempt = 0
        if action is Action.STOP:
            self.done = self.stopped = True
        elif self.step >= self.max_steps:
            self.done = True
        self.reported = self._noisy(self.pose)
        if self.track is not None and self.measures is not None:
            self.track.poses.append(self.pose)
            self.track.done, self.track.stopped = self.done, self.stopped
            self.measures.update(self.track)

    # --- views -------------------------------------------------------------------------------

    def frame(self) -> Frame:
        """The current frame, rendered when the shared buffer holds anything else (valid until the next render)."""
        key = (self.id, self.step)
        if self.renderer.key != key:
            self.renderer.render(self.pose, key, noise=(self.seed, self.step))
        return self.renderer.frame

    def distance_to_goal(self) -> float | None:
        if self.measures is None:
            return None
        return self.measures.get(DistanceToGoal).metric

    def result(self, frame_url: str = "") -> StepResult:
        return StepResult(
            episode_id=self.id,
            step=self.step,
            pose=self.reported,
            done=self.done,
            fenced=self.fenced,
            stopped=self.stopped,
            frame_url=frame_url,
            evaluation=EvalInfo(distance_to_goal=self.distance_to_goal()),
        )

    def header(self, encoding: FrameEncoding) -> ObservationHeader:
        return ObservationHeader(
            episode_id=self.id,
            step=self.step,
            pose=self.reported,
            ground_level=self.world.ground_level,
            image_size=self.image_size,
            encoding=encoding,
            fenced=self.fenced,
            done=self.done,
            map_name=self.world.name,
        )

    def info(self, priors: GeoPriors) -> SimEpisodeInfo:
        t = self.task
        return SimEpisodeInfo(
            episode_id=self.id,
            dataset_episode=t.dataset_episode,
            map_name=t.map_name,
            instruction=t.instruction,
            start_pose=t.start_pose,
            ground_level=self.world.ground_level,
            image_size=self.image_size,
            max_steps=self.max_steps,
            difficulty=t.difficulty,
            split=t.split,
            priors=priors,
        )

    def metrics(self) -> EpisodeMetrics:
        if self.track is None or self.measures is None:
            raise Conflict(f"episode {self.id} has no target position, so it has no metrics")
        return self.measures.metrics(self.track)
