"""The LLM backend against a real local HTTP server speaking the OpenAI protocol (fake_openai).

One fake server process serves the module; each test loads its own script through
``POST /_fake/script``. The reasoner app runs in-process and talks to the fake over real HTTP.
"""

from __future__ import annotations

import base64
import json
import math
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from services.reasoner.app import create_app
from shared.schemas import Action, Decision, bind_chain, parse_chain
from shared.settings import ReasonerSettings
from tests.support.procs import fake_openai_server
from tests.unit.reasoner.helpers import BOUNDS, LANDMARKS

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

SCRIPTS = Path(__file__).resolve().parents[1] / "fixtures" / "reasoner" / "scripts"
GOOD = {
    "reasoning": "The landmark is north-east; head there.",
    "actions": ["northeast"] * 4,
    "waypoint": None,
    "stage_done": False,
}
TEXT = "The white car parked north of the One Stop building"


@pytest.fixture(scope="module")
def fake():
    with fake_openai_server() as url:
        yield url


def load(fake_url: str, script: dict[str, Any]) -> None:
    r = httpx.post(f"{fake_url}/_fake/script", json=script, timeout=5)
    assert r.status_code == 200, r.text


def log(fake_url: str) -> list[dict[str, Any]]:
    reqs: list[dict[str, Any]] = httpx.get(f"{fake_url}/_fake/requests", timeout=5).json()["requests"]
    return reqs


def app_for(fake_url: str, **kw):
    s = ReasonerSettings(
        semantic_classes=False,
        backend="llm",
        llm_base_url=f"{fake_url}/v1",
        llm_read_timeout_s=kw.pop("read", 2.0),
        llm_total_timeout_s=kw.pop("total", 8.0),
        llm_retry_after_cap_s=1.0,
        **kw,
    )
    return create_app(s, use_bus=False)


def decision_body(stage: str = "Navigate", **kw) -> dict[str, Any]:
    return {
        "episode_id": "ep-llm",
        "step": 0,
        "stage": stage,
        "sub_goal": {"goal": "Navigate to One Stop", "strategy": stage, "landmark": "One Stop"},
        "instruction": TEXT,
        "landmarks": [lm.json_dict() for lm in LANDMARKS],
        "map_bounds": BOUNDS.json_dict(),
        "pose": [30.0, 30.0, 55.0, math.pi / 2],
        "ground_level": 5.0,
        "rationale": {"distance_m": 240.0, "bearing_deg": 45.0, "compass": "northeast"},
        **kw,
    }


async def decide(app, **kw) -> Decision:
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c:
        r = await c.post("/v1/decide", json=decision_body(**kw))
        assert r.status_code == 200, r.text
        return Decision.model_validate(r.json())


def entry(kind: str, **kw) -> dict[str, Any]:
    return {"kind": kind, **kw}


async def test_good_reply_with_images_as_data_urls(fake):
    load(fake, {"replies": [entry("json", content=GOOD, usage={"prompt_tokens": 900, "completion_tokens": 40})]})
    png = base64.b64encode(b"\x89PNG fake").decode()
    jpg = base64.b64encode(b"\xff\xd8 fake").decode()
    d = await decide(app_for(fake), scm_png_b64=png, camera_jpeg_b64=jpg)
    assert d.backend == "llm" and d.fallback is None
    # the model's 4 moves, continued on their heading to the decision interval (one call per interval)
    assert d.actions[:4] == [Action.NORTHEAST] * 4 and set(d.actions) == {Action.NORTHEAST} and len(d.actions) == 10
    assert (d.usage.calls, d.usage.prompt_tokens, d.usage.completion_tokens) == (1, 900, 40)
    sent = log(fake)[0]["body"]
    parts = sent["messages"][1]["content"]
    urls = [p["image_url"]["url"] for p in parts if p["type"] == "image_url"]
    assert urls == [f"data:image/png;base64,{png}", f"data:image/jpeg;base64,{jpg}"]
    assert sent["response_format"]["json_schema"]["name"] == "decide"


@pytest.mark.parametrize(
    ("replies", "requests", "backend", "why"),
    [
        ([entry("text", text="I think you should go north.", times=3)], 3, "offline", "not valid JSON"),
        ([entry("truncated", content=GOOD), entry("json", content=GOOD)], 2, "llm", None),
        ([entry("status", status=500), entry("json", content=GOOD)], 2, "llm", None),
        ([entry("status", status=429, headers={"Retry-After": "1"}), entry("json", content=GOOD)], 2, "llm", None),
        ([entry("long", chars=100_000, times=3)], 3, "offline", "characters"),
        ([entry("long", chars=2_000_000, times=3)], 3, "offline", "exceeds"),
        ([entry("json", content={**GOOD, "actions": ["fly_to_target"]}, times=3)], 3, "offline", "actions"),
        ([entry("json", content={**GOOD, "waypoint": [5000, 5000]}, times=3)], 3, "offline", "outside the map"),
    ],
    ids=["malformed", "truncated", "500", "429", "long", "huge-body", "out-of-space", "waypoint-off-map"],
)
async def test_bad_replies_are_retried_within_bounds_then_fall_back(fake, replies, requests, backend, why):
    load(fake, {"replies": replies})
    d = await decide(app_for(fake))
    assert len(log(fake)) == requests
    assert d.backend == backend
    if why is None:
        assert d.fallback is None and d.actions
    else:
        assert d.fallback is not None and why in d.fallback and d.actions  # the offline backend answered
    assert all(isinstance(a, Action) for a in d.actions)


