"""LLM faults end to end: a fault-injecting OpenAI-protocol server behind the reasoner of a real stack.

The fake server (``services.reasoner.tools.fake_openai``) answers every chat request of the episode's
parse, plan, decisions and op chain with one fault after another: a reply slower than the read
timeout, 500, 429 with Retry-After, prose instead of JSON, JSON cut in half, schema-shaped JSON
with actions outside the 13-action space, a waypoint 100 km outside the map, a 200 kB reply. The
reference is the same episodes during a plain LLM outage (503 on every call): every fault must end
in the same offline fallback, so the runs must be identical, each fallback recorded in the trace
and counted in ``EpisodeView.fallbacks``, and no executed action outside the action space.

The same stack carries an API token and an LLM key, so the module also checks that neither ever
appears in a log line or a response.
"""

from __future__ import annotations

import asyncio
import uuid
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from services.cli.stack import HTTP_ORDER
from shared.schemas import Action, EpisodeRequest, EpisodeState
from tests.support import stack as harness
from tests.support.procs import fake_openai_server
from tests.support.stack import Outcome, StackHarness

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TOKEN = f"tok-{uuid.uuid4().hex}"
LLM_KEY = f"sk-{uuid.uuid4().hex}"
ACTIONS = {a.value for a in Action}
GOOD = {"reasoning": "north", "actions": ["north"], "waypoint": None, "stage_done": False}
FAULTS: list[dict[str, Any]] = [
    {"kind": "json", "content": GOOD, "delay_s": 2.5},  # slower than the 1 s read timeout
    {"kind": "status", "status": 500},
    {"kind": "status", "status": 429, "headers": {"Retry-After": "1"}},
    {"kind": "text", "text": "I would fly north, then stop."},
    {"kind": "truncated", "content": GOOD},
    {"kind": "json", "content": {**GOOD, "actions": ["teleport", "self_destruct", "north"]}},
    {"kind": "json", "content": {**GOOD, "actions": [], "waypoint": [99_999.0, -99_999.0]}},
    {"kind": "long", "chars": 200_000},
]
LLM_ENV = {
    "GEONAV_API_TOKEN": TOKEN,
    "GEONAV_REASONER_LLM_API_KEY": LLM_KEY,
    "GEONAV_REASONER_LLM_READ_TIMEOUT_S": "1",
    "GEONAV_REASONER_LLM_TOTAL_TIMEOUT_S": "5",
    "GEONAV_REASONER_LLM_RETRY_AFTER_CAP_S": "2",
    "GEONAV_REASONER_BREAKER_FAILURES": "100",  # keep every fault reaching the server
    # a 30-step run still goes through Navigate and Search (decisions) before Localize
    "GEONAV_ORCHESTRATOR_LOCALIZE_RESERVE": "5",
}
#: The longest a run may take: every LLM call gives up within its 5 s budget.
RUN_BOUND_S = 150.0


