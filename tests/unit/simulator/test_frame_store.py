"""The simulator's frame store: retention per episode and overall, and the run token on a fetch."""

from __future__ import annotations

import pytest

from services.simulator.frame_store import FrameStore
from shared import topics
from shared.bus import IncomingQuery
from shared.errors import InvalidInput, NotFound, Unauthorized


def test_a_frame_is_served_with_its_run_token_only() -> None:
    store = FrameStore()
    store.hold("e", 0, b"pixels", "token-a")
    assert store.fetch("e", 0, "token-a") == b"pixels"
    with pytest.raises(Unauthorized, match="no run token"):
        store.fetch("e", 0, None)
    with pytest.raises(Unauthorized, match="another run's token"):
        store.fetch("e", 0, "token-b")
    assert (store.served, store.refused) == (1, 2)


def test_an_episode_without_a_token_checks_nothing() -> None:
    store = FrameStore()
    store.hold("e", 3, b"x", None)
    assert store.fetch("e", 3, None) == b"x"


def test_each_episode_keeps_its_last_frames() -> None:
    store = FrameStore(per_episode=2, max_frames=10)
    for seq in range(4):
        store.hold("e", seq, bytes([seq]), None)
    store.hold("f", 0, b"f", None)
    with pytest.raises(NotFound, match="no longer held"):
        store.fetch("e", 1, None)
    assert [store.fetch("e", s, None) for s in (2, 3)] == [b"\x02", b"\x03"]
    assert store.fetch("f", 0, None) == b"f" and len(store) == 3


def test_the_oldest_frame_goes_first_when_the_store_is_full() -> None:
    store = FrameStore(per_episode=4, max_frames=3)
    for i, ep in enumerate(("a", "b", "c", "d")):
        store.hold(ep, 0, ep.encode(), None)
        assert len(store) == min(i + 1, 3)
    with pytest.raises(NotFound):
        store.fetch("a", 0, None)
    store.hold("a", 1, b"again", None)  # an evicted episode's bookkeeping starts over cleanly
    assert store.fetch("a", 1, None) == b"again" and len(store) == 3


def test_the_queryable_reads_episode_and_seq_from_the_key() -> None:
    store = FrameStore()
    store.hold("ep-1", 5, b"frame", "tok")
    answer = store.answer(IncomingQuery(topics.frame("ep-1", 5), "", b"tok", None))
    assert answer.payload == b"frame"
    with pytest.raises(InvalidInput):
        store.answer(IncomingQuery("geonav/sim/frame/ep-1/x/v1", "", b"tok", None))
