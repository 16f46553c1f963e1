"""``geonav serve perception-worker``: one detection worker process.

The worker loads its backend, warms it up, then declares its job queryable
(``topics.worker_job(id)``) and only after that its liveliness token: the dispatcher therefore never
sees a worker that cannot answer yet. A worker that needs CUDA (``require_cuda``) on a machine
without it stays up, unready, with the reason on ``/health``, and never declares its token. A
missing or incomplete model directory stops it before anything starts, naming the path.

With ``--port`` the worker also serves ``/live``, ``/health`` and ``/metrics``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from services.perception.batcher import Batcher
from services.perception.detector import Detector, detector_class
from services.perception.frame_fetch import fetch_frame
from services.perception.jobs import ParsedJob, by_reference, check_job, job_problem, read_job
from services.perception.worker_metrics import WorkerMetrics
from shared import logs, topics
from shared.bus import Answer, Bus, IncomingQuery, wait_for_router
from shared.errors import ConfigError, GeoNavError, InvalidInput
from shared.schemas.detection import JobReceipt
from shared.service import create_service_app
from shared.settings import PerceptionWorkerSettings, ServiceSettings

log = logging.getLogger("geonav.perception.worker")


def cuda_problem(settings: PerceptionWorkerSettings) -> str | None:
    """Why a worker that must have CUDA cannot run here (None when it may run)."""
    if not (settings.require_cuda or settings.device == "cuda"):
        return None
    import torch

    if torch.cuda.is_available():
        return None
    return "CUDA is required (GEONAV_WORKER_REQUIRE_CUDA / device=cuda) but torch sees no CUDA device"


class WorkerRuntime:
    """The worker's bus side: loading, warm-up, the job queryable and its liveliness token."""

    def __init__(self, settings: PerceptionWorkerSettings, metrics: WorkerMetrics) -> None:
        self.settings = settings
        self.metrics = metrics
        self.cls = detector_class(settings.backend)
        self.cls.check_settings(settings)  # a bad model directory stops the worker here
        self.detector: Detector | None = None
        self.batcher: Batcher | None = None
        self.bus: Bus | None = None
        self.fatal: asyncio.Event = asyncio.Event()
        self._state = "starting"
        self._task: asyncio.Task[None] | None = None

    def readiness(self) -> str | None:
        return None if self._state == "ready" else self._state

    async def start(self) -> None:
        s = self.settings
        self.bus = await wait_for_router(s.bus, "perception-worker", timeout=s.bus.open_timeout_s)
        self._task = asyncio.get_running_loop().create_task(self._bring_up(), name="worker-bring-up")

    async def _bring_up(self) -> None:
        s = self.settings
        problem = await asyncio.to_thread(cuda_problem, s)
        if problem is not None:
            self._state = problem
            log.error("worker %s not serving: %s", s.worker_id, problem)
            return
        try:
            self._state = "loading the detector"
            detector = await asyncio.to_thread(self._load)
            self._state = "warming up"
            await asyncio.to_thread(detector.warmup)
        except GeoNavError as exc:
            self._state = f"detector failed to start: {exc.message}"
            log.error("worker %s: %s", s.worker_id, self._state)
            self.fatal.set()
            return
        except Exception as exc:  # a library failure while loading: stop with the reason, not hang unready
            self._state = f"detector failed to start: {type(exc).__name__}: {exc}"
            log.exception("worker %s: detector failed to start", s.worker_id)
            self.fatal.set()
            return
        self.detector = detector
        self.batcher = Batcher(
            detector,
            worker_id=s.worker_id,
            backend=s.backend,
            batch_size=s.batch_size,
            batch_wait_ms=s.batch_wait_ms,
            observe=self.metrics.observe,
        )
        self.batcher.start()
        assert self.bus is not None
        self.bus.declare_queryable(topics.worker_job(s.worker_id), self._on_job)
        self.bus.declare_token(topics.liveliness("perception-worker", s.worker_id))
        self._state = "ready"
        log.info("worker %s ready (backend %s on %s)", s.worker_id, s.backend, detector.device)

    def _load(self) -> Detector:
        if self.cls.uses_torch:  # several workers share few cores: cap intra-op threads first
            import torch

            torch.set_num_threads(self.settings.torch_threads)
        return self.cls(self.settings)

    async def _on_job(self, q: IncomingQuery) -> Answer:
        assert self.batcher is not None and self.detector is not None
        try:
            job = await self._read(q)
        except InvalidInput:
            self.metrics.invalid.labels(self.settings.worker_id).inc()
            raise
        self.metrics.queue.labels(self.settings.worker_id).set(self.batcher.depth + 1)
        batch = await self.batcher.submit(job)
        self.metrics.queue.labels(self.settings.worker_id).set(self.batcher.depth)
        if job.error is not None:
            self.metrics.frames.labels(self.settings.worker_id, "error").inc()
        receipt = JobReceipt(worker_id=self.settings.worker_id, job_id=job.job.job_id)
        return Answer(batch.to_bytes(), attachment=receipt.to_bytes())

    async def _read(self, q: IncomingQuery) -> ParsedJob:
        """The checked job; a frame sent by reference is fetched from the simulator first (only
        when nothing else is wrong with the job), and a failed fetch is that frame's error."""
        assert self.detector is not None and self.bus is not None
        need_labels = not self.detector.accepts_empty_labels
        job, header, data = read_job(q.payload, q.attachment)
        if by_reference(data) and job_problem(job, header, need_labels=need_labels) is None:
            started = time.perf_counter()
            try:
                data = memoryview(await fetch_frame(self.bus, job.envelope))
            except GeoNavError as exc:
                self.metrics.fetch_failed.labels(self.settings.worker_id).inc()
                return ParsedJob(job, header, None, f"frame not fetched: {exc.message}")
            self.metrics.fetch.labels(self.settings.worker_id).observe(time.perf_counter() - started)
        return check_job(job, header, data, need_labels=need_labels)

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self.batcher is not None:
            await self.batcher.close()
        if self.bus is not None:
            await self.bus.close()