@pytest.fixture(scope="module")
def fake_llm(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with fake_openai_server(tmp_path_factory.mktemp("fake-llm") / "fake.log") as url:
        yield url


@pytest.fixture(scope="module")
def stack(fake_llm: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    env = {**LLM_ENV, "GEONAV_REASONER_LLM_BASE_URL": f"{fake_llm}/v1"}
    with harness.running(tmp_path_factory.mktemp("llm"), workers=2, world_dir=world, env=env) as h:
        yield h


def script(fake_llm: str, replies: list[dict[str, Any]]) -> None:
    httpx.post(f"{fake_llm}/_fake/script", json={"replies": replies}, timeout=5).raise_for_status()


def run(stack: StackHarness, requests: list[EpisodeRequest]) -> list[Outcome]:
    async def main() -> list[Outcome]:
        async with stack.api(token=TOKEN) as client:
            return await harness.run_episodes(client, requests, timeout=2 * RUN_BOUND_S)

    return asyncio.run(main())


def traces(stack: StackHarness, outs: list[Outcome]) -> list[list[dict[str, Any]]]:
    async def main() -> list[list[dict[str, Any]]]:
        async with stack.api(token=TOKEN) as client:
            return [(await client.trace(o.episode_id))["entries"] for o in outs]

    return asyncio.run(main())


@pytest.fixture(scope="module")
def requests(stack: StackHarness) -> list[EpisodeRequest]:
    async def main() -> list[str]:
        async with stack.api(token=TOKEN) as client:
            listing = await client.map_episodes("synthetic_block_1", split="test_unseen", difficulty="medium")
        return sorted(e["id"] for e in listing["items"])[:2]

    return [
        EpisodeRequest(dataset_episode=i, max_steps=30, seed=5, reasoner_backend="llm") for i in asyncio.run(main())
    ]


@pytest.fixture(scope="module")
def outage(stack: StackHarness, fake_llm: str, requests: list[EpisodeRequest]) -> list[Outcome]:
    """The reference: the LLM answers 503 to everything (the script is empty)."""
    script(fake_llm, [])
    return run(stack, requests)


def test_every_llm_fault_falls_back_and_the_runs_equal_an_llm_outage(stack, fake_llm, requests, outage):
    script(fake_llm, FAULTS * 4)
    fallbacks_before = stack.metric("reasoner", "reasoner_fallbacks_total")
    outs = run(stack, requests)
    served = httpx.get(f"{fake_llm}/_fake/requests", timeout=5).json()["requests"]
    used = {r["reply"] for r in served if isinstance(r["reply"], int)}
    assert {i % len(FAULTS) for i in used} == set(range(len(FAULTS))), "not every fault reached the reasoner"

    decisions = 0
    for o, ref, entries in zip(outs, outage, traces(stack, outs), strict=True):
        assert o.view.status is EpisodeState.FINISHED, o.view.error
        assert o.result == ref.result, f"{o.view.dataset_episode}: a fault changed the run"
        assert set(o.actions) <= ACTIONS
        wall = (o.view.finished_at - o.view.started_at).total_seconds()  # type: ignore[operator]
        assert wall < RUN_BOUND_S, f"{o.view.dataset_episode} took {wall:.0f}s"
        # every answer came from the fallback, and says so
        recorded = [e for e in entries if e["kind"] in ("plan", "decision") and e["data"].get("fallback")]
        asked = [e for e in entries if e["kind"] == "plan" or (e["kind"] == "decision" and "backend" in e["data"])]
        assert asked and all(e["data"]["fallback"] for e in asked), [e["data"] for e in asked]
        assert all(e["data"]["backend"] != "llm" for e in asked)
        assert o.view.fallbacks == len(recorded) == len(asked)
        decisions += sum(1 for e in asked if e["kind"] == "decision" and e["data"].get("stage") != "Localize")
        ne = o.view.metrics.ne if o.view.metrics else float("nan")
        print(f"\n{o.view.dataset_episode}: {wall:.1f}s, {o.view.fallbacks} fallbacks recorded, NE {ne:.1f} m")
    assert decisions >= 1, "no Navigate/Search decision was asked for: the faults missed the decision path"
    assert stack.metric("reasoner", "reasoner_fallbacks_total") - fallbacks_before >= sum(
        o.view.fallbacks for o in outs
    )
    print(f"fake LLM served {len(served)} requests, {len(used)} scripted faults")


def test_orchestrator_kill_9_mid_search_reruns_the_llm_episode_identically(stack, fake_llm, requests, outage):
    """A re-run after a crash starts from clean state everywhere, the reasoner's per-episode state too
    (its explored grid of a run without SCM layers, which the interrupted attempt had filled)."""
    script(fake_llm, [])
    state: dict[str, float] = {}

    def kill_orchestrator_mid_search(views: dict[str, Any]) -> bool:
        if not any(v.status is EpisodeState.RUNNING and v.stage == "Search" and v.step >= 10 for v in views.values()):
            return False
        argv = stack.kill("orchestrator")
        state["restart_s"] = stack.restart("orchestrator", argv)
        return True

    async def main() -> list[Outcome]:
        async with stack.api(token=TOKEN) as client:
            return await harness.run_episodes(
                client, requests, timeout=2 * RUN_BOUND_S, trigger=kill_orchestrator_mid_search
            )

    outs = asyncio.run(main())
    for o, ref in zip(outs, outage, strict=True):
        assert o.view.status is EpisodeState.FINISHED, o.view.error
        assert o.result == ref.result, f"{o.view.dataset_episode}: the re-run after the restart differs"
    assert max(o.view.attempts for o in outs) == 2


def test_no_secret_in_any_log_or_response(stack, outage):
    """The API token and the LLM key are used (auth works, the LLM was called) but never shown."""
    secrets = (TOKEN, LLM_KEY)
    episode = outage[-1].episode_id
    bodies: list[str] = []
    with httpx.Client(timeout=30) as c:
        assert c.get(f"{stack.url}/v1/episodes").status_code == 401
        wrong = c.get(f"{stack.url}/v1/episodes", headers={"Authorization": f"Bearer {TOKEN}x"})
        assert wrong.status_code == 401
        bodies.append(wrong.text)
        spec = c.get(f"{stack.url}/openapi.json").json()
        for path, item in spec["paths"].items():
            if "get" not in item or path.endswith("/events"):
                continue
            url = stack.url + path.replace("{episode_id}", episode).replace("{map_name}", "synthetic_block_1")
            for auth in ({"headers": {"Authorization": f"Bearer {TOKEN}"}}, {"params": {"access_token": TOKEN}}):
                r = c.get(url, **auth)  # type: ignore[arg-type]
                assert r.status_code < 500, (path, r.status_code, r.text[:300])
                bodies.append(r.text if "json" in r.headers.get("content-type", "") else "")
                bodies.append(str(dict(r.headers)))
        with c.stream("GET", f"{stack.url}/v1/episodes/{episode}/events", params={"access_token": TOKEN}) as s:
            bodies.append("".join(s.iter_text()))
        for name in HTTP_ORDER:
            base = stack.layout.url(name)
            for path in ("/health", "/metrics", "/openapi.json"):
                bodies.append(c.get(base + path, headers=stack.internal if name != "orchestrator" else {}).text)
        bodies.append(c.get(f"{stack.layout.url('reasoner')}/v1/backends", headers=stack.internal).text)
    for text in bodies:
        for secret in secrets:
            assert secret not in text
    logs = {name: stack.log(name) for name in stack.names()}
    assert all(logs.values())
    for name, text in logs.items():
        for secret in secrets:
            assert secret not in text, f"a secret is in {name}.log"
    assert stack.metric("reasoner", "reasoner_llm_calls_total") > 0  # the key was in use
    assert stack.error_lines() == {}
