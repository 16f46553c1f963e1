"""The supervisor's bookkeeping and `geonav scale`'s count, on a run directory without a stack."""

from __future__ import annotations

import subprocess
import sys

import pytest

from services.cli import supervise
from services.cli.stack import _live_worker_ids
from services.cli.stack_layout import MARKER, StackLayout
from services.cli.supervise import BACKOFF_MAX_S, BACKOFF_MIN_S, Watch


@pytest.mark.parametrize(
    ("consecutive", "delay"),
    [(1, 0.0), (2, BACKOFF_MIN_S), (3, 2 * BACKOFF_MIN_S), (4, 4 * BACKOFF_MIN_S), (30, BACKOFF_MAX_S)],
)
def test_the_first_death_is_restarted_at_once_then_the_delay_doubles(consecutive, delay):
    assert Watch(consecutive=consecutive).delay() == delay


def test_restarts_file_lists_only_what_was_restarted(tmp_path):
    assert supervise.read_restarts(tmp_path) == {}
    supervise._save(tmp_path, {"memory": Watch(restarts=2), "router": Watch()})
    assert supervise.read_restarts(tmp_path) == {"memory": 2}


def test_scale_counts_live_workers_not_the_pid_files_of_dead_ones(tmp_path, capsys):
    """Issue 19: `geonav scale perception-worker 2` answered "already 2" with one worker alive."""
    layout = StackLayout(run_dir=tmp_path, workers=["w0", "w1"])
    layout.save()
    # a live process whose command line carries the marker stands in for worker w0
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", MARKER])
    dead = subprocess.Popen([sys.executable, "-c", "pass", MARKER])
    dead.wait()
    try:
        (tmp_path / "worker-w0.pid").write_text(str(alive.pid))
        (tmp_path / "worker-w1.pid").write_text(str(dead.pid))
        assert _live_worker_ids(layout) == ["w0"]
    finally:
        alive.kill()
        alive.wait()
    assert "1 worker(s) had exited: w1" in capsys.readouterr().out
    assert not (tmp_path / "worker-w1.pid").exists()
    saved = StackLayout.load(tmp_path)
    assert saved is not None and saved.workers == ["w0"]
