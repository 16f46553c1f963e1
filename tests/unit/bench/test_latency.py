"""The per-step breakdown from runner stamps and probe records (no stack: fake records)."""

from __future__ import annotations

import pytest

from services.bench.latency import COMPONENTS, Driven, StepStamp, breakdown, first_records
from services.bench.probe import Record, record_of
from services.orchestrator.runner.episode import RunTimings
from shared.bus import BusMessage
from shared.schemas import AppliedAck, EpisodeRequest
from shared.schemas.detection import DetectionBatch
from shared.schemas.observation import Envelope

MS = 1_000_000


def driven(episode: str, decide_s: list[float]) -> Driven:
    d = Driven(episode, EpisodeRequest(dataset_episode="m:1:0"))
    d.timings = RunTimings(decide=decide_s)
    return d


def records_for(episode: str, step: int, t0: int) -> list[Record]:
    """sim 2 ms, transport 5 ms, perception 40 ms, memory 10 ms, the ack reaches the runner 1 ms later."""
    return [
        Record("obs", episode, step, recv_ns=t0 + 3 * MS, stamp_ns=t0 + 2 * MS),
        Record("det", episode, step, recv_ns=t0 + 48 * MS, stamp_ns=t0 + 47 * MS, latency_ms=40.0),
        Record("ack", episode, step, recv_ns=t0 + 57 * MS),
    ]


def test_components_add_up_to_the_step() -> None:
    t0 = 10**18
    d = driven("e", [0.004, 0.0])
    stamps = {("e", 1): StepStamp(t0, t0 + 3 * MS, t0 + 58 * MS), ("e", 2): StepStamp(t0 + 100 * MS, 0, t0 + 158 * MS)}
    records = records_for("e", 1, t0) + records_for("e", 2, t0 + 100 * MS)
    b = breakdown([d], stamps, records)
    assert b.missing == 0
    first = {k: v[0] for k, v in b.parts.items()}
    assert first["sim"] == pytest.approx(0.002)
    assert first["transport"] == pytest.approx(0.005)
    assert first["perception"] == pytest.approx(0.040)
    assert first["memory"] == pytest.approx(0.010)
    assert first["orchestration"] == pytest.approx(0.001)
    assert first["decision"] == pytest.approx(0.004)
    assert first["frame_hop"] == pytest.approx(0.001)
    assert sum(first[c] for c in COMPONENTS) == pytest.approx(first["step_total"])
    assert first["step_total"] == pytest.approx(0.062)
    assert b.summary()["perception"]["n"] == 2


def test_a_step_without_all_its_messages_is_counted_and_left_out() -> None:
    t0 = 10**18
    d = driven("e", [0.0])
    stamps = {("e", 1): StepStamp(t0, 0, t0 + 58 * MS)}
    records = [r for r in records_for("e", 1, t0) if r.kind != "ack"]
    b = breakdown([d], stamps, records)
    assert b.missing == 1 and b.parts["sim"] == []
    assert b.summary()["steps_without_all_messages"] == 1


def test_a_republished_frame_counts_from_its_first_copy() -> None:
    early = Record("obs", "e", 3, recv_ns=5, stamp_ns=1)
    late = Record("obs", "e", 3, recv_ns=9, stamp_ns=7, attempt=1)
    assert first_records([late, early])[("obs", "e", 3)] is early


def test_probe_records_from_bus_messages() -> None:
    env = Envelope(episode_id="e", step=4, stamp_ns=123, producer="simulator").to_bytes()
    obs = record_of("obs", BusMessage("k", b"frame", env), 200)
    assert obs == Record("obs", "e", 4, 200, 123, 0)
    batch = DetectionBatch(
        episode_id="e", step=4, pose=(0, 0, 50, 0), ground_level=0, image_size=512, latency_ms=12.5, worker_id="w1"
    )
    det = record_of("det", BusMessage("k", batch.to_bytes(), env), 300)
    assert det is not None and det.latency_ms == 12.5 and det.worker == "w1"
    ack = record_of("ack", BusMessage("k", AppliedAck(episode_id="e", step=4).to_bytes(), None), 400)
    assert ack == Record("ack", "e", 4, 400)
    assert record_of("obs", BusMessage("k", b"x", None), 1) is None
    assert record_of("det", BusMessage("k", b"not json", env), 1) is None


def test_timed_backends_take_every_argument_the_runner_passes() -> None:
    """The runner calls ``step(..., on_hold)``; a timed override with fewer parameters failed every episode."""
    import inspect

    from services.bench.latency import TimedBackends
    from services.orchestrator.backends import Backends

    for name in ("step", "configure_perception", "query", "scm_layers", "scm_png", "decide"):
        mine = list(inspect.signature(getattr(TimedBackends, name)).parameters)
        theirs = list(inspect.signature(getattr(Backends, name)).parameters)
        assert mine == theirs, name
