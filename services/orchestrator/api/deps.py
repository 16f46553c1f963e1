"""Dependencies of the public API: state accessors and bearer-token auth.

All are ``async``: FastAPI runs a plain ``def`` dependency in its thread pool, a hand-off that cost the
memory service about 2.5 ms a request under load for what is an attribute read.
"""

from __future__ import annotations

from typing import Annotated, cast

from fastapi import Depends, Request

from services.orchestrator.backends import Backends
from services.orchestrator.events import EventHub
from services.orchestrator.runner.pool import RunPool
from services.orchestrator.storage import EpisodeStore
from shared.errors import Unauthorized, Unavailable
from shared.service import bearer_of, token_matches
from shared.settings import OrchestratorSettings


def _state(request: Request, name: str) -> object:
    value = getattr(request.app.state, name, None)
    if value is None:
        raise Unavailable(f"orchestrator is starting ({name} not ready)")
    return value


async def get_store(request: Request) -> EpisodeStore:
    return cast(EpisodeStore, _state(request, "store"))  # a Protocol: the lifespan put one there


async def get_pool(request: Request) -> RunPool:
    pool = _state(request, "pool")
    assert isinstance(pool, RunPool)
    return pool


async def get_hub(request: Request) -> EventHub:
    hub = _state(request, "hub")
    assert isinstance(hub, EventHub)
    return hub


async def get_backends(request: Request) -> Backends:
    b = _state(request, "backends")
    assert isinstance(b, Backends)
    return b


async def require_token(request: Request) -> None:
    """Bearer token from GEONAV_API_TOKEN; ``?access_token=`` also works for EventSource and <img>."""
    settings: OrchestratorSettings = request.app.state.settings
    if settings.api_token is None:
        return
    given = bearer_of(request.headers.get("authorization", ""))
    if given is None and request.method == "GET":
        given = request.query_params.get("access_token")
    if not token_matches(given, settings.api_token.get_secret_value()):
        raise Unauthorized("missing or wrong bearer token")  # answered with WWW-Authenticate: Bearer


StoreDep = Annotated[EpisodeStore, Depends(get_store)]
PoolDep = Annotated[RunPool, Depends(get_pool)]
HubDep = Annotated[EventHub, Depends(get_hub)]
BackendsDep = Annotated[Backends, Depends(get_backends)]
