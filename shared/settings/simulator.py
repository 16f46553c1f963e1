"""Simulator settings (``GEONAV_SIMULATOR_*``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.schemas.observation import FrameEncoding
from shared.settings import ServiceSettings


class SimulatorSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_SIMULATOR_", extra="forbid", env_nested_delimiter="__")

    port: Annotated[int, Field(ge=0, le=65535)] = 8101
    #: Dataset root in the CityNav layout; when absent, a synthetic world is generated into it.
    world_dir: Path | None = None
    generate_seed: int = 7
    generate_blocks: Annotated[int, Field(ge=1, le=64)] = 4
    frame_encoding: FrameEncoding = FrameEncoding.RAW
    jpeg_quality: Annotated[int, Field(ge=10, le=100)] = 90
    image_size: Annotated[int, Field(ge=64, le=2048)] = 512
    max_episodes: Annotated[int, Field(ge=1, le=100_000)] = 1000  # live episodes kept in memory

    def resolved_world_dir(self) -> Path:
        return self.world_dir if self.world_dir is not None else self.data_dir / "world"
