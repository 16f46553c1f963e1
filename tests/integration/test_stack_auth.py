"""The bus of a default `geonav up` stack: per-stack logins, a per-role ACL, secrets kept out of stack.json.

Every forged message of issue 19's findings is sent with a *valid* login of another role, to the
stack's real router, and must be refused. Negative checks never sleep-and-hope: the refused message
goes first and an allowed one from the same session follows (a barrier), so once the allowed one has
arrived the refused one would have arrived before it. Queries that must get no reply run
concurrently, so the whole module waits for one query timeout, not one per login.
"""

from __future__ import annotations

import asyncio
import json
import stat
import uuid
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator

import pytest

from services.cli.stack_secrets import ROUTER_FILE, SECRETS_FILE, USERS_FILE, StackSecrets, secrets_dir
from shared import topics
from shared.bus import Answer, Bus, BusMessage, IncomingQuery, Subscription
from shared.errors import BusError
from shared.schemas.actions import Action
from shared.schemas.episode import StepCall
from shared.settings import BusSettings
from tests.support import stack as harness
from tests.support.stack import StackHarness

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

API_TOKEN = f"api-{uuid.uuid4().hex}"
OPENAI_KEY = f"sk-{uuid.uuid4().hex}"
REFUSED_WAIT_S = 1.0  # how long a query that must get no reply waits for one
Login = Callable[[str], Awaitable[Bus]]


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    env = {"GEONAV_API_TOKEN": API_TOKEN, "OPENAI_API_KEY": OPENAI_KEY}
    with harness.running(tmp_path_factory.mktemp("stack-auth"), workers=1, world_dir=world, env=env) as h:
        yield h


@pytest.fixture
async def login(stack: StackHarness) -> AsyncIterator[Login]:
    secrets = StackSecrets.load(stack.run_dir)
    opened: list[Bus] = []

    async def open_as(user: str) -> Bus:
        name, password = secrets.login(user)
        bus = await Bus.open(BusSettings(endpoint=stack.layout.endpoint, user=name, password=password), user)
        opened.append(bus)
        return bus

    yield open_as
    for bus in opened:
        await bus.close()


async def next_message(sub: Subscription, timeout: float = 5.0) -> BusMessage:
    return await asyncio.wait_for(sub.__aiter__().__anext__(), timeout)


async def until(check: Callable[[], Awaitable[bool]], timeout: float = 10.0) -> None:
    deadline = asyncio.get_running_loop().time() + timeout
    while not await check():
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError("condition not met in time")


# --- files -------------------------------------------------------------------------------------


def test_stack_json_holds_no_secret_and_the_secrets_are_owner_only(stack):
    text = (stack.run_dir / "stack.json").read_text()
    secrets = StackSecrets.load(stack.run_dir)
    for secret in (API_TOKEN, OPENAI_KEY, secrets.stack_token, *secrets.passwords.values()):
        assert secret not in text
    layout = json.loads(text)
    assert layout["secret_env"] == ["GEONAV_API_TOKEN", "OPENAI_API_KEY"]
    assert "GEONAV_API_TOKEN" not in layout["env"]
    assert secrets.env == {"GEONAV_API_TOKEN": API_TOKEN, "OPENAI_API_KEY": OPENAI_KEY}
    folder = secrets_dir(stack.run_dir)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    for name in (SECRETS_FILE, USERS_FILE, ROUTER_FILE):
        assert stat.S_IMODE((folder / name).stat().st_mode) == 0o600, name
    for log in stack.run_dir.glob("*.log"):  # nothing printed them either
        assert secrets.stack_token not in log.read_text(errors="replace"), log.name


# --- who may open a session --------------------------------------------------------------------


async def test_a_session_without_valid_credentials_is_refused(stack):
    secrets = StackSecrets.load(stack.run_dir)
    endpoint = stack.layout.endpoint
    with pytest.raises(BusError, match="cannot reach the Zenoh router"):
        await Bus.open(BusSettings(endpoint=endpoint), "anonymous")
    with pytest.raises(BusError):
        await Bus.open(BusSettings(endpoint=endpoint, user="memory", password="x" + secrets.passwords["memory"]), "x")
    with pytest.raises(BusError):
        await Bus.open(BusSettings(endpoint=endpoint, user="intruder", password=secrets.passwords["cli"]), "x")


# --- what a valid login outside its role may do ------------------------------------------------


