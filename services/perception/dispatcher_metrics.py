"""Prometheus metrics of the dispatcher, per worker where it matters."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from services.perception.worker_metrics import LATENCY_BUCKETS


class DispatcherMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
        self.received = Counter("perception_frames_received_total", "Frames received", registry=registry)
        self.invalid = Counter(
            "perception_frames_invalid_total", "Frames dropped because their header is unreadable", registry=registry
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
        self.end_to_end = Histogram(
            "perception_frame_seconds",
            "Receive-to-publish time per frame",
            registry=registry,
            buckets=LATENCY_BUCKETS,
        )
