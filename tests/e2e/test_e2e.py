"""`make e2e` inside `make test`: a fixed set of 12 episodes across the three difficulties through the REST API."""

from __future__ import annotations

import asyncio

import pytest

from services.bench.campaign import Run, aggregate, dataset_episodes, submit_all, table, wait_all
from shared.clients.orchestrator import OrchestratorClient
from shared.schemas import AgentKind, EpisodeRequest, EpisodeState
from tests.regression.floor import check

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def test_twelve_episodes_finish_with_metrics(stack):
    async def main() -> list[Run]:
        client = OrchestratorClient(stack.url, timeout=30.0)
        try:
            eps = await dataset_episodes(
                client, split="test_unseen", difficulties=("easy", "medium", "hard"), per_difficulty=4
            )
            runs = [Run(EpisodeRequest(dataset_episode=e.id), "geonav", e, 0) for e in eps]
            await submit_all(client, runs)
            await wait_all(client, runs, timeout_s=900)
            return runs
        finally:
            await client.aclose()

    runs = asyncio.run(main())
    assert len(runs) >= 12
    assert {r.episode.difficulty for r in runs} == {"easy", "medium", "hard"}
    print(table(aggregate(runs, lambda r: (r.label, r.episode.difficulty)), ["agent", "difficulty"]))
    for r in runs:
        assert r.view is not None and r.view.status is EpisodeState.FINISHED, (r.episode.id, r.view and r.view.error)
        m = r.view.metrics
        assert m is not None and m.steps >= 1 and m.distances and len(m.distances) == m.steps + 1
    successes = sum(1 for r in runs if r.view and r.view.metrics and r.view.metrics.success)
    print(f"e2e floor: {successes}/{len(runs)}")
    check("e2e_twelve", len(runs), successes)


def test_greedy_and_random_baselines_run(stack):
    async def main() -> list[Run]:
        client = OrchestratorClient(stack.url, timeout=30.0)
        try:
            eps = await dataset_episodes(client, split="test_unseen", difficulties=("easy",), per_difficulty=1)
            runs = [
                Run(EpisodeRequest(dataset_episode=e.id, agent=a, seed=3), a.value, e, 0)
                for e in eps
                for a in (AgentKind.GREEDY, AgentKind.RANDOM)
            ]
            await submit_all(client, runs)
            await wait_all(client, runs, timeout_s=300)
            return runs
        finally:
            await client.aclose()

    for r in asyncio.run(main()):
        assert r.ok, (r.label, r.view and r.view.error)
