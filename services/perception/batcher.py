"""Micro-batching of a worker's jobs onto one inference thread.

Jobs arrive concurrently (the dispatcher keeps a few in flight per worker, so the next frame is
already here when the current one finishes). The batcher takes the oldest job, waits up to
``batch_wait_ms`` for more with the same labels (up to ``batch_size``), and runs one ``detect``
call on a single dedicated thread: inference never runs concurrently with itself and never blocks
the event loop, which keeps the Zenoh replies and the HTTP probes responsive.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from services.perception.detector import Detector
from services.perception.jobs import ParsedJob, batch_for, error_batch
from shared.errors import GeoNavError
from shared.schemas.detection import DetectionBatch

log = logging.getLogger("geonav.perception.batcher")


@dataclass
class _Pending:
    job: ParsedJob
    future: asyncio.Future[DetectionBatch]
    queued_at: float = field(default_factory=time.perf_counter)


ObserveFn = Callable[[int, float, bool], None]  # (batch size, seconds per frame, ok)


class Batcher:
    def __init__(
        self,
        detector: Detector,
        *,
        worker_id: str,
        backend: str,
        batch_size: int = 1,
        batch_wait_ms: float = 2.0,
        observe: ObserveFn | None = None,
    ) -> None:
        self.detector = detector
        self.worker_id = worker_id
        self.backend = backend
        self.batch_size = batch_size
        self.batch_wait_s = batch_wait_ms / 1000.0
        self._observe = observe
        self._queue: asyncio.Queue[_Pending] = asyncio.Queue()
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="detect")
        self._task: asyncio.Task[None] | None = None
        self._held: list[_Pending] = []

    @property
    def depth(self) -> int:
        """Jobs waiting for the inference thread."""
        return self._queue.qsize() + len(self._held)

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="batcher")

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        self._executor.shutdown(wait=False, cancel_futures=True)

    async def submit(self, job: ParsedJob) -> DetectionBatch:
        """The batch of one job (an error batch when the job or the detector failed)."""
        if job.error is not None:
            return error_batch(job.header, job.error, worker_id=self.worker_id, backend=self.backend)
        fut: asyncio.Future[DetectionBatch] = asyncio.get_running_loop().create_future()
        self._queue.put_nowait(_Pending(job, fut))
        return await fut

    async def _next_group(self) -> list[_Pending]:
        first = self._held.pop(0) if self._held else await self._queue.get()
        group = [first]
        deadline = time.perf_counter() + self.batch_wait_s
        while len(group) < self.batch_size:
            same = next((p for p in self._held if p.job.labels == first.job.labels), None)
            if same is not None:
                self._held.remove(same)
                group.append(same)
                continue
            remaining = deadline - time.perf_counter()
            try:
                nxt = (
                    self._queue.get_nowait() if remaining <= 0 else await asyncio.wait_for(self._queue.get(), remaining)
                )
            except (asyncio.QueueEmpty, TimeoutError):
                break
            if nxt.job.labels == first.job.labels:
                group.append(nxt)
            else:
                self._held.append(nxt)
        return group

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            group = [p for p in await self._next_group() if not p.future.done()]
            if not group:
                continue
            started = time.perf_counter()
            try:
                results = await loop.run_in_executor(self._executor, self._detect, [p.job for p in group])
            except asyncio.CancelledError:
                for p in group:
                    p.future.cancel()
                raise
            per_frame = (time.perf_counter() - started) / len(group)
            for p, batch in zip(group, results, strict=True):
                batch.latency_ms = round((time.perf_counter() - p.queued_at) * 1000.0, 3)
                if self._observe is not None:
                    self._observe(len(group), per_frame, batch.error is None)
                if not p.future.done():
                    p.future.set_result(batch)

    def _detect(self, jobs: list[ParsedJob]) -> list[DetectionBatch]:  # inference thread
        frames = [j.frame for j in jobs]
        headers = [j.header for j in jobs]
        try:
            detections = self.detector.detect(frames, headers, list(jobs[0].labels))  # type: ignore[arg-type]
        except GeoNavError as exc:
            return [self._error(j, exc.message) for j in jobs]
        except Exception as exc:  # a backend bug must not kill the worker: the frame gets the error
            log.exception("detector %s failed on %d frame(s)", self.backend, len(jobs))
            return [self._error(j, f"detector failed: {type(exc).__name__}: {exc}") for j in jobs]
        out = []
        for job, dets in zip(jobs, detections, strict=True):
            batch = batch_for(job.header, worker_id=self.worker_id, backend=self.backend)
            batch.detections = dets
            out.append(batch)
        return out

    def _error(self, job: ParsedJob, message: str) -> DetectionBatch:
        return error_batch(job.header, message, worker_id=self.worker_id, backend=self.backend)
