"""deploy/zenoh/auth/router-acl.json5 on a real router process: usrpwd logins + default-deny ACL.

The example is loaded as shipped; only the dictionary path is pointed at a file with fresh passwords
for the users its subjects name. Negative checks never sleep-and-hope: the refused message is sent
first and an allowed one from the same session follows on the same watcher, so once the allowed one
has arrived the refused one would have arrived before it.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import secrets
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path

import httpx
import numpy as np
import pytest
import zenoh

from shared import topics
from shared.bus import Answer, Bus, BusMessage, IncomingQuery, Subscription
from shared.errors import BusError
from shared.frames import encode_frame, pack_observation
from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader
from shared.settings import BusSettings
from tests.support.procs import REPO, Proc, ServiceProcess, free_port, wait_tcp

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

ACL_EXAMPLE = REPO / "deploy" / "zenoh" / "auth" / "router-acl.json5"


def usernames() -> list[str]:
    acl = json.loads(zenoh.Config.from_file(str(ACL_EXAMPLE)).get_json("access_control"))
    return sorted({u for s in acl["subjects"] for u in s.get("usernames") or []})


@pytest.fixture(scope="module")
def acl_router(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("acl")
    passwords = {user: secrets.token_hex(8) for user in usernames()}
    users = tmp / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in passwords.items()))
    conf = zenoh.Config.from_file(str(ACL_EXAMPLE))
    conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(users)))
    config_file = tmp / "router-acl.json5"
    config_file.write_text(str(conf))
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    proc = Proc(
        ["serve", "router", "--zenoh", endpoint, "--id", "acl"],
        env={"GEONAV_ROUTER_CONFIG_FILE": str(config_file)},
        log=tmp / "router.log",
    ).start()
    try:
        wait_tcp(port)
    except TimeoutError:
        proc.stop()
        raise RuntimeError(proc.output()) from None
    yield endpoint, passwords
    proc.stop()


@pytest.fixture
async def login(acl_router) -> AsyncIterator[Callable[[str], Awaitable[Bus]]]:
    endpoint, passwords = acl_router
    opened: list[Bus] = []

    async def open_as(user: str) -> Bus:
        bus = await Bus.open(BusSettings(endpoint=endpoint, user=user, password=passwords[user], lease_ms=1000), user)
        opened.append(bus)
        return bus

    yield open_as
    for bus in opened:
        await bus.close()


async def next_message(sub: Subscription, timeout: float = 5.0) -> BusMessage:
    return await asyncio.wait_for(sub.__aiter__().__anext__(), timeout)


async def until(check: Callable[[], Awaitable[bool]], timeout: float = 10.0, every: float = 0.1) -> None:
    deadline = asyncio.get_running_loop().time() + timeout
    while not await check():
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError("condition not met in time")
        await asyncio.sleep(every)


async def test_only_the_perception_service_may_publish_detections(login):
    watcher = await login("memory")  # the role that consumes detections
    perception = await login("perception")
    sub = watcher.subscribe(topics.detections_all())

    async def delivered() -> bool:  # retried until the subscription has reached the router
        await perception.put(topics.detections("e1"), b"from perception")
        try:
            msg = await next_message(sub, timeout=0.2)
        except TimeoutError:
            return False
        return msg.payload == b"from perception"

    await until(delivered)
    for user in ("memory", "orchestrator", "simulator", "perception-worker", "cli"):
        forger = await login(user)
        await forger.put(topics.detections("e1"), f"from {user}".encode())
    await perception.put(topics.detections("e2"), b"barrier")  # after every forged one
    seen: list[BusMessage] = []
    while not seen or seen[-1].payload != b"barrier":
        seen.append(await next_message(sub))
    assert {m.payload for m in seen} <= {b"from perception", b"barrier"}, [m.payload for m in seen]


async def test_only_the_orchestrator_may_ask_for_steps(login):
    async def step(q: IncomingQuery) -> Answer:
        return Answer(b"stepped")

    simulator = await login("simulator")
    simulator.declare_queryable(topics.sim_step_rpc(), step)
    orchestrator = await login("orchestrator")

    async def served() -> bool:
        return bool(await orchestrator.get(topics.sim_step_rpc(), payload=b"{}", timeout=0.5))

    await until(served)
    others = [await login(u) for u in ("memory", "perception", "perception-worker", "reasoner", "cli")]
    replies = await asyncio.gather(*(b.get(topics.sim_step_rpc(), payload=b"{}", timeout=1.0) for b in others))
    assert list(replies) == [[] for _ in others]


async def test_only_workers_may_register_as_workers_and_serve_frame_jobs(login):
    worker = await login("perception-worker")
    rogue = await login("memory")
    dispatcher = await login("perception")

    async def echo(q: IncomingQuery) -> Answer:
        return Answer(b"detections for " + q.payload)

    worker.declare_queryable(topics.worker_job("good"), echo)
    worker.declare_token(topics.liveliness("perception-worker", "good"))
    rogue.declare_queryable(topics.worker_job("rogue"), echo)  # would receive frames if allowed
    rogue.declare_token(topics.liveliness("perception-worker", "rogue"))
    rogue.declare_token(topics.liveliness("memory", "barrier"))  # allowed, declared after the rogue one

    async def both_sessions_seen() -> bool:
        # The barrier orders only the rogue session's tokens; the good worker's token comes over its own
        # session and may arrive later, so wait for both before judging who got in.
        alive = await dispatcher.alive_tokens(topics.liveliness_all())
        return {topics.liveliness("memory", "barrier"), topics.liveliness("perception-worker", "good")} <= set(alive)

    await until(both_sessions_seen)
    workers = await dispatcher.alive_tokens(topics.liveliness_of("perception-worker"))
    assert workers == [topics.liveliness("perception-worker", "good")]

    replies = await dispatcher.get(topics.worker_job("good"), payload=b"frame 1")
    assert [r.payload for r in replies] == [b"detections for frame 1"]
    assert await dispatcher.get(topics.worker_job("rogue"), payload=b"frame 2", timeout=1.0) == []


async def test_sessions_without_valid_credentials_are_refused(acl_router):
    endpoint, passwords = acl_router
    with pytest.raises(BusError, match="cannot reach the Zenoh router"):
        await Bus.open(BusSettings(endpoint=endpoint), "anonymous")
    with pytest.raises(BusError):
        await Bus.open(
            BusSettings(endpoint=endpoint, user="perception", password="not-" + passwords["perception"]), "x"
        )
    with pytest.raises(BusError):
        await Bus.open(BusSettings(endpoint=endpoint, user="intruder", password="whatever"), "intruder")


@pytest.mark.slow
async def test_frames_become_detections_through_the_acl(acl_router, login, tmp_path):
    """The real dispatcher and worker, each logged in as its role: the example lets the stack work."""
    endpoint, passwords = acl_router

    def role(user: str) -> dict[str, str]:
        return {"GEONAV_ZENOH_USER": user, "GEONAV_ZENOH_PASSWORD": passwords[user]}

    dispatcher = ServiceProcess("perception", endpoint, data_dir=tmp_path / "data", env=role("perception"))
    worker = Proc(["serve", "perception-worker", "--id", "acl-w0", "--zenoh", endpoint], env=role("perception-worker"))
    try:
        worker.start()
        dispatcher.start()  # healthy once it sees a live worker through the router
        simulator, memory = await login("simulator"), await login("memory")
        sub = memory.subscribe(topics.detections_all())
        frame = encode_frame(np.full((512, 512, 3), 90, np.uint8), FrameEncoding.RAW)

        steps = itertools.count()

        async def detected() -> bool:  # the worker may still be warming up: publish the next step
            step = next(steps)
            header = ObservationHeader(
                episode_id="acl-e1", step=step, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=512
            )
            envelope = Envelope(episode_id="acl-e1", step=step, producer="simulator")
            await simulator.put(
                topics.observation("acl-e1"), pack_observation(header, frame), attachment=envelope.to_bytes()
            )
            try:
                msg = await next_message(sub, timeout=1.0)
            except TimeoutError:
                return False
            return msg.key == topics.detections("acl-e1") and json.loads(msg.payload)["worker_id"] == "acl-w0"

        await until(detected, timeout=60.0, every=0.0)
    finally:
        worker.stop()
        dispatcher.stop()


@pytest.mark.slow
@pytest.mark.e2e
def test_an_episode_runs_with_every_process_logged_in_as_its_role(acl_router, tmp_path):
    """The whole stack through the ACL router: nothing a service needs is cut off by the example."""
    endpoint, passwords = acl_router

    def role(user: str) -> dict[str, str]:
        return {"GEONAV_ZENOH_USER": user, "GEONAV_ZENOH_PASSWORD": passwords[user]}

    worker = Proc(["serve", "perception-worker", "--id", "acl-w1", "--zenoh", endpoint], env=role("perception-worker"))
    procs: list[Proc] = [worker.start()]
    try:
        urls = {}
        for name in ("simulator", "perception", "memory", "reasoner"):
            proc = ServiceProcess(name, endpoint, data_dir=tmp_path / "data", env=role(name))
            procs.append(proc.start(timeout=120))
            urls[f"GEONAV_ORCHESTRATOR_{name.upper()}_URL"] = proc.url
        orchestrator = ServiceProcess(
            "orchestrator", endpoint, data_dir=tmp_path / "data", env={**role("orchestrator"), **urls}
        )
        procs.append(orchestrator.start(timeout=120))
        api = httpx.Client(base_url=orchestrator.url, timeout=10)
        map_name = api.get("/v1/maps").json()["maps"][0]["name"]
        episode = api.get(f"/v1/maps/{map_name}/episodes").json()["items"][0]["id"]
        accepted = api.post("/v1/episodes", json={"dataset_episode": episode, "max_steps": 20})
        assert accepted.status_code == 202, accepted.text
        deadline = time.monotonic() + 180
        while (view := api.get(accepted.json()["url"]).json())["status"] in ("queued", "running"):
            assert time.monotonic() < deadline, view
            time.sleep(0.5)
        assert view["status"] == "finished", view
        assert view["metrics"]["steps"] > 0
    finally:
        for started in reversed(procs):
            started.stop()


def test_the_example_is_the_generated_acl():
    """deploy/zenoh/auth/router-acl.json5 is `python -m services.cli.stack_acl`'s output, unedited."""
    from services.cli.stack_acl import DEPLOY_HEADER, deploy_config

    assert ACL_EXAMPLE.read_text() == DEPLOY_HEADER + json.dumps(deploy_config(), indent=2) + "\n"


def test_the_example_dictionary_names_every_acl_user():
    example = Path(ACL_EXAMPLE.parent / "users.example.txt").read_text().split()
    assert sorted(line.split(":", 1)[0] for line in example) == usernames()
    assert all(line.split(":", 1)[1].startswith("CHANGE-ME") for line in example)
