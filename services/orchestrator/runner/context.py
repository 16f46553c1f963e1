"""What one running episode knows: its request, the agent-visible episode info, pose, step, usage."""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from shapely.geometry import Point, Polygon

from services.orchestrator.backends import Backends
from shared.geometry import Bounds, Pose4D
from shared.schemas import Ablation, Decision, EpisodeRequest, GeoPriors, Landmark, SimEpisodeInfo, Strategy
from shared.settings import OrchestratorSettings

Emit = Callable[[str, dict[str, Any]], None]


@dataclass
class Usage:
    calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    fallbacks: int = 0

    def add(self, decision: Decision) -> None:
        self.calls += decision.usage.calls
        self.prompt_tokens += decision.usage.prompt_tokens
        self.completion_tokens += decision.usage.completion_tokens
        if decision.fallback:
            self.fallbacks += 1

    def as_dict(self) -> dict[str, int]:
        return {
            "calls": self.calls,
            "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens,
            "fallbacks": self.fallbacks,
        }


@dataclass
class EpisodeContext:
    episode_id: str
    request: EpisodeRequest
    info: SimEpisodeInfo
    priors: GeoPriors
    backends: Backends
    settings: OrchestratorSettings
    emit: Emit
    pose: Pose4D
    step: int = 0
    done: bool = False
    stage: Strategy | None = None
    usage: Usage = field(default_factory=Usage)
    rng: random.Random = field(default_factory=random.Random)
    stage_progress: list[dict[str, Any]] = field(default_factory=list)

    @property
    def bounds(self) -> Bounds:
        return self.priors.bounds.to_bounds()

    @property
    def ground_level(self) -> float:
        return self.info.ground_level

    @property
    def max_steps(self) -> int:
        return min(self.request.max_steps, self.info.max_steps)

    @property
    def steps_left(self) -> int:
        return self.max_steps - self.step

    def has(self, ablation: Ablation) -> bool:
        return ablation in self.request.ablations

    def landmark(self, name: str | None) -> Landmark | None:
        return self.priors.by_name(name) if name else None

    def distance_to(self, landmark: Landmark) -> float:
        """2D distance from the UAV to the landmark region (0 inside it)."""
        return float(Polygon(landmark.polygon).distance(Point(self.pose.x, self.pose.y)))

    def distance_to_centroid(self, landmark: Landmark) -> float:
        c = landmark.center
        return math.hypot(c.x - self.pose.x, c.y - self.pose.y)
