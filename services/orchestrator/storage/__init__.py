"""Durable episode state: pick the store by the database URL's scheme.

``GEONAV_ORCHESTRATOR_DATABASE_URL=postgresql://…`` shares one PostgreSQL database between
orchestrator replicas; without it one SQLite file under the data directory (the embedded default).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlsplit

from services.orchestrator.storage.base import EpisodeStore, Event, body_hash
from shared.errors import ConfigError
from shared.settings import OrchestratorSettings

__all__ = ["EpisodeStore", "Event", "body_hash", "open_store"]


def _sqlite(url: str) -> EpisodeStore:
    from services.orchestrator.storage.sqlite import SqliteEpisodeStore

    return SqliteEpisodeStore(Path(urlsplit(url).path))


def _postgres(url: str) -> EpisodeStore:
    from services.orchestrator.storage.postgres import PostgresEpisodeStore

    return PostgresEpisodeStore(url)


STORES: dict[str, Callable[[str], EpisodeStore]] = {
    "sqlite": _sqlite,
    "postgresql": _postgres,
    "postgres": _postgres,
}


def open_store(settings: OrchestratorSettings) -> EpisodeStore:
    url = settings.database_url.get_secret_value() if settings.database_url else None
    if url is None:
        return _sqlite(f"sqlite://{settings.resolved_db_path().absolute()}")
    scheme = urlsplit(url).scheme
    if scheme not in STORES:
        known = ", ".join(sorted(STORES))
        raise ConfigError(f"GEONAV_ORCHESTRATOR_DATABASE_URL: unknown scheme {scheme!r} (known: {known})")
    return STORES[scheme](url)
