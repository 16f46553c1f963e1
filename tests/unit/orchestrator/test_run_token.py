"""Run tokens in the orchestrator: each run gets a fresh token, step and republish calls carry it,
and only acks with it complete a step.

The bus is a stand-in for the two things the backends use here: the ack subscription (fed by the
test) and the simulator's queryables (``get``, recorded, answered with a step result).
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Any

import pytest

from services.orchestrator.backends import Backends
from services.orchestrator.runner.episode import sim_spec
from shared import runtoken, topics
from shared.bus import BusMessage, Reply
from shared.schemas import Action, AppliedAck, EpisodeRequest, StepResult
from shared.schemas.observation import Envelope
from shared.settings import OrchestratorSettings

pytestmark = pytest.mark.anyio


class Acks:
    """The ack subscription: what the test puts in comes out of ``models``."""

    def __init__(self) -> None:
        self.queue: asyncio.Queue[BusMessage] = asyncio.Queue()

    async def models(self, model: type[AppliedAck]) -> AsyncIterator[tuple[BusMessage, AppliedAck]]:
        while True:
            msg = await self.queue.get()
            yield msg, model.from_bytes(msg.payload)


class FakeBus:
    def __init__(self) -> None:
        self.acks = Acks()
        self.calls: list[tuple[str, dict[str, Any]]] = []

    def subscribe(self, key: str, **_: object) -> Acks:
        return self.acks

    async def get(self, key: str, *, payload: bytes, timeout: float, **_: bool) -> list[Reply]:
        call = json.loads(payload)
        self.calls.append((key, call))
        result = StepResult(
            episode_id=call["episode_id"], step=call.get("expect_step") or 0, pose=(0, 0, 50, 0), done=False
        )
        return [Reply(key, result.to_bytes(), None, ok=True)]


def ack(episode_id: str, step: int, token: str | None, *, attachment: bytes | None = None) -> BusMessage:
    env = Envelope(episode_id=episode_id, step=step, producer="memory", run_token=token).to_bytes()
    payload = AppliedAck(episode_id=episode_id, step=step).to_bytes()
    return BusMessage(topics.applied(episode_id), payload, env if attachment is None else attachment)


@pytest.fixture
async def backends() -> AsyncIterator[tuple[Backends, FakeBus, list[str]]]:
    bus = FakeBus()
    drops: list[str] = []
    b = Backends(OrchestratorSettings(step_timeout_s=30.0), bus, on_ack_drop=drops.append)  # type: ignore[arg-type]
    await b.start()
    yield b, bus, drops
    await b.close()


async def settle() -> None:
    for _ in range(5):
        await asyncio.sleep(0)


async def test_every_run_gets_a_fresh_token_and_the_specs_carry_it(backends):
    b, _, _ = backends
    first, second = b.open_run("e1"), b.open_run("e1")
    assert first != second and b.run_token("e1") == second and len(second) == 43
    spec = sim_spec(EpisodeRequest(dataset_episode="m:1:0"), "e1", second)
    assert spec.run_token == second and sim_spec(EpisodeRequest(dataset_episode="m:1:0"), None).run_token is None
    assert second not in repr(spec)


async def test_step_and_republish_calls_carry_the_token(backends):
    b, bus, _ = backends
    token = b.open_run("e1")
    await b.republish("e1")
    step = asyncio.ensure_future(b.step("e1", 1, Action.NORTH))
    await settle()
    bus.acks.queue.put_nowait(ack("e1", 1, token))
    result, _ = await asyncio.wait_for(step, 5)
    assert result.step == 1
    assert [(k, c.get("run_token")) for k, c in bus.calls] == [
        (topics.sim_republish_rpc(), token),
        (topics.sim_step_rpc(), token),
    ]
    await b.release("e1")
    assert b.run_token("e1") is None


async def test_only_acks_with_the_runs_token_complete_a_step(backends):
    b, bus, drops = backends
    token = b.open_run("e1")
    waiting = b.acks.expect("e1", 1)
    for forged in (
        ack("e1", 1, None),
        ack("e1", 1, runtoken.issue()),
        ack("e1", 1, token, attachment=b"not an envelope"),
        ack("other", 1, token),  # an episode this orchestrator does not run
    ):
        bus.acks.queue.put_nowait(forged)
    await settle()
    assert not waiting.done() and not b.acks.already_applied("e1", 1)
    assert drops == ["no_token", "wrong_token", "no_token", "not_running"]
    bus.acks.queue.put_nowait(ack("e1", 1, token))
    assert (await asyncio.wait_for(waiting, 5)).step == 1


async def test_an_ack_of_an_earlier_run_does_not_count_for_the_next(backends):
    b, bus, drops = backends
    old = b.open_run("e1")
    b.acks.forget("e1")  # the run ended (or the process restarted): a re-run opens a new one
    b.open_run("e1")
    waiting = b.acks.expect("e1", 0)
    bus.acks.queue.put_nowait(ack("e1", 0, old))
    await settle()
    assert not waiting.done() and drops == ["wrong_token"]
