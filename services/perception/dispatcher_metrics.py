"""Prometheus metrics of the dispatcher, per worker where it matters.

A worker's breaker state is an enum gauge (``perception_worker_breaker_state{worker,state}`` is 1 for
the current state and 0 for the others), so a dashboard can count or alert on quarantined workers
without parsing the status JSON.
"""

from __future__ import annotations

import contextlib

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from services.perception.breaker import BreakerState
from services.perception.worker_metrics import LATENCY_BUCKETS


class DispatcherMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
        self.received = Counter("perception_frames_received_total", "Frames received", registry=registry)
        self.invalid = Counter(
            "perception_frames_invalid_total", "Frames dropped because their header is unreadable", registry=registry
        )
        self.by_reference = Counter(
            "perception_frames_by_reference_total",
            "Frames received as a header only, fetched by the assigned worker from the simulator",
            registry=registry,
        )
        self.relayed_bytes = Counter(
            "perception_job_payload_bytes_total",
            "Observation bytes sent to workers with jobs (headers only for frames sent by reference)",
            registry=registry,
        )
        self.published = Counter(
            "perception_batches_published_total", "Detection batches published", ["outcome"], registry=registry
        )
        self.worker_frames = Counter(
            "perception_worker_frames_processed_total",
            "Frames a worker answered",
            ["worker", "outcome"],
            registry=registry,
        )
        self.worker_latency = Histogram(
            "perception_worker_latency_seconds",
            "Dispatch-to-reply latency per frame",
            ["worker"],
            registry=registry,
            buckets=LATENCY_BUCKETS,
        )
        self.worker_inflight = Gauge(
            "perception_worker_inflight", "Frames in flight at a worker", ["worker"], registry=registry
        )
        self.redispatched = Counter(
            "perception_redispatches_total", "Frames dispatched again", ["reason"], registry=registry
        )
        self.queue_depth = Gauge("perception_queue_depth", "Frames waiting for a worker", registry=registry)
        self.pending = Gauge("perception_pending_frames", "Frames accepted and not yet published", registry=registry)
        self.live_workers = Gauge("perception_live_workers", "Usable workers", registry=registry)
        self.breaker_state = Gauge(
            "perception_worker_breaker_state",
            "1 for the worker's current breaker state (closed, open, half_open), 0 for the others",
            ["worker", "state"],
            registry=registry,
        )
        self.breaker_trips = Counter(
            "perception_worker_breaker_trips_total",
            "Times a worker's breaker opened (a failed half-open trial included)",
            ["worker"],
            registry=registry,
        )
        self.quarantined = Gauge(
            "perception_quarantined_workers", "Live workers whose breaker is open or half-open", registry=registry
        )
        self.end_to_end = Histogram(
            "perception_frame_seconds",
            "Receive-to-publish time per frame",
            registry=registry,
            buckets=LATENCY_BUCKETS,
        )

    def set_breaker(self, worker: str, state: BreakerState) -> None:
        for each in BreakerState:
            self.breaker_state.labels(worker, each.value).set(1.0 if each is state else 0.0)

    def forget_worker(self, worker: str) -> None:
        """Drop the per-worker gauges of a worker that left (its counters stay)."""
        with contextlib.suppress(KeyError):
            self.worker_inflight.remove(worker)
        for state in BreakerState:
            with contextlib.suppress(KeyError):
                self.breaker_state.remove(worker, state.value)
