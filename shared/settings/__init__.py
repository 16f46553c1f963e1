"""Settings (pydantic-settings), one class per service, never built at import time.

Each service reads ``GEONAV_<SERVICE>_*`` variables; the Zenoh link reads ``GEONAV_ZENOH_*`` and is
shared by all. Build them in ``main``/app factories (``SimulatorSettings()``) or pass them in tests.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_PORTS = {
    "simulator": 8101,
    "perception": 8102,
    "memory": 8103,
    "reasoner": 8104,
    "orchestrator": 8105,
}

Port = Annotated[int, Field(ge=0, le=65535)]


def default_instance_id() -> str:
    return f"{socket.gethostname()}-{os.getpid()}"


class BusSettings(BaseSettings):
    """The Zenoh link: every service is a client of the router unless told otherwise."""

    model_config = SettingsConfigDict(env_prefix="GEONAV_ZENOH_", extra="forbid")

    endpoint: str = DEFAULT_ROUTER_ENDPOINT
    mode: Literal["client", "peer"] = "client"
    connect: list[str] = Field(default_factory=list)  # extra endpoints (other routers)
    lease_ms: Annotated[int, Field(ge=200, le=600_000)] = 2000  # a hung peer is noticed after ~0.95 lease
    shared_memory: bool = True
    config_file: Path | None = None  # a zenoh JSON5 file (TLS, ACL) applied before these settings
    user: str | None = None
    password: SecretStr | None = None
    open_timeout_s: Annotated[float, Field(ge=0.0, le=600.0)] = 10.0  # retry window for the router at start


class ServiceSettings(BaseSettings):
    """Fields every HTTP service has."""

    model_config = SettingsConfigDict(extra="forbid", env_nested_delimiter="__")

    host: str = "127.0.0.1"
    port: Port = 0
    data_dir: Path = Path(".geonav/data")
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    instance_id: str = Field(default_factory=default_instance_id)
    bus: BusSettings = Field(default_factory=BusSettings)


class RouterSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GEONAV_ROUTER_", extra="forbid")

    listen: list[str] = Field(default_factory=lambda: [DEFAULT_ROUTER_ENDPOINT])
    connect: list[str] = Field(default_factory=list)  # peer routers on other hosts
    lease_ms: Annotated[int, Field(ge=200, le=600_000)] = 2000
    config_file: Path | None = None
    instance_id: str = Field(default_factory=default_instance_id)


from shared.settings.memory import MemorySettings  # noqa: E402
from shared.settings.orchestrator import OrchestratorSettings  # noqa: E402
from shared.settings.perception import PerceptionSettings, PerceptionWorkerSettings  # noqa: E402
from shared.settings.reasoner import ReasonerSettings  # noqa: E402
from shared.settings.simulator import SimulatorSettings  # noqa: E402

__all__ = [
    "DEFAULT_PORTS",
    "DEFAULT_ROUTER_ENDPOINT",
    "BusSettings",
    "MemorySettings",
    "OrchestratorSettings",
    "PerceptionSettings",
    "PerceptionWorkerSettings",
    "ReasonerSettings",
    "RouterSettings",
    "ServiceSettings",
    "SimulatorSettings",
]
