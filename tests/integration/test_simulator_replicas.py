"""Simulator replicas on one real PostgreSQL server (issue 21 item 1, the simulator's part, core only).

Two :class:`Simulator` objects with their own :class:`SimLog` on one database stand for two replicas:
an episode is one replica's at a time; when its owner stops (its lease lapses) the other re-creates
it from the log and re-applies the actions, and the run goes on exactly as on a single undisturbed
simulator (poses with GPS noise, metrics and the frame); the replica that lost it cannot move it.
Then two simulator services as real processes on one database, each advertising its URL: HTTP asks
reaching the non-owner are forwarded to the owner (:mod:`services.simulator.forward`); the owner is
killed (-9) mid-run, the other says 503 with Retry-After while the lease runs and answers the next
step itself once it lapsed. Last, the same over the Zenoh step
RPC the orchestrator uses: both replicas declare it, only the owner answers, and a killed owner's
episode is answered by the other once its lease lapses.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable, Iterator

import httpx
import psycopg
import pytest

from services.bench.procs import free_port
from services.orchestrator.backends import Backends
from services.simulator.core import Simulator
from services.simulator.durable import SimLog
from services.simulator.synth.generate import SyntheticDataset
from shared import topics
from shared.bus import Bus, Reply
from shared.errors import NotFound
from shared.pglease import NotOwner
from shared.schemas.actions import Action
from shared.schemas.episode import SimEpisodeCreate, StepCall, StepResult
from shared.settings import OrchestratorSettings
from tests.support.postgres import Cluster, throwaway_cluster, unavailable_reason
from tests.support.procs import RouterProcess, ServiceProcess

pytestmark = [pytest.mark.integration]

ACTIONS = [Action.NORTH, Action.TURN_LEFT, Action.EAST, Action.ASCEND, Action.NORTHEAST, Action.TURN_RIGHT]


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    if (why := unavailable_reason()) is not None:
        pytest.skip(why)
    with throwaway_cluster() as c:
        yield c


@pytest.fixture(scope="module")
def dataset() -> SyntheticDataset:
    return SyntheticDataset(seed=11, blocks=1, size_m=300.0, mpp=0.25, sizes_path=None)


def request(dataset: SyntheticDataset) -> SimEpisodeCreate:
    first = dataset.episodes()[0]
    return SimEpisodeCreate(
        episode_id="run-1", dataset_episode=first.episode_id, gps_noise_m=2.0, seed=5, image_size=128, max_steps=40
    )


def lapse(dsn: str, owner: str) -> None:
    """What the owner's death does to its leases once they run out (no renewal comes)."""
    with psycopg.connect(dsn, autocommit=True) as conn:
        conn.execute("UPDATE sim_leases SET lease_until = 0 WHERE owner = %s", (owner,))


def test_an_episode_moves_to_another_replica_and_goes_on_as_undisturbed(cluster, dataset):
    dsn = cluster.create_database("sim1")
    single = Simulator(dataset, frame_noise_sigma=3.0)
    a = Simulator(dataset, frame_noise_sigma=3.0, durable=SimLog(dsn, "s-a", lease_s=60))
    b = Simulator(dataset, frame_noise_sigma=3.0, durable=SimLog(dsn, "s-b", lease_s=60))
    try:
        single.create(request(dataset))
        a.create(request(dataset))
        undisturbed = [single.step("run-1", act) for act in ACTIONS]
        got = [a.step("run-1", act) for act in ACTIONS[:3]]
        with pytest.raises(NotOwner, match="owned by simulator replica 's-a'"):
            b.get("run-1")  # one owner at a time
        lapse(dsn, "s-a")
        got += [b.step("run-1", act) for act in ACTIONS[3:]]  # b re-creates it and replays 3 actions
        assert [r.model_dump() for r in got] == [r.model_dump() for r in undisturbed]
        assert b.get("run-1").metrics() == single.get("run-1").metrics()
        assert (b.get("run-1").frame().copy() == single.get("run-1").frame()).all()
        with pytest.raises(NotOwner):  # a still thinks it holds the lease: the log refuses its step
            a.step("run-1", Action.NORTH)
        assert b.get("run-1").step == len(ACTIONS)  # ... and nothing moved
        with pytest.raises(NotOwner):
            a.get("run-1")
    finally:
        for sim in (a, b):
            assert sim.durable is not None
            sim.durable.close()


def test_a_handed_back_episode_is_taken_on_at_once_and_a_retry_is_answered_not_replayed(cluster, dataset):
    dsn = cluster.create_database("sim2")
    a = Simulator(dataset, durable=SimLog(dsn, "s-a", lease_s=600))
    b = Simulator(dataset, durable=SimLog(dsn, "s-b", lease_s=600))
    try:
        a.create(request(dataset))
        first = a.step("run-1", Action.NORTH, expect_step=1)
        assert a.durable is not None
        a.durable.release_all()  # a graceful stop: no waiting for the ten-minute lease
        again = b.step("run-1", Action.NORTH, expect_step=1)  # the retry of a lost reply
        assert again.model_dump() == first.model_dump() and b.get("run-1").step == 1
        assert b.step("run-1", Action.NORTH, expect_step=2).step == 2
        b.delete("run-1")
        with pytest.raises(NotFound):  # deleted under b's lease: a finds nothing it may rebuild
            a.get("run-1")
    finally:
        for sim in (a, b):
            assert sim.durable is not None
            sim.durable.close()


