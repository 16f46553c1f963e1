"""The hf backend: the ``llm`` backend's prompts, validation and fallback, answered by a local model.

The model (``GEONAV_REASONER_HF_MODEL_DIR``: a ``from_pretrained`` directory of an
image-text-to-text chat model such as LLaVA or Qwen2-VL) runs in this process through
transformers; see :mod:`services.reasoner.hf`. Only the chat client differs from the ``llm``
backend: the messages, reply models, domain checks (waypoint on the map, plan in stage order,
chains that bind) and the offline fallback are the ``llm`` backend's own. Replies are decoded
under their JSON schema (xgrammar), with a decision's numbers bounded to the map.
"""

from __future__ import annotations

from typing import Any

from services.reasoner.backends.base import BACKENDS, BackendDeps
from services.reasoner.backends.llm import LlmBackend
from services.reasoner.hf.client import NUMBER_RANGE, HfChatClient
from services.reasoner.hf.grammar import waypoint_range
from services.reasoner.hf.runtime import HfRuntime
from shared.schemas.decision import Decision, DecisionRequest


@BACKENDS.register("hf")
class HfBackend(LlmBackend):
    name = "hf"

    def __init__(self, deps: BackendDeps) -> None:
        super().__init__(deps)
        if self.client is not None:  # the llm backend's HTTP client, built when a base URL is set
            self._http = self.client
        self.runtime = HfRuntime(deps.settings, deps.metrics)
        self.client = HfChatClient(
            deps.settings, self.runtime, on_call=lambda outcome: deps.metrics.llm_calls.labels(outcome).inc()
        )

    async def start(self) -> None:
        """Check the model directory (raises ``HfModelError``) and start loading and warm-up."""
        self.runtime.start()

    def readiness(self) -> str | None:
        return self.runtime.readiness()

    def status(self) -> dict[str, Any]:
        return {"configured": bool(self.deps.settings.hf_model_dir), **self.runtime.status()}

    async def aclose(self) -> None:
        await self.runtime.aclose()
        http = getattr(self, "_http", None)
        if http is not None:
            await http.aclose()

    async def decide(self, req: DecisionRequest) -> Decision:
        b = req.map_bounds
        lo, hi = waypoint_range(b.x_min, b.y_min, b.x_max, b.y_max)
        token = NUMBER_RANGE.set((lo, hi) if lo <= hi else None)
        try:
            return await super().decide(req)
        finally:
            NUMBER_RANGE.reset(token)