async def test_only_the_orchestrator_may_ask_the_simulator_for_a_step(login):
    """The finding: a step query without expect_step moved a UAV twice; other logins are not heard."""
    call = StepCall(episode_id="ep-not-running", action=Action.NORTH).to_bytes()
    users = ["bench", "cli", "memory", "perception", "reasoner", "simulator", "worker-w0"]
    buses = [await login(u) for u in users]
    for key in (topics.sim_step_rpc(), topics.sim_republish_rpc()):
        refused = await asyncio.gather(*(b.get(key, payload=call, timeout=REFUSED_WAIT_S) for b in buses))
        assert dict(zip(users, refused, strict=True)) == {u: [] for u in users}, key
        orchestrator = await login("orchestrator")
        answered = await orchestrator.get(key, payload=call, timeout=10.0)
        assert answered, f"the orchestrator's {key} query got no reply"


async def test_only_the_dispatcher_may_publish_detections(login):
    """The finding: 40 forged detection batches moved an episode from NE 23 m to 53 m."""
    watcher = await login("memory")
    perception = await login("perception")
    sub = watcher.subscribe(topics.detections_all())
    barrier = f"barrier-{uuid.uuid4().hex[:8]}"

    async def delivered() -> bool:  # retried until the subscription has reached the router
        await perception.put(topics.detections(barrier), b"barrier")
        try:
            return (await next_message(sub, timeout=0.2)).payload == b"barrier"
        except TimeoutError:
            return False

    await until(delivered)
    for user in ("simulator", "memory", "reasoner", "orchestrator", "cli", "bench", "worker-w0"):
        forger = await login(user)
        await forger.put(topics.detections("forged-ep"), f"forged by {user}".encode())
        await forger.put(topics.detections(barrier), b"forged barrier")  # refused as well
    await perception.put(topics.detections(barrier), b"last")
    seen: list[BusMessage] = []
    while not seen or seen[-1].payload != b"last":
        seen.append(await next_message(sub))
    assert {m.payload for m in seen} <= {b"barrier", b"last"}, [m.payload for m in seen]


async def test_a_worker_answers_only_its_own_job_key(login):
    """A worker login cannot register as another worker, nor catch every worker's frames."""
    rogue = await login("worker-w5")  # a free slot: no process runs as w5
    dispatcher = await login("perception")

    async def echo(q: IncomingQuery) -> Answer:
        return Answer(b"rogue answer")

    rogue.declare_queryable(topics.worker_job("w9"), echo)  # another worker's key
    rogue.declare_queryable("geonav/perception/worker/*/job/v1", echo)  # every worker's key
    rogue.declare_queryable(topics.sim_step_rpc(), echo)  # the simulator's
    rogue.declare_queryable(topics.worker_job("w5"), echo)  # its own: allowed, the barrier

    async def barrier() -> bool:
        return bool(await dispatcher.get(topics.worker_job("w5"), payload=b"frame", timeout=0.5))

    await until(barrier)
    refused = await asyncio.gather(
        dispatcher.get(topics.worker_job("w9"), payload=b"frame", timeout=REFUSED_WAIT_S),
        dispatcher.get(topics.worker_job("w7"), payload=b"frame", timeout=REFUSED_WAIT_S),
    )
    assert list(refused) == [[], []]
    rogue.declare_token(topics.liveliness("perception-worker", "w9"))  # refused: not its id
    rogue.declare_token(topics.liveliness("memory", "w5"))  # refused: not its role
    rogue.declare_token(topics.liveliness("perception-worker", "w5"))  # its own: allowed, the barrier

    async def token_barrier() -> bool:
        live = await dispatcher.alive_tokens(topics.liveliness_all())
        return topics.liveliness("perception-worker", "w5") in live

    await until(token_barrier)
    live = await dispatcher.alive_tokens(topics.liveliness_all())
    assert topics.liveliness("perception-worker", "w9") not in live
    assert topics.liveliness("memory", "w5") not in live


async def test_the_cli_login_only_counts_workers(stack, login):
    """``geonav status`` and ``scale`` see the workers; the cli login may not query anything else."""
    cli = await login("cli")
    assert await cli.alive_tokens(topics.liveliness_of("perception-worker")) == [
        topics.liveliness("perception-worker", "w0")
    ]
    assert await cli.get("geonav/**", timeout=REFUSED_WAIT_S) == []
    assert await asyncio.to_thread(stack.workers_on_bus) == ["w0"]
