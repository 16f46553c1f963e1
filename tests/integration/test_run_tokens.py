"""Issue 19's forgeries replayed with valid bus logins that lack the run token, on a default `geonav up` stack.

The ACL already keeps every other role from publishing detections, asking for steps or publishing
acks (test_stack_auth.py). Here each forgery comes from the one login the ACL *does* let send that
message — the dispatcher's for detections, the orchestrator's for step calls, memory's for acks — as a
stale or confused process of that role would, but without the run's token. An undisturbed run of
an easy episode is the baseline; the same episode (same seed) then runs while, once it is under
way, 40 forged detection batches for its future steps, forged acks for them, and step and republish
calls without the token (and with a wrong one) arrive. The run must equal the baseline action by
action, each forgery must be refused where it lands (the counters by reason say so), and a refused
step call gets an ``unauthorized`` error reply.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable, Iterator

import httpx
import pytest

from services.cli.stack_secrets import StackSecrets
from shared import runtoken, topics
from shared.bus import Bus
from shared.schemas import Action, AppliedAck, DetectionBatch, EpisodeRequest, EpisodeState, EpisodeView, StepCall
from shared.schemas.episode import RepublishCall
from shared.schemas.observation import Envelope
from shared.settings import BusSettings
from tests.support import stack as harness
from tests.support.stack import Outcome, StackHarness

pytestmark = [pytest.mark.integration, pytest.mark.slow]

FORGED_STEPS = 40


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    env = {"GEONAV_SIMULATOR_FRAMES_BY_REFERENCE": "true"}  # the worker fetches each frame with the token
    with harness.running(tmp_path_factory.mktemp("run-tokens"), workers=1, world_dir=world, env=env) as h:
        yield h


@pytest.fixture(scope="module")
def request_and_baseline(stack: StackHarness) -> tuple[EpisodeRequest, Outcome]:
    request = harness.first_easy_request(stack)
    out = harness.run_one(stack, request)
    assert out.view.status is EpisodeState.FINISHED, out.view.error
    return request, out


def scene_graph(stack: StackHarness, episode_id: str) -> dict[str, object]:
    """What memory built for the episode (every object node with its polygon), its id left out."""
    url = f"{stack.layout.url('memory')}/v1/episodes/{episode_id}/hsg"
    r = httpx.get(url, params={"polygons": "true"}, headers=stack.internal, timeout=10.0)
    r.raise_for_status()
    view = dict(r.json())
    view.pop("episode_id", None)
    return view


def forged_batch(episode_id: str, step: int) -> DetectionBatch:
    """A well-formed batch for a step the run has not reached: empty, so that taking it for the real
    one would drop that step's detections (the finding moved NE from 23 m to 53 m this way)."""
    return DetectionBatch(episode_id=episode_id, step=step, pose=(0, 0, 60, 0), ground_level=0, image_size=512)


async def forge(stack: StackHarness, episode_id: str, at_step: int) -> dict[str, list[dict[str, object]]]:
    """Every forgery once; the error replies of the refused calls, by kind."""
    secrets = StackSecrets.load(stack.run_dir)

    async def login(user: str) -> Bus:
        name, password = secrets.login(user)
        return await Bus.open(BusSettings(endpoint=stack.layout.endpoint, user=name, password=password), user)

    dispatcher, orchestrator, memory = await login("perception"), await login("orchestrator"), await login("memory")
    worker = await login("worker-w0")
    wrong = runtoken.issue()
    try:
        for step in range(at_step + 1, at_step + 1 + FORGED_STEPS):
            batch = forged_batch(episode_id, step).to_bytes()
            token = wrong if step % 2 else None  # half carry no token, half another run's
            env = Envelope(episode_id=episode_id, step=step, producer="perception/forger", run_token=token)
            await dispatcher.put(topics.detections(episode_id), batch, attachment=env.to_bytes())
            ack = AppliedAck(episode_id=episode_id, step=step).to_bytes()
            await memory.put(
                topics.applied(episode_id), ack, attachment=env.model_copy(update={"producer": "memory"}).to_bytes()
            )
        replies: dict[str, list[dict[str, object]]] = {}
        for kind, key, calls in (
            (
                "step",
                topics.sim_step_rpc(),
                [StepCall(episode_id=episode_id, action=Action.STOP, run_token=t) for t in (None, wrong)],
            ),
            (
                "republish",
                topics.sim_republish_rpc(),
                [RepublishCall(episode_id=episode_id, run_token=t) for t in (None, wrong)],
            ),
        ):
            for call in calls:
                (reply,) = await orchestrator.get(key, payload=call.to_bytes(), timeout=10.0)
                assert not reply.ok, f"a {kind} call without the run token was answered"
                replies.setdefault(kind, []).append(json.loads(reply.payload))
        for seq in range(max(0, at_step - 2), at_step + 2):  # the frames the simulator holds now
            for token in (b"", wrong.encode()):
                (reply,) = await worker.get(topics.frame(episode_id, seq), payload=token, timeout=10.0)
                assert not reply.ok, f"frame {seq} was handed out without the run token"
                replies.setdefault("frame", []).append(json.loads(reply.payload))
        return replies
    finally:
        for bus in (dispatcher, orchestrator, memory, worker):
            await bus.close()


