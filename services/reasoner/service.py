"""The reasoner as the routes see it: backend choice per request, metrics, per-episode usage."""

from __future__ import annotations

import time
from typing import Any

import httpx
from prometheus_client import CollectorRegistry

from services.reasoner.backends import BACKENDS, BackendDeps, ReasonerBackend
from services.reasoner.backends.hf import HfBackend
from services.reasoner.backends.llm import LlmBackend
from services.reasoner.episodes import EpisodeStore
from services.reasoner.metrics import ReasonerMetrics
from services.reasoner.parsing import InstructionParser
from services.reasoner.semantic import shared_classifier
from shared.errors import ConfigError, InvalidInput
from shared.schemas.decision import Decision, DecisionRequest, OpChainReply, OpChainRequest, TokenUsage
from shared.schemas.instruction import ParsedInstruction, ParseRequest
from shared.schemas.plan import Plan, PlanRequest
from shared.settings import ReasonerSettings


class Reasoner:
    def __init__(
        self,
        settings: ReasonerSettings,
        registry: CollectorRegistry,
        *,
        transport: httpx.AsyncBaseTransport | None = None,
    ) -> None:
        self.settings = settings
        BACKENDS.get(settings.backend)  # an unknown default backend is a start-up error
        semantic = shared_classifier(settings.semantic_min_similarity) if settings.semantic_classes else None
        self.deps = BackendDeps(
            settings=settings,
            parser=InstructionParser(semantic),
            episodes=EpisodeStore(settings.episodes_kept),
            metrics=ReasonerMetrics(registry),
            transport=transport,
        )
        self._backends: dict[str, ReasonerBackend] = {}

    def backend(self, name: str | None) -> ReasonerBackend:
        key = name or self.settings.backend
        if key not in self._backends:
            try:
                cls = BACKENDS.get(key)
            except ConfigError as exc:
                raise InvalidInput(exc.message) from None
            self._backends[key] = cls(self.deps)
        return self._backends[key]

    async def parse(self, req: ParseRequest) -> ParsedInstruction:
        b = self.backend(req.backend)
        out = await b.parse(req)
        self.deps.metrics.answers.labels("parse", b.name).inc()
        return out

    async def plan(self, req: PlanRequest) -> Plan:
        out = await self.backend(req.backend).plan(req)
        self.deps.metrics.answers.labels("plan", out.backend).inc()
        return out

    async def decide(self, req: DecisionRequest) -> Decision:
        started = time.perf_counter()
        out = await self.backend(req.backend).decide(req)
        self.deps.metrics.latency.labels(req.stage.value, out.backend).observe(time.perf_counter() - started)
        self.deps.metrics.answers.labels("decide", out.backend).inc()
        return out

    async def opchain(self, req: OpChainRequest) -> OpChainReply:
        out = await self.backend(req.backend).opchain(req)
        self.deps.metrics.answers.labels("opchain", out.backend).inc()
        return out

    def usage(self, episode_id: str) -> TokenUsage:
        state = self.deps.episodes.peek(episode_id)
        return state.usage.model_copy() if state is not None else TokenUsage()

    def status(self) -> dict[str, Any]:
        llm = self.backend("llm")
        assert isinstance(llm, LlmBackend)
        semantic = self.deps.parser.semantic
        return {
            "default": self.settings.backend,
            "backends": BACKENDS.names(),
            "llm": llm.status(),
            **({"hf": hf.status()} if isinstance(hf := self._backends.get("hf"), HfBackend) else {}),
            "semantic_classes": {
                "enabled": semantic is not None,
                "loaded": bool(semantic and semantic.loaded),
                "failure": semantic.failure if semantic else None,
            },
            "prompt_version": self.settings.prompt_version,
        }

    async def start(self) -> None:
        """Start the default backend (the hf backend checks its model and starts loading it)."""
        await self.backend(None).start()

    def readiness(self) -> str | None:
        """The default backend's reason for not being ready (``/health``), None when ready."""
        return self.backend(None).readiness()

    async def aclose(self) -> None:
        for b in self._backends.values():
            await b.aclose()
