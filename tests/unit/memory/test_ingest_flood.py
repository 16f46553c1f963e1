"""A flood of batches for made-up episode ids: every one counted, the log rate-limited."""

from __future__ import annotations

import logging

import pytest

from services.memory.ingest import Throttle, consume
from services.memory.toyscene import batch
from tests.unit.memory.test_run_token import INIT, POSES, SCENE, TOKEN, Feed, dropped, make, on_bus, real

pytestmark = pytest.mark.anyio


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


async def test_unknown_episodes_are_counted_each_and_logged_once_per_interval(tmp_path, caplog):
    m, acks, store, metrics = await make(tmp_path)
    await m.create("e1", INIT)
    clock = Clock()
    throttle = Throttle(10.0, clock)
    made_up = [on_bus(batch(f"forged-{i}", 1, SCENE.objects, POSES[1]), None) for i in range(500)]
    with caplog.at_level(logging.WARNING, logger="geonav.memory.ingest"):
        await consume(Feed([*made_up, on_bus(real(0), TOKEN)]), m, metrics, unknown=throttle)  # type: ignore[arg-type]
        lines = [r.getMessage() for r in caplog.records if r.name == "geonav.memory.ingest"]
        assert len(lines) == 1 and lines[0].startswith("dropped 1 batch(es) for unknown episodes, the last forged-0")
        clock.now += 9.9  # still inside the interval: counted, not logged
        await consume(Feed(made_up[:10]), m, metrics, unknown=throttle)  # type: ignore[arg-type]
        clock.now += 0.2  # the next one after 10 s reports everything dropped since the first line
        await consume(Feed(made_up[:1]), m, metrics, unknown=throttle)  # type: ignore[arg-type]
    lines = [r.getMessage() for r in caplog.records if r.name == "geonav.memory.ingest"]
    assert len(lines) == 2 and lines[1].startswith("dropped 510 batch(es) for unknown episodes")
    assert dropped(metrics, "unknown_episode") == 511
    assert [a.step for a in acks.acks] == [0]  # the real episode went on
    await store.close()


def test_the_throttle_reports_the_first_drop_at_once():
    clock = Clock()
    t = Throttle(5.0, clock)
    assert [t.hit(), t.hit(), t.hit()] == [1, 0, 0]
    clock.now += 5.0
    assert t.hit() == 3
