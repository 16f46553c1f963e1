"""The model's lifecycle in the reasoner: checked → loading → warm (or failed, with the reason).

``start`` checks the directory at once (a bad one raises :class:`HfModelError`); then, in a worker
thread so ``/live`` answers meanwhile, it checks the device (``hf_device=cuda`` without CUDA:
failed, the reason shown by ``/health``), loads the model and warms up. ``readiness`` is None only once warm-up
(one constrained generation with an image) is done. ``generate`` goes through the batcher.
"""

from __future__ import annotations

import asyncio
import base64
import io
import logging
import time
from collections.abc import Sequence
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from services.reasoner.hf.batcher import Batcher
from services.reasoner.hf.chat import GenJob, GenResult
from services.reasoner.hf.grammar import Limits, decoding_schema
from services.reasoner.hf.model import HfModelError, ModelInfo, inspect_model_dir, load_model, pick_device
from services.reasoner.llm.replies import ChainReply, DecisionReply, ParseReply, PlanReply
from services.reasoner.metrics import ReasonerMetrics
from shared.settings import ReasonerSettings

if TYPE_CHECKING:
    from services.reasoner.hf.engine import HfEngine

log = logging.getLogger("geonav.reasoner.hf")

REPLIES = (DecisionReply, PlanReply, ChainReply, ParseReply)


class State(StrEnum):
    IDLE = "idle"
    LOADING = "loading"
    READY = "ready"
    FAILED = "failed"


def _warmup_png() -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (64, 64), (40, 120, 40)).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


class HfRuntime:
    def __init__(self, settings: ReasonerSettings, metrics: ReasonerMetrics) -> None:
        self.settings = settings
        self.metrics = metrics
        self.state = State.IDLE
        self.reason: str | None = "not started"
        self.info: ModelInfo | None = None
        self.device: str | None = None
        self.engine: HfEngine | None = None
        self.warmup_s: float | None = None
        self._ready = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self.batcher: Batcher[GenJob, GenResult] = Batcher(
            self._run,
            max_batch=settings.hf_max_batch,
            max_wait_s=settings.hf_batch_wait_ms / 1000.0,
            on_batch=metrics.hf_batch.observe,
        )

    def limits(self, number_range: tuple[int, int] | None = None) -> Limits:
        s = self.settings
        if number_range is None:
            return Limits(s.hf_max_text_chars, s.hf_max_items)
        return Limits(s.hf_max_text_chars, s.hf_max_items, number_range)

    def readiness(self) -> str | None:
        return None if self.state is State.READY else f"{self.state.value}: {self.reason}"

    def start(self) -> None:
        """Check the directory and device now; load and warm up in the background (idempotent)."""
        if self.state is not State.IDLE:
            return
        try:
            self.info = inspect_model_dir(self.settings.hf_model_dir)
        except HfModelError as exc:
            self._fail(exc.message)
            raise
        self.state, self.reason = State.LOADING, f"loading {self.info.path}"
        self._task = asyncio.get_running_loop().create_task(self._load(), name="hf-load")

    def _fail(self, reason: str) -> None:
        self.state, self.reason = State.FAILED, reason
        self._ready.set()
        log.error("hf backend unusable: %s", reason)

    async def _load(self) -> None:
        try:
            self.device, why = await asyncio.to_thread(pick_device, self.settings.hf_device)
            if why is not None:
                self._fail(why)
                return
            self.reason = f"loading {self.info.path if self.info else None} on {self.device}"
            await asyncio.to_thread(self._load_sync)
        except HfModelError as exc:
            self._fail(exc.message)
        except Exception as exc:  # any load/warm-up failure leaves the backend failed, with the reason
            self._fail(f"load or warm-up failed: {type(exc).__name__}: {exc}"[:500])
        else:
            self.state, self.reason = State.READY, None
            self._ready.set()
            log.info(
                "hf backend warm (%s on %s, warm-up %.2f s)",
                self.info.path if self.info else None,
                self.device,
                self.warmup_s or 0.0,
            )

    def _load_sync(self) -> None:
        import torch

        from services.reasoner.hf.engine import HfEngine

        assert self.info is not None and self.device is not None
        s = self.settings
        if s.hf_threads:
            torch.set_num_threads(s.hf_threads)
        loaded = load_model(self.info, self.device, s.hf_dtype)
        engine = HfEngine(loaded, max_new_tokens=s.hf_max_new_tokens, temperature=s.llm_temperature)
        started = time.perf_counter()
        for reply in REPLIES:  # compile the fixed grammars once
            engine.grammars.get(decoding_schema(reply, self.limits()))
        if s.hf_warmup:
            self.reason = "warming up"
            png = _warmup_png()
            messages: list[dict[str, Any]] = [
                {"role": "system", "content": "Answer with JSON."},
                {
                    "role": "user",
                    "content": [
                        {"type": "text", "text": "warm-up"},
                        {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{png}"}},
                    ],
                },
            ]
            schema = decoding_schema(DecisionReply, self.limits()) if s.hf_constrained else None
            engine.generate([engine.render(messages, schema)], max_new_tokens=8)
        self.warmup_s = time.perf_counter() - started
        self.engine = engine

    async def wait_ready(self, timeout: float) -> bool:
        if self.state is State.IDLE:
            return False
        try:
            await asyncio.wait_for(asyncio.shield(self._ready.wait()), timeout)
        except TimeoutError:
            return False
        return self.state is State.READY

    def _run(self, jobs: Sequence[GenJob]) -> list[GenResult]:
        assert self.engine is not None
        results = self.engine.generate(jobs)
        if results:
            self.metrics.hf_generate.observe(results[0].seconds)
        return results

    async def render(self, messages: list[dict[str, Any]], schema: dict[str, Any] | None) -> GenJob:
        assert self.engine is not None
        return await asyncio.to_thread(self.engine.render, messages, schema)

    async def generate(self, job: GenJob) -> GenResult:
        return await self.batcher.submit(job)

    def status(self) -> dict[str, Any]:
        return {
            "state": self.state.value,
            "reason": self.reason,
            "model_dir": str(self.info.path) if self.info else self.settings.hf_model_dir,
            "model_type": self.info.model_type if self.info else None,
            "device": self.device,
            "dtype": str(self.engine.loaded.dtype) if self.engine else None,
            "constrained": self.settings.hf_constrained,
            "max_batch": self.settings.hf_max_batch,
            "warmup_s": self.warmup_s,
        }

    async def aclose(self) -> None:
        await self.batcher.aclose()
        if self._task is not None and not self._task.done():
            self._task.cancel()
