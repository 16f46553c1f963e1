"""The OpenAI-compatible client: strict replies, bounded retries, Retry-After, breaker, schema fallback."""

from __future__ import annotations

import json
from typing import Any

import httpx
import pytest

from services.reasoner.llm import client as client_mod
from services.reasoner.llm.breaker import BreakerState, CircuitBreaker
from services.reasoner.llm.client import ChatClient, LlmError
from services.reasoner.llm.replies import DecisionReply, ReplyInvalid, parse_reply, strict_schema
from shared.schemas import Action
from shared.settings import ReasonerSettings

pytestmark = pytest.mark.anyio

GOOD = {"reasoning": "north is closer", "actions": ["north", "north"], "waypoint": None, "stage_done": False}
MESSAGES = [{"role": "system", "content": "sys"}, {"role": "user", "content": "go"}]


def completion(content: str, *, finish: str = "stop", usage: tuple[int, int] = (100, 20)) -> httpx.Response:
    return httpx.Response(
        200,
        json={
            "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": finish}],
            "usage": {"prompt_tokens": usage[0], "completion_tokens": usage[1]},
        },
    )


class Script:
    """A MockTransport handler answering from a list; records the request bodies."""

    def __init__(self, *answers: httpx.Response | Exception) -> None:
        self.answers = list(answers)
        self.bodies: list[dict[str, Any]] = []

    def __call__(self, request: httpx.Request) -> httpx.Response:
        self.bodies.append(json.loads(request.content))
        item = self.answers.pop(0) if len(self.answers) > 1 else self.answers[0]
        if isinstance(item, Exception):
            raise item
        return item


@pytest.fixture
def sleeps(monkeypatch):
    waited: list[float] = []

    async def fake_sleep(s: float) -> None:
        waited.append(s)

    monkeypatch.setattr(client_mod.asyncio, "sleep", fake_sleep)  # type: ignore[attr-defined]
    return waited


def make(script: Script, **kw) -> ChatClient:
    s = ReasonerSettings(llm_base_url="http://llm.test/v1", llm_api_key="k", semantic_classes=False, **kw)
    return ChatClient(s, transport=httpx.MockTransport(script))


async def test_good_reply_with_structured_output_and_usage(sleeps):
    script = Script(completion(json.dumps(GOOD)))
    c = make(script)
    r = await c.complete(MESSAGES, DecisionReply, "decide")
    assert r.value.actions == [Action.NORTH, Action.NORTH] and r.attempts == 1
    assert (r.usage.calls, r.usage.prompt_tokens, r.usage.completion_tokens) == (1, 100, 20)
    body = script.bodies[0]
    assert body["response_format"]["type"] == "json_schema" and body["response_format"]["json_schema"]["strict"]
    assert body["model"] == "gpt-4o" and body["temperature"] == 0.0
    await c.aclose()


async def test_a_single_json_fence_is_accepted():
    c = make(Script(completion("```json\n" + json.dumps(GOOD) + "\n```")))
    assert (await c.complete(MESSAGES, DecisionReply, "decide")).value.reasoning == "north is closer"


@pytest.mark.parametrize(
    "content",
    [
        "Sure! Here is my answer: " + json.dumps(GOOD),  # prose around JSON: not extracted by substring
        json.dumps(GOOD)[:-5],
        json.dumps({**GOOD, "actions": ["teleport"]}),  # schema-valid JSON, action outside the space
        json.dumps({**GOOD, "extra": 1}),
        json.dumps({**GOOD, "actions": ["north"] * 11}),
        "",
        "x" * 40_000,
    ],
)
async def test_invalid_replies_are_retried_then_given_up(content, sleeps):
    script = Script(completion(content))
    c = make(script)
    with pytest.raises(LlmError) as err:
        await c.complete(MESSAGES, DecisionReply, "decide")
    assert len(script.bodies) == 3  # 1 + 2 retries, never more
    assert err.value.usage.calls == 3 and "invalid" in err.value.reason
    assert c.breaker.state is BreakerState.CLOSED  # a bad model answer is not an endpoint failure


async def test_a_retry_can_succeed(sleeps):
    script = Script(completion("not json", usage=(10, 1)), completion(json.dumps(GOOD), usage=(10, 2)))
    r = await make(script).complete(MESSAGES, DecisionReply, "decide")
    assert r.attempts == 2 and r.usage.calls == 2 and r.usage.completion_tokens == 3


async def test_truncated_reply_is_not_accepted(sleeps):
    script = Script(completion(json.dumps(GOOD), finish="length"), completion(json.dumps(GOOD)))
    r = await make(script).complete(MESSAGES, DecisionReply, "decide")
    assert r.attempts == 2


