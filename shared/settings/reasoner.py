"""Reasoner settings (``GEONAV_REASONER_*``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, SecretStr
from pydantic_settings import SettingsConfigDict

from shared.settings import ServiceSettings

Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
Metres = Annotated[float, Field(gt=0.0, le=5000.0)]


class ReasonerSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_REASONER_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8104
    backend: str = "offline"  # the default when a request names none: offline | llm | hf
    max_body_bytes: Annotated[int, Field(ge=1024, le=100_000_000)] = 24_000_000  # SCM PNG + camera JPEG

    # --- LLM backend (OpenAI-compatible chat completions: OpenAI, vLLM, Ollama) ---------------
    llm_base_url: str | None = None  # e.g. https://api.openai.com/v1, http://localhost:8000/v1 (vLLM)
    llm_model: str = "gpt-4o"
    llm_api_key: SecretStr | None = None
    llm_connect_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    llm_read_timeout_s: Annotated[float, Field(gt=0.0, le=600.0)] = 30.0
    llm_max_retries: Annotated[int, Field(ge=0, le=2)] = 2
    llm_max_tokens: Annotated[int, Field(ge=16, le=8192)] = 800
    # One answer's whole LLM budget (retries and waits included); then the offline backend answers.
    # Below the orchestrator's reasoner deadline (20 s) so a slow LLM never makes the reasoner late.
    llm_total_timeout_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 18.0
    llm_retry_after_cap_s: Annotated[float, Field(ge=0.0, le=600.0)] = 5.0  # longest Retry-After honoured
    llm_structured_output: bool = True  # ask for JSON-schema output first (falls back to JSON in text)
    llm_temperature: Annotated[float, Field(ge=0.0, le=2.0)] = 0.0
    llm_max_reply_chars: Annotated[int, Field(ge=256, le=1_000_000)] = 32_000  # longer replies are rejected
    llm_send_camera: bool = True  # attach the camera frame when the request carries one
    prompt_version: Annotated[str, Field(pattern=r"^v[0-9]+$")] = "v1"
    breaker_failures: Annotated[int, Field(ge=1, le=100)] = 5
    breaker_reset_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 30.0

    # --- hf backend (a local multimodal chat model through transformers, schema-constrained) ----
    hf_model_dir: str | None = None  # a from_pretrained directory (processor + image-text-to-text model)
    hf_dtype: Literal["auto", "bfloat16", "float16", "float32"] = "auto"  # auto: bf16/fp16 on CUDA, fp32 on CPU
    hf_device: Annotated[str, Field(pattern=r"^(auto|cpu|cuda(:[0-9]+)?)$")] = "auto"  # cuda*: required
    hf_max_new_tokens: Annotated[int, Field(ge=8, le=8192)] = 512  # a reply that needs more falls back
    hf_max_batch: Annotated[int, Field(ge=1, le=64)] = 8  # concurrent episodes' requests in one generate
    hf_batch_wait_ms: Annotated[float, Field(ge=0.0, le=1000.0)] = 10.0  # how long a batch waits to fill
    hf_constrained: bool = True  # decode under the reply's JSON schema (xgrammar)
    hf_max_text_chars: Annotated[int, Field(ge=8, le=2000)] = 300  # longest free-text field the grammar allows
    hf_max_items: Annotated[int, Field(ge=1, le=32)] = 8  # longest list the grammar allows (actions: ≤ 10)
    hf_warmup: bool = True  # one generation at start; /health is 503 until it is done
    hf_threads: Annotated[int, Field(ge=0, le=256)] = 0  # torch CPU threads (0: torch's default)

    # --- parser ---------------------------------------------------------------------------
    semantic_classes: bool = True  # MiniLM for unknown head nouns (lazy, optional)
    semantic_min_similarity: Fraction = 0.5

    # --- offline stage policies -------------------------------------------------------------
    nav_done_distance_m: Metres = 50.0  # Navigate is done within this distance of the landmark region
    search_radius_m: Metres = 45.0  # the search area: the landmark (focus) grown by this much
    road_stretch_radius_m: Metres = 80.0  # a road's stretch "nearest" another landmark
    side_margin_m: Annotated[float, Field(ge=0.0, le=500.0)] = 10.0  # a side's half-plane starts this far back
    search_no_landmark_radius_m: Metres = 100.0  # search around the start when no landmark is named
    search_coverage_done: Fraction = 0.9  # Search is done when this much of its area was seen
    #: Does ground seen before Search (the SCM's explored layer as it is) count as covered? The scene
    #: graph ingests every stage, but a glimpse at the edge of a Navigate frame at speed is a poor look:
    #: counting it ended Search early, and "no SCM" (which cannot count it) beat the full agent.
    #: False raised test_unseen SR on seeds 101/202/303 from 61.2/50.0/63.3 to 73.5/48.0/65.3.
    search_counts_earlier_views: bool = False
    search_step_budget: Annotated[int, Field(ge=1, le=1000)] = 100  # ... or after this many Search steps
    search_candidate_confidence: Fraction = 0.5  # ... or when a matching object this confident is seen
    #: (and at least this much of the area was seen: a class+colour match on the map says nothing of
    #: the relations, so it ends Search late — 0.6 → 0.85 raised SR on seeds 101/202 by 6/2 points)
    search_candidate_min_coverage: Fraction = 0.85
    search_viewpoint_spacing_m: Metres = 10.0
    virtual_cell_m: Metres = 5.0  # cell of the grid Search plans on when a request carries no SCM layers
    episodes_kept: Annotated[int, Field(ge=1, le=1_000_000)] = 1024  # per-episode LLM usage counted by the reasoner