def sim_process(router, tmp_path, name: str, env: dict[str, str] | None = None, *, advertise: bool = False):
    world = {
        "GEONAV_SIMULATOR_DATASET": "synthetic",  # the same generated world in each process (one seed)
        "GEONAV_SIMULATOR_GENERATE_SEED": "11",
        "GEONAV_SIMULATOR_GENERATE_BLOCKS": "1",
        "GEONAV_SIMULATOR_GENERATE_SIZE_M": "300",
        "GEONAV_SIMULATOR_GENERATE_MPP": "0.25",
        "GEONAV_SIMULATOR_PUBLISH_OBSERVATIONS": "false",
    }
    proc = ServiceProcess("simulator", router.endpoint, data_dir=tmp_path / name, env={**world, **(env or {})})
    if advertise:  # the port is chosen before the start: the replica says where it answers
        proc.env["GEONAV_SIMULATOR_ADVERTISE_URL"] = proc.url
    return proc.start(timeout=180)


def first_episode(url: str) -> str:
    maps = httpx.get(f"{url}/v1/maps", timeout=30).json()["maps"]
    listing = httpx.get(f"{url}/v1/maps/{maps[0]['name']}/episodes", timeout=30).json()
    return str(listing["items"][0]["id"])


def error_of(resp: httpx.Response) -> tuple[int, str, str]:
    err = resp.json()["error"]
    return resp.status_code, err["code"], err["message"]


def test_http_at_the_non_owner_is_forwarded_and_a_killed_owners_run_goes_on_at_the_other(router, tmp_path, cluster):
    """Two replicas advertising their URLs, behind the stack token: every HTTP ask reaching the
    non-owner (create, step, metrics, the episode, its frame, a delete) is answered by the owner, as the
    owner answers it itself; a request without the token is refused before anything is forwarded, and
    a forwarded one is not forwarded again. The owner killed (-9): a 503 with Retry-After while its
    lease runs, then the other takes the episode over and the run goes on as on one undisturbed
    simulator."""
    dsn = cluster.create_database("sim3")
    token = "sim-replicas-token"
    lease = {"GEONAV_SIMULATOR_DATABASE_URL": dsn, "GEONAV_SIMULATOR_LEASE_S": "5", "GEONAV_STACK_TOKEN": token}
    single = sim_process(router, tmp_path, "single")  # one replica, undisturbed, no database
    a = sim_process(router, tmp_path, "s-a", {**lease, "GEONAV_SIMULATOR_OWNER_ID": "s-a"}, advertise=True)
    b = sim_process(router, tmp_path, "s-b", {**lease, "GEONAV_SIMULATOR_OWNER_ID": "s-b"}, advertise=True)
    http = httpx.Client(timeout=30, headers={"Authorization": f"Bearer {token}"})

    def step(url: str, k: int, act: str) -> httpx.Response:
        return http.post(f"{url}/v1/episodes/run-1/step", json={"action": act, "expect_step": k})

    try:
        body = {"episode_id": "run-1", "dataset_episode": first_episode(single.url), "gps_noise_m": 2.0, "seed": 5}
        body |= {"image_size": 128, "max_steps": 40}
        assert http.post(f"{single.url}/v1/episodes", json=body).status_code == 201
        assert http.post(f"{a.url}/v1/episodes", json=body).status_code == 201  # a owns run-1
        again = http.post(f"{b.url}/v1/episodes", json=body)  # forwarded: a's own answer to a repeat
        assert error_of(again) == error_of(http.post(f"{a.url}/v1/episodes", json=body))
        assert error_of(again)[:2] == (409, "conflict") and "already exists" in again.text
        undisturbed = [step(single.url, k, act).json() for k, act in enumerate(ACTIONS, start=1)]
        got = [step(b.url if k == 2 else a.url, k, act).json() for k, act in enumerate(ACTIONS[:3], start=1)]
        assert got == undisturbed[:3]  # step 2 went through b to a
        for path in ("/v1/episodes/run-1/metrics", "/v1/episodes/run-1"):
            assert http.get(f"{b.url}{path}").json() == http.get(f"{a.url}{path}").json()
        frame = http.get(f"{b.url}/v1/episodes/run-1/frame")
        assert frame.status_code == 200 and frame.headers["X-GeoNav-Step"] == "3"
        assert frame.content == http.get(f"{a.url}/v1/episodes/run-1/frame").content
        anonymous = httpx.get(f"{b.url}/v1/episodes/run-1/metrics", timeout=30)
        assert anonymous.status_code == 401  # refused at b: nothing of it reached a
        hop = http.get(f"{b.url}/v1/episodes/run-1", headers={"X-GeoNav-Forwarded-By": "s-x"})
        assert hop.status_code == 409 and "owned by simulator replica 's-a'" in hop.text  # one hop only
        assert http.post(f"{a.url}/v1/episodes", json={**body, "episode_id": "run-2"}).status_code == 201
        assert http.delete(f"{b.url}/v1/episodes/run-2").status_code == 204  # a deletes its own
        assert http.get(f"{a.url}/v1/episodes/run-2").status_code == 404
        a.kill()
        down = step(b.url, 4, ACTIONS[3])  # a's lease (5 s, renewed every 1.7 s) still runs
        assert down.status_code == 503, down.text
        assert 1 <= int(down.headers["Retry-After"]) <= 5 and down.json()["error"]["code"] == "unavailable"
        deadline = time.monotonic() + 60
        for k, act in enumerate(ACTIONS[3:], start=4):
            while (r := step(b.url, k, act)).status_code == 503:  # until a's lease lapses; then b replays
                assert time.monotonic() < deadline, r.text
                time.sleep(0.2)
            assert r.status_code == 200, r.text
            got.append(r.json())
        assert got == undisturbed
        assert "actions replayed" in b.output()
    finally:
        http.close()
        for p in (single, a, b):
            p.stop()


