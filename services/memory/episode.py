"""One episode's memory — the SCM and the HSG — and its snapshot codec. No I/O here.

A batch changes the state only through :meth:`EpisodeMemory.apply`, so replaying the stored batches
in step order reproduces the state, and a snapshot (the node states, the pose list) plus the batches
after it reproduces it too: every derived structure (edges, rows, the explored raster) is rebuilt
from those by the same code.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Iterable

from services.memory.hsg.graph import ApplyStats, SceneGraph
from services.memory.hsg.merge import MergeConfig
from services.memory.hsg.nodes import ObjectNode
from services.memory.hsg.query import QueryExecutor
from services.memory.scm.layers import scm_layers
from services.memory.scm.render import ScmRenderer
from services.memory.scm.state import CognitiveMap
from shared.errors import Conflict, InvalidInput
from shared.geometry import Pose4D
from shared.schemas.decision import ScmLayers
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import MemoryEpisodeInit, MemorySummary, SceneGraphView
from shared.schemas.query import ChainError, QueryRequest, QueryResult
from shared.settings.memory import MemorySettings

SNAPSHOT_FORMAT = 1


def merge_config(settings: MemorySettings) -> MergeConfig:
    return MergeConfig(settings.merge_gamma, settings.merge_rho, settings.merge_sigma_m, settings.merge)


class EpisodeMemory:
    def __init__(self, episode_id: str, init: MemoryEpisodeInit, settings: MemorySettings) -> None:
        self.episode_id = episode_id
        self.init = init
        self.settings = settings
        self.graph = SceneGraph(init.priors, settings.rules, merge_config(settings), edges_enabled=init.hsg_enabled)
        self.scm = CognitiveMap(init.priors, settings.scm.explored_cell_m)
        self.renderer = ScmRenderer(self.graph.landmark_nodes(), settings.scm)
        self.next_step = init.first_step
        self.last_applied: int | None = None

    # --- updates ---------------------------------------------------------------------------

    def apply(self, batch: DetectionBatch) -> ApplyStats:
        """Apply the batch of ``next_step`` (the caller orders them)."""
        if batch.step != self.next_step:
            raise InvalidInput(f"step {batch.step} applied out of order (expected {self.next_step})")
        self.scm.add_observation(batch.step, Pose4D(*batch.pose), batch.ground_level, batch.image_size)
        stats = self.graph.apply(batch.detections, batch.step)
        self.last_applied = batch.step
        self.next_step = batch.step + 1
        return stats

    # --- reads -----------------------------------------------------------------------------

    def objects(self) -> list[ObjectNode]:
        return list(self.graph.objects.values())

    def png(self, size: int, window_m: float | None) -> bytes:
        self._require_scm()
        return self.renderer.png(self.scm, self.objects(), size, window_m)

    def layers(self, cell_m: float | None) -> ScmLayers:
        self._require_scm()
        return scm_layers(self.scm, self.objects(), cell_m or self.settings.scm.layers_cell_m)

    def hsg(self, *, polygons: bool = False, embeddings: bool = False) -> SceneGraphView:
        return self.graph.view(self.episode_id, polygons=polygons, embeddings=embeddings)

    def query(self, req: QueryRequest) -> QueryResult:
        if not self.init.hsg_enabled:
            raise Conflict(f"episode {self.episode_id} was initialised with hsg_enabled=false")
        try:
            return QueryExecutor(self.graph, self.settings.rules).run(req)
        except ChainError as exc:
            raise InvalidInput(f"chain {exc}", details={"step": exc.step, "reason": exc.reason}) from None

    def summary(self, pending: Iterable[int] = (), *, created: bool = False) -> MemorySummary:
        counts = self.graph.counts()
        per_class: dict[str, int] = {}
        for o in self.graph.objects.values():
            per_class[o.object_class.value] = per_class.get(o.object_class.value, 0) + 1
        return MemorySummary(
            episode_id=self.episode_id,
            map_name=self.init.priors.map_name,
            hsg_enabled=self.init.hsg_enabled,
            scm_enabled=self.init.scm_enabled,
            created=created,
            first_step=self.init.first_step,
            last_applied_step=self.last_applied,
            next_step=self.next_step,
            buffered_steps=sorted(pending),
            nodes_per_layer={k: counts[k] for k in ("block", "landmark", "object")},
            edges=counts["edges"],
            edges_per_relation={k.split(".", 1)[1]: v for k, v in counts.items() if k.startswith("edges.")},
            objects_per_class=dict(sorted(per_class.items())),
            poses=len(self.scm.poses),
            explored_m2=self.scm.explored_m2(),
        )

    def _require_scm(self) -> None:
        if not self.init.scm_enabled:
            raise Conflict(f"episode {self.episode_id} was initialised with scm_enabled=false")

    # --- snapshots -------------------------------------------------------------------------

    def snapshot(self) -> bytes:
        state = {
            "format": SNAPSHOT_FORMAT,
            "last_applied": self.last_applied,
            "next_step": self.next_step,
            "scm": self.scm.dump_state(),
            "hsg": self.graph.dump_state(),
        }
        return zlib.compress(json.dumps(state, separators=(",", ":")).encode(), 3)

    @classmethod
    def restore(
        cls,
        episode_id: str,
        init: MemoryEpisodeInit,
        settings: MemorySettings,
        snapshot: bytes | None,
        batches: Iterable[DetectionBatch],
    ) -> EpisodeMemory:
        """Snapshot (if any) then replay the batches after it, in step order."""
        ep = cls(episode_id, init, settings)
        if snapshot is not None:
            state = json.loads(zlib.decompress(snapshot))
            if state.get("format") != SNAPSHOT_FORMAT:
                raise InvalidInput(f"snapshot of {episode_id} has format {state.get('format')!r}")
            ep.scm = CognitiveMap.from_state(init.priors, state["scm"], settings.scm.explored_cell_m)
            ep.graph = SceneGraph.from_state(
                init.priors, state["hsg"], settings.rules, merge_config(settings), edges_enabled=init.hsg_enabled
            )
            ep.renderer = ScmRenderer(ep.graph.landmark_nodes(), settings.scm)
            ep.last_applied = state["last_applied"]
            ep.next_step = int(state["next_step"])
        for b in batches:
            if b.step >= ep.next_step:
                ep.apply(b)
        return ep
