"""The simulator as one in-process object: maps, episodes, steps. HTTP and Zenoh both call it.

It owns the dataset and the live episodes (at most ``max_episodes``; when full, the oldest finished
ones are dropped first, and a new episode is refused with 429 when none has finished).

With a shared log (:class:`~services.simulator.durable.SimLog`, simulator replicas on one
PostgreSQL) an episode is this replica's only while it holds the episode's lease: every create and
action is logged under the lease before it takes effect, and an episode this replica does not hold
(created elsewhere, or taken over from a replica that died) is re-created from its log and its
actions re-applied when it is first asked for, if its lease is free.
"""

from __future__ import annotations

import logging
import uuid
from collections import OrderedDict
from functools import lru_cache
from typing import TYPE_CHECKING

import cv2

from services.simulator.dynamics import Geofence
from services.simulator.episode import SimEpisode, Task
from services.simulator.render import Renderer
from services.simulator.world import Dataset, World
from shared import runtoken
from shared.errors import Conflict, InvalidInput, NotFound, TooManyRequests, Unauthorized
from shared.geometry import Point2D, Pose4D
from shared.pglease import NotOwner
from shared.schemas.actions import Action
from shared.schemas.episode import (
    DatasetEpisodeInfo,
    EpisodeList,
    MapInfo,
    MapList,
    SimEpisodeCheck,
    SimEpisodeCreate,
    StepResult,
)
from shared.schemas.priors import BoundsModel, GeoPriors
from shared.schemas.vocab import Difficulty, Split

if TYPE_CHECKING:  # psycopg only where a database is configured
    from services.simulator.durable import SimLog

log = logging.getLogger("geonav.simulator.core")

FRAME_URL = "/v1/episodes/{id}/frame"


class RunRefused(Unauthorized):
    """A call without the episode's run token (401 ``unauthorized``); ``reason`` labels the metric."""

    def __init__(self, message: str, reason: runtoken.Refusal) -> None:
        super().__init__(message)
        self.reason = reason


