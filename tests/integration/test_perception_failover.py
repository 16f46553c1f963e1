"""Dispatch and failover with real worker processes, a real router and the real perception service.

Workers are killed (SIGKILL) or hung (SIGSTOP) mid-stream, or a rogue joins that answers every job
with an error at once: no frame may be lost or published twice, every episode's batches must arrive
in step order, and the detections must equal those of the same detector run in-process (the
undisturbed result).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import time

import httpx
import pytest

from services.perception.detector import create_detector
from services.perception.phrases import DEFAULT_LABELS
from services.perception.synthetic import make_frame
from services.simulator.frame_store import FrameStore
from shared import topics
from shared.bus import Answer, Bus, IncomingQuery
from shared.errors import UpstreamError
from shared.frames import encode_frame, pack_observation
from shared.schemas.detection import DetectionBatch, DetectJob
from shared.schemas.observation import Envelope, FrameEncoding
from shared.settings import PerceptionWorkerSettings
from tests.support.procs import Proc, ServiceProcess

pytestmark = [pytest.mark.integration, pytest.mark.anyio, pytest.mark.slow]

LEASE_ENV = {"GEONAV_ZENOH_LEASE_MS": "1000"}
EPISODES = ("ep-a", "ep-b")
STEPS = 12


def _worker(endpoint: str, wid: str) -> Proc:
    return Proc(["serve", "perception-worker", "--id", wid, "--zenoh", endpoint], env=LEASE_ENV)


def _frames():
    out = []
    for step in range(STEPS):
        for ep in EPISODES:
            s = make_frame(1000 * EPISODES.index(ep) + step, step=step, episode_id=ep)
            out.append((ep, step, s))
    return out


def _expected(frames):
    detector = create_detector(PerceptionWorkerSettings())
    labels = list(DEFAULT_LABELS)  # what the dispatcher sends for an episode without a config
    return {(ep, step): detector.detect([s.frame], [s.header], labels)[0] for ep, step, s in frames}


def _live_workers(url: str) -> list[str]:
    return [w["worker_id"] for w in httpx.get(f"{url}/v1/workers", timeout=2).json()["workers"] if w["usable"]]


def _wait(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def stack(router, tmp_path, request):
    """Two workers and the service; a test's ``service_env`` mark sets the service's environment."""
    mark = request.node.get_closest_marker("service_env")
    workers = [_worker(router.endpoint, w).start() for w in ("w1", "w2")]
    service = ServiceProcess("perception", router.endpoint, data_dir=tmp_path, env=mark.args[0] if mark else None)
    try:
        service.start(60)
        _wait(lambda: sorted(_live_workers(service.url)) == ["w1", "w2"], 30, "both workers")
        yield service, workers
    finally:
        service.stop()
        for w in workers:
            w.stop()


async def _stream(bus_settings, frames, during, *, by_reference: bool = False) -> list[DetectionBatch]:
    """Publish every frame (20 ms apart), call ``during`` after a third of them, collect the batches.
    ``by_reference``: the source holds the frames as the simulator does and the workers fetch them."""
    bus = await Bus.open(bus_settings, "test-source")
    got: list[DetectionBatch] = []
    store = FrameStore(per_episode=len(frames), max_frames=len(frames))  # a stream, not one step at a time
    if by_reference:
        store.serve(bus)
    try:
        sub = bus.subscribe(topics.detections_all(), maxsize=4096)
        await asyncio.sleep(0.3)

        async def collect() -> None:
            async for msg in sub:
                got.append(DetectionBatch.from_bytes(msg.payload))
                if len(got) >= len(frames):
                    return

        collector = asyncio.ensure_future(collect())
        for i, (ep, step, s) in enumerate(frames):
            frame = encode_frame(s.frame, FrameEncoding.RAW)
            if by_reference:
                store.hold(ep, i, frame, None)
                frame = b""
            payload = pack_observation(s.header, frame)
            env = Envelope(episode_id=ep, step=step, seq=i, producer="test")
            await bus.put(topics.observation(ep), payload, attachment=env.to_bytes())
            if i == len(frames) // 3:
                await asyncio.to_thread(during)
            await asyncio.sleep(0.02)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(collector, 20)
        collector.cancel()
        await asyncio.sleep(0.5)  # anything published twice would arrive now
    finally:
        await bus.close()
    return got


def _check(got: list[DetectionBatch], frames, expected) -> None:
    keys = [(b.episode_id, b.step) for b in got]
    assert sorted(keys) == sorted((ep, step) for ep, step, _ in frames), "a frame was lost or published twice"
    for ep in EPISODES:
        steps = [b.step for b in got if b.episode_id == ep]
        assert steps == sorted(steps), f"{ep} out of step order: {steps}"
    for b in got:
        assert b.error is None, b.error
        want = [d.model_dump() for d in expected[(b.episode_id, b.step)]]
        assert [d.model_dump() for d in b.detections] == want, f"detections differ for {b.episode_id}/{b.step}"


def _metric(url: str, name: str) -> float:
    total = 0.0
    for line in httpx.get(f"{url}/metrics", timeout=2).text.splitlines():
        if line.startswith(name) and not line.startswith("#"):
            total += float(line.rsplit(" ", 1)[1])
    return total


@pytest.mark.parametrize("by_reference", [False, True], ids=["inline", "by_reference"])
async def test_sigkill_of_a_worker_mid_stream_loses_no_frame(stack, bus_settings, by_reference):
    """By reference, w2 fetches again the frames that were in flight at w1 (the source still holds
    them), and the dispatcher sends the workers headers only."""
    service, (w1, _w2) = stack
    frames = _frames()
    expected = _expected(frames)
    got = await _stream(bus_settings, frames, w1.kill, by_reference=by_reference)
    _check(got, frames, expected)
    assert _live_workers(service.url) == ["w2"]
    assert _metric(service.url, "perception_batches_published_total") == len(frames)
    assert _metric(service.url, "perception_redispatches_total") >= 1  # w1 died with frames in flight
    by_ref = _metric(service.url, "perception_frames_by_reference_total")
    assert by_ref == (len(frames) if by_reference else 0)
    jobs = _metric(service.url, "perception_worker_latency_seconds_count")  # answered jobs
    relayed = _metric(service.url, "perception_job_payload_bytes_total")
    if by_reference:
        assert relayed < 4096 * (jobs + 10)  # headers only: no frame crossed the dispatcher
    else:
        assert relayed >= len(frames) * 512 * 512 * 3


async def test_sigstop_of_a_worker_is_noticed_within_the_lease_and_its_frames_move(stack, bus_settings):
    service, (w1, _w2) = stack
    frames = _frames()
    expected = _expected(frames)
    stopped_at: list[float] = []

    def hang() -> None:
        w1.signal(signal.SIGSTOP)
        stopped_at.append(time.monotonic())

    try:
        got = await _stream(bus_settings, frames, hang)
        _check(got, frames, expected)
        assert _live_workers(service.url) == ["w2"]
        assert _metric(service.url, "perception_redispatches_total") >= 1  # w1 hung with frames in flight
    finally:
        w1.signal(signal.SIGCONT)
    # all frames arrived while w1 was still stopped and long before the 30 s job timeout: the hang
    # was noticed through the 1 s liveliness lease, not through a timed-out request
    assert stopped_at and time.monotonic() - stopped_at[0] < 25.0


@pytest.mark.service_env({"GEONAV_PERCEPTION_BREAKER_FAILURES": "1"})
async def test_a_worker_that_errors_instantly_is_quarantined_and_changes_no_result(stack, bus_settings):
    """The finding "a worker that fails fast captures the pool": before the breaker such a worker
    looked least loaded, drew most jobs and exhausted frames' attempts while w1 and w2 idled.

    The breaker trips on the first failure here: selection ranks a failure streak before load, so
    after one failure the rogue draws a frame only while both healthy workers are full — how many
    that is depends on the machine's speed, and a threshold of 3 made the trip itself timing-bound.
    The rogue sorts first, so it always draws the stream's first frame."""
    service, _ = stack
    frames = _frames()
    expected = _expected(frames)
    drawn: list[tuple[str, int]] = []

    async def fail_at_once(q: IncomingQuery) -> Answer:
        env = DetectJob.from_bytes(q.attachment or b"").envelope
        drawn.append((env.episode_id, env.step))
        raise UpstreamError("rogue worker: no detections today")

    rogue = await Bus.open(bus_settings, "rogue-worker")
    try:
        rogue.declare_queryable(topics.worker_job("a-rogue"), fail_at_once)  # sorts first: wins every tie
        rogue.declare_token(topics.liveliness("perception-worker", "a-rogue"))
        await asyncio.to_thread(_wait, lambda: "a-rogue" in _live_workers(service.url), 30, "the rogue to join")
        got = await _stream(bus_settings, frames, lambda: None)
        view = httpx.get(f"{service.url}/v1/workers", timeout=2).json()
    finally:
        await rogue.close()
    _check(got, frames, expected)  # no frame lost, none twice, detections as a healthy-only run
    assert {b.worker_id for b in got} <= {"w1", "w2"}
    assert view["quarantined"] == ["a-rogue"], (drawn, view)
    state = {w["worker_id"]: w for w in view["workers"]}
    assert state["a-rogue"]["breaker"] in ("open", "half_open") and state["a-rogue"]["trips"] >= 1
    assert state["w1"]["breaker"] == state["w2"]["breaker"] == "closed"
    assert len(drawn) == len(set(drawn)), "a retry went back to the worker that had just failed the frame"
    # the one that tripped it, at most one more already on its way, then one trial per back-off (1, 2, 4 s…)
    assert 1 <= len(drawn) <= 6, drawn
    assert _metric(service.url, 'perception_worker_breaker_trips_total{worker="a-rogue"}') >= 1
    assert _metric(service.url, "perception_batches_published_total") == len(frames)
    print(f"\nrogue drew {len(drawn)} of {len(frames)} frames, {state['a-rogue']['trips']} trip(s)")


async def test_same_results_with_one_or_four_workers(router, tmp_path, bus_settings):
    frames = _frames()[:8]
    expected = _expected(frames)
    for n in (1, 4):
        workers = [_worker(router.endpoint, f"n{n}w{i}").start() for i in range(n)]
        service = ServiceProcess("perception", router.endpoint, data_dir=tmp_path)
        try:
            service.start(60)
            _wait(lambda: len(_live_workers(service.url)) == n, 30, f"{n} workers")  # noqa: B023
            got = await _stream(bus_settings, frames, lambda: None)
            _check(got, frames, expected)
        finally:
            service.stop()
            for w in workers:
                w.stop()
