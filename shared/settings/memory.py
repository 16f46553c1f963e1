"""Memory settings (``GEONAV_MEMORY_*``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.settings import ServiceSettings


class MemorySettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_MEMORY_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8103
    db_path: Path | None = None  # default: <data_dir>/memory.sqlite
    merge_gamma: Annotated[float, Field(ge=0.0, le=1.0)] = 0.95
    merge_rho: Annotated[float, Field(ge=0.0, le=1.0)] = 0.8
    merge_sigma_m: Annotated[float, Field(gt=0.0)] = 10.0

    def resolved_db_path(self) -> Path:
        return self.db_path if self.db_path is not None else self.data_dir / "memory.sqlite"
