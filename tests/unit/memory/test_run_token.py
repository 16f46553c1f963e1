"""Run tokens in memory: a batch without the episode's token is dropped before it can be held or
count as its step's batch, acks carry the token, and the token outlives a restart.

Issue 19's finding replayed in process: forged batches for future steps used to be buffered, and
the real batches were then dropped as duplicates.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator

import pytest
from fastapi.testclient import TestClient
from prometheus_client import CollectorRegistry

from services.memory.api import RUN_TOKEN_HEADER
from services.memory.app import create_app
from services.memory.ingest import consume, run_token_of
from services.memory.manager import EpisodeManager, ForgedBatch
from services.memory.metrics import MemoryMetrics
from services.memory.store import AsyncStore
from services.memory.toyscene import batch, lawnmower, toy_city
from shared import runtoken, topics
from shared.bus import BusMessage
from shared.schemas import DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit
from shared.schemas.observation import Envelope
from shared.settings.memory import MemorySettings
from tests.unit.memory.test_manager import RecordingAcks

pytestmark = pytest.mark.anyio

SCENE = toy_city(2, lots=2, n_rows=2, per_row=6)
POSES = lawnmower(SCENE, stride=60.0)
TOKEN = runtoken.issue()
INIT = MemoryEpisodeInit(priors=SCENE.priors, run_token=TOKEN)


def real(step: int) -> DetectionBatch:
    return batch("e1", step, SCENE.objects, POSES[step % len(POSES)])


def forged(step: int) -> DetectionBatch:
    """A plausible batch that would move the map: the objects seen from somewhere else."""
    return batch("e1", step, SCENE.objects, POSES[(step + 5) % len(POSES)])


async def make(tmp_path) -> tuple[EpisodeManager, RecordingAcks, AsyncStore, MemoryMetrics]:
    s = MemorySettings(data_dir=tmp_path)
    store = await AsyncStore.open(s.resolved_db_path())
    acks = RecordingAcks()
    metrics = MemoryMetrics(CollectorRegistry())
    m = EpisodeManager(store, s, metrics, acks)
    await m.restore()
    return m, acks, store, metrics


def dropped(metrics: MemoryMetrics, reason: str) -> float:
    return float(metrics.dropped.labels(reason)._value.get())


async def test_batches_without_the_token_are_dropped_and_counted_by_reason(tmp_path):
    m, acks, store, metrics = await make(tmp_path)
    await m.create("e1", INIT)
    with pytest.raises(ForgedBatch) as missing:
        await m.submit(forged(0))
    with pytest.raises(ForgedBatch) as wrong:
        await m.submit(forged(0), run_token=runtoken.issue())
    assert (missing.value.reason, missing.value.first) == ("no_token", True)
    assert (wrong.value.reason, wrong.value.first) == ("wrong_token", False)  # logged once per episode
    assert missing.value.code == "unauthorized" and TOKEN not in wrong.value.message
    assert (dropped(metrics, "no_token"), dropped(metrics, "wrong_token")) == (1, 1)
    assert acks.acks == [] and m.summary("e1").next_step == 0
    ack = await m.submit(real(0), run_token=TOKEN)
    assert (ack.step, ack.duplicate) == (0, False) and acks.tokens == [TOKEN]
    await store.close()


async def test_forged_future_steps_never_preempt_the_real_batches(tmp_path):
    clean, _, clean_store, _ = await make(tmp_path / "clean")
    attacked, acks, store, _ = await make(tmp_path / "attacked")
    for m in (clean, attacked):
        await m.create("e1", INIT)
    for step in range(1, 8):  # the finding: forgeries for every step ahead of the run
        for token in (None, runtoken.issue()):
            with pytest.raises(ForgedBatch):
                await attacked.submit(forged(step), run_token=token)
    assert attacked.summary("e1").buffered_steps == []
    for step in range(8):
        await clean.submit(real(step), run_token=TOKEN)
        ack = await attacked.submit(real(step), run_token=TOKEN)
        assert not ack.duplicate and not ack.buffered
    assert [a.step for a in acks.acks] == list(range(8)) and set(acks.tokens) == {TOKEN}
    view = await attacked.read("e1", lambda mem: mem.hsg(polygons=True))
    assert view == await clean.read("e1", lambda mem: mem.hsg(polygons=True))
    await clean_store.close()
    await store.close()


async def test_of_two_valid_batches_for_one_step_the_first_is_kept(tmp_path):
    m, acks, store, _ = await make(tmp_path)
    await m.create("e1", INIT)
    assert (await m.submit(real(1), run_token=TOKEN)).buffered
    assert (await m.submit(forged(1), run_token=TOKEN)).buffered  # a second valid one: held once only
    await m.submit(real(0), run_token=TOKEN)
    again = await m.submit(forged(1), run_token=TOKEN)
    assert again.duplicate and [a.step for a in acks.acks] == [0, 1, 1]
    stored = [DetectionBatch.from_bytes(b) for b in store.store.batches("e1")]
    assert stored[1] == real(1)
    await store.close()


async def test_the_token_survives_a_restart(tmp_path):
    m, _, store, _ = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(real(0), run_token=TOKEN)
    await store.close()
    again, acks, store, _ = await make(tmp_path)  # a new process on the same data directory
    with pytest.raises(ForgedBatch):
        await again.submit(forged(1))
    assert not (await again.submit(real(1), run_token=TOKEN)).duplicate
    assert acks.tokens == [TOKEN] and again.summary("e1").next_step == 2
    await store.close()


async def test_an_episode_opened_without_a_token_checks_none(tmp_path):
    m, acks, store, _ = await make(tmp_path)
    await m.create("e1", MemoryEpisodeInit(priors=SCENE.priors))
    await m.submit(real(0))
    await m.submit(real(1), run_token=runtoken.issue())
    assert [a.step for a in acks.acks] == [0, 1] and acks.tokens == [None, None]
    await store.close()


class Feed:
    """A subscription stand-in: the given messages, then the end of the stream."""

    def __init__(self, messages: list[BusMessage]) -> None:
        self.messages = messages

    async def __aiter__(self) -> AsyncIterator[BusMessage]:
        for msg in self.messages:
            yield msg


def on_bus(b: DetectionBatch, token: str | None, *, attachment: bytes | None = None) -> BusMessage:
    env = Envelope(episode_id=b.episode_id, step=b.step, producer="perception/x", run_token=token)
    return BusMessage(topics.detections(b.episode_id), b.to_bytes(), attachment or env.to_bytes())


async def test_the_bus_intake_reads_the_envelope_and_logs_forgeries_once(tmp_path, caplog):
    m, acks, store, metrics = await make(tmp_path)
    await m.create("e1", INIT)
    flood = [on_bus(forged(s), None) for s in range(1, 6)] + [on_bus(forged(6), runtoken.issue())]
    flood.append(on_bus(forged(7), TOKEN, attachment=b"not an envelope"))
    real_ones = [on_bus(real(s), TOKEN) for s in range(3)]
    with caplog.at_level(logging.WARNING, logger="geonav.memory.ingest"):
        await consume(Feed(flood + real_ones), m, metrics)  # type: ignore[arg-type]
    warnings = [r for r in caplog.records if r.name == "geonav.memory.ingest"]
    assert len(warnings) == 1 and "later ones of this episode are only counted" in warnings[0].getMessage()
    assert TOKEN not in caplog.text
    assert (dropped(metrics, "no_token"), dropped(metrics, "wrong_token")) == (6, 1)
    await m.drain()  # an ack may be held back until the previous step is applied
    assert [a.step for a in acks.acks] == [0, 1, 2] and m.summary("e1").buffered_steps == []
    assert run_token_of(None) is None and run_token_of(b"{") is None
    await store.close()


def test_http_batches_need_the_token_in_a_header(tmp_path):
    with TestClient(create_app(MemorySettings(data_dir=tmp_path), use_bus=False)) as c:
        assert c.post("/v1/episodes/e1", json=INIT.json_dict()).status_code == 201
        url, body = "/v1/episodes/e1/detections", real(0).to_bytes()
        json_type = {"content-type": "application/json"}
        r = c.post(url, content=body, headers=json_type)
        assert r.status_code == 401 and "no run token" in r.json()["error"]["message"]
        r = c.post(url, content=body, headers={**json_type, RUN_TOKEN_HEADER: runtoken.issue()})
        assert r.status_code == 401 and "another run's token" in r.json()["error"]["message"]
        r = c.post(url, content=body, headers={**json_type, RUN_TOKEN_HEADER: TOKEN})
        assert r.status_code == 200 and r.json()["step"] == 0
        assert TOKEN not in c.get("/v1/episodes/e1/summary").text


async def test_a_batch_of_an_earlier_run_does_not_count_for_the_re_run(tmp_path):
    """An orchestrator restart re-runs the episode under the same id with a new token: a late batch
    of the interrupted run is refused, not taken for the new run's step."""
    m, acks, store, _ = await make(tmp_path)
    await m.create("e1", INIT)
    await m.submit(real(0), run_token=TOKEN)
    await m.delete("e1")
    rerun = runtoken.issue()
    await m.create("e1", INIT.model_copy(update={"run_token": rerun}))
    with pytest.raises(ForgedBatch) as late:
        await m.submit(forged(0), run_token=TOKEN)
    assert late.value.reason == "wrong_token"
    await m.submit(real(0), run_token=rerun)
    assert acks.tokens == [TOKEN, rerun]
    await store.close()
