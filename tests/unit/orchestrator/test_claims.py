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


def _writes(store: SqliteEpisodeStore) -> list[str]:
    """Every statement the store's connection runs from now on that could take the writer lock."""
    seen: list[str] = []

    def note(sql: str) -> None:
        if sql.lstrip().upper().startswith(("UPDATE", "INSERT", "DELETE", "BEGIN")):
            seen.append(sql)

    store._db.set_trace_callback(note)
    return seen


async def test_an_idle_poll_only_reads_and_a_poll_with_work_claims(tmp_path):
    store = SqliteEpisodeStore(tmp_path / "o.sqlite")
    taken: list[str] = []
    claims = _claims(store, "a", taken, [])
    claims.poll()  # the first round: takes back nothing, holds nothing
    writes = _writes(store)
    for _ in range(3):
        claims._renewed = None  # a renewal is due every round: with nothing held it writes nothing either
        claims.poll()
    assert writes == [] and taken == []
    store.insert("ep-0", EpisodeRequest(dataset_episode="synthetic_block_0:3:0"), idem_key=None)
    writes.clear()
    claims.poll()
    assert taken == ["ep-0"] and any(w.lstrip().upper().startswith("UPDATE") for w in writes)
    store.close()


async def test_a_full_replica_does_not_even_look(tmp_path):
    store = SqliteEpisodeStore(tmp_path / "o.sqlite")
    store.insert("ep-0", EpisodeRequest(dataset_episode="synthetic_block_0:3:0"), idem_key=None)
    taken: list[str] = []
    claims = _claims(store, "a", taken, [], wanted=0)
    claims.poll()
    assert taken == [] and store.any_claimable()
    store.close()


async def test_handed_back_episodes_are_claimed_by_another_replica_at_once(tmp_path):
    store = SqliteEpisodeStore(tmp_path / "o.sqlite")
    for i in range(3):
        store.insert(f"ep-{i}", EpisodeRequest(dataset_episode="synthetic_block_0:3:0", seed=i), idem_key=None)
    taken: list[str] = []
    claims = Claims(
        store, "a", lease_s=3600.0, poll_s=60.0, wanted=lambda: 3 - len(taken), take=taken.append, lost=[].extend
    )
    claims.poll()
    assert taken == ["ep-0", "ep-1", "ep-2"]
    store.finish("ep-0", EpisodeState.FINISHED, owner="a")  # ended: not handed back, keeps its fence
    claims.done("ep-0")
    assert store.claim("b", lease_s=60, limit=5) == []  # an hour's lease: b could not take them
    assert claims.release_held(claims.held()) == ["ep-1", "ep-2"]
    assert claims.held() == set()
    assert store.claim("b", lease_s=60, limit=5) == ["ep-1", "ep-2"]
    assert store.get("ep-0").status is EpisodeState.FINISHED
    assert store.renew("a", lease_s=60) == []
    store.close()


async def test_an_episode_dropped_without_handing_back_lapses_instead_of_being_renewed(tmp_path):
    """The run pool drops an episode whose end it could not record (the store failed): it must be
    re-run by whoever claims it after the lease, not renewed forever with the episodes still held."""
    store = SqliteEpisodeStore(tmp_path / "o.sqlite")
    for i in range(2):
        store.insert(f"ep-{i}", EpisodeRequest(dataset_episode="synthetic_block_0:3:0", seed=i), idem_key=None)
    taken: list[str] = []
    claims = _claims(store, "a", taken, [])
    claims.poll()
    assert taken == ["ep-0", "ep-1"]
    claims.done("ep-0")
    store.renew("a", lease_s=-1)  # both leases run out ...
    claims._renew()  # ... and a renews only the one it still runs
    assert store.claim("b", lease_s=60, limit=5) == ["ep-0"]
    store.close()
