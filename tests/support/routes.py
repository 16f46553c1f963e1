"""Wait until Zenoh has a route, instead of sleeping a fixed pause and hoping it was long enough.

A put that matches no subscriber the router knows of yet is dropped, and a get that finds no
queryable yet returns no reply: both happen for a moment after a declaration, longer on a loaded
machine. These helpers probe until the route is there (each probe is an ordinary message or query
the test then ignores), with a deadline that fails loudly.
"""

from __future__ import annotations

import asyncio
import time

from shared.bus import Bus, Subscription


async def until_subscribed(pub: Bus, key: str, sub: Subscription, *, probe: bytes, timeout: float = 10.0) -> None:
    """Put ``probe`` on ``key`` until ``sub`` has received one (the test then skips probes)."""
    deadline = time.monotonic() + timeout
    while sub.received == 0:
        if time.monotonic() > deadline:
            raise AssertionError(f"no route to the subscriber of {key} after {timeout} s")
        await pub.put(key, probe)
        await asyncio.sleep(0.05)


async def until_answered(client: Bus, key: str, *, payload: bytes = b"probe", timeout: float = 10.0) -> None:
    """Query ``key`` until any reply (an error reply counts) comes back."""
    deadline = time.monotonic() + timeout
    while not await client.get(key, payload=payload, timeout=0.5):
        if time.monotonic() > deadline:
            raise AssertionError(f"no queryable answers {key} after {timeout} s")
        await asyncio.sleep(0.05)
