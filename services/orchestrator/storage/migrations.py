"""Versioned schema migrations of the episode store, one list for both dialects.

Why versioned and not ``CREATE TABLE IF NOT EXISTS`` alone: several orchestrator replicas share one
PostgreSQL database, and a column added by a newer release must be added exactly once, by whichever
replica starts first, while older files (SQLite databases written before this table existed) must
open unchanged. Each migration runs in one transaction together with the row that records it; on
PostgreSQL an advisory lock makes replicas that start at once take turns.

Never edit a migration that has shipped: append a new one.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Migration:
    version: int
    name: str
    sqlite: tuple[str, ...]
    postgres: tuple[str, ...]


MIGRATIONS: tuple[Migration, ...] = (
    Migration(
        1,
        "episodes and their events",
        sqlite=(
            """CREATE TABLE IF NOT EXISTS episodes (
                seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT UNIQUE NOT NULL, request TEXT NOT NULL,
                status TEXT NOT NULL, agent TEXT NOT NULL, dataset_episode TEXT, map_name TEXT, difficulty TEXT,
                instruction TEXT, created_at REAL NOT NULL, started_at REAL, finished_at REAL,
                attempts INTEGER NOT NULL DEFAULT 0, stage TEXT, step INTEGER NOT NULL DEFAULT 0, pose TEXT,
                distance REAL, metrics TEXT, usage TEXT, error TEXT, idem_key TEXT UNIQUE, idem_hash TEXT)""",
            "CREATE INDEX IF NOT EXISTS episodes_status ON episodes(status, seq)",
            """CREATE TABLE IF NOT EXISTS events (
                episode_id TEXT NOT NULL, seq INTEGER NOT NULL, kind TEXT NOT NULL, data TEXT NOT NULL,
                PRIMARY KEY (episode_id, seq))""",
        ),
        postgres=(
            """CREATE TABLE episodes (
                seq BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY, id TEXT UNIQUE NOT NULL, request TEXT NOT NULL,
                status TEXT NOT NULL, agent TEXT NOT NULL, dataset_episode TEXT, map_name TEXT, difficulty TEXT,
                instruction TEXT, created_at DOUBLE PRECISION NOT NULL, started_at DOUBLE PRECISION,
                finished_at DOUBLE PRECISION, attempts INTEGER NOT NULL DEFAULT 0, stage TEXT,
                step INTEGER NOT NULL DEFAULT 0, pose TEXT, distance DOUBLE PRECISION, metrics TEXT, usage TEXT,
                error TEXT, idem_key TEXT UNIQUE, idem_hash TEXT)""",
            "CREATE INDEX episodes_status ON episodes(status, seq)",
            """CREATE TABLE events (
                episode_id TEXT NOT NULL, seq INTEGER NOT NULL, kind TEXT NOT NULL, data TEXT NOT NULL,
                PRIMARY KEY (episode_id, seq))""",
        ),
    ),
    Migration(
        2,
        "ownership lease: which replica runs an episode, and until when without renewing",
        sqlite=(
            "ALTER TABLE episodes ADD COLUMN owner TEXT",
            "ALTER TABLE episodes ADD COLUMN lease_until REAL",
        ),
        postgres=(
            "ALTER TABLE episodes ADD COLUMN owner TEXT",
            "ALTER TABLE episodes ADD COLUMN lease_until DOUBLE PRECISION",
            "CREATE INDEX episodes_claimable ON episodes(seq) WHERE status IN ('queued', 'running')",
        ),
    ),
)

LATEST = MIGRATIONS[-1].version
