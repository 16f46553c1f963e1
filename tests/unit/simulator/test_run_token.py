"""Run tokens in the simulator: a step or republish without the episode's token is refused before
anything moves, and every observation of the episode carries the token.

Issue 19's finding: a step query from outside the run (it carried no ``expect_step``) moved a UAV
twice and stopped it.
"""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from prometheus_client import CollectorRegistry

from services.simulator.app import create_app
from services.simulator.core import RunRefused, Simulator
from services.simulator.episode import SimEpisode
from services.simulator.state import SimMetrics, SimState
from services.simulator.zenoh_io import ObservationPublisher
from shared import runtoken
from shared.schemas.episode import SimEpisodeCreate
from shared.schemas.observation import Envelope, FrameEncoding
from shared.settings import SimulatorSettings
from tests.unit.simulator.test_api import wait_ready

pytestmark = pytest.mark.anyio
TOKEN = runtoken.issue()


def start(sim: Simulator, dataset, token: str | None = TOKEN) -> SimEpisode:
    first = dataset.episodes()[0].episode_id
    return sim.create(SimEpisodeCreate(dataset_episode=first, episode_id="e1", run_token=token))


@pytest.mark.parametrize("given", [None, "", "x" * 43], ids=["missing", "empty", "wrong"])
def test_a_step_without_the_token_is_refused_and_the_uav_does_not_move(dataset, given):
    sim = Simulator(dataset)
    ep = start(sim, dataset)
    pose, step = ep.pose, ep.step
    for expect in (None, 1):  # with or without expect_step: refused before either is looked at
        with pytest.raises(RunRefused) as refused:
            sim.step("e1", "stop", expect, run_token=given)
        assert refused.value.code == "unauthorized" and "e1" in refused.value.message
        assert refused.value.reason == ("wrong_token" if given else "no_token")
        assert TOKEN not in refused.value.message
    assert (ep.pose, ep.step, ep.done) == (pose, step, False)
    assert sim.step("e1", "north", 1, run_token=TOKEN).step == 1


def test_an_episode_created_without_a_token_takes_any_call(dataset):
    sim = Simulator(dataset)
    start(sim, dataset, token=None)
    assert sim.step("e1", "north").step == 1
    assert sim.step("e1", "north", run_token=TOKEN).step == 2


class Recorder:
    def __init__(self) -> None:
        self.published: list[tuple[str, int]] = []

    async def publish(self, ep: SimEpisode) -> None:
        self.published.append((ep.id, ep.step))


async def test_republish_needs_the_token_and_refusals_are_counted(dataset):
    registry = CollectorRegistry()
    state = SimState(SimMetrics(registry), simulator=Simulator(dataset), publisher=Recorder())
    start(state.require(), dataset)
    for given in (None, runtoken.issue()):
        with pytest.raises(RunRefused):
            await state.republish("e1", given)
        with pytest.raises(RunRefused):
            await state.step("e1", "north", "zenoh", None, given)
    assert state.publisher.published == []  # type: ignore[union-attr]
    assert (await state.republish("e1", TOKEN)).step == 0
    assert (await state.step("e1", "north", "zenoh", 1, TOKEN)).step == 1
    assert state.publisher.published == [("e1", 0), ("e1", 1)]  # type: ignore[union-attr]
    for reason in ("no_token", "wrong_token"):
        assert registry.get_sample_value("sim_calls_refused_total", {"reason": reason}) == 2


def test_observations_carry_the_run_token(dataset):
    sim = Simulator(dataset)
    publisher = ObservationPublisher(None, FrameEncoding.RAW)  # type: ignore[arg-type]  # payload() needs no bus
    _, attachment = publisher.payload(start(sim, dataset))
    assert Envelope.from_bytes(attachment).run_token == TOKEN


def test_http_steps_need_the_token(world_dir, dataset):
    app = create_app(SimulatorSettings(world_dir=world_dir, port=0), use_bus=False)
    with TestClient(app) as c:
        wait_ready(c)
        spec = {"dataset_episode": dataset.episodes()[0].episode_id, "episode_id": "e1", "run_token": TOKEN}
        assert c.post("/v1/episodes", json=spec).status_code == 201
        r = c.post("/v1/episodes/e1/step", json={"action": "north", "expect_step": 1})
        assert r.status_code == 401 and "carries no run token" in r.json()["error"]["message"]
        assert TOKEN not in c.get("/v1/episodes/e1").text
        r = c.post("/v1/episodes/e1/step", json={"action": "north", "expect_step": 1, "run_token": TOKEN})
        assert r.status_code == 200 and r.json()["step"] == 1