async def until(check: Callable[[], Awaitable[bool]], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not await check():
        assert time.monotonic() < deadline, f"not within {timeout} s"
        await asyncio.sleep(0.1)


@pytest.mark.anyio
async def test_over_zenoh_only_the_owner_answers_and_a_killed_owners_run_goes_on(
    router, bus_settings, tmp_path, cluster
):
    """The orchestrator's step path (``Backends.sim_step``: a query to every replica) on two replicas
    of one router and database: each step has exactly one reply (the non-owner stays silent), and
    after the owner is killed (-9) the next steps are answered by the other once the lease lapses,
    with the results of an undisturbed single simulator (on a router of its own)."""
    dsn = cluster.create_database("sim4")
    lease = {"GEONAV_SIMULATOR_DATABASE_URL": dsn, "GEONAV_SIMULATOR_LEASE_S": "2"}
    alone = RouterProcess(f"tcp/127.0.0.1:{free_port()}").start()
    single = await asyncio.to_thread(sim_process, alone, tmp_path, "single")
    a = await asyncio.to_thread(sim_process, router, tmp_path, "s-a", {**lease, "GEONAV_SIMULATOR_OWNER_ID": "s-a"})
    b = await asyncio.to_thread(sim_process, router, tmp_path, "s-b", {**lease, "GEONAV_SIMULATOR_OWNER_ID": "s-b"})
    bus = await Bus.open(bus_settings, "test-orchestrator")
    backends = Backends(OrchestratorSettings(simulator_url=a.url), bus)

    async def replies(step: int, act: Action) -> list[Reply]:
        """Every replica's reply to a retry of ``step`` (answered, never applied twice)."""
        call = StepCall(episode_id="run-1", action=act, expect_step=step)
        return await bus.get(topics.sim_step_rpc(), payload=call.to_bytes(), timeout=10.0, fan_out=True)

    try:
        unknown = StepCall(episode_id="no-such-episode", action=Action.NORTH).to_bytes()

        async def both_reachable() -> bool:  # each replica answers an episode nobody logged (not_found)
            got = await bus.get(topics.sim_step_rpc(), payload=unknown, timeout=2.0, fan_out=True)
            return len(got) == 2

        await until(both_reachable)
        async with httpx.AsyncClient(timeout=30) as http:
            body = {"episode_id": "run-1", "dataset_episode": first_episode(single.url), "gps_noise_m": 2.0}
            body |= {"seed": 5, "image_size": 128, "max_steps": 40}
            for url in (single.url, a.url):
                assert (await http.post(f"{url}/v1/episodes", json=body)).status_code == 201
            undisturbed = []
            for k, act in enumerate(ACTIONS, start=1):
                r = await http.post(f"{single.url}/v1/episodes/run-1/step", json={"action": act, "expect_step": k})
                undisturbed.append(StepResult.model_validate_json(r.content))
        got = [await backends.sim_step("run-1", k, act) for k, act in enumerate(ACTIONS[:3], start=1)]
        (only,) = await replies(3, ACTIONS[2])  # a answers, b (not the owner, a's lease runs) is silent
        assert only.ok and StepResult.model_validate_json(only.payload) == got[-1]
        a.kill()
        got += [await backends.sim_step("run-1", k, act) for k, act in enumerate(ACTIONS[3:], start=4)]
        assert got == undisturbed  # b took it over (after the lease lapsed), replayed 3 actions, went on
        assert "actions replayed" in b.output()  # b rebuilt the episode from the log
        (only,) = await replies(len(ACTIONS), ACTIONS[-1])
        assert only.ok and StepResult.model_validate_json(only.payload) == got[-1]
    finally:
        await backends.close()
        await bus.close()
        for p in (single, a, b, alone):
            p.stop()
