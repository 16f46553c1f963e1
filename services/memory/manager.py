"""Episodes, step ordering and durability: the memory service's core loop.

Per episode, batches are taken strictly in step order: the batch of ``next_step`` is appended to the
log (one small SQLite write), acknowledged (``AppliedAck`` on the bus, BLOCK put; held back in a task
until the previous step is applied, so memory is never more than one apply behind), and then
folded into the SCM and HSG off the event loop by a task of its own, chained after the episode's
previous apply; a read of the episode (query, layers, summary…) waits until every acknowledged step
is folded in (:meth:`EpisodeManager.settled`), so no reader sees the state before an acknowledged
step. The apply (milliseconds) overlaps the orchestrator's next step instead of sitting between the
detections and the ack, and the bus consumer does not wait for it either (:meth:`EpisodeManager.take`):
with eight episodes in flight, a batch used to queue behind the applies of the other seven. Reads and
applies exclude each other (``Slot.state``), the log append and the ack only each other (``Slot.lock``),
so a query no longer holds back the next step's ack. The applies of all episodes run one at a time on
one thread (``memory-apply``), in the order they were taken: they are pure Python under the GIL, so
running several at once finished none sooner and kept the event loop from the GIL (a first version
ran them on the default pool: memory's loop lag with 8 episodes in flight went from 14.6 to 32.0 ms mean).

A batch of an earlier step is a duplicate (re-acknowledged with ``duplicate=True``, nothing changes);
a later step is held until the steps before it arrive (a bounded buffer). A failed append changes
nothing (the batch was not taken); a batch the graph cannot take after its ack is kept, and replayed,
without its detections.

Recovery is snapshot + replay: a snapshot is written every ``snapshot_every`` steps after the apply,
and a restart rebuilds an episode from its latest snapshot and the logged batches after it, when it
is first used, not at start-up: rebuilding every episode ever stored before turning ready made the
restart time grow with the history (about a second per episode here) until it outlasted the
orchestrator's retry window. A ``kill -9`` at any point loses no acknowledged step.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from services.memory.episode import EpisodeMemory
from services.memory.metrics import MemoryMetrics
from services.memory.ownership import NotOwner, Ownership, SoleOwner
from services.memory.store import AsyncStore, LogStore, StoredEpisode
from shared import runtoken, topics
from shared.bus import Bus
from shared.errors import Conflict, GeoNavError, InvalidInput, NotFound, TooManyRequests, Unauthorized
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import AppliedAck, MemoryEpisodeInit, MemorySummary
from shared.schemas.observation import Envelope
from shared.schemas.query import QueryRequest, QueryResult
from shared.settings.memory import MemorySettings

log = logging.getLogger("geonav.memory.manager")

T = TypeVar("T")


class AckSink(Protocol):
    async def publish(self, ack: AppliedAck, run_token: str | None = None) -> None: ...


class BusAcks:
    """Acks on ``topics.applied(episode)`` with congestion control BLOCK (a step depends on them),
    the episode's run token in the envelope (the orchestrator drops an ack without it)."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus

    async def publish(self, ack: AppliedAck, run_token: str | None = None) -> None:
        env = Envelope(
            episode_id=ack.episode_id,
            step=ack.step,
            producer="memory",
            schema_ref=AppliedAck.schema_id(),
            run_token=run_token,
        )
        await self.bus.put(topics.applied(ack.episode_id), ack.to_bytes(), attachment=env.to_bytes())


class NoAcks:
    async def publish(self, ack: AppliedAck, run_token: str | None = None) -> None:
        return None


