"""Prometheus metrics of the reasoner (on the app's own registry)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram

from shared.schemas.decision import TokenUsage


class ReasonerMetrics:
    def __init__(self, registry: CollectorRegistry) -> None:
        self.answers = Counter(
            "reasoner_answers_total",
            "Answers by endpoint and the backend that answered",
            ["endpoint", "backend"],
            registry=registry,
        )
        self.fallbacks = Counter(
            "reasoner_fallbacks_total", "LLM answers replaced by the offline backend", ["endpoint"], registry=registry
        )
        self.llm_calls = Counter(
            "reasoner_llm_calls_total", "LLM HTTP attempts by outcome", ["outcome"], registry=registry
        )
        self.llm_tokens = Counter(
            "reasoner_llm_tokens_total", "LLM tokens from the replies' usage", ["kind"], registry=registry
        )
        self.latency = Histogram(
            "reasoner_decision_seconds",
            "Time to answer /v1/decide",
            ["stage", "backend"],
            registry=registry,
            buckets=(0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 20),
        )

        self.hf_batch = Histogram(
            "reasoner_hf_batch_size",
            "Requests per generate() of the hf backend",
            registry=registry,
            buckets=(1, 2, 4, 8, 16, 32, 64),
        )
        self.hf_generate = Histogram(
            "reasoner_hf_generate_seconds",
            "Wall time of one (batched) generate() of the hf backend",
            registry=registry,
            buckets=(0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 20, 60),
        )

    def tokens(self, usage: TokenUsage) -> None:
        if usage.prompt_tokens:
            self.llm_tokens.labels("prompt").inc(usage.prompt_tokens)
        if usage.completion_tokens:
            self.llm_tokens.labels("completion").inc(usage.completion_tokens)