async def test_429_waits_for_retry_after_up_to_the_cap(sleeps):
    limited = httpx.Response(429, headers={"Retry-After": "2"}, json={"error": {"message": "slow down"}})
    script = Script(limited, completion(json.dumps(GOOD)))
    r = await make(script, llm_retry_after_cap_s=5.0).complete(MESSAGES, DecisionReply, "decide")
    assert r.attempts == 2 and sleeps == [2.0]
    sleeps.clear()
    long = httpx.Response(429, headers={"Retry-After": "120"})
    await make(Script(long, completion(json.dumps(GOOD))), llm_retry_after_cap_s=1.5).complete(
        MESSAGES, DecisionReply, "decide"
    )
    assert sleeps == [1.5]


async def test_server_errors_and_timeouts_back_off_and_count_for_the_breaker(sleeps):
    script = Script(httpx.Response(500), httpx.ReadTimeout("slow"), httpx.Response(503))
    c = make(script, breaker_failures=10)
    with pytest.raises(LlmError):
        await c.complete(MESSAGES, DecisionReply, "decide")
    assert len(script.bodies) == 3 and sleeps == [0.25, 0.5]
    assert c.breaker._count == 3


async def test_breaker_opens_and_fails_fast(sleeps):
    script = Script(httpx.Response(500))
    c = make(script, breaker_failures=2, breaker_reset_s=60)
    with pytest.raises(LlmError) as err:
        await c.complete(MESSAGES, DecisionReply, "decide")
    assert "circuit opened" in err.value.reason and len(script.bodies) == 2
    with pytest.raises(LlmError) as err:
        await c.complete(MESSAGES, DecisionReply, "decide")
    assert "circuit open" in err.value.reason and len(script.bodies) == 2  # no request went out


async def test_rejected_structured_output_falls_back_to_json_in_text(sleeps):
    rejected = httpx.Response(400, json={"error": {"message": "response_format json_schema is not supported"}})
    script = Script(rejected, completion(json.dumps(GOOD)))
    c = make(script)
    r = await c.complete(MESSAGES, DecisionReply, "decide")
    assert r.value.stage_done is False and c.structured is False
    assert "response_format" not in script.bodies[1]
    assert "JSON schema" in script.bodies[1]["messages"][0]["content"]


async def test_client_errors_are_not_retried(sleeps):
    script = Script(httpx.Response(401, json={"error": {"message": "bad key"}}))
    with pytest.raises(LlmError) as err:
        await make(script).complete(MESSAGES, DecisionReply, "decide")
    assert len(script.bodies) == 1 and "401" in err.value.reason


async def test_domain_check_failures_are_retried(sleeps):
    def check(r):
        raise ValueError("waypoint outside the map")

    script = Script(completion(json.dumps(GOOD)))
    with pytest.raises(LlmError) as err:
        await make(script).complete(MESSAGES, DecisionReply, "decide", check=check)
    assert "waypoint outside the map" in err.value.reason and len(script.bodies) == 3


async def test_api_key_is_sent_as_bearer():
    seen = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request.headers.get("authorization"))
        return completion(json.dumps(GOOD))

    s = ReasonerSettings(llm_base_url="http://llm.test/v1", llm_api_key="sk-test", semantic_classes=False)
    await ChatClient(s, transport=httpx.MockTransport(handler)).complete(MESSAGES, DecisionReply, "decide")
    assert seen == ["Bearer sk-test"]


# --- pieces ---------------------------------------------------------------------------------


def test_breaker_half_opens_after_the_reset_time():
    now = [0.0]
    b = CircuitBreaker(failures=2, reset_s=10, clock=lambda: now[0])
    b.failure()
    assert b.allow()
    b.failure()
    assert b.state is BreakerState.OPEN and not b.allow()
    now[0] = 11.0
    assert b.state is BreakerState.HALF_OPEN  # type: ignore[comparison-overlap]
    assert b.allow() and not b.allow()  # one probe at a time
    b.failure()
    assert b.state is BreakerState.OPEN
    now[0] = 22.0
    assert b.allow()
    b.success()
    assert b.state is BreakerState.CLOSED


def test_strict_schema_is_closed_and_fully_required():
    schema = strict_schema(DecisionReply)
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == {"reasoning", "actions", "waypoint", "stage_done"}
    assert "$defs" not in json.dumps(schema) and "default" not in json.dumps(schema)
    assert set(schema["properties"]["actions"]["items"]["enum"]) == {a.value for a in Action}


def test_parse_reply_never_extracts_json_from_prose():
    with pytest.raises(ReplyInvalid):
        parse_reply('I think {"reasoning": "x"} is right', DecisionReply, 1000)
