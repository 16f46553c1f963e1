"""Bad episodes are refused at submission: a real simulator process answers the orchestrator's check.

Unknown map or dataset episode → 404, a start outside the map or its altitude band → 422, each with
the reason, and nothing is queued. Memory, perception and the reasoner are a socket that never
answers: accepted episodes stay running, and no test here depends on them.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from services.bench.procs import free_port
from services.orchestrator.app import create_app
from services.simulator.datasets.writer import write_dataset
from services.simulator.synth.generate import SyntheticDataset
from shared.clients.simulator import SimulatorClient
from shared.schemas import MapList
from shared.settings import BusSettings, OrchestratorSettings
from tests.support.procs import RouterProcess, ServiceProcess

pytestmark = [pytest.mark.integration]


@pytest.fixture(scope="module")
def module_router() -> Iterator[RouterProcess]:
    proc = RouterProcess(f"tcp/127.0.0.1:{free_port()}").start()
    yield proc
    proc.stop()


@pytest.fixture(scope="module")
def simulator(module_router: RouterProcess, tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServiceProcess]:
    root = tmp_path_factory.mktemp("submit-checks")
    world = write_dataset(SyntheticDataset(seed=4, blocks=1, size_m=200.0, mpp=0.5, sizes_path=None), root / "world")
    svc = ServiceProcess(
        "simulator", module_router.endpoint, data_dir=root, env={"GEONAV_SIMULATOR_WORLD_DIR": str(world)}
    ).start()
    yield svc
    svc.stop()


@pytest.fixture(scope="module")
def catalogue(simulator: ServiceProcess) -> dict[str, Any]:
    import asyncio

    async def read() -> dict[str, Any]:
        async with SimulatorClient(simulator.url) as sim:
            maps: MapList = await sim.maps()
            m = maps.maps[0]
            episodes = await sim.episodes(m.name, limit=1)
            return {"map": m, "episode": episodes.items[0].id}

    return asyncio.run(read())


@pytest.fixture(scope="module")
def black_hole() -> Iterator[str]:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(100)
    yield f"http://127.0.0.1:{s.getsockname()[1]}"
    s.close()


@pytest.fixture(scope="module")
def api(
    module_router: RouterProcess, simulator: ServiceProcess, black_hole: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[TestClient]:
    settings = OrchestratorSettings(
        data_dir=tmp_path_factory.mktemp("submit-checks-orch"),
        bus=BusSettings(endpoint=module_router.endpoint),
        simulator_url=simulator.url,
        perception_url=black_hole,
        memory_url=black_hole,
        reasoner_url=black_hole,
        parallel_episodes=1,
    )
    with TestClient(create_app(settings)) as c:
        yield c


def custom(catalogue: dict[str, Any], *, dx: float = 20.0, dy: float = 20.0, altitude: float = 60.0) -> dict[str, Any]:
    m = catalogue["map"]
    b = m.bounds
    pose = [b.x_min + dx, b.y_min + dy, m.ground_level + altitude, 0.0]
    return {"custom": {"map_name": m.name, "instruction": "the red car", "start_pose": pose}}


def stored(api: TestClient) -> int:
    return len(api.get("/v1/episodes", params={"limit": 500}).json()["items"])


def test_good_episodes_are_accepted(api: TestClient, catalogue: dict[str, Any]) -> None:
    before = stored(api)
    assert api.post("/v1/episodes", json={"dataset_episode": catalogue["episode"]}).status_code == 202
    assert api.post("/v1/episodes", json=custom(catalogue)).status_code == 202
    assert stored(api) == before + 2


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        (lambda c: {"dataset_episode": "atlantis:1:0"}, "atlantis"),
        (lambda c: {"dataset_episode": f"{c['map'].name}:999999:0"}, "999999"),
        (lambda c: {**custom(c), "custom": {**custom(c)["custom"], "map_name": "atlantis"}}, "atlantis"),
    ],
    ids=["unknown-map-of-a-dataset-episode", "unknown-dataset-episode", "custom-task-on-an-unknown-map"],
)
def test_unknown_maps_and_episodes_are_404_at_submission(api, catalogue, body, reason) -> None:
    before = stored(api)
    r = api.post("/v1/episodes", json=body(catalogue))
    assert r.status_code == 404, r.text
    assert r.json()["error"]["code"] == "not_found" and reason in r.json()["error"]["message"]
    assert stored(api) == before


@pytest.mark.parametrize(
    ("where", "reason"),
    [
        ({"dx": -500.0}, "outside the map bounds"),
        ({"dy": 1e5}, "outside the map bounds"),
        ({"altitude": -534.0}, "altitude -534.0 m is outside 10..150 m above ground"),
        ({"altitude": 400.0}, "altitude 400.0 m is outside"),
    ],
    ids=["west-of-the-map", "far-north", "below-ground", "above-the-ceiling"],
)
def test_a_start_outside_the_fence_is_422_at_submission(api, catalogue, where, reason) -> None:
    before = stored(api)
    r = api.post("/v1/episodes", json=custom(catalogue, **where))
    assert r.status_code == 422, r.text
    assert r.json()["error"]["code"] == "invalid_input" and reason in r.json()["error"]["message"]
    assert stored(api) == before


def test_an_idempotent_replay_gets_the_first_answer(api, catalogue) -> None:
    body, key = {"dataset_episode": catalogue["episode"], "seed": 9}, {"Idempotency-Key": "submit-checks-1"}
    first = api.post("/v1/episodes", json=body, headers=key)
    assert first.status_code == 202
    assert api.post("/v1/episodes", json=body, headers=key).json() == first.json()


def test_a_simulator_that_cannot_answer_refuses_nothing(module_router, black_hole, tmp_path: Path) -> None:
    """Restarting or still loading its world: the episode is accepted; its run checks when it starts."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        gone = f"http://127.0.0.1:{s.getsockname()[1]}"  # bound, never listening: connections are refused
        settings = OrchestratorSettings(
            data_dir=tmp_path,
            bus=BusSettings(endpoint=module_router.endpoint),
            simulator_url=gone,
            perception_url=black_hole,
            memory_url=black_hole,
            reasoner_url=black_hole,
            parallel_episodes=1,
        )
        with TestClient(create_app(settings)) as c:
            assert c.post("/v1/episodes", json={"dataset_episode": "atlantis:1:0"}).status_code == 202


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy on the centroid's overflowing area sums
def test_local_refusals_come_before_the_simulator_is_asked(api, catalogue) -> None:
    """A request the store could not keep faithfully is refused for that, whatever its start pose."""
    polygon = [[-1e300, 1e300], [1e300, 1e300], [1e300, -1e300], [-1e300, -1e300]]
    body = custom(catalogue, dx=-500.0)  # also outside the map: the simulator would say so
    body["priors"] = {
        "map_name": catalogue["map"].name,
        "bounds": {"x_min": 0, "y_min": 0, "x_max": 100, "y_max": 100},
        "ground_level": 0,
        "landmarks": [{"name": "huge", "polygon": polygon}],
    }
    r = api.post("/v1/episodes", json=body)
    assert r.status_code == 422 and "centroid" in r.json()["error"]["message"], r.text
