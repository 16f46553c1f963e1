"""The frame-by-reference key: one frame per (episode, envelope seq), parsed back exactly."""

from __future__ import annotations

import pytest

from shared import topics


def test_frame_key_round_trip() -> None:
    key = topics.frame("ep-1", 7)
    assert key == "geonav/sim/frame/ep-1/7/v1"
    assert topics.parse_frame(key) == ("ep-1", 7)


def test_frame_keys_match_the_wildcard() -> None:
    import zenoh

    assert zenoh.KeyExpr(topics.frames_all()).intersects(zenoh.KeyExpr(topics.frame("e", 0)))


@pytest.mark.parametrize("bad", ["geonav/sim/frame/e/x/v1", "geonav/sim/obs/e/1/v1", "geonav/sim/frame/e/1"])
def test_parse_frame_refuses_other_keys(bad: str) -> None:
    with pytest.raises(ValueError):
        topics.parse_frame(bad)


def test_frame_refuses_bad_chunks() -> None:
    with pytest.raises(ValueError):
        topics.frame("a/b", 1)
    with pytest.raises(ValueError):
        topics.frame("a", -1)