async def run_worker(settings: PerceptionWorkerSettings) -> None:
    """Run one worker until SIGTERM/SIGINT; ConfigError when it cannot start."""
    logs.configure(f"perception-worker {settings.worker_id}", settings.log_level)
    _check_id(settings.worker_id)
    if settings.port:
        await _run_with_http(settings)
        return
    from prometheus_client import CollectorRegistry

    runtime = WorkerRuntime(settings, WorkerMetrics(CollectorRegistry(), settings.worker_id))
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    await runtime.start()
    try:
        await _wait_any(stop, runtime.fatal)
    finally:
        await runtime.close()
    if runtime.fatal.is_set():
        raise ConfigError(f"worker {settings.worker_id}: {runtime.readiness()}")


def _check_id(worker_id: str) -> None:
    try:
        topics.chunk(worker_id)
    except ValueError:
        raise ConfigError(f"worker id {worker_id!r} may only contain letters, digits and _ . : -") from None


async def _wait_any(*events: asyncio.Event) -> None:
    waits = [asyncio.ensure_future(e.wait()) for e in events]
    try:
        await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for w in waits:
            w.cancel()


def create_worker_app(settings: PerceptionWorkerSettings) -> FastAPI:
    """The worker's HTTP side: probes and metrics around a :class:`WorkerRuntime` lifespan part."""
    service_settings = ServiceSettings(
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level,
        instance_id=settings.worker_id,
        bus=settings.bus,
    )

    @asynccontextmanager
    async def runtime_part(app: FastAPI) -> AsyncIterator[None]:
        runtime = WorkerRuntime(settings, WorkerMetrics(app.state.metrics_registry, settings.worker_id))
        app.state.runtime = runtime
        app.state.health.add("detector", runtime.readiness)
        await runtime.start()
        try:
            yield
        finally:
            await runtime.close()

    return create_service_app(
        "perception-worker",
        service_settings,
        parts=[runtime_part],
        use_bus=False,
        description="One perception worker: probes and metrics.",
    )


async def _run_with_http(settings: PerceptionWorkerSettings) -> None:
    import uvicorn

    from shared.listen import bind_socket, server_config

    app = create_worker_app(settings)
    sock = bind_socket(settings.host, settings.port)
    server = uvicorn.Server(server_config(app))
    holder: dict[str, BaseException] = {}
    app.state.startup_error_holder = holder
    logging.getLogger("uvicorn.error").addFilter(lambda record: "error" not in holder)  # one line, no traceback

    async def watch_fatal() -> None:
        while not hasattr(app.state, "runtime"):
            await asyncio.sleep(0.05)
        await app.state.runtime.fatal.wait()
        server.should_exit = True

    watcher = asyncio.get_running_loop().create_task(watch_fatal())
    try:
        await server.serve(sockets=[sock])
    except SystemExit:
        pass
    finally:
        watcher.cancel()
        sock.close()
    err = holder.get("error")
    if err is not None:
        raise err
    runtime = getattr(app.state, "runtime", None)
    if runtime is not None and runtime.fatal.is_set():
        raise ConfigError(f"worker {settings.worker_id}: {runtime.readiness()}")
