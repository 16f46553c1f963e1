"""The reasoner as a real service process (``geonav serve reasoner``) with the fake LLM as another one."""

from __future__ import annotations

import math

import httpx
import pytest

from shared.clients.reasoner import ReasonerClient
from shared.errors import InvalidInput
from shared.schemas import (
    Action,
    DecisionRequest,
    OpChainRequest,
    ParseRequest,
    PlanRequest,
    Rationale,
    Strategy,
    SubGoal,
    bind_chain,
    parse_chain,
)
from tests.support.procs import ServiceProcess, fake_openai_server
from tests.unit.reasoner.helpers import BOUNDS, LANDMARKS

pytestmark = [pytest.mark.integration, pytest.mark.anyio]
TEXT = "The white car parked north of the One Stop building, next to a red car"


@pytest.fixture
def fake_llm():
    with fake_openai_server() as url:
        yield url


@pytest.fixture
def reasoner(router, fake_llm, tmp_path):
    env = {
        "GEONAV_REASONER_LLM_BASE_URL": f"{fake_llm}/v1",
        "GEONAV_REASONER_LLM_READ_TIMEOUT_S": "2",
        "GEONAV_REASONER_SEMANTIC_CLASSES": "false",
    }
    proc = ServiceProcess("reasoner", router.endpoint, data_dir=tmp_path, env=env)
    proc.start(timeout=60)
    yield proc
    proc.stop()


def request(stage: Strategy, backend: str | None = None) -> DecisionRequest:
    return DecisionRequest(
        episode_id="svc-1",
        step=0,
        stage=stage,
        sub_goal=SubGoal(goal="g", strategy=stage, landmark="One Stop"),
        instruction=TEXT,
        landmarks=LANDMARKS,
        map_bounds=BOUNDS,
        pose=(30.0, 30.0, 55.0, math.pi / 2),
        ground_level=5.0,
        rationale=Rationale(),
        backend=backend,
    )


async def test_service_process_answers_all_endpoints(reasoner, fake_llm):
    good = {
        "reasoning": "north-east to One Stop",
        "actions": ["northeast", "northeast"],
        "waypoint": None,
        "stage_done": False,
    }
    httpx.post(f"{fake_llm}/_fake/script", json={"replies": [{"kind": "json", "content": good}]}, timeout=5)
    async with ReasonerClient(reasoner.url) as c:
        parsed = await c.parse(ParseRequest(instruction=TEXT, landmarks=["One Stop", "Walsall Road"]))
        assert parsed.target.object_class.value == "car" and parsed.primary_landmark == "One Stop"
        plan = await c.plan(PlanRequest(instruction=TEXT, landmarks=LANDMARKS, parsed=parsed))
        assert [g.strategy for g in plan.sub_goals] == [Strategy.NAVIGATE, Strategy.SEARCH, Strategy.LOCALIZE]
        offline = await c.decide(request(Strategy.NAVIGATE))
        assert offline.backend == "offline" and offline.actions
        llm = await c.decide(request(Strategy.NAVIGATE, "llm"))
        assert llm.backend == "llm" and llm.actions[:2] == [Action.NORTHEAST, Action.NORTHEAST]
        assert set(llm.actions) == {Action.NORTHEAST}  # the two moves, their course held to the interval
        again = await c.decide(request(Strategy.NAVIGATE, "llm"))  # the script is exhausted (503)
        assert again.backend == "offline" and again.fallback and "503" in again.fallback
        chain = await c.opchain(OpChainRequest(instruction=TEXT, landmarks=["One Stop"]))
        bind_chain(parse_chain([op.json_dict() for op in chain.chain]))
        usage = await c.usage("svc-1")
        assert usage.calls == 1 + 3
        with pytest.raises(InvalidInput):
            await c.parse(ParseRequest.model_construct(instruction="x" * 2001, landmarks=[], backend=None))
    metrics = httpx.get(f"{reasoner.url}/metrics", timeout=5).text
    assert 'reasoner_fallbacks_total{endpoint="decide"} 1.0' in metrics
    assert httpx.get(f"{reasoner.url}/health", timeout=5).json()["status"] == "ok"
