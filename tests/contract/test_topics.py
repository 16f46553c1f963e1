from __future__ import annotations

import pytest

from shared import topics


def test_keys_end_with_schema_and_version():
    assert topics.observation("ep-1") == "geonav/sim/obs/ep-1/observation/v1"
    assert topics.detections("ep-1") == "geonav/perception/det/ep-1/detections/v1"
    assert topics.applied("ep-1") == "geonav/memory/applied/ep-1/applied/v1"
    assert topics.worker_job("w0") == "geonav/perception/worker/w0/job/v1"


def test_wildcards_match_the_per_episode_keys():
    import zenoh

    for one, every in (
        (topics.observation("a"), topics.observations_all()),
        (topics.detections("a"), topics.detections_all()),
        (topics.applied("a"), topics.applied_all()),
        (topics.liveliness("perception-worker", "w1"), topics.liveliness_of("perception-worker")),
        (topics.liveliness("memory", "x"), topics.liveliness_all()),
    ):
        assert zenoh.KeyExpr(every).intersects(zenoh.KeyExpr(one))


def test_episode_and_liveliness_parsing():
    assert topics.episode_of(topics.detections("ep-9")) == "ep-9"
    assert topics.parse_liveliness(topics.liveliness("memory", "h-1")) == ("memory", "h-1")


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "a$b", "**", "x?y", "a b"])
def test_chunks_with_separators_or_wildcards_are_refused(bad):
    with pytest.raises(ValueError):
        topics.observation(bad)
