"""The simulator's world readiness as ``/health`` reports it, and how a waiting side reads it.

While the world loads, ``/health`` is 503 with the reason ``world: loading``; when it cannot be
loaded, 503 with ``world: failed: <one line naming the file and field>`` for as long as the process
runs. A loading world may become ready; a failed one never does, so whoever waits for the
simulator (``geonav up``, every ``geonav bench``) stops at the first :func:`load_failure` instead of
running out its timeout. Import-light on purpose: the CLI reads it without the simulator's code.
"""

from __future__ import annotations

from collections.abc import Iterable

WORLD_CHECK = "world"
LOADING = "loading"
FAILED = "failed: "


def world_readiness(error: str | None, loaded: bool) -> str | None:
    """The ``world`` check's reason: None when ready, ``loading``, or ``failed: <error on one line>``."""
    if loaded:
        return None
    if error is not None:
        return FAILED + " ".join(error.split())
    return LOADING


def load_failure(reasons: Iterable[object]) -> str | None:
    """The load error in a ``/health`` body's ``reasons``, or None while the world loads or is ready."""
    prefix = f"{WORLD_CHECK}: {FAILED}"
    for reason in reasons:
        if isinstance(reason, str) and reason.startswith(prefix):
            return reason[len(prefix) :]
    return None
