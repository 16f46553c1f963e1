"""Reasoner backends: the four answers (parse, plan, decide, op chain), registered by name."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import httpx

from services.reasoner.episodes import EpisodeStore
from services.reasoner.metrics import ReasonerMetrics
from services.reasoner.parsing import InstructionParser, KnownLandmark, ParseDetail
from services.reasoner.policies.regions import is_road
from shared.registry import Registry
from shared.schemas.decision import Decision, DecisionRequest, OpChainReply, OpChainRequest
from shared.schemas.instruction import ParsedInstruction, ParseRequest
from shared.schemas.plan import Plan, PlanRequest
from shared.schemas.priors import Landmark
from shared.settings import ReasonerSettings


@dataclass(frozen=True)
class BackendDeps:
    settings: ReasonerSettings
    parser: InstructionParser
    episodes: EpisodeStore
    metrics: ReasonerMetrics
    transport: httpx.AsyncBaseTransport | None = None  # the LLM's (tests)


def known(landmarks: list[Landmark]) -> list[KnownLandmark]:
    return [KnownLandmark(lm.name, is_road(lm)) for lm in landmarks]


class ReasonerBackend(ABC):
    name = ""

    def __init__(self, deps: BackendDeps) -> None:
        self.deps = deps

    def detail(self, instruction: str, landmarks: list[Landmark]) -> ParseDetail:
        return self.deps.parser.parse(instruction, known(landmarks))

    @abstractmethod
    async def parse(self, req: ParseRequest) -> ParsedInstruction: ...

    @abstractmethod
    async def plan(self, req: PlanRequest) -> Plan: ...

    @abstractmethod
    async def decide(self, req: DecisionRequest) -> Decision: ...

    @abstractmethod
    async def opchain(self, req: OpChainRequest) -> OpChainReply: ...

    async def start(self) -> None:
        """Called once at start-up for the default backend (load and warm up; raise ConfigError if unusable)."""
        return None

    async def aclose(self) -> None:
        return None

    def readiness(self) -> str | None:
        return None


BACKENDS: Registry[ReasonerBackend] = Registry("reasoner backend", ReasonerBackend)
