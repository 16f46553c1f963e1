"""``GeoNavEnv``: the simulator as a Gymnasium environment (for learning agents and offline tests).

- observation: ``{"rgb": N×N×3 uint8, "pose": [x, y, z, yaw] float64}`` (the reported pose);
- action: ``Discrete(13)`` indexing :data:`ACTIONS` (the order of :class:`~shared.schemas.actions.Action`);
- reward: the decrease of the 2D distance to the goal this step (metres), plus ``success_reward``
  when the episode ends successfully;
- ``terminated`` on STOP, ``truncated`` at the step limit (habitat/Gymnasium semantics);
- ``reset(seed=..., options={"episode_id": ...})``: the episode is the given one or drawn with the
  environment's seeded generator, so two resets with the same seed give the same observation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from services.simulator.episode import SimEpisode, Task
from services.simulator.world import Dataset
from shared.errors import InvalidInput, NotFound
from shared.schemas.actions import Action

ACTIONS: tuple[Action, ...] = tuple(Action)
POSE_LIMIT = 1e7  # metres; finite so the space can be sampled (yaw is wrapped to [−π, π))
Obs = dict[str, Any]


class GeoNavEnv(gym.Env[Obs, np.int64]):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (Gymnasium declares it so)

    def __init__(
        self,
        dataset: Dataset,
        *,
        episode_ids: Sequence[str] | None = None,
        image_size: int = 256,
        max_steps: int = 200,
        gps_noise_m: float = 0.0,
        success_reward: float = 10.0,
        render_mode: str | None = None,
    ) -> None:
        self.dataset = dataset
        self.episode_ids = list(episode_ids) if episode_ids is not None else [e.episode_id for e in dataset.episodes()]
        if not self.episode_ids:
            raise InvalidInput("GeoNavEnv needs at least one episode")
        self.image_size = image_size
        self.max_steps = max_steps
        self.gps_noise_m = gps_noise_m
        self.success_reward = success_reward
        self.render_mode = render_mode
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (image_size, image_size, 3), np.uint8),
                "pose": spaces.Box(
                    np.array([-POSE_LIMIT, -POSE_LIMIT, -POSE_LIMIT, -4.0]),
                    np.array([POSE_LIMIT, POSE_LIMIT, POSE_LIMIT, 4.0]),
                    (4,),
                    np.float64,
                ),
            }
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._ep: SimEpisode | None = None

    def _obs(self) -> Obs:
        assert self._ep is not None
        return {"rgb": self._ep.frame().copy(), "pose": np.asarray(self._ep.reported, dtype=np.float64)}

    def _info(self) -> dict[str, Any]:
        assert self._ep is not None
        return {
            "episode_id": self._ep.task.dataset_episode,
            "step": self._ep.step,
            "fenced": self._ep.fenced,
            "distance_to_goal": self._ep.distance_to_goal(),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        super().reset(seed=seed)
        wanted = (options or {}).get("episode_id")
        if wanted is None:
            wanted = self.episode_ids[int(self.np_random.integers(len(self.episode_ids)))]
        try:
            e = self.dataset.episode(str(wanted))
        except NotFound:
            raise InvalidInput(f"unknown episode {wanted!r}") from None
        task = Task(
            map_name=e.map_name,
            instruction=e.instruction,
            start_pose=e.start_pose,
            target=e.target_position,
            reference_length_m=e.reference_length_m,
            dataset_episode=e.episode_id,
            split=e.split,
            difficulty=e.difficulty,
        )
        self._ep = SimEpisode(
            e.episode_id,
            self.dataset.world(e.map_name),
            task,
            image_size=self.image_size,
            max_steps=self.max_steps,
            gps_noise_m=self.gps_noise_m,
            seed=int(self.np_random.integers(2**31 - 1)),
        )
        info = self._info()
        info["instruction"] = e.instruction
        return self._obs(), info

    def step(self, action: np.int64 | int) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        if self._ep is None:
            raise InvalidInput("call reset() before step()")
        if not self.action_space.contains(np.int64(action)):
            raise InvalidInput(f"action must be an integer in 0..{len(ACTIONS) - 1}, got {action!r}")
        before = self._ep.distance_to_goal() or 0.0
        self._ep.apply(ACTIONS[int(action)])
        after = self._ep.distance_to_goal() or 0.0
        reward = before - after
        terminated = self._ep.stopped
        truncated = self._ep.done and not self._ep.stopped
        info = self._info()
        if self._ep.done:
            metrics = self._ep.metrics()
            info["metrics"] = metrics.json_dict()
            if metrics.success:
                reward += self.success_reward
        return self._obs(), float(reward), terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode != "rgb_array" or self._ep is None:
            return None
        return self._ep.frame().copy()
