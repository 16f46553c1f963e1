"""HTTP routes of the perception service: per-episode labels and the worker view."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Path, Request, Response

from services.perception.dispatcher import Dispatcher
from services.perception.episodes import EpisodeConfigs
from shared.errors import Unavailable
from shared.schemas.detection import PerceptionEpisodeConfig, WorkersView
from shared.service import ERROR_RESPONSES

EpisodePath = Annotated[str, Path(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:\-]+$")]


async def get_configs(request: Request) -> EpisodeConfigs:
    configs: EpisodeConfigs = request.app.state.episode_configs
    return configs


async def get_dispatcher(request: Request) -> Dispatcher:
    dispatcher: Dispatcher | None = getattr(request.app.state, "dispatcher", None)
    if dispatcher is None:
        raise Unavailable("the dispatcher is not running")
    return dispatcher


ConfigsDep = Annotated[EpisodeConfigs, Depends(get_configs)]
DispatcherDep = Annotated[Dispatcher, Depends(get_dispatcher)]

router = APIRouter(prefix="/v1", tags=["perception"], responses=ERROR_RESPONSES)


@router.put("/episodes/{episode_id}", response_model=PerceptionEpisodeConfig)
async def put_episode(
    episode_id: EpisodePath, config: PerceptionEpisodeConfig, configs: ConfigsDep
) -> PerceptionEpisodeConfig:
    """Set the labels perception looks for in this episode's frames (replaces any earlier config)."""
    configs.put(episode_id, config)
    return config


@router.get("/episodes/{episode_id}", response_model=PerceptionEpisodeConfig)
async def get_episode(episode_id: EpisodePath, configs: ConfigsDep) -> PerceptionEpisodeConfig:
    """The episode's config (404 when none was set: its frames use every class)."""
    return configs.get(episode_id)


@router.delete("/episodes/{episode_id}", status_code=204)
async def delete_episode(episode_id: EpisodePath, configs: ConfigsDep) -> Response:
    """Forget the episode's config."""
    configs.delete(episode_id)
    return Response(status_code=204)


@router.get("/workers", response_model=WorkersView)
async def workers(dispatcher: DispatcherDep) -> WorkersView:
    """Live workers with their load and breaker state, the quarantined ones, and the frames waiting."""
    return dispatcher.view()
