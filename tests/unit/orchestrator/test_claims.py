"""Claims on a real SQLite store: what a replica takes, keeps and gives up."""

from __future__ import annotations

import asyncio

import pytest

from services.orchestrator.runner.claims import Claims
from services.orchestrator.storage.sqlite import SqliteEpisodeStore
from shared.schemas import EpisodeRequest, EpisodeState

pytestmark = pytest.mark.anyio


def _claims(store, owner, taken, lost, wanted=4):
    return Claims(
        store, owner, lease_s=3.0, poll_s=0.01, wanted=lambda: wanted - len(taken), take=taken.append, lost=lost.extend
    )


async def test_a_finished_run_is_not_reported_lost_and_a_taken_over_one_is(tmp_path):
    store = SqliteEpisodeStore(tmp_path / "o.sqlite")
    for i in range(3):
        store.insert(f"ep-{i}", EpisodeRequest(dataset_episode="synthetic_block_0:3:0", seed=i), idem_key=None)
    taken: list[str] = []
    lost: list[str] = []
    claims = _claims(store, "a", taken, lost)
    claims.start()
    try:
        while len(taken) < 3:
            await asyncio.sleep(0.01)
        assert taken == ["ep-0", "ep-1", "ep-2"] and claims.held() == {"ep-0", "ep-1", "ep-2"}
        store.finish("ep-0", EpisodeState.FINISHED, owner="a")
        claims.done("ep-0")  # what the pool does once the end is recorded
        store.renew("a", lease_s=-1)  # a's leases lapse (it stalled) ...
        assert store.claim("b", lease_s=60, limit=1) == ["ep-1"]  # ... and b takes the oldest
        claims._renew()
        assert lost == ["ep-1"] and claims.held() == {"ep-2"}
    finally:
        await claims.stop()
        store.close()


async def test_a_restarted_replica_gets_its_own_runs_back_at_once(tmp_path):
    store = SqliteEpisodeStore(tmp_path / "o.sqlite")
    store.insert("ep-0", EpisodeRequest(dataset_episode="synthetic_block_0:3:0"), idem_key=None)
    assert store.claim("a", lease_s=60, limit=5) == ["ep-0"]
    taken: list[str] = []
    claims = _claims(store, "a", taken, [])
    claims.start()  # renews before its first claim: no waiting for the lease
    try:
        assert taken == ["ep-0"]
    finally:
        await claims.stop()
        store.close()