def until(check: Callable[[], bool], timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.05)


def test_forgeries_without_the_run_token_are_refused_and_the_run_is_unchanged(stack, request_and_baseline):
    request, undisturbed = request_and_baseline
    baseline = undisturbed.result
    before = {
        "memory": stack.metric("memory", "memory_batches_dropped_total"),
        "sim": stack.metric("simulator", "sim_calls_refused_total"),
        "acks": stack.metric("orchestrator", "orchestrator_acks_dropped_total"),
    }
    replies: dict[str, list[dict[str, object]]] = {}

    def attack(views: dict[str, EpisodeView]) -> bool:
        running = [v for v in views.values() if v.status is EpisodeState.RUNNING and v.step >= 1]
        if not running:
            return False
        replies.update(asyncio.run(forge(stack, running[0].id, running[0].step)))
        return True

    out = harness.run_one(stack, request, trigger=attack)
    assert replies, "the episode ended before the forgeries were sent"
    assert out.result == baseline, "the run differs under forged messages"
    summary = harness.memory_summary(stack, out.episode_id)
    assert summary["poses"] == len(out.steps) and summary["buffered_steps"] == [], summary
    # every step's batch in memory is the real one: the same scene graph as the undisturbed run's
    assert scene_graph(stack, out.episode_id) == scene_graph(stack, undisturbed.episode_id)
    for kind in ("step", "republish"):
        assert [r["code"] for r in replies[kind]] == ["unauthorized", "unauthorized"], replies[kind]
        messages = [str(r["message"]) for r in replies[kind]]
        assert "carries no run token" in messages[0] and "carries another run's token" in messages[1]

    codes = {str(r["code"]) for r in replies["frame"]}
    assert "unauthorized" in codes and codes <= {"unauthorized", "not_found"}, replies["frame"]
    # frames went by reference, and none failed to arrive (an error batch would say so)
    assert stack.metric("perception", "perception_frames_by_reference_total") >= len(out.steps)
    assert stack.metric("perception", "perception_batches_published_total", outcome="error") == 0

    half = FORGED_STEPS // 2
    until(lambda: stack.metric("memory", "memory_batches_dropped_total") - before["memory"] >= FORGED_STEPS)
    assert stack.metric("memory", "memory_batches_dropped_total", reason="no_token") >= half
    assert stack.metric("memory", "memory_batches_dropped_total", reason="wrong_token") >= half
    assert stack.metric("simulator", "sim_calls_refused_total") - before["sim"] == 4
    until(lambda: stack.metric("orchestrator", "orchestrator_acks_dropped_total") - before["acks"] >= FORGED_STEPS)
    for reason in ("no_token", "wrong_token"):
        assert stack.metric("orchestrator", "orchestrator_acks_dropped_total", reason=reason) >= half
    warnings = [
        line for line in stack.log("memory").splitlines() if "later ones of this episode are only counted" in line
    ]
    assert len(warnings) == 1, warnings  # one line for 40 forgeries
