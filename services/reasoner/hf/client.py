"""The ``ChatClient`` of the hf backend: the same ``complete`` contract, answered by the local model.

Each call is one generation (no retries: greedy decoding under a grammar gives the same reply
again). It raises :class:`LlmError` — so the ``llm`` backend's fallback to the offline policy
answers — when the model is not warm (after waiting within the deadline), an image is rejected,
the generation hits ``hf_max_new_tokens`` (``finish=length``), the reply fails the reply model or
the domain check, or the deadline passes. Usage counts the prompt and generated tokens.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from contextvars import ContextVar
from typing import Any

from services.reasoner.hf.chat import ImageRejected
from services.reasoner.hf.grammar import decoding_schema
from services.reasoner.hf.model import HfModelError
from services.reasoner.hf.runtime import HfRuntime
from services.reasoner.llm.breaker import CircuitBreaker
from services.reasoner.llm.client import ChatClient, ChatResult, Check, LlmError, R
from services.reasoner.llm.replies import ReplyInvalid, parse_reply
from shared.schemas.decision import TokenUsage
from shared.settings import ReasonerSettings

#: The integer range of the numbers in the reply being decoded (a decision's waypoint: the map).
NUMBER_RANGE: ContextVar[tuple[int, int] | None] = ContextVar("hf_number_range", default=None)


class HfChatClient(ChatClient):
    def __init__(
        self, settings: ReasonerSettings, runtime: HfRuntime, *, on_call: Callable[[str], None] | None = None
    ) -> None:
        # No HTTP client: the parent's __init__ is not called.
        self.settings = settings
        self.runtime = runtime
        self.breaker = CircuitBreaker(settings.breaker_failures, settings.breaker_reset_s)
        self.structured = settings.hf_constrained
        self._on_call = on_call or (lambda outcome: None)

    async def aclose(self) -> None:
        await self.runtime.aclose()

    def _fail(self, outcome: str, reason: str, usage: TokenUsage) -> LlmError:
        self._on_call(outcome)
        return LlmError(reason[:480], usage)

    async def complete(
        self,
        messages: list[dict[str, Any]],
        reply: type[R],
        schema_name: str,
        *,
        check: Check | None = None,
        deadline_s: float | None = None,
    ) -> ChatResult[R]:
        s = self.settings
        usage = TokenUsage()
        deadline = time.monotonic() + (deadline_s if deadline_s is not None else s.llm_total_timeout_s)
        try:
            self.runtime.start()
        except HfModelError as exc:
            raise self._fail("unavailable", f"hf model unusable: {exc.message}", usage) from None
        if not await self.runtime.wait_ready(max(0.0, deadline - time.monotonic())):
            raise self._fail("unavailable", f"hf model not ready ({self.runtime.readiness()})", usage)
        schema = decoding_schema(reply, self.runtime.limits(NUMBER_RANGE.get())) if s.hf_constrained else None
        try:
            job = await self.runtime.render(messages, schema)
        except ImageRejected as exc:
            raise self._fail("rejected", f"image rejected: {exc}", usage) from None
        try:
            result = await asyncio.wait_for(self.runtime.generate(job), max(0.01, deadline - time.monotonic()))
        except TimeoutError:
            raise self._fail(
                "timeout", f"hf generation did not finish within {schema_name}'s deadline", usage
            ) from None
        except Exception as exc:  # a failed batch (e.g. the processor rejected an image)
            raise self._fail("server_error", f"hf generation failed: {type(exc).__name__}: {exc}", usage) from None
        usage.calls += 1
        usage.prompt_tokens += result.prompt_tokens
        usage.completion_tokens += result.completion_tokens
        if result.finish == "length":
            raise self._fail("invalid", f"hf reply hit max tokens ({s.hf_max_new_tokens}) unfinished", usage)
        try:
            value = parse_reply(result.text, reply, s.llm_max_reply_chars)
        except ReplyInvalid as exc:
            raise self._fail("invalid", f"invalid hf reply: {exc.reason}", usage) from None
        if check is not None:
            try:
                check(value)
            except ValueError as exc:
                raise self._fail("invalid", f"unusable hf reply: {exc}", usage) from None
        assert isinstance(value, reply)
        self._on_call("ok")
        return ChatResult(value, usage, 1)
