"""Queries to replicas of which one answers, over a real router: a silent queryable and ``first_ok``.

The simulator's replicas all declare the step queryable and only the episode's owner replies; the
orchestrator asks all of them (``fan_out``) and takes the first ok reply (``first_ok``) without
waiting for a replica that is slow or gone.
"""

from __future__ import annotations

import asyncio

import pytest

from shared.bus import Answer, Bus, IncomingQuery
from tests.support.routes import until_answered

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

KEY = "geonav/test/replicas/v1"


async def test_a_silent_queryable_sends_no_reply_and_first_ok_does_not_wait_for_a_slow_one(bus_settings):
    owner, silent, slow, client = [await Bus.open(bus_settings, n) for n in ("owner", "silent", "slow", "client")]
    release = asyncio.Event()
    asked: list[str] = []

    async def answer(q: IncomingQuery) -> Answer:
        return Answer(b"owner:" + q.payload)

    async def say_nothing(q: IncomingQuery) -> None:
        asked.append("silent")

    async def hang(q: IncomingQuery) -> Answer:
        asked.append("slow")
        await release.wait()
        return Answer(b"late")

    try:
        owner.declare_queryable(KEY, answer)
        silent.declare_queryable(KEY, say_nothing)
        await until_answered(client, KEY)

        async def both_asked() -> list[bytes]:
            asked.clear()
            got = await client.get(KEY, payload=b"1", timeout=10.0, fan_out=True)
            return [r.payload for r in got if r.ok]

        while (got := await both_asked()) and asked != ["silent"]:  # until the silent one is routed to
            pass
        assert got == [b"owner:1"]  # every queryable finished, one reply

        slow.declare_queryable(KEY, hang)
        while "slow" not in asked:  # until the slow one is routed to as well
            asked.clear()
            # The slow one never finishes before ``release``: waiting for it would run to the
            # query's two-minute timeout, far past this one.
            replies = await asyncio.wait_for(
                client.get(KEY, payload=b"2", timeout=120.0, fan_out=True, first_ok=True), 60.0
            )
            assert replies[0].ok and replies[0].payload == b"owner:2"
    finally:
        release.set()
        for bus in (owner, silent, slow, client):
            await bus.close()
