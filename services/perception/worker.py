"""``geonav serve perception-worker``: one detection worker process (foundation: liveliness only)."""

from __future__ import annotations

import asyncio
import logging
import signal

from shared import logs, topics
from shared.bus import wait_for_router
from shared.settings import PerceptionWorkerSettings

log = logging.getLogger("geonav.perception.worker")


async def run_worker(settings: PerceptionWorkerSettings) -> None:
    logs.configure(f"perception-worker {settings.worker_id}", settings.log_level)
    bus = await wait_for_router(settings.bus, "perception-worker", timeout=settings.bus.open_timeout_s)
    bus.declare_token(topics.liveliness("perception-worker", settings.worker_id))
    log.info("worker %s up (backend %s)", settings.worker_id, settings.backend)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    try:
        await stop.wait()
    finally:
        await bus.close()
