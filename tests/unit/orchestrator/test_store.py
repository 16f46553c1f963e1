from __future__ import annotations

import pytest

from services.orchestrator.store import EpisodeStore, Event
from shared.errors import Conflict, NotFound
from shared.schemas import EpisodeMetrics, EpisodeRequest, EpisodeState


def req(seed: int = 0) -> EpisodeRequest:
    return EpisodeRequest(dataset_episode="synthetic_block_0:3:0", seed=seed)


def test_insert_get_and_survive_reopen(tmp_path):
    path = tmp_path / "o.sqlite"
    s = EpisodeStore(path)
    v = s.insert("ep-1", req(), idem_key=None)
    assert v.status is EpisodeState.QUEUED and v.map_name == "synthetic_block_0"
    s.close()
    s2 = EpisodeStore(path)
    assert s2.get("ep-1").id == "ep-1"
    assert s2.unfinished() == ["ep-1"]


def test_idempotency_same_body_replays_different_body_conflicts(tmp_path):
    s = EpisodeStore(tmp_path / "o.sqlite")
    s.insert("ep-1", req(), idem_key="k1")
    assert s.find_idempotent("k1", req()).id == "ep-1"
    with pytest.raises(Conflict):
        s.find_idempotent("k1", req(seed=5))
    assert s.find_idempotent("other", req()) is None


def test_running_episodes_are_recovered_in_order_and_attempts_count(tmp_path):
    s = EpisodeStore(tmp_path / "o.sqlite")
    for i in range(3):
        s.insert(f"ep-{i}", req(i), idem_key=None)
    assert s.mark_running("ep-1") == 1
    s.append_events("ep-1", [Event(0, "step", {"step": 1})])
    s.finish(
        "ep-0",
        EpisodeState.FINISHED,
        metrics=EpisodeMetrics(
            ne=1, success=True, oracle_success=True, spl=1, path_length=1, reference_length=1, steps=1, stopped=True
        ),
    )
    assert s.unfinished() == ["ep-1", "ep-2"]
    assert s.mark_running("ep-1") == 2
    assert s.events("ep-1") == []  # the earlier attempt's events are discarded
    assert s.get("ep-0").metrics.success


def test_pagination_newest_first(tmp_path):
    s = EpisodeStore(tmp_path / "o.sqlite")
    for i in range(5):
        s.insert(f"ep-{i}", req(i), idem_key=None)
    page, cursor = s.page(status=None, limit=2, cursor=None)
    assert [v.id for v in page] == ["ep-4", "ep-3"]
    page2, cursor2 = s.page(status=None, limit=10, cursor=cursor)
    assert [v.id for v in page2] == ["ep-2", "ep-1", "ep-0"] and cursor2 is None
    with pytest.raises(NotFound):
        s.get("nope")
