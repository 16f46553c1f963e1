"""The episode store's behaviour, the same on SQLite and on a real PostgreSQL server.

One suite, two databases: what the API, the run pool and the hub rely on (commit before 202,
idempotency, restart order, events rewritten per attempt) must not depend on which one is
configured. The PostgreSQL cluster is Debian's server in a temp directory (tests/support/postgres.py).
"""

from __future__ import annotations

import threading

import psycopg
import pytest

from services.orchestrator.storage import open_store
from services.orchestrator.storage.base import Event
from services.orchestrator.storage.migrations import LATEST
from services.orchestrator.storage.postgres import PostgresEpisodeStore
from services.orchestrator.storage.sqlite import SqliteEpisodeStore
from shared.errors import ConfigError, Conflict, NotFound, Unavailable
from shared.schemas import EpisodeMetrics, EpisodeRequest, EpisodeState
from shared.settings import OrchestratorSettings
from tests.support.postgres import Cluster, throwaway_cluster, unavailable_reason

pytestmark = [pytest.mark.integration]

METRICS = EpisodeMetrics(
    ne=1, success=True, oracle_success=True, spl=1, path_length=1, reference_length=1, steps=1, stopped=True
)


@pytest.fixture(scope="module")
def cluster():
    if (why := unavailable_reason()) is not None:
        pytest.skip(why)
    with throwaway_cluster() as c:
        yield c


_counter = iter(range(10_000))


@pytest.fixture(params=["sqlite", "postgresql"])
def open_db(request, tmp_path):
    """A function that opens the store again on the same database (a restart), for either dialect."""
    if request.param == "sqlite":
        path = tmp_path / "o.sqlite"
        stores = []

        def reopen_sqlite():
            stores.append(SqliteEpisodeStore(path))
            return stores[-1]

        yield reopen_sqlite
    else:
        c: Cluster = request.getfixturevalue("cluster")
        dsn = c.create_database(f"t{next(_counter)}")
        stores = []

        def reopen_pg():
            stores.append(PostgresEpisodeStore(dsn))
            return stores[-1]

        yield reopen_pg
    for s in stores:
        s.close()


def req(seed: int = 0) -> EpisodeRequest:
    return EpisodeRequest(dataset_episode="synthetic_block_0:3:0", seed=seed)


def test_insert_get_and_survive_reopen(open_db):
    s = open_db()
    v = s.insert("ep-1", req(), idem_key=None)
    assert v.status is EpisodeState.QUEUED and v.map_name == "synthetic_block_0"
    s.close()
    s2 = open_db()
    assert s2.get("ep-1").id == "ep-1" and s2.unfinished() == ["ep-1"]
    assert s2.schema_version() == LATEST


def test_idempotency_same_body_replays_different_body_conflicts(open_db):
    s = open_db()
    s.insert("ep-1", req(), idem_key="k1")
    assert s.find_idempotent("k1", req()).id == "ep-1"
    with pytest.raises(Conflict):
        s.find_idempotent("k1", req(seed=5))
    assert s.find_idempotent("other", req()) is None
    # two replicas that both missed the key: the second insert answers with the first episode
    assert s.insert("ep-2", req(), idem_key="k1").id == "ep-1"


def test_running_episodes_are_recovered_in_order_and_attempts_count(open_db):
    s = open_db()
    for i in range(3):
        s.insert(f"ep-{i}", req(i), idem_key=None)
    assert s.mark_running("ep-1") == 1
    s.append_events("ep-1", [Event(0, "step", {"step": 1}), Event(1, "step", {"step": 2})])
    s.append_events("ep-1", [Event(1, "decision", {"x": 1})])  # a rewritten seq replaces the row
    assert [(e.seq, e.kind) for e in s.events("ep-1")] == [(0, "step"), (1, "decision")]
    assert [e.seq for e in s.events("ep-1", after=0, kinds=("decision",))] == [1]
    s.finish("ep-0", EpisodeState.FINISHED, metrics=METRICS)
    assert s.unfinished() == ["ep-1", "ep-2"] and s.count_active() == 2
    assert s.mark_running("ep-1") == 2
    assert s.events("ep-1") == []  # the earlier attempt's events are discarded
    assert s.get("ep-0").metrics.success and s.status_of("ep-0") is EpisodeState.FINISHED
    s.update_info("ep-1", step=7, pose=[1.0, 2.0, 50.0, 0.0], usage={"calls": 3}, bogus=1)
    view = s.get("ep-1")
    assert view.step == 7 and (view.pose.x, view.pose.z) == (1.0, 50.0) and view.reasoner_calls == 3
    assert s.request_of("ep-2").seed == 2