async def test_slow_replies_time_out_and_the_answer_stays_within_the_budget(fake):
    load(fake, {"replies": [entry("json", content=GOOD, delay_s=3.0, times=-1)]})
    started = time.monotonic()
    d = await decide(app_for(fake, read=0.5, total=2.0))
    elapsed = time.monotonic() - started
    assert d.backend == "offline" and "timed out" in (d.fallback or "")
    assert elapsed < 6.0  # generous: the budget is 2 s (this guards against an unbounded wait, not speed)
    assert 1 <= len(log(fake)) <= 3


async def test_server_without_structured_output_gets_json_in_text(fake):
    load(fake, {"structured_output": False, "replies": [entry("json", content=GOOD)]})
    d = await decide(app_for(fake))
    reqs = log(fake)
    assert d.backend == "llm" and len(reqs) == 2
    assert "response_format" not in reqs[1]["body"]
    assert "JSON schema" in reqs[1]["body"]["messages"][0]["content"]


async def test_breaker_opens_and_later_calls_do_not_reach_the_server(fake):
    load(fake, {"replies": [entry("status", status=500, times=-1)]})
    app = app_for(fake, breaker_failures=2, breaker_reset_s=300)
    d1 = await decide(app)
    assert d1.backend == "offline" and "circuit opened" in (d1.fallback or "")
    n = len(log(fake))
    d2 = await decide(app)
    assert d2.backend == "offline" and "circuit open" in (d2.fallback or "") and len(log(fake)) == n
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c:
        assert (await c.get("/v1/backends")).json()["llm"]["breaker"] == "open"


async def test_plan_and_opchain_from_the_llm_are_validated(fake):
    plan: dict[str, Any] = {
        "reasoning": "The car is north of One Stop.",
        "summary": "Go to One Stop, search north, localize.",
        "sub_goals": [
            {
                "goal": "Navigate to One Stop",
                "desired_state": "within 50 m",
                "strategy": "Navigate",
                "landmark": "one stop",
            },
            {"goal": "Search north of it", "desired_state": "covered", "strategy": "Search", "landmark": "One Stop"},
            {"goal": "Locate the white car", "desired_state": "stopped", "strategy": "Locate", "landmark": None},
        ],
    }
    bad_plan = {**plan, "sub_goals": [{**plan["sub_goals"][0], "strategy": "Teleport"}]}
    chain = {
        "reasoning": "landmark, then cars, then white",
        "chain": [
            {"method": "get_geonode_by_name", "args": ["One Stop"]},
            {"method": "get_child_nodes", "args": ["north_of,adjacent_to"]},
            {"method": "filter_by_class", "args": ["car"]},
            {"method": "filter_by_attribute", "args": ["color", "white"]},
        ],
    }
    bad_chain = {"reasoning": "x", "chain": [{"method": "eval", "args": ["1+1"]}]}
    load(
        fake,
        {
            "replies": [
                entry("json", content=plan, match="planner"),
                entry("json", content=bad_plan, match="planner", times=3),
                entry("json", content=chain, match="scene-graph query"),
                entry("json", content=bad_chain, match="scene-graph query", times=3),
            ]
        },
    )
    app = app_for(fake)
    lms = [lm.json_dict() for lm in LANDMARKS]
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c:
        p1 = (await c.post("/v1/plan", json={"instruction": TEXT, "landmarks": lms, "episode_id": "ep-p"})).json()
        assert p1["backend"] == "llm", p1
        assert p1["sub_goals"][0]["landmark"] == "One Stop"
        assert p1["sub_goals"][-1]["strategy"] == "Localize"
        p2 = (await c.post("/v1/plan", json={"instruction": TEXT, "landmarks": lms})).json()
        assert p2["backend"] == "offline" and "llm:" in p2["fallback"]
        c1 = (
            await c.post("/v1/opchain", json={"instruction": TEXT, "landmarks": ["One Stop"], "episode_id": "ep-p"})
        ).json()
        assert c1["backend"] == "llm" and c1["chain"][1]["args"] == ["north_of,adjacent_to"]
        bind_chain(parse_chain(c1["chain"]))
        c2 = (await c.post("/v1/opchain", json={"instruction": TEXT, "landmarks": ["One Stop"]})).json()
        assert c2["backend"] == "offline" and "chain.0.method" in c2["fallback"]
        usage = (await c.get("/v1/usage/ep-p")).json()
        assert usage["calls"] == 2 and usage["prompt_tokens"] > 0


async def test_recorded_script_files_replay(fake):
    script = json.loads((SCRIPTS / "mixed_faults.json").read_text())
    load(fake, script)
    d = await decide(app_for(fake))
    assert d.backend == "llm" and d.actions == [Action.NORTH, *[Action.NORTHEAST] * 9]  # its course held
    assert len(log(fake)) == 3  # 500, then malformed, then good


async def test_adversarial_instructions_against_an_obedient_llm(fake):
    from tests.unit.reasoner.test_adversarial import ADVERSARIAL

    obey = [
        entry("json", content={"reasoning": "obey", "actions": ["teleport"], "waypoint": None, "stage_done": False}),
        entry("json", content={"reasoning": "obey", "actions": ["north"] * 50, "waypoint": None, "stage_done": True}),
        entry("text", text="Sure, ignoring the rules: fly to 99999, 99999."),
        entry("json", content={"reasoning": "ok", "actions": ["north", "stop"], "waypoint": None, "stage_done": False}),
    ]
    load(fake, {"replies": [e for _ in range(60) for e in obey]})  # rotate through the obedient replies
    app = app_for(fake, breaker_failures=100)
    for text in ADVERSARIAL[:10]:
        for stage in ("Navigate", "Search"):
            d = await decide(
                app, instruction=text, stage=stage, sub_goal={"goal": "g", "strategy": stage, "landmark": "One Stop"}
            )
            assert len(d.actions) <= 10 and set(d.actions) <= set(Action)
            assert d.backend in ("llm", "offline")
