"""Prometheus metrics of the memory service (registered on the app's registry)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from shared.bus import Subscription

FAST_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5)


class MemoryMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
        self.batches = Counter("memory_batches_total", "Detection batches by outcome", ["outcome"], registry=registry)
        self.dropped = Counter(
            "memory_batches_dropped_total", "Detection batches dropped, by reason", ["reason"], registry=registry
        )
        self.apply_seconds = Histogram(
            "memory_apply_seconds", "Merging one batch into the SCM and HSG", registry=registry, buckets=FAST_BUCKETS
        )
        self.commit_seconds = Histogram(
            "memory_commit_seconds", "Committing one batch to SQLite", registry=registry, buckets=FAST_BUCKETS
        )
        self.queries = Counter("memory_queries_total", "HSG queries by result", ["found"], registry=registry)
        self.query_seconds = Histogram(
            "memory_query_seconds", "Executing one operation chain", registry=registry, buckets=FAST_BUCKETS
        )
        self.episodes = Gauge("memory_episodes", "Episodes held in memory", registry=registry)
        self.objects = Gauge("memory_object_nodes", "Object nodes over all episodes", registry=registry)
        self._registry = registry

    def watch_subscription(self, sub: Subscription) -> None:
        """Export the subscription's queue overflows and invalid payloads."""
        g = Gauge("memory_bus_queue_dropped", "Detection samples dropped by a full queue", registry=self._registry)
        g.set_function(lambda: sub.dropped)
