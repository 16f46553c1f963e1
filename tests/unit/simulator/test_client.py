"""SimulatorClient over ASGITransport: every method, errors back as the shared.errors tree."""

from __future__ import annotations

import httpx
import pytest

from services.simulator.app import create_app
from services.simulator.core import Simulator
from shared.clients.simulator import SimulatorClient, _error
from shared.errors import Conflict, InvalidInput, NotFound, UpstreamError
from shared.schemas.actions import Action
from shared.schemas.episode import CustomTask, SimEpisodeCreate
from shared.schemas.vocab import Split
from shared.settings import SimulatorSettings

pytestmark = pytest.mark.anyio


@pytest.fixture
async def sim(dataset):
    app = create_app(SimulatorSettings(port=0), use_bus=False)
    app.state.sim.simulator = Simulator(dataset)  # what the lifespan would do once the world is loaded
    async with SimulatorClient("http://sim", transport=httpx.ASGITransport(app=app)) as client:
        yield client


async def test_every_method(sim):
    maps = await sim.maps()
    name = maps.maps[0].name
    eps = await sim.episodes(name, split=Split.TRAIN, limit=5)
    assert eps.items and all(e.split is Split.TRAIN for e in eps.items)
    priors = await sim.priors(name)
    assert priors.landmarks
    assert (await sim.orthophoto(name))[:4] == b"\x89PNG"
    info = await sim.create_episode(SimEpisodeCreate(dataset_episode=eps.items[0].id, episode_id="c-1"))
    assert (await sim.episode("c-1")).instruction == info.instruction
    r = await sim.step("c-1", Action.NORTHEAST)
    assert r.step == 1 and r.evaluation.distance_to_goal is not None
    assert (await sim.frame("c-1", "jpeg"))[:2] == b"\xff\xd8"
    m = await sim.metrics("c-1")
    assert m.steps == 1
    await sim.step("c-1", "stop")
    with pytest.raises(Conflict):
        await sim.step("c-1", Action.NORTH)
    await sim.delete_episode("c-1")
    with pytest.raises(NotFound):
        await sim.episode("c-1")


async def test_errors_are_translated(sim):
    with pytest.raises(NotFound):
        await sim.priors("../../etc/passwd")
    bad = SimEpisodeCreate(
        custom=CustomTask(map_name="synthetic_block_0", instruction="x", start_pose=(-1e4, 0.0, 60.0, 0.0))
    )
    with pytest.raises(InvalidInput, match="outside the map"):
        await sim.create_episode(bad)


def test_bus_error_payloads_map_to_errors():
    assert isinstance(_error(b'{"code": "not_found", "message": "unknown episode"}'), NotFound)
    assert isinstance(_error(b'{"code": "conflict", "message": "finished"}'), Conflict)
    assert isinstance(_error(b"garbage"), UpstreamError)
