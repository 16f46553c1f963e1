"""The OpenAI-compatible chat-completions client (OpenAI GPT-4o, vLLM, Ollama) over httpx.

One ``complete`` call = at most 1 + ``llm_max_retries`` (≤ 3) HTTP requests inside one overall
deadline (``llm_total_timeout_s``), each with connect 5 s / read ``llm_read_timeout_s`` timeouts.
Retried: timeouts, connection errors, 5xx, 429 (waiting ``Retry-After`` up to a cap), and replies
that are not valid (malformed, truncated, too long, schema-valid but out of the action space).
Structured output (``response_format: json_schema``) is asked for first; a server that rejects it
with 400 is asked again once without it, with the schema in the prompt, and remembered as such.
The breaker (:mod:`.breaker`) short-circuits calls while the endpoint is failing. Token usage is
summed from every reply's ``usage``. Any give-up raises :class:`LlmError` carrying that usage.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import httpx

from services.reasoner.llm.breaker import CircuitBreaker
from services.reasoner.llm.replies import Reply, ReplyInvalid, parse_reply, strict_schema
from shared.errors import UpstreamError
from shared.schemas.decision import TokenUsage
from shared.settings import ReasonerSettings

log = logging.getLogger("geonav.reasoner.llm")

R = TypeVar("R", bound=Reply)
Check = Callable[[Any], object]  # a domain check on the parsed reply: raises ValueError when unusable
BACKOFF_S = 0.25
JSON_IN_TEXT = (
    "Answer with exactly one JSON object and nothing else (no prose, no markdown outside an optional ```json "
    "fence). It must validate against this JSON schema:\n"
)


class LlmError(UpstreamError):
    """The LLM gave no usable answer; ``reason`` says why in one line."""

    code = "llm_error"

    def __init__(self, reason: str, usage: TokenUsage | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.usage = usage or TokenUsage()


@dataclass(frozen=True)
class ChatResult(Generic[R]):
    value: R
    usage: TokenUsage
    attempts: int


class _Retry(Exception):
    def __init__(self, kind: str, reason: str, *, server_fault: bool, wait: float | None = None) -> None:
        super().__init__(reason)
        self.kind = kind  # metrics label: timeout, unreachable, rate_limited, server_error, invalid
        self.reason = reason
        self.wait = wait  # None: exponential backoff for server faults, none for bad replies
        self.server_fault = server_fault


class ChatClient:
    def __init__(
        self,
        settings: ReasonerSettings,
        *,
        transport: httpx.AsyncBaseTransport | None = None,
        on_call: Callable[[str], None] | None = None,
    ) -> None:
        if not settings.llm_base_url:
            raise ValueError("llm_base_url is not set")
        self.settings = settings
        headers = {"Content-Type": "application/json"}
        if settings.llm_api_key is not None:
            headers["Authorization"] = f"Bearer {settings.llm_api_key.get_secret_value()}"
        self._http = httpx.AsyncClient(
            base_url=settings.llm_base_url.rstrip("/"),
            headers=headers,
            transport=transport,
            timeout=httpx.Timeout(settings.llm_read_timeout_s, connect=settings.llm_connect_timeout_s),
        )
        self.breaker = CircuitBreaker(settings.breaker_failures, settings.breaker_reset_s)
        self.structured = settings.llm_structured_output
        self._on_call = on_call or (lambda outcome: None)

    async def aclose(self) -> None:
        await self._http.aclose()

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
        if not self.breaker.allow():
            raise LlmError(f"circuit open after repeated LLM failures (retry in {self.breaker.retry_in():.0f} s)")
        deadline = time.monotonic() + (deadline_s if deadline_s is not None else s.llm_total_timeout_s)
        schema = strict_schema(reply)
        attempts = 0
        reason = "no attempt made"
        probe_left = True
        while attempts <= s.llm_max_retries:
            remaining = deadline - time.monotonic()
            if remaining <= 0.05:
                reason = f"deadline of {deadline_s or s.llm_total_timeout_s:.1f} s reached ({reason})"
                break
            attempts += 1
            try:
                value = await self._attempt(messages, reply, schema_name, schema, usage, check, remaining)
            except _Unsupported:
                if probe_left:  # the capability probe does not count as a retry
                    probe_left = False
                    attempts -= 1
                    continue
                reason = "the server rejects structured output"
                self.breaker.release()
                break
            except _Retry as exc:
                reason = exc.reason
                if exc.server_fault:
                    self.breaker.failure()
                    if not self.breaker.allow():
                        reason += "; circuit opened"
                        break
                else:
                    self.breaker.release()
                log.info("llm attempt %d failed: %s", attempts, exc.reason)
                self._on_call(exc.kind)
                pause = (
                    exc.wait if exc.wait is not None else (BACKOFF_S * 2 ** (attempts - 1) if exc.server_fault else 0.0)
                )
                wait = min(pause, max(0.0, deadline - time.monotonic() - 0.05))
                if wait > 0 and attempts <= s.llm_max_retries:
                    await asyncio.sleep(wait)
                continue
            except _Fatal as exc:
                self.breaker.failure()
                self._on_call("rejected")
                raise LlmError(exc.reason, usage) from None
            self.breaker.success()
            self._on_call("ok")
            return ChatResult(value, usage, attempts)
        raise LlmError(f"gave up after {attempts} attempt(s): {reason}"[:480], usage)

    async def _attempt(
        self,
        messages: list[dict[str, Any]],
        reply: type[R],
        schema_name: str,
        schema: dict[str, Any],
        usage: TokenUsage,
        check: Check | None,
        remaining: float,
    ) -> R:
        s = self.settings
        body: dict[str, Any] = {
            "model": s.llm_model,
            "messages": messages if self.structured else _with_schema_text(messages, schema),
            "max_tokens": s.llm_max_tokens,
            "temperature": s.llm_temperature,
        }
        if self.structured:
            body["response_format"] = {
                "type": "json_schema",
                "json_schema": {"name": schema_name, "schema": schema, "strict": True},
            }
        timeout = httpx.Timeout(
            min(s.llm_read_timeout_s, remaining),
            connect=min(s.llm_connect_timeout_s, remaining),
            pool=min(s.llm_connect_timeout_s, remaining),
        )
        cap = s.llm_max_reply_chars * 4 + 65_536  # bytes: a reply body larger than this is refused unread
        try:
            async with self._http.stream("POST", "/chat/completions", json=body, timeout=timeout) as stream:
                raw = await _read_capped(stream, cap)
                resp = _Answer(stream.status_code, stream.headers.get("Retry-After", ""), raw or b"")
        except httpx.TimeoutException:
            raise _Retry("timeout", "LLM request timed out", server_fault=True) from None
        except httpx.HTTPError as exc:
            raise _Retry("unreachable", f"LLM unreachable ({type(exc).__name__})", server_fault=True) from None
        usage.calls += 1
        if raw is None:
            raise _Retry("invalid", f"LLM reply body exceeds {cap} bytes", server_fault=False)
        if resp.status_code == 400 and self.structured and _rejects_schema(resp):
            self.structured = False
            log.warning("the LLM server rejects response_format json_schema; sending the schema as text")
            raise _Unsupported()
        if resp.status_code == 429:
            wait = min(_retry_after(resp, BACKOFF_S), s.llm_retry_after_cap_s)
            raise _Retry("rate_limited", "LLM rate limited (429)", server_fault=True, wait=wait)
        if resp.status_code >= 500:
            raise _Retry("server_error", f"LLM server error ({resp.status_code})", server_fault=True)
        if resp.status_code >= 400:
            raise _Fatal(f"LLM request rejected ({resp.status_code}): {resp.text[:200]}")
        content, finish = self._content(resp, usage)
        if finish == "length":
            raise _Retry("invalid", "LLM reply truncated (finish_reason=length)", server_fault=False)
        try:
            value = parse_reply(content, reply, s.llm_max_reply_chars)
        except ReplyInvalid as exc:
            raise _Retry("invalid", f"invalid LLM reply: {exc.reason}", server_fault=False) from None
        if check is not None:
            try:
                check(value)
            except ValueError as exc:
                raise _Retry("invalid", f"unusable LLM reply: {exc}"[:300], server_fault=False) from None
        assert isinstance(value, reply)
        return value

    @staticmethod
    def _content(resp: _Answer, usage: TokenUsage) -> tuple[str, str | None]:
        try:
            data = json.loads(resp.body)
        except ValueError:
            raise _Retry("server_error", "LLM answered with a non-JSON body", server_fault=True) from None
        if not isinstance(data, dict):
            raise _Retry("server_error", "LLM answered with an unexpected body", server_fault=True)
        u = data.get("usage")
        if isinstance(u, dict):
            usage.prompt_tokens += _int(u.get("prompt_tokens"))
            usage.completion_tokens += _int(u.get("completion_tokens"))
        choices = data.get("choices")
        if not isinstance(choices, list) or not choices or not isinstance(choices[0], dict):
            raise _Retry("server_error", "LLM reply has no choices", server_fault=True)
        msg = choices[0].get("message")
        content = msg.get("content") if isinstance(msg, dict) else None
        if not isinstance(content, str):
            raise _Retry("invalid", "LLM reply has no text content", server_fault=False)
        finish = choices[0].get("finish_reason")
        return content, finish if isinstance(finish, str) else None


class _Unsupported(Exception):
    pass


class _Fatal(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


async def _read_capped(stream: httpx.Response, cap: int) -> bytes | None:
    """The body, or None once it grows past ``cap`` bytes (the rest is not read)."""
    chunks: list[bytes] = []
    size = 0
    async for chunk in stream.aiter_bytes():
        size += len(chunk)
        if size > cap:
            return None
        chunks.append(chunk)
    return b"".join(chunks)


def _int(v: Any) -> int:
    return v if isinstance(v, int) and 0 <= v < 10**9 else 0


@dataclass(frozen=True)
class _Answer:
    status_code: int
    retry_after: str
    body: bytes

    @property
    def text(self) -> str:
        return self.body.decode("utf-8", errors="replace")


def _retry_after(resp: _Answer, default: float) -> float:
    try:
        value = float(resp.retry_after)
    except ValueError:
        return default
    return max(0.0, value) if math.isfinite(value) else default


def _rejects_schema(resp: _Answer) -> bool:
    text = resp.text[:2000].lower()
    return "response_format" in text or "json_schema" in text or "structured" in text


def _with_schema_text(messages: list[dict[str, Any]], schema: dict[str, Any]) -> list[dict[str, Any]]:
    out = [dict(m) for m in messages]
    suffix = JSON_IN_TEXT + json.dumps(schema, separators=(",", ":"))
    first = out[0]
    first["content"] = f"{first['content']}\n\n{suffix}" if isinstance(first["content"], str) else first["content"]
    return out
