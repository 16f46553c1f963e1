"""The simulator as a real process: HTTP + Zenoh observations + the step/republish queryables."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.generate import SyntheticDataset
from shared import topics
from shared.bus import Bus, Subscription
from shared.clients.simulator import SimulatorBusClient, SimulatorClient
from shared.errors import Conflict, InvalidInput, NotFound
from shared.frames import decode_frame, unpack_observation
from shared.schemas.actions import Action
from shared.schemas.episode import SimEpisodeCreate
from shared.schemas.observation import Envelope
from tests.support.procs import ServiceProcess

pytestmark = [pytest.mark.integration, pytest.mark.anyio]


@pytest.fixture(scope="module")
def small_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ds = SyntheticDataset(seed=4, blocks=1, size_m=200.0, mpp=0.5, sizes_path=None)
    return write_dataset(ds, tmp_path_factory.mktemp("simsvc") / "world")


async def next_obs(sub: Subscription, timeout: float = 5.0, episode: str = "it-1", bus: Bus | None = None):
    """The next observation of ``episode`` (others, such as the warm-up's, are skipped). Frames
    come by reference: with ``bus`` the frame is fetched from the simulator as a worker would."""
    async with asyncio.timeout(timeout):
        async for msg in sub:
            header, frame = unpack_observation(msg.payload)
            if header.episode_id == episode:
                assert msg.attachment is not None
                env = Envelope.from_bytes(msg.attachment)
                assert len(frame) == 0  # the observation carries the header only
                if bus is not None:
                    (reply,) = await bus.get(topics.frame(episode, env.seq), timeout=timeout)
                    assert reply.ok
                    frame = memoryview(reply.payload)
                return header, frame, env
    raise AssertionError("subscription closed")


async def test_observations_and_rpcs(router, bus_settings, small_world, tmp_path):
    env = {"GEONAV_SIMULATOR_WORLD_DIR": str(small_world), "GEONAV_SIMULATOR_FRAMES_BY_REFERENCE": "true"}
    svc = ServiceProcess("simulator", router.endpoint, data_dir=tmp_path, env=env).start()
    bus = await Bus.open(bus_settings, "test")
    try:
        sub = bus.subscribe(topics.observations_all(), maxsize=16)
        await asyncio.sleep(0.3)
        async with SimulatorClient(svc.url) as http:
            maps = await http.maps()
            eps = await http.episodes(maps.maps[0].name)
            zsim = SimulatorBusClient(bus)
            # Warm the route first: until the router has told the simulator about our subscriber a frame
            # is not delivered — exactly the case republish exists for.
            await http.create_episode(SimEpisodeCreate(dataset_episode=eps.items[0].id, episode_id="warm"))
            for _ in range(20):
                try:
                    await next_obs(sub, timeout=0.5, episode="warm")
                    break
                except TimeoutError:
                    await zsim.republish("warm")
            info = await http.create_episode(SimEpisodeCreate(dataset_episode=eps.items[0].id, episode_id="it-1"))
            header, frame, env = await next_obs(sub, bus=bus)
            assert (header.episode_id, header.step, env.step, env.seq, env.producer) == ("it-1", 0, 0, 0, "simulator")
            assert header.pose == info.start_pose and header.map_name == maps.maps[0].name
            rgb = decode_frame(frame, header.encoding, header.image_size)
            assert rgb.shape == (512, 512, 3) and int(rgb.std()) > 10

            r = await zsim.step("it-1", Action.NORTH)
            assert r.step == 1 and r.pose[1] == pytest.approx(info.start_pose[1] + 5.0)
            header, frame, env = await next_obs(sub, bus=bus)
            assert (header.step, env.seq, env.attempt) == (1, 1, 0)

            again = await zsim.republish("it-1")
            assert again.step == 1
            header2, frame2, env2 = await next_obs(sub, bus=bus)
            assert (header2.step, env2.seq, env2.attempt) == (1, 2, 1)
            assert bytes(frame2) == bytes(frame)
            (gone,) = await bus.get(topics.frame("it-1", 999))  # never published: not held
            assert not gone.ok and b"not_found" in gone.payload

            r = await http.step("it-1", Action.EAST)  # HTTP steps publish too
            header, _, env = await next_obs(sub)
            assert r.step == header.step == 2

            with pytest.raises(NotFound):
                await zsim.step("nope", Action.NORTH)
            replies = await bus.get(topics.sim_step_rpc(), payload=b'{"episode_id": "it-1", "action": "fly"}')
            assert len(replies) == 1 and not replies[0].ok and b"invalid_input" in replies[0].payload
            with pytest.raises(InvalidInput):
                await zsim._ask(topics.sim_step_rpc(), b"not json")

            await zsim.step("it-1", Action.STOP)
            with pytest.raises(Conflict):
                await zsim.step("it-1", Action.NORTH)
            m = await http.metrics("it-1")
            assert m.stopped and m.steps == 3 and m.path_length == pytest.approx(10.0)
            assert np.isfinite(m.ne)
    finally:
        await bus.close()
        svc.stop()


async def test_first_start_generates_the_default_world(router, tmp_path):
    env = {
        "GEONAV_SIMULATOR_GENERATE_BLOCKS": "1",
        "GEONAV_SIMULATOR_GENERATE_SIZE_M": "160",
        "GEONAV_SIMULATOR_GENERATE_MPP": "0.5",
    }
    svc = ServiceProcess("simulator", router.endpoint, data_dir=tmp_path, env=env).start(timeout=120)
    try:
        assert (tmp_path / "world" / "manifest.json").is_file()
        async with SimulatorClient(svc.url) as http:
            assert [m.name for m in (await http.maps()).maps] == ["synthetic_block_0"]
    finally:
        svc.stop()
