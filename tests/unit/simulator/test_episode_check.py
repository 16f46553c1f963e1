"""``POST /v1/episodes/check``: the create path's refusals, without creating anything."""

from __future__ import annotations

import httpx
import pytest

from services.simulator.app import create_app
from services.simulator.core import Simulator
from shared.clients.simulator import SimulatorClient
from shared.errors import InvalidInput, NotFound
from shared.schemas.episode import CustomTask, SimEpisodeCreate
from shared.settings import SimulatorSettings

pytestmark = pytest.mark.anyio


@pytest.fixture
def simulator(dataset):
    return Simulator(dataset)


@pytest.fixture
async def client(simulator):
    app = create_app(SimulatorSettings(port=0), use_bus=False)
    app.state.sim.simulator = simulator
    async with SimulatorClient("http://sim", transport=httpx.ASGITransport(app=app)) as c:
        yield c


def custom(simulator: Simulator, x: float | None = None, y: float | None = None, z: float = 60.0) -> SimEpisodeCreate:
    world = simulator.world(simulator.dataset.map_names()[0])
    b = world.bounds
    pose = (b.x_min + 10 if x is None else x, b.y_min + 10 if y is None else y, world.ground_level + z, 0.0)
    return SimEpisodeCreate(custom=CustomTask(map_name=world.name, instruction="the red car", start_pose=pose))


async def test_a_good_episode_is_described_and_nothing_is_created(client, simulator):
    spec = custom(simulator)
    check = await client.check_episode(spec)
    assert spec.custom is not None
    assert check.map_name == spec.custom.map_name and check.start_pose == spec.custom.start_pose
    assert (check.min_altitude_m, check.max_altitude_m) == (10.0, 150.0)
    first = simulator.dataset.episodes()[0]
    by_id = await client.check_episode(SimEpisodeCreate(dataset_episode=first.episode_id, altitude_m=80.0))
    assert by_id.start_pose[2] == pytest.approx(by_id.ground_level + 80.0)
    assert simulator.count() == 0


@pytest.mark.parametrize(
    ("spec", "error", "reason"),
    [
        (SimEpisodeCreate(dataset_episode="nowhere:1:0"), NotFound, "nowhere"),
        (
            SimEpisodeCreate(custom=CustomTask(map_name="nowhere", instruction="x", start_pose=(0, 0, 50, 0))),
            NotFound,
            "nowhere",
        ),
    ],
)
async def test_unknown_maps_and_episodes_are_not_found(client, spec, error, reason):
    with pytest.raises(error, match=reason):
        await client.check_episode(spec)


async def test_an_unknown_episode_of_a_known_map_is_not_found(client, simulator):
    name = simulator.dataset.map_names()[0]
    with pytest.raises(NotFound):
        await client.check_episode(SimEpisodeCreate(dataset_episode=f"{name}:999999:0"))


async def test_a_start_outside_the_fence_is_refused_with_the_reason(client, simulator):
    b = simulator.world(simulator.dataset.map_names()[0]).bounds
    with pytest.raises(InvalidInput, match="outside the map bounds"):
        await client.check_episode(custom(simulator, x=b.x_max + 500))
    with pytest.raises(InvalidInput, match=r"altitude -534\.0 m is outside 10\.\.150 m"):
        await client.check_episode(custom(simulator, z=-534.0))
    # what the check refuses, create refuses the same way
    with pytest.raises(InvalidInput, match="altitude"):
        simulator.create(custom(simulator, z=-534.0))
    assert simulator.count() == 0
