"""``geonav serve router``: a Zenoh router process every service connects to in client mode.

Multi-host set-ups link routers with ``GEONAV_ROUTER_CONNECT`` (see deploy/README.md); TLS and access
control come from a Zenoh JSON5 file (``GEONAV_ROUTER_CONFIG_FILE``).
"""

from __future__ import annotations

import asyncio
import logging
import signal

from shared import logs, topics
from shared.bus import Bus
from shared.settings import BusSettings, RouterSettings

log = logging.getLogger("geonav.router")


async def run_router(settings: RouterSettings, *, ready: asyncio.Event | None = None) -> None:
    """Listen until SIGTERM/SIGINT. A listen endpoint already in use is a BusError."""
    logs.configure("router")
    bus_settings = BusSettings(
        endpoint=settings.listen[0],
        connect=settings.connect,
        lease_ms=settings.lease_ms,
        config_file=settings.config_file,
    )
    bus = await Bus.open(bus_settings, "router", mode="router", listen=settings.listen)
    bus.declare_token(topics.liveliness("router", settings.instance_id))
    log.info("router %s listening on %s", bus.zid(), ", ".join(settings.listen))
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    if ready is not None:
        ready.set()
    try:
        await stop.wait()
    finally:
        await bus.close()
        log.info("router stopped")
