"""Prometheus metrics of one worker process (exposed on its optional HTTP port)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

LATENCY_BUCKETS = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)


class WorkerMetrics:
    def __init__(self, registry: CollectorRegistry, worker_id: str) -> None:
        self.worker_id = worker_id
        self.frames = Counter(
            "perception_worker_frames_total", "Frames answered", ["worker", "outcome"], registry=registry
        )
        self.latency = Histogram(
            "perception_worker_detect_seconds",
            "Inference time per frame",
            ["worker"],
            registry=registry,
            buckets=LATENCY_BUCKETS,
        )
        self.batch = Histogram(
            "perception_worker_batch_size",
            "Frames per detect call",
            ["worker"],
            registry=registry,
            buckets=(1, 2, 4, 8, 16, 32, 64),
        )
        self.queue = Gauge("perception_worker_queue_depth", "Jobs waiting for inference", ["worker"], registry=registry)
        self.invalid = Counter(
            "perception_worker_invalid_jobs_total", "Jobs rejected before inference", ["worker"], registry=registry
        )
        self.fetch = Histogram(
            "perception_worker_frame_fetch_seconds",
            "Time to fetch a frame sent by reference from the simulator",
            ["worker"],
            registry=registry,
            buckets=LATENCY_BUCKETS,
        )
        self.fetch_failed = Counter(
            "perception_worker_frame_fetch_failed_total",
            "Frames sent by reference that could not be fetched (answered with an error batch)",
            ["worker"],
            registry=registry,
        )

    def observe(self, batch_size: int, seconds_per_frame: float, ok: bool) -> None:
        w = self.worker_id
        self.frames.labels(w, "ok" if ok else "error").inc()
        self.latency.labels(w).observe(seconds_per_frame)
        self.batch.labels(w).observe(batch_size)
