"""The campaign's FIFO wait (polls only the head of the queue) and its deadline, with a fake API."""

from __future__ import annotations

import asyncio
import time
from datetime import UTC, datetime
from typing import Any

import pytest

from services.bench import budget
from services.bench.campaign import DatasetEpisode, Run
from services.bench.navreport import tags, wait_fifo
from shared.errors import Conflict
from shared.schemas import EpisodeMetrics, EpisodeRequest, EpisodeState, EpisodeView


class FakeApi:
    """Episodes finish one poll after they were first polled; ``cancel`` works on queued ones."""

    def __init__(self, ids: list[str]) -> None:
        self.polls: dict[str, int] = {i: 0 for i in ids}
        self.cancelled: list[str] = []
        self.polled_per_round: list[set[str]] = [set()]

    async def episode(self, episode_id: str) -> EpisodeView:
        self.polls[episode_id] += 1
        self.polled_per_round[-1].add(episode_id)
        now = datetime.now(UTC)
        if episode_id in self.cancelled:
            status = EpisodeState.CANCELLED
        else:
            status = EpisodeState.FINISHED if self.polls[episode_id] >= 2 else EpisodeState.RUNNING
        metrics = None
        if status is EpisodeState.FINISHED:
            metrics = EpisodeMetrics(
                ne=1.0,
                success=True,
                oracle_success=True,
                spl=1.0,
                path_length=1.0,
                reference_length=1.0,
                steps=3,
                stopped=True,
            )
        return EpisodeView(
            id=episode_id,
            status=status,
            agent="geonav",
            created_at=now,
            started_at=now,
            finished_at=now,
            metrics=metrics,
        )

    async def cancel(self, episode_id: str) -> dict[str, Any]:
        if self.polls[episode_id] >= 2:
            raise Conflict("already finished")
        self.cancelled.append(episode_id)
        return {}


class Sink:
    def __init__(self) -> None:
        self.done: list[str] = []

    def finished(self, run: Run) -> None:
        self.done.append(str(run.episode_id))


def make_runs(n: int) -> list[Run]:
    runs = []
    for i in range(n):
        ep = DatasetEpisode(f"m:{i}:0", "m", "val_seen", "easy", "x")
        run = Run(EpisodeRequest(dataset_episode=ep.id), "geonav", ep, 0)
        run.episode_id = f"ep-{i}"
        runs.append(run)
    return runs


def wait(n: int, deadline_in_s: float) -> tuple[int, list[Run], FakeApi, Sink]:
    """``wait_fifo`` over ``n`` runs, two at a time; returns what it answered and what it touched."""
    runs = make_runs(n)
    api = FakeApi([str(r.episode_id) for r in runs])
    sink = Sink()
    left = asyncio.run(
        wait_fifo(
            api,  # type: ignore[arg-type]  # the fake stands in for OrchestratorClient
            runs,
            window=2,
            deadline=time.monotonic() + deadline_in_s,
            artifacts=sink,  # type: ignore[arg-type]
            progress=None,
            poll_s=0.0,
        )
    )
    return left, runs, api, sink


def test_only_the_head_of_the_queue_is_polled() -> None:
    left, runs, api, sink = wait(6, deadline_in_s=60)
    assert left == 0
    assert all(r.view is not None and r.view.status is EpisodeState.FINISHED for r in runs)
    assert sink.done == [f"ep-{i}" for i in range(6)]
    assert max(api.polls.values()) == 2  # nobody polled beyond need: the window moved on


def test_past_the_deadline_the_queued_runs_are_cancelled() -> None:
    left, runs, api, sink = wait(5, deadline_in_s=-1)
    assert left == 3
    assert api.cancelled == ["ep-2", "ep-3", "ep-4"]
    assert [r.view.status for r in runs if r.view] == [EpisodeState.FINISHED] * 2 + [EpisodeState.CANCELLED] * 3
    assert sink.done == ["ep-0", "ep-1"]


def test_every_run_is_tagged_with_the_cells_that_read_it() -> None:
    order = budget.sample(
        {(s, d): [f"{s}{d}{i}" for i in range(5)] for s in budget.SPLITS for d in budget.DIFFICULTIES}
    )
    specs = [c for s in budget.sections() for c in s.specs]
    t = tags(specs, order)
    assert set(t) == {r.key for r in budget.runs_of(specs, order)}
    shared = [cells for (label, eid, _), cells in t.items() if label == "geonav" and eid.startswith("val_seen")]
    assert all(set(c) == {"t1|val_seen|geonav", "t3|val_seen|geonav", "t5|val_seen|geonav"} for c in shared)


def test_llm_rows_need_an_endpoint(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.bench.navreport import LLM_ENV, llm_configured

    monkeypatch.delenv(LLM_ENV, raising=False)
    assert not llm_configured()
    assert not llm_configured([f"{LLM_ENV}="])
    assert llm_configured([f"{LLM_ENV}=http://127.0.0.1:9/v1"])
    monkeypatch.setenv(LLM_ENV, "http://127.0.0.1:9/v1")
    assert llm_configured()