def test_pagination_newest_first_and_unknown_ids(open_db):
    s = open_db()
    for i in range(5):
        s.insert(f"ep-{i}", req(i), idem_key=None)
    page, cursor = s.page(status=None, limit=2, cursor=None)
    assert [v.id for v in page] == ["ep-4", "ep-3"]
    page2, cursor2 = s.page(status=None, limit=10, cursor=cursor)
    assert [v.id for v in page2] == ["ep-2", "ep-1", "ep-0"] and cursor2 is None
    assert s.page(status=EpisodeState.FINISHED, limit=10, cursor=None) == ([], None)
    for call in (s.get, s.status_of, s.request_of, s.mark_running):
        with pytest.raises(NotFound):
            call("nope")


def test_claims_are_disjoint_and_a_lapsed_lease_moves(open_db):
    a, b = open_db(), open_db()  # two replicas on one database
    for i in range(6):
        a.insert(f"ep-{i}", req(i), idem_key=None)
    assert a.claim("r1", lease_s=60, limit=4) == ["ep-0", "ep-1", "ep-2", "ep-3"]
    assert b.claim("r2", lease_s=60, limit=4) == ["ep-4", "ep-5"]
    assert b.claim("r2", lease_s=60, limit=4) == []  # nothing new; what it holds, renew lists
    assert b.renew("r2", lease_s=60) == ["ep-4", "ep-5"]
    a.finish("ep-0", EpisodeState.FINISHED, metrics=METRICS)
    assert a.renew("r1", lease_s=60) == ["ep-1", "ep-2", "ep-3"]
    assert a.renew("r1", lease_s=-1) == ["ep-1", "ep-2", "ep-3"]  # r1 stops renewing: lapsed at once
    assert b.claim("r2", lease_s=60, limit=10) == ["ep-1", "ep-2", "ep-3"]
    assert a.renew("r1", lease_s=60) == []  # taken over: r1 now knows it holds nothing
    assert a.finish("ep-1", EpisodeState.FAILED, error="late", owner="r1") is False  # fenced off
    assert b.status_of("ep-1") is EpisodeState.QUEUED
    a.append_events("ep-1", [Event(0, "step", {"by": "r1"})], owner="r1")  # fenced off too
    a.update_info("ep-1", owner="r1", step=99)
    b.append_events("ep-1", [Event(0, "step", {"by": "r2"})], owner="r2")
    assert b.finish("ep-1", EpisodeState.FINISHED, metrics=METRICS, owner="r2") is True
    b.append_events("ep-1", [Event(1, "status", {"status": "finished"})], owner="r2")  # after the end: still r2's
    assert [e.data for e in b.events("ep-1")] == [{"by": "r2"}, {"status": "finished"}]
    assert b.get("ep-1").step == 0
    b.release("r2", "ep-5")
    b.release("r1", "ep-4")  # not r1's: nothing happens
    assert a.claim("r1", lease_s=60, limit=10) == ["ep-5"]
    assert a.renew("r1", lease_s=60) == ["ep-5"]


def test_the_cheap_look_agrees_with_the_claim_and_a_handed_back_end_keeps_its_owner(open_db):
    a, b = open_db(), open_db()
    assert not a.any_claimable()
    a.insert("ep-0", req(0), idem_key=None)
    a.insert("ep-1", req(1), idem_key=None)
    assert a.any_claimable()
    assert a.claim("r1", lease_s=60, limit=5) == ["ep-0", "ep-1"]
    assert not b.any_claimable()  # both leased: nothing for r2
    assert a.renew("r1", lease_s=60, only={"ep-1"}) == ["ep-1"]  # a running replica renews what it runs
    assert a.renew("r1", lease_s=60, only=set()) == []
    a.finish("ep-0", EpisodeState.FINISHED, metrics=METRICS, owner="r1")
    a.release("r1", "ep-0")  # ended: the owner stays (its last events' fence)
    a.release("r1", "ep-1")
    assert b.any_claimable() and b.claim("r2", lease_s=60, limit=5) == ["ep-1"]
    a.append_events("ep-0", [Event(0, "status", {"status": "finished"})], owner="r1")
    assert [e.data for e in b.events("ep-0")] == [{"status": "finished"}]


