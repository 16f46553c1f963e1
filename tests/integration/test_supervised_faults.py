"""`geonav up`'s supervisor under kill -9: nobody restarts anything by hand, and the result is unchanged.

Issue 19 found that after ``kill -9`` of memory only a person brought it back. Here the stack runs
with its supervisor; an undisturbed run of an easy episode is the baseline, then the same episode
(same seed) runs while memory, and in a second run the only worker, is killed mid-episode. The
supervisor alone restarts them; each run must equal the baseline action by action, and
``geonav status`` must count the restarts.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from services.cli.stack import stack_status
from shared.schemas import EpisodeRequest, EpisodeState
from tests.support import stack as harness
from tests.support.stack import StackHarness, when_any_at_step

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    root = tmp_path_factory.mktemp("supervised")
    with harness.running(root, workers=1, world_dir=world, supervised=True) as h:
        yield h


@pytest.fixture(scope="module")
def request_and_baseline(stack: StackHarness) -> tuple[EpisodeRequest, dict[str, object]]:
    request = harness.first_easy_request(stack)
    out = harness.run_one(stack, request)
    assert out.view.status is EpisodeState.FINISHED, out.view.error
    return request, out.result


@pytest.mark.parametrize("victim", ["memory", "worker-w0"])
def test_a_killed_process_is_restarted_by_the_supervisor_and_the_run_is_unchanged(stack, request_and_baseline, victim):
    request, baseline = request_and_baseline
    before = stack_status(stack.run_dir)["restarts"].get(victim, 0)
    out = harness.run_one(stack, request, trigger=when_any_at_step(3, lambda: stack.kill(victim)))
    assert out.view.status is EpisodeState.FINISHED, out.view.error
    assert out.result == baseline, f"the run differs after kill -9 of {victim}"
    assert stack_status(stack.run_dir)["restarts"][victim] == before + 1
    stack.wait_healthy(timeout=60)
