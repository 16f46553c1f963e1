"""A step's wait for memory's ack: lost frames spend retries, a memory that is down spends none."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from services.orchestrator.waiting import AckPatience, await_applied
from shared.errors import Unavailable, UpstreamTimeout

pytestmark = pytest.mark.anyio

FAST = AckPatience(timeout_s=0.05, retries=1, down_s=30.0, probe_every_s=0.01)


class Memory:
    """Memory as the waiter sees it: down for its first ``down_probes`` probes, and applying the
    frame on the ``applies_on``-th republish it receives while up (None: never)."""

    def __init__(self, ack: asyncio.Future[Any], *, down_probes: int = 0, applies_on: int | None = 1) -> None:
        self.ack = ack
        self.down_probes = down_probes
        self.applies_on = applies_on
        self.probes = 0
        self.republishes = 0
        self.holds: list[dict[str, Any]] = []

    async def probe(self) -> str | None:
        self.probes += 1
        return "memory unreachable (ConnectError)" if self.probes <= self.down_probes else None

    async def republish(self) -> None:
        self.republishes += 1
        if self.republishes == self.applies_on:
            self.ack.set_result("applied")


async def wait(memory: Memory, patience: AckPatience = FAST) -> int:
    return await await_applied(
        "step 5 of ep-1",
        memory.ack,
        patience,
        probe=memory.probe,
        republish=memory.republish,
        on_hold=memory.holds.append,
    )


async def test_a_lost_frame_is_republished_and_counts_as_a_retry():
    memory = Memory(asyncio.get_running_loop().create_future(), applies_on=1)
    assert await wait(memory) == 1
    assert memory.holds == []


async def test_a_healthy_memory_that_never_applies_fails_after_the_retries():
    memory = Memory(asyncio.get_running_loop().create_future(), applies_on=None)
    with pytest.raises(UpstreamTimeout, match="2 tries"):
        await wait(memory)
    assert memory.republishes == FAST.retries and memory.ack.cancelled()


async def test_a_memory_down_for_longer_than_every_retry_is_waited_for_and_resumed():
    # 40 probes of 10 ms: four times what all the retries of a healthy memory would have taken
    memory = Memory(asyncio.get_running_loop().create_future(), down_probes=40, applies_on=1)
    assert await wait(memory) == 0  # the down time spent no retry
    assert memory.republishes == 1  # once, the moment memory was ready again
    assert [(h["reason"][:18], h["resumed"]) for h in memory.holds] == [
        ("memory unavailable", False),
        ("memory is back", True),
    ]
    assert memory.holds[1]["waited_s"] >= 0.3 and memory.holds[0]["on"] == "memory"


async def test_the_wait_for_a_down_memory_is_bounded():
    memory = Memory(asyncio.get_running_loop().create_future(), down_probes=10**9)
    patience = AckPatience(timeout_s=0.05, retries=5, down_s=0.2, probe_every_s=0.01)
    with pytest.raises(Unavailable, match=r"memory unavailable for 0\.2s"):
        await wait(memory, patience)
    assert memory.republishes == 0 and memory.ack.cancelled() and len(memory.holds) == 1


async def test_an_ack_that_lands_while_memory_is_probed_ends_the_wait():
    ack: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
    memory = Memory(ack, down_probes=3, applies_on=None)
    original = memory.probe

    async def probe() -> str | None:
        why = await original()
        if memory.probes == 2:
            ack.set_result("applied")  # memory came back and applied the frame it already had
        return why

    memory.probe = probe  # type: ignore[method-assign]
    assert await wait(memory) == 0 and memory.republishes == 0