def test_concurrent_claimers_never_take_one_episode_twice(open_db):
    stores = [open_db() for _ in range(4)]
    for i in range(40):
        stores[0].insert(f"ep-{i:02d}", req(i), idem_key=None)
    taken: dict[str, list[str]] = {}

    def claimer(k: int) -> None:
        mine = taken.setdefault(f"r{k}", [])
        while got := stores[k].claim(f"r{k}", lease_s=60, limit=3):
            mine.extend(got)

    threads = [threading.Thread(target=claimer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    everything = [e for ids in taken.values() for e in ids]
    assert sorted(everything) == [f"ep-{i:02d}" for i in range(40)]  # each exactly once


def test_migrations_bring_an_old_sqlite_file_up_to_date(tmp_path):
    """A database written before the migrations table existed opens, keeps its rows and gains the lease."""
    import sqlite3

    from services.orchestrator.storage.migrations import MIGRATIONS

    path = tmp_path / "old.sqlite"
    db = sqlite3.connect(path)
    for statement in MIGRATIONS[0].sqlite:
        db.execute(statement)
    db.execute(
        "INSERT INTO episodes (id, request, status, agent, created_at) VALUES (?, ?, 'queued', 'geonav', 0)",
        ("ep-old", req().model_dump_json()),
    )
    db.commit()
    db.close()
    s = SqliteEpisodeStore(path)
    assert s.schema_version() == LATEST and s.unfinished() == ["ep-old"]
    assert s.claim("r1", lease_s=5, limit=5) == ["ep-old"]
    s.close()


def test_replicas_starting_together_migrate_once(cluster):
    dsn = cluster.create_database(f"t{next(_counter)}")
    stores: list[PostgresEpisodeStore] = []
    threads = [threading.Thread(target=lambda: stores.append(PostgresEpisodeStore(dsn))) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert len(stores) == 4 and {s.schema_version() for s in stores} == {LATEST}
    with psycopg.connect(dsn) as conn:
        assert conn.execute("SELECT COUNT(*) FROM schema_migrations").fetchone()[0] == LATEST
    for s in stores:
        s.close()


def test_database_down_is_unavailable_with_a_reason_then_work_resumes(cluster):
    dsn = cluster.create_database(f"t{next(_counter)}")
    s = PostgresEpisodeStore(dsn)
    s.insert("ep-1", req(), idem_key=None)
    cluster.stop()
    try:
        with pytest.raises(Unavailable, match="episode database") as info:
            s.insert("ep-2", req(), idem_key=None)
        assert "password" not in str(info.value)
        with pytest.raises(Unavailable):
            s.get("ep-1")
    finally:
        cluster.restart()
    assert s.get("ep-1").id == "ep-1"  # the same store object reconnects by itself
    s.insert("ep-2", req(), idem_key=None)
    assert s.unfinished() == ["ep-1", "ep-2"]
    s.close()


def test_a_store_opened_while_the_database_is_down_migrates_when_it_comes_up(cluster):
    dsn = cluster.create_database(f"t{next(_counter)}")
    cluster.stop()
    try:
        s = PostgresEpisodeStore(dsn)
        with pytest.raises(Unavailable, match="unreachable"):
            s.count_active()
    finally:
        cluster.restart()
    assert s.count_active() == 0 and s.schema_version() == LATEST
    s.close()


def test_the_url_picks_the_store(tmp_path, cluster):
    sqlite_store = open_store(OrchestratorSettings(data_dir=tmp_path))
    assert isinstance(sqlite_store, SqliteEpisodeStore) and sqlite_store.path == tmp_path / "orchestrator.sqlite"
    sqlite_store.close()
    pg = open_store(OrchestratorSettings(data_dir=tmp_path, database_url=cluster.dsn()))
    assert isinstance(pg, PostgresEpisodeStore)
    pg.close()
    with pytest.raises(ConfigError, match="unknown scheme 'mysql'"):
        open_store(OrchestratorSettings(data_dir=tmp_path, database_url="mysql://x@y/z"))
