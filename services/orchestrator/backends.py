"""The orchestrator's view of the other services: HTTP clients plus the Zenoh hot path.

The step itself goes over a Zenoh query to the simulator (one round trip, no HTTP stack), and the
step's completion is the memory service's ``AppliedAck`` on the bus; everything else is HTTP through
``shared.clients``. Services are never imported.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections import defaultdict
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from pydantic import ValidationError

from services.orchestrator.waiting import AckPatience, OnHold, await_applied
from shared import runtoken, topics
from shared.bus import Bus, BusMessage, Overflow, Subscription
from shared.clients.base import ServiceClient
from shared.clients.memory import JSON_CONTENT, query_params
from shared.errors import BusError, BusTimeout, GeoNavError, NotFound, Unavailable, UpstreamError, UpstreamTimeout
from shared.schemas import (
    Action,
    AppliedAck,
    Decision,
    DecisionRequest,
    EpisodeMetrics,
    MemoryEpisodeInit,
    OpChainReply,
    OpChainRequest,
    ParsedInstruction,
    ParseRequest,
    PerceptionEpisodeConfig,
    Plan,
    PlanRequest,
    QueryRequest,
    QueryResult,
    ScmLayers,
    SimEpisodeCheck,
    SimEpisodeCreate,
    SimEpisodeInfo,
    StepResult,
)
from shared.schemas.observation import Envelope
from shared.settings import OrchestratorSettings

log = logging.getLogger("geonav.orchestrator.backends")

#: Failures worth retrying for a while: the dependency is restarting, or the router is.
T = TypeVar("T")

RETRYABLE: tuple[type[GeoNavError], ...] = (Unavailable, UpstreamTimeout, BusError)


def _client(name: str, url: str, timeout: float, token: str | None) -> ServiceClient:
    c = ServiceClient(url, timeout=timeout, token=token)
    c.service = name
    return c


class AckWaiter:
    """Resolves ``(episode, step)`` futures from memory's AppliedAck stream.

    Only acks of an episode run here count, and only with its run token in their envelope: any
    other is dropped (counted by reason, logged once per run), so an ack cannot be forged to
    complete a step whose detections memory never took.
    """

    def __init__(self, sub: Subscription, on_drop: Callable[[str], None] | None = None) -> None:
        self._sub = sub
        self._waiters: dict[tuple[str, int], asyncio.Future[AppliedAck]] = {}
        self._latest: dict[str, int] = defaultdict(lambda: -1)
        self._tokens: dict[str, str] = {}
        self._warned: set[str] = set()
        self._on_drop = on_drop
        self._task: asyncio.Task[None] | None = None

    def start(self) -> None:
        self._task = asyncio.create_task(self._pump(), name="ack-waiter")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()

    def open(self, episode_id: str, run_token: str) -> None:
        """Take acks of ``episode_id`` from now on, those carrying ``run_token`` only."""
        self._tokens[episode_id] = run_token
        self._warned.discard(episode_id)

    def _origin(self, msg: BusMessage, ack: AppliedAck) -> str | None:
        """Why an ack does not count (``not_running``, ``no_token``, ``wrong_token``), or None."""
        expected = self._tokens.get(ack.episode_id)
        if expected is None:
            return "not_running"
        given = None
        if msg.attachment:
            try:
                given = Envelope.from_bytes(msg.attachment).run_token
            except ValidationError:
                given = None
        return runtoken.refusal(expected, given)

    async def _pump(self) -> None:
        async for msg, ack in self._sub.models(AppliedAck):
            why = self._origin(msg, ack)
            if why is not None:
                if self._on_drop is not None:
                    self._on_drop(why)
                if why != "not_running" and ack.episode_id not in self._warned:
                    self._warned.add(ack.episode_id)
                    log.warning(
                        "dropped an ack of %s/%d with %s; later ones are only counted", ack.episode_id, ack.step, why
                    )
                continue
            latest = self._latest[ack.episode_id]
            self._latest[ack.episode_id] = max(latest, ack.step)
            fut = self._waiters.pop((ack.episode_id, ack.step), None)
            if fut is not None and not fut.done():
                fut.set_result(ack)

    def expect(self, episode_id: str, step: int) -> asyncio.Future[AppliedAck]:
        """Register interest before triggering the step (the ack may come back very fast)."""
        fut: asyncio.Future[AppliedAck] = asyncio.get_running_loop().create_future()
        self._waiters[(episode_id, step)] = fut
        return fut

    def forget(self, episode_id: str) -> None:
        self._latest.pop(episode_id, None)
        self._tokens.pop(episode_id, None)
        self._warned.discard(episode_id)
        for key in [k for k in self._waiters if k[0] == episode_id]:
            fut = self._waiters.pop(key)
            if not fut.done():
                fut.cancel()

    def already_applied(self, episode_id: str, step: int) -> bool:
        return self._latest.get(episode_id, -1) >= step


@dataclass
class StepTiming:
    rpc_s: float
    wait_s: float
    republishes: int


class Backends:
    """Everything the runner calls, with errors in the shared.errors tree."""

    def __init__(
        self, settings: OrchestratorSettings, bus: Bus, on_ack_drop: Callable[[str], None] | None = None
    ) -> None:
        self.settings = settings
        self.bus = bus
        self._runs: dict[str, str] = {}  # episode id -> the run token of its current run
        token = settings.stack_bearer()  # the internal APIs' bearer (GEONAV_STACK_TOKEN)
        self.sim = _client("simulator", settings.simulator_url, 30.0, token)
        self.perception = _client("perception", settings.perception_url, 10.0, token)
        self.memory = _client("memory", settings.memory_url, 30.0, token)
        self.reasoner = _client("reasoner", settings.reasoner_url, settings.reasoner_deadline_s, token)
        self.acks = AckWaiter(
            bus.subscribe(topics.applied_all(), maxsize=100_000, overflow=Overflow.DROP_OLDEST), on_ack_drop
        )
        self._reasoner_default: str | None = None

    async def start(self) -> None:
        self.acks.start()

    async def _retry(self, what: str, call: Callable[[], Awaitable[T]]) -> T:
        """Call until it works or ``dependency_retry_s`` is spent (a service or the router restarting).

        Only idempotent calls come through here: reads, PUTs, init-with-the-same-body, and steps
        carrying ``expect_step``.
        """
        deadline = time.monotonic() + self.settings.dependency_retry_s
        delay = 0.1
        while True:
            try:
                return await call()
            except RETRYABLE as exc:
                if time.monotonic() + delay > deadline:
                    raise
                log.warning("%s failed (%s); retrying in %.1fs", what, exc.message, delay)
                await asyncio.sleep(delay)
                delay = min(delay * 2, 2.0)

    async def close(self) -> None:
        await self.acks.stop()
        for c in (self.sim, self.perception, self.memory, self.reasoner):
            await c.aclose()

    # --- runs ---------------------------------------------------------------------------------

    def open_run(self, episode_id: str) -> str:
        """Issue the run token of a new run of ``episode_id`` (the simulator and memory get it when
        the run opens the episode there; step calls carry it; only acks with it count).

        Each run gets a new token, a re-run after a restart included: it re-creates the episode in
        the simulator and memory with the new one, so nothing of a token needs to outlive the
        process, and a batch or ack of the interrupted run can never count for the new one.
        """
        token = runtoken.issue()
        self._runs[episode_id] = token
        self.acks.open(episode_id, token)
        return token

    def run_token(self, episode_id: str) -> str | None:
        return self._runs.get(episode_id)

    # --- simulator ----------------------------------------------------------------------------

    async def create_episode(self, spec: SimEpisodeCreate) -> SimEpisodeInfo:
        async def attempt() -> SimEpisodeInfo:
            if spec.episode_id is not None:  # a retry after a lost reply must not hit "already exists"
                await self.delete_sim_episode(spec.episode_id)
            return await self.sim.call("POST", "/v1/episodes", SimEpisodeInfo, json=spec.json_dict())

        return await self._retry("create the simulator episode", attempt)

    async def check_episode(self, spec: SimEpisodeCreate) -> None:
        """Raise what creating ``spec`` would raise (NotFound, InvalidInput), without creating it.

        A simulator that cannot answer now (restarting, loading its world, too slow) refuses nothing:
        the episode is accepted and its run meets the same check when it creates the episode.
        """
        try:
            await self.sim.call(
                "POST",
                "/v1/episodes/check",
                SimEpisodeCheck,
                json=spec.json_dict(),
                timeout=self.settings.submit_check_timeout_s,
            )
        except (Unavailable, UpstreamError) as exc:
            log.info("episode accepted unchecked (%s); its run checks it", exc.message)

    async def delete_sim_episode(self, episode_id: str) -> None:
        try:
            await self.sim.request("DELETE", f"/v1/episodes/{episode_id}")
        except NotFound:
            pass

    async def metrics(self, episode_id: str) -> EpisodeMetrics:
        return await self._retry(
            "read the metrics", lambda: self.sim.call("GET", f"/v1/episodes/{episode_id}/metrics", EpisodeMetrics)
        )

    async def _sim_rpc(self, key: str, payload: dict[str, Any]) -> StepResult:
        """One step/republish query to every simulator replica: only the episode's owner answers
        (the others stay silent), so the first ok reply is the answer; none at all (no simulator
        reachable, or the owner died and its lease still runs) is retried by the caller."""
        replies = await self.bus.get(
            key, payload=json.dumps(payload).encode(), timeout=10.0, fan_out=True, first_ok=True
        )
        if not replies:
            raise Unavailable("no simulator answered the step query (none reachable, or the owner's lease still runs)")
        reply = replies[0]
        if not reply.ok:
            raise _rpc_error(reply.payload)
        return StepResult.model_validate_json(reply.payload)

    async def step(
        self, episode_id: str, step: int, action: Action, on_hold: OnHold | None = None
    ) -> tuple[StepResult, StepTiming]:
        """Apply one action and wait until its observation's detections are in memory."""
        ack = self.acks.expect(episode_id, step)
        t0 = time.perf_counter()
        result = await self.sim_step(episode_id, step, action)
        t1 = time.perf_counter()
        republishes = await self._await_ack(episode_id, step, ack, on_hold)
        return result, StepTiming(t1 - t0, time.perf_counter() - t1, republishes)

    async def sim_step(self, episode_id: str, step: int, action: Action) -> StepResult:
        """The simulator's part of a step: the action applied (retried, by ``expect_step``, until
        a replica answers), the memory's ack not awaited."""
        call = {"episode_id": episode_id, "action": action.value, "expect_step": step, **self._token_of(episode_id)}
        return await self._retry(f"step {step} of {episode_id}", lambda: self._sim_rpc(topics.sim_step_rpc(), call))

    async def republish(self, episode_id: str) -> StepResult:
        """Ask the simulator to publish the current observation again."""
        return await self._retry(
            f"republish {episode_id}",
            lambda: self._sim_rpc(topics.sim_republish_rpc(), {"episode_id": episode_id, **self._token_of(episode_id)}),
        )

    def _token_of(self, episode_id: str) -> dict[str, str]:
        token = self._runs.get(episode_id)
        return {} if token is None else {"run_token": token}

    async def wait_initial(
        self, episode_id: str, ack: asyncio.Future[AppliedAck], on_hold: OnHold | None = None
    ) -> None:
        await self._await_ack(episode_id, 0, ack, on_hold)

    async def _await_ack(
        self, episode_id: str, step: int, ack: asyncio.Future[AppliedAck], on_hold: OnHold | None
    ) -> int:
        s = self.settings
        patience = AckPatience(s.step_timeout_s, s.step_retries, s.dependency_retry_s)

        async def republish() -> None:
            try:
                await self.republish(episode_id)
            except (GeoNavError, BusTimeout) as exc:
                log.warning("republish of %s/%d failed: %s", episode_id, step, exc)

        what = f"step {step} of {episode_id}"
        return await await_applied(what, ack, patience, probe=self.memory_down, republish=republish, on_hold=on_hold)

    async def memory_down(self) -> str | None:
        """None when memory is ready (its /health is 200), else why it is not."""
        try:
            await self.memory.request("GET", "/health", timeout=2.0)
        except GeoNavError as exc:
            return exc.message[:200]
        return None

    # --- perception / memory ------------------------------------------------------------------

    async def configure_perception(self, episode_id: str, labels: list[str]) -> None:
        body = PerceptionEpisodeConfig(labels=labels[:32])
        await self._retry(
            "configure perception",
            lambda: self.perception.request("PUT", f"/v1/episodes/{episode_id}", json=body.json_dict()),
        )

    async def release(self, episode_id: str) -> None:
        """Free per-episode state in the services (best effort: the episode is over)."""
        for client, path in (
            (self.perception, f"/v1/episodes/{episode_id}"),
            (self.sim, f"/v1/episodes/{episode_id}"),
        ):
            try:
                await client.request("DELETE", path, timeout=5.0)
            except GeoNavError as exc:
                log.info("release %s on %s: %s", episode_id, client.service, exc.message)
        self.acks.forget(episode_id)
        self._runs.pop(episode_id, None)

    async def init_memory(self, episode_id: str, init: MemoryEpisodeInit) -> None:
        async def attempt() -> None:
            try:
                await self.memory.request("DELETE", f"/v1/episodes/{episode_id}")
            except NotFound:
                pass
            await self.memory.request("POST", f"/v1/episodes/{episode_id}", json=init.json_dict())

        await self._retry("initialise memory", attempt)

    async def query(self, episode_id: str, request: QueryRequest, *, trace: bool = False) -> QueryResult:
        """``trace`` only where the trace is shown (Localize's decision): without it the answer is compact."""
        body, params = request.to_bytes(), query_params(trace=trace)
        return await self._retry(
            "query memory",
            lambda: self.memory.call(
                "POST",
                f"/v1/episodes/{episode_id}/query",
                QueryResult,
                content=body,
                headers=JSON_CONTENT,
                params=params,
            ),
        )

    async def scm_layers(self, episode_id: str) -> ScmLayers:
        return await self._retry(
            "read the SCM layers", lambda: self.memory.call("GET", f"/v1/episodes/{episode_id}/scm", ScmLayers)
        )

    async def scm_png(self, episode_id: str, size: int = 1024) -> bytes:
        async def attempt() -> bytes:
            r = await self.memory.request("GET", f"/v1/episodes/{episode_id}/scm.png", params={"size": size})
            return r.content

        return await self._retry("render the SCM", attempt)

    async def hsg(self, episode_id: str) -> bytes:
        return (await self.memory.request("GET", f"/v1/episodes/{episode_id}/hsg")).content

    async def memory_summary(self, episode_id: str) -> bytes:
        return (await self.memory.request("GET", f"/v1/episodes/{episode_id}/summary")).content

    # --- reasoner -----------------------------------------------------------------------------

    async def parse(self, req: ParseRequest) -> ParsedInstruction:
        body = req.json_dict()
        return await self._retry(
            "parse the instruction", lambda: self.reasoner.call("POST", "/v1/parse", ParsedInstruction, json=body)
        )

    async def reasoner_default_backend(self) -> str:
        """The backend the reasoner answers with when a request names none (asked once, then cached):
        an episode that names no backend must get the inputs that backend needs (SCM image, op chain)."""
        if self._reasoner_default is None:
            resp = await self._retry(
                "ask the reasoner's backends", lambda: self.reasoner.request("GET", "/v1/backends")
            )
            try:
                name = resp.json()["default"]
            except (ValueError, KeyError, TypeError):
                raise UpstreamError("the reasoner answered GET /v1/backends without a default backend") from None
            if not isinstance(name, str) or not name:
                raise UpstreamError("the reasoner answered GET /v1/backends with an invalid default backend")
            self._reasoner_default = name
        return self._reasoner_default

    async def plan(self, req: PlanRequest) -> Plan:
        body = req.json_dict()
        return await self._retry("plan", lambda: self.reasoner.call("POST", "/v1/plan", Plan, json=body))

    async def decide(self, req: DecisionRequest, timeout: float) -> Decision:
        return await self.reasoner.call("POST", "/v1/decide", Decision, json=req.json_dict(), timeout=timeout)

    async def opchain(self, req: OpChainRequest) -> OpChainReply:
        return await self.reasoner.call("POST", "/v1/opchain", OpChainReply, json=req.json_dict())

    # --- pass-through for the public API ----------------------------------------------------

    async def maps(self) -> bytes:
        return (await self.sim.request("GET", "/v1/maps")).content

    async def map_episodes(self, map_name: str, params: dict[str, str] | None = None) -> bytes:
        return (await self.sim.request("GET", f"/v1/maps/{map_name}/episodes", params=params)).content

    async def map_priors(self, map_name: str) -> bytes:
        return (await self.sim.request("GET", f"/v1/maps/{map_name}/priors")).content

    async def orthophoto(self, map_name: str) -> bytes:
        return (await self.sim.request("GET", f"/v1/maps/{map_name}/orthophoto")).content

    async def frame(self, episode_id: str) -> bytes:
        return (await self.sim.request("GET", f"/v1/episodes/{episode_id}/frame", params={"format": "jpeg"})).content


def _rpc_error(payload: bytes) -> GeoNavError:
    try:
        body = json.loads(payload)
        code, message = str(body.get("code", "")), str(body.get("message", payload[:200]))
    except (ValueError, AttributeError):
        code, message = "", payload[:200].decode(errors="replace")
    from shared.errors import Conflict, InvalidInput

    cls: type[GeoNavError] = {"not_found": NotFound, "conflict": Conflict, "invalid_input": InvalidInput}.get(
        code, UpstreamError
    )
    return cls(f"simulator: {message}")
