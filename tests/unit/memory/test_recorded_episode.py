"""The scene graph of a recorded episode stays exactly what it was before the apply was made faster.

The fixture holds the init and the 30 detection batches of one real GeoNav episode as the memory
service stored them (classical detector, synthetic world, bench matrix run); the golden file holds a
digest of the resulting graph (every node with outline and embedding, every edge, the snapshot state)
taken with the code before the speed work. A speed change that alters one coordinate or one edge fails
here. Regenerate after an *intended* change of the graph with ``GEONAV_REGEN_GOLDEN=1``.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from services.memory.episode import EpisodeMemory
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit
from shared.settings.memory import MemorySettings

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "memory"
EPISODE = FIXTURES / "recorded_episode.json.gz"
GOLDEN = FIXTURES / "recorded_episode_hsg.json"


def recorded() -> tuple[str, MemoryEpisodeInit, list[DetectionBatch]]:
    doc = json.loads(gzip.decompress(EPISODE.read_bytes()))
    batches = [DetectionBatch.model_validate(b) for b in doc["batches"]]
    return doc["episode_id"], MemoryEpisodeInit.model_validate(doc["init"]), batches


def fingerprint(mem: EpisodeMemory) -> dict[str, Any]:
    """Counts to read and one digest over everything a reader or a snapshot can see."""
    view = mem.hsg(polygons=True, embeddings=True).model_dump_json()
    state = json.dumps(mem.graph.dump_state(), sort_keys=True)
    scm = json.dumps(mem.scm.dump_state(), sort_keys=True)
    digest = hashlib.sha256("\n".join((view, state, scm)).encode()).hexdigest()
    return {"counts": mem.graph.counts(), "digest": digest}


def test_the_recorded_episode_builds_the_same_graph_as_before():
    episode_id, init, batches = recorded()
    mem = EpisodeMemory(episode_id, init, MemorySettings())
    for b in batches:
        mem.apply(b)
    got = fingerprint(mem)
    if os.environ.get("GEONAV_REGEN_GOLDEN"):
        GOLDEN.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(GOLDEN.read_text())
    assert got["counts"] == want["counts"]
    assert got["digest"] == want["digest"]


def test_snapshot_and_replay_of_the_recorded_episode_give_the_same_graph():
    episode_id, init, batches = recorded()
    settings = MemorySettings()
    mem = EpisodeMemory(episode_id, init, settings)
    for b in batches[:17]:
        mem.apply(b)
    restored = EpisodeMemory.restore(episode_id, init, settings, mem.snapshot(), batches[17:])
    assert fingerprint(restored) == json.loads(GOLDEN.read_text())
