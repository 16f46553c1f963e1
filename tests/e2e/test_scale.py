"""`geonav scale perception-worker N` on a running stack: workers join and leave mid-run, episodes finish."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time

import pytest

from services.bench.campaign import Run, dataset_episodes, submit_all, wait_all
from shared.clients.orchestrator import OrchestratorClient
from shared.schemas import EpisodeRequest, EpisodeState
from tests.support.procs import REPO

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def geonav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=120
    )


def live_workers(run_dir) -> list[str]:
    st = geonav("status", "--run-dir", str(run_dir), "--json")
    return sorted(json.loads(st.stdout)["workers"])


def test_workers_join_and_leave_during_a_run(stack):
    run_dir = stack.layout.run_dir

    async def main() -> list[Run]:
        client = OrchestratorClient(stack.url, timeout=30.0)
        try:
            eps = await dataset_episodes(client, split="val_unseen", difficulties=("medium", "hard"), per_difficulty=2)
            runs = [Run(EpisodeRequest(dataset_episode=e.id, seed=11), "geonav", e, 0) for e in eps]
            await submit_all(client, runs)
            # wait until the runs are under way, then grow and shrink the pool under them
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                views = [await client.episode(r.episode_id) for r in runs if r.episode_id]
                if any(v.step >= 3 for v in views):
                    break
                await asyncio.sleep(0.5)
            up = await asyncio.to_thread(geonav, "scale", "perception-worker", "4", "--run-dir", str(run_dir))
            assert up.returncode == 0, up.stderr
            assert len(await asyncio.to_thread(live_workers, run_dir)) == 4
            down = await asyncio.to_thread(geonav, "scale", "perception-worker", "1", "--run-dir", str(run_dir))
            assert down.returncode == 0, down.stderr
            await wait_all(client, runs, timeout_s=900)
            return runs
        finally:
            await client.aclose()

    try:
        runs = asyncio.run(main())
        for r in runs:
            finished = r.view is not None and r.view.status is EpisodeState.FINISHED
            assert finished, (r.episode.id, r.view and r.view.error)
        assert live_workers(run_dir) == ["w0"]
    finally:
        geonav("scale", "perception-worker", "2", "--run-dir", str(run_dir))  # leave the shared stack as found