class Simulator:
    def __init__(
        self,
        dataset: Dataset,
        *,
        max_episodes: int = 1000,
        frame_noise_sigma: float = 0.0,
        durable: SimLog | None = None,
    ) -> None:
        self.frame_noise_sigma = frame_noise_sigma
        self.durable = durable
        self.dataset = dataset
        self.max_episodes = max_episodes
        self._episodes: OrderedDict[str, SimEpisode] = OrderedDict()
        self._priors: dict[str, GeoPriors] = {}
        self._renderers: dict[tuple[str, int], Renderer] = {}
        self.steps_total = 0

    # --- maps ----------------------------------------------------------------------------

    def world(self, map_name: str) -> World:
        return self.dataset.world(map_name)

    def maps(self) -> MapList:
        items = []
        for name in self.dataset.map_names():
            w = self.dataset.world(name)
            counts: dict[str, int] = {}
            for e in self.dataset.episodes(map_name=name):
                counts[e.split.value] = counts.get(e.split.value, 0) + 1
            items.append(
                MapInfo(
                    name=name,
                    bounds=BoundsModel.of(w.bounds),
                    ground_level=w.ground_level,
                    mpp=w.mpp,
                    landmarks=len(w.landmarks),
                    episodes=counts,
                )
            )
        return MapList(dataset=self.dataset.kind, maps=items)

    def map_episodes(
        self,
        map_name: str,
        split: Split | None = None,
        difficulty: Difficulty | None = None,
        limit: int = 1000,
        offset: int = 0,
    ) -> EpisodeList:
        self.world(map_name)  # 404 for an unknown map
        eps = self.dataset.episodes(map_name=map_name, split=split, difficulty=difficulty)
        page = eps[offset : offset + limit]
        return EpisodeList(
            map_name=map_name,
            total=len(eps),
            items=[
                DatasetEpisodeInfo(
                    id=e.episode_id,
                    map_name=e.map_name,
                    split=e.split,
                    difficulty=e.difficulty,
                    instruction=e.instruction,
                    start_pose=e.start_pose,
                    reference_length_m=e.reference_length_m,
                )
                for e in page
            ],
        )

    def priors(self, map_name: str) -> GeoPriors:
        p = self._priors.get(map_name)
        if p is None:
            p = self.world(map_name).priors()
            self._priors[map_name] = p
        return p

    def orthophoto_png(self, map_name: str) -> bytes:
        return _png(self.world(map_name))

    # --- episodes ------------------------------------------------------------------------

    def _task(self, req: SimEpisodeCreate) -> Task:
        if req.dataset_episode is not None:
            e = self.dataset.episode(req.dataset_episode)
            start = e.start_pose
            return Task(
                map_name=e.map_name,
                instruction=e.instruction,
                start_pose=start,
                target=e.target_position,
                reference_length_m=e.reference_length_m,
                dataset_episode=e.episode_id,
                split=e.split,
                difficulty=e.difficulty,
            )
        assert req.custom is not None
        c = req.custom
        self.world(c.map_name)
        return Task(
            map_name=c.map_name,
            instruction=c.instruction,
            start_pose=Pose4D(*c.start_pose),
            target=Point2D(*c.target_position) if c.target_position is not None else None,
            reference_length_m=c.reference_length_m,
        )

    def _plan(self, req: SimEpisodeCreate) -> tuple[Task, World, Geofence]:
        """The task, its world and fence, the start pose checked against the fence (create and check
        share this, so a check never passes what create refuses)."""
        task = self._task(req)
        world = self.world(task.map_name)
        if req.altitude_m is not None:
            s = task.start_pose
            task = Task(**{**task.__dict__, "start_pose": Pose4D(s.x, s.y, world.ground_level + req.altitude_m, s.yaw)})
        fence = Geofence(world.bounds, world.ground_level)
        fence.check(task.start_pose, "start pose")
        return task, world, fence

    def check(self, req: SimEpisodeCreate) -> SimEpisodeCheck:
        """What :meth:`create` would start from, without creating anything: NotFound for an unknown
        map or dataset episode, InvalidInput for a start outside the map or the altitude band."""
        task, world, fence = self._plan(req)
        return SimEpisodeCheck(
            map_name=world.name,
            start_pose=task.start_pose,
            ground_level=world.ground_level,
            min_altitude_m=fence.min_altitude_m,
            max_altitude_m=fence.max_altitude_m,
        )

    def create(self, req: SimEpisodeCreate) -> SimEpisode:
        eid = req.episode_id or f"sim-{uuid.uuid4().hex[:12]}"
        if eid in self._episodes:
            raise Conflict(f"episode {eid} already exists")
        self._plan(req)  # refused before anything is logged
        self._make_room()
        if self.durable is not None:
            self.durable.begin(eid, req.model_copy(update={"episode_id": eid}).model_dump_json())
        ep = self._build(eid, req)
        log.info("episode %s on %s (%s)", eid, ep.task.map_name, ep.task.dataset_episode or "custom")
        return ep

    def _build(self, eid: str, req: SimEpisodeCreate) -> SimEpisode:
        task, world, _ = self._plan(req)
        renderer = self._renderers.get((world.name, req.image_size))
        if renderer is None:
            renderer = self._renderers[(world.name, req.image_size)] = Renderer(
                world, req.image_size, noise_sigma=self.frame_noise_sigma
            )
        ep = SimEpisode(
            eid,
            world,
            task,
            image_size=req.image_size,
            max_steps=req.max_steps,
            gps_noise_m=req.gps_noise_m,
            seed=req.seed,
            renderer=renderer,
            run_token=req.run_token,
        )
        self._episodes[eid] = ep
        return ep

    def _make_room(self) -> None:
        if len(self._episodes) < self.max_episodes:
            return
        for eid, ep in list(self._episodes.items()):
            if ep.done:
                del self._episodes[eid]
                if len(self._episodes) < self.max_episodes:
                    return
        raise TooManyRequests(f"the simulator already runs {self.max_episodes} unfinished episodes", retry_after=5.0)

    def get(self, episode_id: str) -> SimEpisode:
        if self.durable is not None:
            return self._owned(episode_id, self.durable)
        try:
            return self._episodes[episode_id]
        except KeyError:
            raise NotFound(f"unknown episode {episode_id[:128]!r}") from None

    def _owned(self, episode_id: str, durable: SimLog) -> SimEpisode:
        """The episode while this replica holds its lease (NotOwner when another does), rebuilt from
        the log when it was not held without a break until now."""
        ep = self._episodes.get(episode_id)
        if ep is not None and durable.holds(episode_id):
            return ep
        if not durable.logged(episode_id):
            self._episodes.pop(episode_id, None)
            raise NotFound(f"unknown episode {episode_id[:128]!r}")
        fresh = durable.acquire(episode_id)
        if ep is not None and not fresh:
            return ep
        self._episodes.pop(episode_id, None)
        logged = durable.load(episode_id)
        if logged is None:
            durable.forget(episode_id)
            raise NotFound(f"unknown episode {episode_id[:128]!r}")
        body, actions = logged
        ep = self._build(episode_id, SimEpisodeCreate.model_validate_json(body))
        for action in actions:
            ep.apply(Action(action))
        log.info("episode %s taken on at step %d (%d actions replayed)", episode_id, ep.step, len(actions))
        return ep

    def lost(self, episode_ids: list[str]) -> None:
        """Episodes another replica took over: forget them (a later ask takes them back, rebuilt)."""
        for episode_id in episode_ids:
            self._episodes.pop(episode_id, None)

    def authorize(self, episode_id: str, run_token: str | None, what: str) -> SimEpisode:
        """The episode, if the call carries its run token; :class:`Unauthorized` (naming what is
        wrong, never the token) before anything happens otherwise."""
        ep = self.get(episode_id)
        why = runtoken.refusal(ep.run_token, run_token)
        if why is not None:
            said = "carries no run token" if why == "no_token" else "carries another run's token"
            raise RunRefused(f"{what} of episode {ep.id} refused: the call {said}", why)
        return ep

    def step(
        self, episode_id: str, action: Action | str, expect_step: int | None = None, run_token: str | None = None
    ) -> StepResult:
        """Apply one action. With ``expect_step`` (the step the action produces) a retry of a call
        whose reply was lost (a router restart) is answered with the current result instead of
        moving the UAV a second time; any other mismatch is a 409. A call without the episode's run
        token is refused before the action is even read (the UAV never moves)."""
        ep = self.authorize(episode_id, run_token, "a step")
        try:
            act = Action(action)
        except ValueError:
            raise InvalidInput(
                f"unknown action {str(action)[:40]!r} (one of {', '.join(a.value for a in Action)})"
            ) from None
        if expect_step is not None:
            if ep.step == expect_step:
                return ep.result(FRAME_URL.format(id=ep.id))
            if ep.step != expect_step - 1:
                raise Conflict(f"episode {ep.id} is at step {ep.step}; a call for step {expect_step} does not fit")
        if self.durable is not None and not ep.done:  # logged before it takes effect (replayed as is)
            try:
                self.durable.append(ep.id, ep.step + 1, act.value)
            except NotOwner:  # taken over since this replica last renewed: the UAV did not move here
                self.durable.forget(ep.id)
                self.lost([ep.id])
                raise
        ep.apply(act)
        self.steps_total += 1
        return ep.result(FRAME_URL.format(id=ep.id))

    def delete(self, episode_id: str) -> None:
        self.get(episode_id)
        if self.durable is not None:
            self.durable.delete(episode_id)
        del self._episodes[episode_id]

    def live(self) -> int:
        return sum(1 for e in self._episodes.values() if not e.done)

    def count(self) -> int:
        return len(self._episodes)


@lru_cache(maxsize=4)
def _png(world: World) -> bytes:
    bgr = cv2.cvtColor(world.raster(), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise InvalidInput(f"could not encode the orthophoto of {world.name}")
    return bytes(buf.tobytes())