@dataclass
class Slot:
    memory: EpisodeMemory
    init_hash: str
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)  # step order: the log append and the ack
    state: asyncio.Lock = field(default_factory=asyncio.Lock)  # the memory itself: one apply or one read
    applying: asyncio.Task[None] | None = None  # the episode's last scheduled apply (they run in order)
    acking: asyncio.Task[None] | None = None  # the episode's last held-back ack (see ``_take``)
    pending: dict[int, DetectionBatch] = field(default_factory=dict)
    since_snapshot: int = 0
    forgeries_logged: bool = False  # a batch without the run token was logged (once per episode)
    #: The step the log takes next: ahead of ``memory.next_step`` while logged batches wait for their apply.
    next_log: int = -1

    def __post_init__(self) -> None:
        if self.next_log < 0:
            self.next_log = self.memory.next_step

    @property
    def run_token(self) -> str | None:
        return self.memory.init.run_token


class ForgedBatch(Unauthorized):
    """A batch without the episode's run token (counted under ``reason``; ``first`` is true for the
    first of its episode, the one the caller logs at warning: a flood costs one line, not one each)."""

    def __init__(self, episode_id: str, step: int, reason: runtoken.Refusal, first: bool) -> None:
        said = "no run token" if reason == "no_token" else "another run's token"
        super().__init__(f"the batch for step {step} of episode {episode_id} carries {said}")
        self.reason = reason
        self.first = first


def init_hash(init: MemoryEpisodeInit) -> str:
    return hashlib.sha256(init.to_bytes()).hexdigest()


