"""The dispatcher: every observation to exactly one live worker, results back in order.

Frames arrive on ``topics.observations_all()``. Each becomes a :class:`FrameJob` that goes to the
least-loaded usable worker with ``bus.get(topics.worker_job(id))`` — one explicit key per worker,
never identical queryables with BEST_MATCHING (which always picks the same one). Failover:

- a liveliness DELETE (a crash within milliseconds, a hang within the lease) cancels that worker's
  attempts and puts its frames back at the front of the queue;
- a get with no reply marks the worker unusable until its token reappears;
- an error reply, an unreadable reply or no reply counts against the worker's circuit breaker
  (:mod:`services.perception.breaker`): enough of them in a row quarantine it, and it gets single
  trial jobs after a growing back-off. The failed frame is retried on a worker that has not failed
  it yet whenever one is eligible; after ``max_attempts`` it is published as a batch with ``error``
  set, so the step is never silently lost;
- an ``invalid_input`` error reply is final once a second worker says the same, or when no other
  worker could try it. A worker that refused a frame another worker then read gets a failure on its
  breaker: the dispatcher read the frame's header itself, so a refusal is the worker's word only,
  and a worker that refused everything would otherwise publish an error for every frame.

Frames by reference: an observation whose frame section is empty (a simulator with
``frames_by_reference``) is dispatched as it came, header only, and the worker the job goes to
fetches the frame from the simulator itself (``topics.frame``, :mod:`services.perception.frame_fetch`):
the dispatcher assigns and never relays the 786 KB, and a retry on another worker fetches it again.
An observation that carries its frame inline (the default) is relayed with the job; on one host
Zenoh's shared memory makes those hops cheap (``geonav bench transport``, dispatch section).

Each frame's batch is published once (the first result wins; a cancelled attempt never publishes),
with a BLOCK put on ``topics.detections(episode)``, in arrival order per episode (:class:`Sequencer`).

Origin: only the reply of the worker the job was assigned to is published. A reply's
:class:`JobReceipt` must name that worker and the job id sent with it, and its batch that worker
and the frame's episode and step; anything else is a failure of that worker (``mismatch``), and the
frame is retried. The published envelope carries the observation's run token (memory drops a batch
without it), so the dispatcher is the one place where a worker's answer becomes the run's batch.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import logging
import time
from collections import deque
from collections.abc import Callable

from pydantic import ValidationError

from services.perception.breaker import BreakerPolicy, Clock
from services.perception.dispatcher_metrics import DispatcherMetrics
from services.perception.jobs import by_reference, error_batch
from services.perception.pool import WorkerPool
from services.perception.sequencer import FrameJob, Sequencer
from shared import topics
from shared.bus import Bus, BusMessage, Reply
from shared.errors import BusError, InvalidInput
from shared.frames import unpack_observation
from shared.schemas.detection import DetectionBatch, DetectJob, JobReceipt, WorkersView
from shared.schemas.observation import Envelope
from shared.settings import PerceptionSettings

log = logging.getLogger("geonav.perception.dispatcher")

WORKER_SERVICE = "perception-worker"
RECONCILE_S = 2.0  # how often unusable-but-listed workers are re-checked
PUBLISH_RETRIES = 5

LabelsFor = Callable[[str], tuple[str, ...]]


class Dispatcher:
    def __init__(
        self,
        bus: Bus,
        settings: PerceptionSettings,
        metrics: DispatcherMetrics,
        labels_for: LabelsFor,
        clock: Clock = time.monotonic,
    ) -> None:
        self.bus = bus
        self.settings = settings
        self.metrics = metrics
        self.labels_for = labels_for
        policy = BreakerPolicy(settings.breaker_failures, settings.breaker_backoff_s, settings.breaker_max_backoff_s)
        self.pool = WorkerPool(settings.max_inflight_per_worker, policy, clock)
        self.ready: deque[FrameJob] = deque()
        self.jobs: dict[int, FrameJob] = {}
        self.sequencer = Sequencer()
        self._ids = itertools.count(1)
        self._room = asyncio.Event()
        self._publish_q: asyncio.Queue[FrameJob] = asyncio.Queue()
        self._tasks: list[asyncio.Task[None]] = []
        self._retry_handles: set[asyncio.TimerHandle] = set()
        self._trial_timer: asyncio.TimerHandle | None = None  # when the next open breaker turns half-open
        self._seq = itertools.count()
        self.frames_sub = None

    # --- lifecycle -----------------------------------------------------------------------

    def start(self) -> None:
        watch = self.bus.watch_liveliness(topics.liveliness_of(WORKER_SERVICE))
        sub = self.bus.subscribe(topics.observations_all(), maxsize=self.settings.frame_queue)
        self.frames_sub = sub  # type: ignore[assignment]
        loop = asyncio.get_running_loop()
        self._tasks = [
            loop.create_task(self._membership(watch), name="perception-membership"),
            loop.create_task(self._frames(sub), name="perception-frames"),
            loop.create_task(self._dispatch_loop(), name="perception-dispatch"),
            loop.create_task(self._publisher(), name="perception-publish"),
            loop.create_task(self._reconcile(), name="perception-reconcile"),
        ]

    async def close(self) -> None:
        for h in self._retry_handles:
            h.cancel()
        if self._trial_timer is not None:
            self._trial_timer.cancel()
        for w in list(self.pool.workers.values()):
            for t in w.inflight.values():
                t.cancel()
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t

    def readiness(self) -> str | None:
        if self.pool.usable_count() == 0:
            return "no perception worker is alive"
        quarantined = self.pool.quarantined()
        if all(w.breaker.quarantined for w in self.pool.workers.values() if w.usable):
            return f"every live perception worker is quarantined after repeated failures: {', '.join(quarantined)}"
        return None

    def view(self) -> WorkersView:
        return WorkersView(
            workers=self.pool.statuses(),
            queued=len(self.ready),
            inflight=self.pool.inflight(),
            quarantined=self.pool.quarantined(),
        )

    # --- intake --------------------------------------------------------------------------

    async def _frames(self, sub: object) -> None:
        async for msg in sub:  # type: ignore[attr-defined]
            await self.accept(msg)

    async def accept(self, msg: BusMessage) -> None:
        """Queue one observation for dispatch (waits while too many frames are pending)."""
        self.metrics.received.inc()
        try:
            header, frame = unpack_observation(msg.payload)
        except InvalidInput as exc:
            self.metrics.invalid.inc()
            log.warning("dropped observation on %s: %s", msg.key, exc.message)
            return
        if by_reference(frame):
            self.metrics.by_reference.inc()
        envelope = _envelope(msg.attachment, header.episode_id, header.step)
        while len(self.jobs) >= self.settings.max_pending:
            self._room.clear()
            await self._room.wait()
        job = FrameJob(next(self._ids), header, envelope, msg.payload, self.labels_for(header.episode_id))
        self.jobs[job.id] = job
        self.sequencer.admit(job)
        self.ready.append(job)
        self._gauges()
        self.pool.changed.set()

    # --- membership ----------------------------------------------------------------------

    async def _membership(self, watch: object) -> None:
        async for ev in watch:  # type: ignore[attr-defined]
            try:
                _, wid = topics.parse_liveliness(ev.key)
            except ValueError:
                continue
            if ev.alive:
                log.info("worker %s joined", wid)
                self.pool.add(wid)
            else:
                lost = self.pool.remove(wid)
                log.info("worker %s left with %d frame(s) in flight", wid, len(lost))
                self.metrics.forget_worker(wid)
                self._requeue_front([self.jobs[i] for i in lost if i in self.jobs], "worker_lost")
            self.metrics.live_workers.set(self.pool.usable_count())
            self._breakers_changed()

    async def _reconcile(self) -> None:
        """Give a worker marked unusable a new chance while its token is still alive."""
        while True:
            await asyncio.sleep(RECONCILE_S)
            if all(w.usable for w in self.pool.workers.values()):
                continue
            try:
                keys = await self.bus.alive_tokens(topics.liveliness_of(WORKER_SERVICE))
            except (BusError, TimeoutError):
                continue
            alive = [topics.parse_liveliness(k)[1] for k in keys]
            self.pool.restore_listed(alive, RECONCILE_S)
            self.metrics.live_workers.set(self.pool.usable_count())

    # --- dispatch ------------------------------------------------------------------------

    async def _dispatch_loop(self) -> None:
        while True:
            self.pool.changed.clear()
            self._dispatch_ready()
            self._gauges()
            await self.pool.changed.wait()

    def _dispatch_ready(self) -> None:
        """Send queued frames in order; a frame waiting for a worker it has not failed on yet is
        passed over (it keeps its place) so that it does not hold up the frames behind it."""
        waiting: deque[FrameJob] = deque()
        while self.ready and self.pool.has_capacity():
            job = self.ready.popleft()
            if job.result is not None or job.id not in self.jobs:
                continue
            worker = self.pool.pick(avoid=job.failed_on)
            if worker is None:
                waiting.append(job)
                continue
            job.attempts += 1
            worker.breaker.dispatched(job.id)
            task = asyncio.get_running_loop().create_task(self._attempt(job, worker.worker_id))
            worker.inflight[job.id] = task
            self.metrics.worker_inflight.labels(worker.worker_id).set(len(worker.inflight))
        waiting.extend(self.ready)
        self.ready = waiting

    async def _attempt(self, job: FrameJob, wid: str) -> None:
        started = time.monotonic()
        env = job.envelope.model_copy(update={"attempt": job.attempts - 1})
        attachment = DetectJob(
            envelope=env, labels=list(job.labels), attempt=job.attempts - 1, job_id=job.id
        ).to_bytes()
        replies: list[Reply] = []
        failure = ""
        self.metrics.relayed_bytes.inc(len(job.payload))
        try:
            replies = await self.bus.get(
                topics.worker_job(wid), payload=job.payload, attachment=attachment, timeout=self.settings.job_timeout_s
            )
        except BusError as exc:
            failure = exc.message
        finally:
            state = self.pool.workers.get(wid)
            if state is not None:
                state.inflight.pop(job.id, None)
                self.metrics.worker_inflight.labels(wid).set(len(state.inflight))
            self.pool.changed.set()
        self._judge(job, wid, replies, failure, time.monotonic() - started)

    def _judge(self, job: FrameJob, wid: str, replies: list[Reply], failure: str, elapsed: float) -> None:
        state = self.pool.workers.get(wid)
        if not replies:
            self.pool.mark_unusable(wid)
            self._failed(job, wid, "no_reply", failure or f"worker {wid} gave no reply")
            return
        reply = replies[0]
        if not reply.ok:
            code, message = _error_of(reply.payload)
            if code == "invalid_input":
                self._refused(job, wid, message)
                return
            self._failed(job, wid, "error_reply", f"worker {wid}: {message}")
            return
        try:
            batch = DetectionBatch.from_bytes(reply.payload)
        except ValidationError as exc:
            self._failed(job, wid, "bad_reply", f"worker {wid} sent an invalid batch: {exc.errors()[0]['msg']}")
            return
        mismatch = _mismatch(job, wid, reply.attachment, batch)
        if mismatch is not None:
            self._failed(job, wid, "mismatch", f"worker {wid}: {mismatch}")
            return
        if state is not None:
            state.processed += 1
            state.latency_total_s += elapsed
            state.breaker.success()
        for refuser in job.refused_by:  # they called a frame invalid that this worker could read
            self._count_failure(job, refuser)
        self._breakers_changed()
        self.metrics.worker_frames.labels(wid, "ok" if batch.error is None else "frame_error").inc()
        self.metrics.worker_latency.labels(wid).observe(elapsed)
        self._complete(job, batch)

    def _refused(self, job: FrameJob, wid: str, message: str) -> None:
        """An ``invalid_input`` reply: final when confirmed, else the frame is tried elsewhere once."""
        self.metrics.worker_frames.labels(wid, "invalid").inc()
        job.refused_by.add(wid)
        job.failed_on.add(wid)
        others = [w for w in self.pool.workers.values() if w.worker_id not in job.failed_on and w.usable]
        if len(job.refused_by) >= 2 or not any(not w.breaker.quarantined for w in others):
            self._complete(job, error_batch(job.header, f"worker {wid}: {message}", worker_id=wid))
            return
        log.warning("worker %s refused %s/%s as invalid; asking another worker", wid, job.episode_id, job.header.step)
        self.metrics.redispatched.labels("unconfirmed_invalid").inc()
        self._requeue_front([job], None)

    def _count_failure(self, job: FrameJob, wid: str) -> None:
        state = self.pool.workers.get(wid)
        breaker = state.breaker if state is not None else self.pool.breakers.get(wid)
        if state is not None:
            state.failures += 1
        if breaker is not None and breaker.failure(job.id):
            self.metrics.breaker_trips.labels(wid).inc()
            log.warning(
                "worker %s quarantined after %d consecutive failures (trip %d, next trial in %.1f s)",
                wid,
                breaker.consecutive,
                breaker.trips,
                breaker.retry_in(),
            )

    def _failed(self, job: FrameJob, wid: str, reason: str, message: str) -> None:
        self._count_failure(job, wid)
        job.failed_on.add(wid)
        self._breakers_changed()
        self.metrics.worker_frames.labels(wid, reason).inc()
        job.last_error = message
        if job.attempts >= self.settings.max_attempts:
            log.error("frame %s/%s failed %d times: %s", job.episode_id, job.header.step, job.attempts, message)
            self._complete(job, error_batch(job.header, f"gave up after {job.attempts} attempts: {message}"))
            return
        log.warning("re-dispatching %s/%s (%s): %s", job.episode_id, job.header.step, reason, message)
        self.metrics.redispatched.labels(reason).inc()
        loop = asyncio.get_running_loop()
        handle: asyncio.TimerHandle

        def again() -> None:
            self._retry_handles.discard(handle)
            self._requeue_front([job], None)

        handle = loop.call_later(self.settings.retry_backoff_s, again)
        self._retry_handles.add(handle)

    def _requeue_front(self, jobs: list[FrameJob], reason: str | None) -> None:
        for job in sorted(jobs, key=lambda j: j.id, reverse=True):
            if job.result is None and job.id in self.jobs:
                self.ready.appendleft(job)
                if reason is not None:
                    self.metrics.redispatched.labels(reason).inc()
        self.pool.changed.set()

    def _complete(self, job: FrameJob, batch: DetectionBatch) -> None:
        if job.result is not None:
            return
        job.result = batch
        for done in self.sequencer.complete(job):
            self.jobs.pop(done.id, None)
            self._publish_q.put_nowait(done)
        self._room.set()
        self._gauges()

    # --- publish -------------------------------------------------------------------------

    async def _publisher(self) -> None:
        while True:
            job = await self._publish_q.get()
            assert job.result is not None
            env = Envelope(
                episode_id=job.episode_id,
                step=job.header.step,
                seq=next(self._seq),
                producer=f"perception/{self.settings.instance_id}",
                schema_ref=DetectionBatch.schema_id(),
                attempt=max(job.attempts - 1, 0),
                run_token=job.envelope.run_token,
            )
            await self._put(job, env)

    async def _put(self, job: FrameJob, env: Envelope) -> None:
        assert job.result is not None
        data = job.result.to_bytes()
        for attempt in range(PUBLISH_RETRIES):
            try:
                await self.bus.put(topics.detections(job.episode_id), data, attachment=env.to_bytes())
            except BusError as exc:
                log.warning("publishing %s/%s failed (%s), retrying", job.episode_id, job.header.step, exc.message)
                await asyncio.sleep(0.1 * (attempt + 1))
                continue
            self.metrics.published.labels("ok" if job.result.error is None else "error").inc()
            self.metrics.end_to_end.observe(time.monotonic() - job.received_at)
            return
        log.error(
            "dropped the batch of %s/%s: the bus refused it %d times", job.episode_id, job.header.step, PUBLISH_RETRIES
        )

    def _breakers_changed(self) -> None:
        """Refresh the breaker gauges and arm a wake-up for when the next trial falls due (an open
        breaker turns half-open by the clock alone, with no event that would wake the dispatcher)."""
        for w in self.pool.workers.values():
            self.metrics.set_breaker(w.worker_id, w.breaker.state)
        self.metrics.quarantined.set(len(self.pool.quarantined()))
        if self._trial_timer is not None:
            self._trial_timer.cancel()
            self._trial_timer = None
        delay = self.pool.next_trial_in()
        if delay is not None:
            self._trial_timer = asyncio.get_running_loop().call_later(delay + 0.001, self._trial_due)

    def _trial_due(self) -> None:
        self._trial_timer = None
        self._breakers_changed()
        self.pool.changed.set()

    def _gauges(self) -> None:
        self.metrics.queue_depth.set(len(self.ready))
        self.metrics.pending.set(len(self.jobs))


def _envelope(attachment: bytes | None, episode_id: str, step: int) -> Envelope:
    if attachment:
        try:
            return Envelope.from_bytes(attachment)
        except ValidationError:
            log.debug("observation %s/%s has an unreadable envelope; using the header", episode_id, step)
    return Envelope(episode_id=episode_id, step=step, producer="unknown")


def _mismatch(job: FrameJob, wid: str, attachment: bytes | None, batch: DetectionBatch) -> str | None:
    """Why a reply is not the assigned worker's answer to this job, or None when it is."""
    if not attachment:
        return "the reply has no receipt"
    try:
        receipt = JobReceipt.from_bytes(attachment)
    except ValidationError:
        return "the reply's receipt is unreadable"
    if receipt.worker_id != wid or batch.worker_id != wid:
        return f"the reply names worker {receipt.worker_id!r} (batch {batch.worker_id!r}), not the assigned one"
    if receipt.job_id != job.id:
        return f"the reply is for job {receipt.job_id}, not job {job.id}"
    if (batch.episode_id, batch.step) != (job.episode_id, job.header.step):
        return f"the batch is for {batch.episode_id}/{batch.step}, the job for {job.episode_id}/{job.header.step}"
    return None


def _error_of(payload: bytes) -> tuple[str, str]:
    try:
        body = json.loads(payload)
        return str(body.get("code", "internal")), str(body.get("message", ""))[:500]
    except (ValueError, AttributeError):
        return "internal", payload[:200].decode(errors="replace")
