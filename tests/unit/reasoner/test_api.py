"""The reasoner's HTTP surface through ``httpx.ASGITransport`` (no bus, no network)."""

from __future__ import annotations

import json
import math
from typing import Any

import httpx
import pytest

from services.reasoner.app import create_app
from shared.clients.reasoner import ReasonerClient
from shared.errors import InvalidInput
from shared.schemas import (
    Decision,
    DecisionRequest,
    OpChainRequest,
    ParseRequest,
    PlanRequest,
    Rationale,
    Strategy,
    bind_chain,
    parse_chain,
)
from shared.settings import ReasonerSettings
from tests.unit.reasoner.helpers import BOUNDS, LANDMARKS

pytestmark = pytest.mark.anyio
TEXT = "The white car parked north of the One Stop building, next to a red car"


def app_with_llm(handler=None, **kw):
    transport = httpx.MockTransport(handler) if handler else None
    s = ReasonerSettings(semantic_classes=False, llm_base_url="http://llm.test/v1" if handler else None, **kw)
    return create_app(s, llm_transport=transport, use_bus=False)


def client_for(app) -> httpx.AsyncClient:
    return httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://reasoner")


def decision_body(stage: str = "Navigate", **kw) -> dict[str, Any]:
    req = DecisionRequest(
        episode_id="ep-1",
        step=0,
        stage=Strategy(stage),
        sub_goal={"goal": "g", "strategy": stage, "landmark": "One Stop"},
        instruction=TEXT,
        landmarks=LANDMARKS,
        map_bounds=BOUNDS,
        pose=(30.0, 30.0, 55.0, math.pi / 2),
        ground_level=5.0,
        rationale=Rationale(),
    )
    return {**req.json_dict(), **kw}


async def test_parse_plan_decide_opchain_offline():
    async with client_for(app_with_llm()) as c:
        r = await c.post("/v1/parse", json={"instruction": TEXT, "landmarks": ["One Stop", "Walsall Road"]})
        assert r.status_code == 200
        parsed = r.json()
        assert parsed["target"] == {"class": "car", "colors": ["white"], "attributes": {}}
        assert parsed["primary_landmark"] == "One Stop"
        r = await c.post("/v1/plan", json={"instruction": TEXT, "landmarks": [lm.json_dict() for lm in LANDMARKS]})
        assert r.status_code == 200 and [g["strategy"] for g in r.json()["sub_goals"]] == [
            "Navigate",
            "Search",
            "Localize",
        ]
        r = await c.post("/v1/decide", json=decision_body())
        d = Decision.model_validate(r.json())
        assert r.status_code == 200 and d.backend == "offline" and d.actions and d.fallback is None
        r = await c.post("/v1/opchain", json={"instruction": TEXT, "landmarks": ["One Stop"]})
        bind_chain(parse_chain(r.json()["chain"]))


async def test_input_limits_and_unknown_backend_are_422():
    async with client_for(app_with_llm()) as c:
        for body in ({"instruction": "x" * 2001}, {"instruction": ""}, {"instruction": "car", "extra": 1}):
            r = await c.post("/v1/parse", json=body)
            assert r.status_code == 422 and r.json()["error"]["code"] == "validation_error"
        r = await c.post("/v1/parse", json={"instruction": "car", "backend": "gpt-9"})
        assert r.status_code == 422 and "unknown reasoner backend" in r.json()["error"]["message"]
        r = await c.post("/v1/decide", json={**decision_body(), "stage": "Teleport"})
        assert r.status_code == 422
        r = await c.post("/v1/decide", json=decision_body(max_actions=11))
        assert r.status_code == 422
        r = await c.post("/v1/parse", content=b"{not json", headers={"content-type": "application/json"})
        assert r.status_code == 422


async def test_llm_backend_without_configuration_falls_back():
    async with client_for(app_with_llm()) as c:
        r = await c.post("/v1/decide", json=decision_body(backend="llm"))
        d = r.json()
        assert r.status_code == 200 and d["backend"] == "offline" and "no LLM configured" in d["fallback"]
        r = await c.get("/v1/backends")
        assert r.json()["llm"] == {"configured": False} and r.json()["default"] == "offline"


async def test_llm_decision_counts_usage_per_episode():
    reply = {
        "reasoning": "north-east, toward One Stop",
        "actions": ["northeast"] * 10,
        "waypoint": None,
        "stage_done": False,
    }

    def handler(request: httpx.Request) -> httpx.Response:
        return httpx.Response(
            200,
            json={
                "choices": [{"message": {"content": json.dumps(reply)}, "finish_reason": "stop"}],
                "usage": {"prompt_tokens": 321, "completion_tokens": 45},
            },
        )

    async with client_for(app_with_llm(handler)) as c:
        r = await c.post("/v1/decide", json=decision_body(backend="llm", max_actions=6))
        d = r.json()
        assert (
            d["backend"] == "llm"
            and len(d["actions"]) == 6
            and d["usage"]
            == {
                "calls": 1,
                "prompt_tokens": 321,
                "completion_tokens": 45,
            }
        )
        r = await c.get("/v1/usage/ep-1")
        assert r.json() == {"calls": 1, "prompt_tokens": 321, "completion_tokens": 45}
        assert (await c.get("/v1/usage/nobody")).json()["calls"] == 0
        metrics = (await c.get("/metrics")).text
        assert 'reasoner_llm_tokens_total{kind="prompt"} 321.0' in metrics
        assert 'reasoner_answers_total{backend="llm",endpoint="decide"}' in metrics


async def test_llm_waypoint_only_becomes_actions():
    reply = {"reasoning": "go to the north side", "actions": [], "waypoint": [60.0, 60.0], "stage_done": False}

    def handler(request):
        return httpx.Response(
            200, json={"choices": [{"message": {"content": json.dumps(reply)}, "finish_reason": "stop"}]}
        )

    async with client_for(app_with_llm(handler)) as c:
        d = (await c.post("/v1/decide", json=decision_body(backend="llm"))).json()
        assert d["backend"] == "llm" and d["actions"][0] == "northeast" and d["waypoint"] == [60.0, 60.0]


async def test_reasoner_client_round_trip():
    app = app_with_llm()
    client = ReasonerClient("http://reasoner", transport=httpx.ASGITransport(app=app))
    async with client:
        parsed = await client.parse(ParseRequest(instruction=TEXT, landmarks=["One Stop"]))
        plan = await client.plan(PlanRequest(instruction=TEXT, landmarks=LANDMARKS, parsed=parsed))
        d = await client.decide(DecisionRequest.model_validate(decision_body(stage="Localize")))
        chain = await client.opchain(OpChainRequest(instruction=TEXT, landmarks=["One Stop"]))
        assert plan.sub_goals[0].landmark == "One Stop" and d.op_chain == chain.chain
        with pytest.raises(InvalidInput):
            await client.parse(ParseRequest(instruction=TEXT, backend="nope"))
        assert (await client.backends())["default"] == "offline"


async def test_health_live_and_openapi():
    async with client_for(app_with_llm()) as c:
        assert (await c.get("/live")).status_code == 200
        assert (await c.get("/health")).status_code == 200
        paths = (await c.get("/openapi.json")).json()["paths"]
        assert {"/v1/parse", "/v1/plan", "/v1/decide", "/v1/opchain"} <= set(paths)