class EpisodeManager:
    def __init__(
        self,
        store: AsyncStore,
        settings: MemorySettings,
        metrics: MemoryMetrics,
        acks: AckSink,
        ownership: Ownership | None = None,
    ) -> None:
        self.store = store
        self.ownership: Ownership = ownership or SoleOwner()
        self.settings = settings
        self.metrics = metrics
        self.acks = acks
        self.ready = False
        self._slots: dict[str, Slot] = {}
        self._stored: dict[str, str] = {}  # in the store, not rebuilt yet: episode id -> init hash
        self._admin = asyncio.Lock()
        self._loading = asyncio.Lock()
        self._applier = ThreadPoolExecutor(max_workers=1, thread_name_prefix="memory-apply")

    # --- lifecycle -------------------------------------------------------------------------

    async def restore(self) -> None:
        """Index the stored episodes; each is rebuilt (snapshot + replay) on first use (:meth:`ensure`)."""
        if not self.ownership.shared:  # shared: an episode is loaded once its lease is taken (_own)
            self._stored = await self.store.run(self.store.store.episode_index)
        self._gauges()
        self.ready = True
        if self._stored:
            log.info("%d stored episodes, each rebuilt on first use", len(self._stored))

    async def ensure(self, episode_id: str, *, creating: bool = False) -> None:
        """Rebuild a stored episode now if it is not in memory yet (off the event loop); with
        replicas, own it first (:class:`~services.memory.pgstore.NotOwner` when another does)."""
        if self.ownership.shared:
            await self._own(episode_id, creating)
            return
        if episode_id in self._slots or episode_id not in self._stored:
            return
        async with self._loading:
            if episode_id not in self._stored:  # loaded (or deleted) while we waited
                return
            started = time.perf_counter()
            row = await self.store.run(self.store.store.episode, episode_id)
            if row is not None:
                self._slots[episode_id] = await self.store.run(self._load, row)
                log.info("episode %s rebuilt from the store in %.2fs", episode_id, time.perf_counter() - started)
            self._stored.pop(episode_id, None)
            self._gauges()

    async def _own(self, episode_id: str, creating: bool) -> None:
        """Take (or keep) the episode's lease; rebuild it from the shared log when it was not held
        without a break until now (another replica may have extended the log meanwhile)."""
        if episode_id in self._slots and self.ownership.holds(episode_id):
            return
        async with self._loading:
            fresh = await self.ownership.acquire(episode_id)
            if episode_id in self._slots and not fresh:
                return
            self._slots.pop(episode_id, None)
            started = time.perf_counter()
            row = await self.store.run(self.store.store.episode, episode_id)
            if row is None:
                if not creating:  # nothing to own: no lease kept for a made-up id
                    self.ownership.forget(episode_id)
                return
            self._slots[episode_id] = await self.store.run(self._load, row)
            log.info("episode %s taken on and rebuilt in %.2fs", episode_id, time.perf_counter() - started)
            self._gauges()

    def lost(self, episode_ids: list[str]) -> None:
        """Episodes another replica took over: forget them (a later use takes them back, rebuilt)."""
        for episode_id in episode_ids:
            self._slots.pop(episode_id, None)
            self.ownership.forget(episode_id)
        self._gauges()

    def _load(self, row: StoredEpisode) -> Slot:
        """(store thread) One episode from its init, snapshot and batches."""
        store: LogStore = self.store.store
        init = MemoryEpisodeInit.from_bytes(row.init_json)
        if row.snapshot is not None:
            after = [DetectionBatch.from_bytes(b) for b in store.batches(row.episode_id, row.snapshot_step)]
            try:
                mem = EpisodeMemory.restore(row.episode_id, init, self.settings, row.snapshot, after)
                return Slot(mem, row.init_hash, since_snapshot=len(after))
            except (GeoNavError, ValueError, KeyError) as exc:
                log.warning("snapshot of %s unusable (%s): replaying every batch", row.episode_id, exc)
        batches = [DetectionBatch.from_bytes(b) for b in store.batches(row.episode_id)]
        mem = EpisodeMemory.restore(row.episode_id, init, self.settings, None, batches)
        return Slot(mem, row.init_hash, since_snapshot=len(batches))

    async def _reload(self, episode_id: str) -> None:
        rows = [r for r in await self.store.run(self.store.store.episodes) if r.episode_id == episode_id]
        if not rows:
            self._slots.pop(episode_id, None)
            return
        fresh = await self.store.run(self._load, rows[0])
        old = self._slots.get(episode_id)
        if old is not None:
            fresh.pending = old.pending
            fresh.lock, fresh.state, fresh.applying, fresh.acking = old.lock, old.state, old.applying, old.acking
            fresh.next_log = max(fresh.next_log, old.next_log)  # a batch logged while the store was read
        self._slots[episode_id] = fresh

    def _gauges(self) -> None:
        self.metrics.episodes.set(len(self._slots))
        self.metrics.objects.set(sum(len(s.memory.graph.objects) for s in self._slots.values()))

    # --- episodes --------------------------------------------------------------------------

    def episode_ids(self) -> list[str]:
        return sorted({*self._slots, *self._stored})

    def get(self, episode_id: str) -> Slot:
        """The episode's slot; a stored one not rebuilt yet is rebuilt synchronously (async callers
        ``await ensure()`` first, so the event loop never waits on a rebuild)."""
        slot = self._slots.get(episode_id)
        if slot is None and episode_id in self._stored:
            row = self.store.run_blocking(self.store.store.episode, episode_id)
            if row is not None:
                slot = self._slots[episode_id] = self.store.run_blocking(self._load, row)
            self._stored.pop(episode_id, None)
        if slot is None:
            raise NotFound(f"memory has no episode {episode_id!r} (POST /v1/episodes/{episode_id} first)")
        return slot

    def summary(self, episode_id: str) -> MemorySummary:
        slot = self.get(episode_id)
        return slot.memory.summary(slot.pending)

    async def create(self, episode_id: str, init: MemoryEpisodeInit) -> MemorySummary:
        """Idempotent for the same body; a different body for an existing id is a conflict."""
        digest = init_hash(init)
        await self.ensure(episode_id, creating=True)
        async with self._admin:
            slot = self._slots.get(episode_id)
            if slot is not None:
                if slot.init_hash != digest:
                    raise Conflict(
                        f"episode {episode_id!r} exists with other priors or flags (DELETE it first to re-initialise)"
                    )
                return slot.memory.summary(slot.pending)
            mem = EpisodeMemory(episode_id, init, self.settings)
            await self.store.run(self.store.store.put_episode, episode_id, init.to_bytes(), digest, time.time_ns())
            self._slots[episode_id] = Slot(mem, digest)
            self._gauges()
            log.info(
                "episode %s initialised (%s, %d landmarks)",
                episode_id,
                init.priors.map_name,
                len(init.priors.landmarks),
            )
            return mem.summary(created=True)

    async def delete(self, episode_id: str) -> None:
        await self.ensure(episode_id)
        async with self._admin:
            slot = self.get(episode_id)
            async with slot.lock:
                await self._applied(episode_id)
                await self.store.run(self.store.store.delete_episode, episode_id)
                self._slots.pop(episode_id, None)
                self.ownership.forget(episode_id)
            self._gauges()
            log.info("episode %s deleted", episode_id)

    # --- batches ---------------------------------------------------------------------------

    async def settled(self, episode_id: str) -> None:
        """Wait until every acknowledged step of the episode is folded in (reads call this first)."""
        slot = self._slots.get(episode_id)
        if slot is not None and slot.lock.locked():
            async with slot.lock:
                pass
        await self._applied(episode_id)

    async def _applied(self, episode_id: str) -> None:
        """Wait for the episode's scheduled applies (callable under the slot's lock)."""
        while (slot := self._slots.get(episode_id)) is not None and slot.applying is not None:
            task = slot.applying
            if task.done():
                break
            await asyncio.wait([task])  # an apply never raises; a cancelled one (shutdown) ends the wait too

    async def drain(self) -> None:
        """Wait for every scheduled apply and held-back ack, then stop the apply thread (before the store closes)."""
        for episode_id in list(self._slots):
            await self.settled(episode_id)
            slot = self._slots.get(episode_id)
            if slot is not None and slot.acking is not None:
                await asyncio.wait([slot.acking])  # a held-back ack goes out before the bus closes
        self._applier.shutdown(wait=True)

    async def submit(self, batch: DetectionBatch, raw: bytes | None = None, run_token: str | None = None) -> AppliedAck:
        """:meth:`take`, then wait for the apply; the returned ack counts ``objects_total`` after the
        step's own detections (the published one, sent before the apply, cannot)."""
        ack = await self.take(batch, raw, run_token)
        if ack.buffered or ack.duplicate:
            return ack
        await self.settled(batch.episode_id)
        return ack.model_copy(update={"objects_total": len(self.get(batch.episode_id).memory.graph.objects)})

    async def take(self, batch: DetectionBatch, raw: bytes | None = None, run_token: str | None = None) -> AppliedAck:
        """Log and acknowledge (in order) and schedule the apply, buffer (future step) or
        re-acknowledge (duplicate); returns the ack as published, without waiting for the apply.

        ``raw`` is the batch as it arrived (stored as is, not serialised again); ``run_token`` is
        the one its envelope carried.

        Origin before order: a batch without the episode's run token is refused
        (:class:`ForgedBatch`) before it is compared with ``next_step`` or the buffer, so it is never
        held, never acknowledged and never counts as the step's batch. Issue 19 found forged batches
        for *future* steps held here and the real ones then dropped as duplicates. Of two batches
        with the valid token for one step the first is kept (a later one is a duplicate): both came
        through the dispatcher, the only login the ACL lets publish detections, and the dispatcher
        publishes only the reply of the worker it assigned the frame to (a republished frame is
        detected again, and the same frame gives the same batch), so the first valid batch is the
        assigned worker's, and keeping it keeps the run deterministic.
        """
        await self.ensure(batch.episode_id)
        slot = self.get(batch.episode_id)
        why = runtoken.refusal(slot.run_token, run_token)
        if why is not None:
            self.metrics.dropped.labels(why).inc()
            unlogged = not slot.forgeries_logged
            slot.forgeries_logged = True
            raise ForgedBatch(batch.episode_id, batch.step, why, unlogged)
        if batch.pose.z - batch.ground_level <= 0:
            raise InvalidInput(f"step {batch.step}: the pose is not above the ground (z ≤ ground level)")
        if batch.step < slot.memory.init.first_step:
            raise InvalidInput(f"step {batch.step} is before the episode's first step {slot.memory.init.first_step}")
        async with slot.lock:
            slot = self.get(batch.episode_id)  # a reload may have replaced it while we waited
            if batch.step < slot.next_log:
                self.metrics.batches.labels("duplicate").inc()
                ack = self._ack(slot, batch, duplicate=True)
                await self.acks.publish(ack, slot.run_token)
                return ack
            if batch.step > slot.next_log:
                if batch.step not in slot.pending and len(slot.pending) >= self.settings.max_buffered_steps:
                    self.metrics.dropped.labels("buffer_full").inc()
                    raise TooManyRequests(
                        f"episode {batch.episode_id}: {len(slot.pending)} future steps already held "
                        f"while waiting for step {slot.next_log}"
                    )
                slot.pending.setdefault(batch.step, batch)
                self.metrics.batches.labels("buffered").inc()
                return self._ack(slot, batch, buffered=True)
            first = await self._take(slot, batch, raw)
            while True:
                slot = self.get(batch.episode_id)
                nxt = slot.pending.pop(slot.next_log, None)
                if nxt is None:
                    break
                await self._take(slot, nxt, None)
        return first

    def _ack(self, slot: Slot, batch: DetectionBatch, **flags: bool) -> AppliedAck:
        return AppliedAck(
            episode_id=batch.episode_id,
            step=batch.step,
            detections=len(batch.detections),
            objects_total=len(slot.memory.graph.objects),
            **flags,
        )

    async def _take(self, slot: Slot, batch: DetectionBatch, raw: bytes | None) -> AppliedAck:
        """Append to the log, acknowledge, then schedule the apply (the caller holds the slot's lock)."""
        t0 = time.perf_counter()
        blob = raw if raw is not None else batch.to_bytes()
        try:
            await self.store.run(self.store.store.append_batch, batch.episode_id, batch.step, blob)
        except NotOwner:  # taken over since this replica last renewed: the new owner logs it
            self.metrics.dropped.labels("not_owner").inc()
            self.lost([batch.episode_id])
            raise
        except GeoNavError:
            log.exception("logging step %d of %s failed; the batch was not taken", batch.step, batch.episode_id)
            self.metrics.dropped.labels("store_error").inc()
            raise
        self.metrics.commit_seconds.observe(time.perf_counter() - t0)
        slot.next_log = batch.step + 1
        ack = self._ack(slot, batch)
        behind = [t for t in (slot.applying, slot.acking) if t is not None and not t.done()]
        if behind:
            # Backpressure: step N is acknowledged once step N-1 is applied (N's own apply still overlaps
            # the orchestrator's next step). Acknowledging every step at once let a loaded memory fall
            # ever further behind, until reads, which wait for the applies, timed out (7 of 84 held-out
            # runs of one make bench). The ack waits in a task: the bus consumer goes on with the others.
            slot.acking = asyncio.create_task(
                self._ack_after(behind, ack, slot.run_token), name=f"memory-ack-{batch.episode_id}-{batch.step}"
            )
        else:
            await self.acks.publish(ack, slot.run_token)
        slot.applying = asyncio.create_task(
            self._apply_after(slot.applying, batch), name=f"memory-apply-{batch.episode_id}-{batch.step}"
        )
        return ack

    async def _ack_after(self, behind: list[asyncio.Task[None]], ack: AppliedAck, run_token: str | None) -> None:
        """Publish a held-back ack once the previous apply and the previous held-back ack are done."""
        await asyncio.wait(behind)
        try:
            await self.acks.publish(ack, run_token)
        except GeoNavError as exc:  # the orchestrator re-sends an unacknowledged step: it is re-acked then
            log.warning("ack of step %d of %s not sent (%s)", ack.step, ack.episode_id, exc.message)

    async def _apply_after(self, previous: asyncio.Task[None] | None, batch: DetectionBatch) -> None:
        """The apply of one logged batch, once the episode's previous one is done."""
        if previous is not None and not previous.done():
            await asyncio.wait([previous])
        slot = self._slots.get(batch.episode_id)
        if slot is None:  # deleted meanwhile
            return
        async with slot.state:
            slot = self._slots.get(batch.episode_id)  # a reload may have replaced it while we waited
            if slot is None or batch.step < slot.memory.next_step:  # deleted, or replayed by a reload
                return
            await self._apply(slot, batch)
        self.metrics.batches.labels("applied").inc()
        self._gauges()

    async def _apply(self, slot: Slot, batch: DetectionBatch) -> None:
        """Fold a logged batch in (worker thread), then snapshot every ``snapshot_every`` steps."""
        mem = slot.memory
        t0 = time.perf_counter()
        try:
            await asyncio.get_running_loop().run_in_executor(self._applier, mem.apply, batch)
        except Exception:
            # Acknowledged already: keep the step, without the detections the graph could not take,
            # in the log and in memory alike, so a replay rebuilds exactly this state.
            log.exception("applying step %d of %s failed; kept without its detections", batch.step, batch.episode_id)
            self.metrics.dropped.labels("apply_error").inc()
            empty = batch.model_copy(update={"detections": []})
            await self.store.run(self.store.store.replace_batch, batch.episode_id, batch.step, empty.to_bytes())
            await self._reload(batch.episode_id)
            return
        self.metrics.apply_seconds.observe(time.perf_counter() - t0)
        slot.since_snapshot += 1
        if slot.since_snapshot >= self.settings.snapshot_every:
            try:
                snap = await asyncio.get_running_loop().run_in_executor(self._applier, mem.snapshot)
                await self.store.run(self.store.store.put_snapshot, batch.episode_id, batch.step, snap)
                slot.since_snapshot = 0
            except GeoNavError:  # the log still holds every batch: recovery replays a little more
                log.exception("snapshot of %s after step %d failed", batch.episode_id, batch.step)

    # --- queries ---------------------------------------------------------------------------

    async def read(self, episode_id: str, fn: Callable[[EpisodeMemory], T], *, inline: bool = False) -> T:
        """``fn(memory)`` in a worker thread, with no step being applied meanwhile: a render or a
        large graph's query takes milliseconds, and on the event loop it held every other request,
        bus batch and ack of the service for as long.

        ``inline`` runs it on the loop instead, for reads shorter than the interpreter's GIL switch
        interval (5 ms): pure Python in a thread holds the GIL, so the loop waited for it all the same,
        and the two thread hand-offs cost more than the read (a 3-step chain on a real episode's 123
        objects: 0.13 ms of work in a 4–7 ms HTTP call, of which the hand-off took about 1 ms).
        """
        await self.settled(episode_id)
        async with self.get(episode_id).state:
            mem = self.get(episode_id).memory  # a reload may have replaced it while we waited
            return fn(mem) if inline else await asyncio.to_thread(fn, mem)

    async def query(self, episode_id: str, req: QueryRequest) -> QueryResult:
        def run(mem: EpisodeMemory) -> tuple[QueryResult, float]:
            t0 = time.perf_counter()
            return mem.query(req), time.perf_counter() - t0

        await self.ensure(episode_id)
        small = len(self.get(episode_id).memory.graph.objects) <= self.settings.inline_query_objects
        result, seconds = await self.read(episode_id, run, inline=small)
        self.metrics.query_seconds.observe(seconds)
        self.metrics.queries.labels(str(result.found).lower()).inc()
        return result
