"""Snapshot + replay rebuilds exactly the state that incremental updates produced."""

from __future__ import annotations

import random

import pytest

from services.memory.episode import EpisodeMemory
from services.memory.hsg.graph import SceneGraph
from services.memory.toyscene import batch, lawnmower, toy_city
from shared.errors import InvalidInput
from shared.schemas import DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit
from shared.settings.memory import MemorySettings


@pytest.fixture(scope="module")
def episode() -> tuple[MemoryEpisodeInit, list[DetectionBatch]]:
    scene = toy_city(3, lots=4, n_rows=3, per_row=8)
    rng = random.Random(5)
    poses = lawnmower(scene, stride=45.0)[:24]
    batches = [batch("ep", k, scene.objects, p, rng=rng, embedding_noise=0.03) for k, p in enumerate(poses)]
    return MemoryEpisodeInit(priors=scene.priors), batches


def _state(mem: EpisodeMemory) -> tuple[str, str]:
    return mem.hsg(polygons=True, embeddings=True).model_dump_json(), mem.layers(2.0).model_dump_json()


def test_replay_and_snapshot_restore_are_identical_to_the_live_state(episode):
    init, batches = episode
    settings = MemorySettings()
    live = EpisodeMemory("ep", init, settings)
    snap = None
    for b in batches:
        live.apply(b)
        if b.step == 11:
            snap = live.snapshot()
    assert len(live.graph.objects) > 30 and live.graph.edges.per_relation
    replayed = EpisodeMemory.restore("ep", init, settings, None, batches)
    restored = EpisodeMemory.restore("ep", init, settings, snap, batches)  # skips the steps ≤ 11
    assert _state(replayed) == _state(live)
    assert _state(restored) == _state(live)
    assert restored.next_step == live.next_step == len(batches)
    # and continuing after the restore behaves like continuing live
    extra = batches[3].model_copy(update={"step": len(batches)})
    live.apply(extra)
    restored.apply(extra)
    assert _state(restored) == _state(live)


def test_the_graph_is_a_function_of_its_node_states(episode):
    init, batches = episode
    g = SceneGraph(init.priors)
    for b in batches:
        g.apply(b.detections, b.step)
    rebuilt = SceneGraph.from_state(init.priors, g.dump_state())
    assert rebuilt.view("x", polygons=True) == g.view("x", polygons=True)


def test_batches_must_come_in_order(episode):
    init, batches = episode
    mem = EpisodeMemory("ep", init, MemorySettings())
    with pytest.raises(InvalidInput, match="out of order"):
        mem.apply(batches[1])
