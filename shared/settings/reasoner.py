"""Reasoner settings (``GEONAV_REASONER_*``)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, SecretStr
from pydantic_settings import SettingsConfigDict

from shared.settings import ServiceSettings


class ReasonerSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_REASONER_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8104
    backend: str = "offline"
    llm_base_url: str | None = None  # e.g. https://api.openai.com/v1, http://localhost:8000/v1 (vLLM)
    llm_model: str = "gpt-4o"
    llm_api_key: SecretStr | None = None
    llm_connect_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    llm_read_timeout_s: Annotated[float, Field(gt=0.0, le=600.0)] = 30.0
    llm_max_retries: Annotated[int, Field(ge=0, le=2)] = 2
    llm_max_tokens: Annotated[int, Field(ge=16, le=8192)] = 800
    breaker_failures: Annotated[int, Field(ge=1, le=100)] = 5
    breaker_reset_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 30.0
