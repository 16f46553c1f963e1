"""One episode through the real stack with ``GEONAV_REASONER_BACKEND=hf`` and a tiny random LLaVA.

The model is built in code (tests/support/tiny_vlm.py) into a tmp dir and named by
``GEONAV_REASONER_HF_MODEL_DIR``; the reasoner process loads it with ``from_pretrained``, warms up
(the stack starts only once its ``/health`` is 200) and answers parse, plan, decisions and the op
chain under the replies' JSON schemas. The episode names no backend: the orchestrator asks the
reasoner for its default and takes the multimodal path (SCM PNG, op chain) for it. With random weights the
answers are valid but arbitrary: the test checks the plumbing (answers from the model, the
13-action space, the call budget, latency and tokens in ``/metrics``), not the navigation.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from shared.schemas import Action, Decision, EpisodeRequest, EpisodeState
from tests.support import stack as harness
from tests.support.stack import Outcome, StackHarness
from tests.support.tiny_vlm import build_tiny_vlm

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ACTIONS = {a.value for a in Action}
MAX_STEPS = 30
HF_ENV = {
    "GEONAV_REASONER_BACKEND": "hf",
    "GEONAV_REASONER_HF_MAX_TEXT_CHARS": "16",
    "GEONAV_REASONER_HF_MAX_ITEMS": "3",
    "GEONAV_REASONER_HF_MAX_NEW_TOKENS": "384",
    "GEONAV_REASONER_HF_THREADS": "1",
    "GEONAV_ORCHESTRATOR_LOCALIZE_RESERVE": "5",  # Navigate and Search decisions before Localize
    "HF_HUB_OFFLINE": "1",
    "TRANSFORMERS_OFFLINE": "1",
}


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tiny_vlm(tmp_path_factory.mktemp("tiny-vlm") / "model")


@pytest.fixture(scope="module")
def stack(model_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    env = {**HF_ENV, "GEONAV_REASONER_HF_MODEL_DIR": str(model_dir)}
    with harness.running(tmp_path_factory.mktemp("hf"), workers=1, world_dir=world, env=env) as h:
        yield h


def run_one(stack: StackHarness) -> tuple[Outcome, list[dict[str, object]]]:
    async def main() -> tuple[Outcome, list[dict[str, object]]]:
        async with stack.api() as client:
            listing = await client.map_episodes("synthetic_block_1", split="test_unseen", difficulty="medium")
            first = sorted(e["id"] for e in listing["items"])[0]
            [out] = await harness.run_episodes(
                client,
                [EpisodeRequest(dataset_episode=first, max_steps=MAX_STEPS, seed=5)],
                timeout=150,
            )
            return out, (await client.trace(out.episode_id))["entries"]

    return asyncio.run(main())


def test_an_episode_runs_on_the_hf_backend(stack: StackHarness):
    out, entries = run_one(stack)
    view = out.view
    assert view.status is EpisodeState.FINISHED, view.error
    assert set(out.actions) <= ACTIONS
    decisions = [e["data"] for e in entries if e["kind"] == "decision" and "backend" in e["data"]]  # type: ignore[operator]
    by_model = [d for d in decisions if d["backend"] == "hf"]  # type: ignore[index]
    plans = [e["data"] for e in entries if e["kind"] == "plan"]
    answered = by_model + [p for p in plans if p["backend"] == "hf"]  # type: ignore[index]
    assert answered, f"nothing came from the model: {[d.get('fallback') for d in decisions + plans]}"  # type: ignore[attr-defined]  # type: ignore[attr-defined]
    # LLM calls: one per decision (every 10 steps or at a stage change), plus parse, plan and op chain
    stage_changes = sum(1 for e in entries if e["kind"] == "stage")
    assert 1 <= view.reasoner_calls <= math.ceil(MAX_STEPS / 10) + stage_changes + 3, (
        view.reasoner_calls,
        stage_changes,
    )
    assert view.prompt_tokens > 0 and view.completion_tokens > 0
    assert stack.metric("reasoner", "reasoner_llm_tokens_total", kind="completion") >= view.completion_tokens
    assert stack.metric("reasoner", "reasoner_hf_batch_size_count") >= 1
    assert not stack.error_lines(), stack.error_lines()


def test_a_decision_on_the_stack_reasoner_is_timed_and_counted(stack: StackHarness):
    """The random plan may skip Navigate/Search; one decision straight to the reasoner process."""
    from tests.unit.reasoner.test_hf_backend import decision_body

    before = stack.metric("reasoner", "reasoner_llm_tokens_total", kind="prompt")
    url = f"{stack.layout.url('reasoner')}/v1/decide"
    r = httpx.post(url, json=decision_body(backend="hf"), headers=stack.internal, timeout=60)
    assert r.status_code == 200, r.text
    d = Decision.model_validate(r.json())
    assert d.backend == "hf" and d.fallback is None, d.fallback
    assert {a.value for a in d.actions} <= ACTIONS
    assert stack.metric("reasoner", "reasoner_decision_seconds_count", backend="hf", stage="Navigate") >= 1
    assert stack.metric("reasoner", "reasoner_llm_tokens_total", kind="prompt") - before == d.usage.prompt_tokens > 0
