"""HTTP API of the simulator (``/v1``): maps, dataset episodes, running episodes.

Routes reach the simulator only through :data:`SimDep`; while the world loads every route answers
503 (``/health`` says why). Observations of steps taken here are published on Zenoh too.
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Any, Literal

import cv2
from fastapi import APIRouter, Depends, Query, Request, Response

from services.simulator.core import Simulator
from services.simulator.state import SimState
from shared.errors import InvalidInput
from shared.schemas.episode import (
    EpisodeList,
    EpisodeMetrics,
    MapList,
    SimEpisodeCheck,
    SimEpisodeCreate,
    SimEpisodeInfo,
    StepRequest,
    StepResult,
)
from shared.schemas.priors import GeoPriors
from shared.schemas.vocab import Difficulty, Split
from shared.service import ERROR_RESPONSES


async def get_state(request: Request) -> SimState:
    state = request.app.state.sim
    assert isinstance(state, SimState)
    return state


async def get_simulator(state: Annotated[SimState, Depends(get_state)]) -> Simulator:
    return state.require()


StateDep = Annotated[SimState, Depends(get_state)]
SimDep = Annotated[Simulator, Depends(get_simulator)]
PNG: dict[str, Any] = {"content": {"image/png": {}}}

router = APIRouter(prefix="/v1", tags=["simulator"], responses=ERROR_RESPONSES)


@router.get("/maps", response_model=MapList)
async def read_maps(sim: SimDep) -> MapList:
    """Every map of the served dataset with its frame and episode counts per split."""
    return sim.maps()


@router.get("/maps/{map_name}/episodes", response_model=EpisodeList)
async def read_map_episodes(
    sim: SimDep,
    map_name: str,
    split: Split | None = None,
    difficulty: Difficulty | None = None,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> EpisodeList:
    """Dataset episodes of a map (instruction and start; never the target)."""
    return sim.map_episodes(map_name, split, difficulty, limit, offset)


@router.get("/maps/{map_name}/priors", response_model=GeoPriors)
async def read_priors(sim: SimDep, map_name: str) -> GeoPriors:
    """The map's landmarks (names, categories, polygons), bounds and ground level."""
    return sim.priors(map_name)


@router.get("/maps/{map_name}/orthophoto", response_class=Response, responses={200: PNG})
async def read_orthophoto(sim: SimDep, map_name: str) -> Response:
    """The full orthophoto as PNG (north up; pixel (0, 0) at x_min, y_max)."""
    sim.world(map_name)
    data = await asyncio.to_thread(sim.orthophoto_png, map_name)
    return Response(data, media_type="image/png")


@router.post("/episodes", response_model=SimEpisodeInfo, status_code=201)
async def create_episode(sim: SimDep, state: StateDep, req: SimEpisodeCreate) -> SimEpisodeInfo:
    """Start an episode from a dataset episode or a custom task; publishes the step-0 observation
    (unless ``publish_initial`` is false: then the first republish does)."""
    ep = sim.create(req)
    state.metrics.episodes.inc()
    state.metrics.live.set(sim.live())
    if req.publish_initial:
        await state.publish(ep)
    return ep.info(sim.priors(ep.task.map_name))


@router.post("/episodes/check", response_model=SimEpisodeCheck)
async def check_episode(sim: SimDep, req: SimEpisodeCreate) -> SimEpisodeCheck:
    """Where ``POST /v1/episodes`` with this body would start, creating nothing: 404 for an unknown
    map or dataset episode, 422 for a start outside the map or the altitude band (the orchestrator
    asks at submission, so a bad episode is refused there and never queued)."""
    return sim.check(req)


@router.get("/episodes/{episode_id}", response_model=SimEpisodeInfo)
async def read_episode(sim: SimDep, episode_id: str) -> SimEpisodeInfo:
    """What the agent may know: instruction, start, ground level, the map's priors (no target)."""
    ep = sim.get(episode_id)
    return ep.info(sim.priors(ep.task.map_name))


@router.post("/episodes/{episode_id}/step", response_model=StepResult)
async def step_episode(sim: SimDep, state: StateDep, episode_id: str, req: StepRequest) -> StepResult:
    """Apply one action (409 once the episode is over; 401 without the episode's run token);
    publishes the new observation."""
    del sim  # the dependency only gates on readiness
    return await state.step(episode_id, req.action, "http", req.expect_step, req.run_token)


@router.get("/episodes/{episode_id}/frame", response_class=Response, responses={200: PNG})
async def read_frame(sim: SimDep, episode_id: str, format: Literal["png", "jpeg"] = "png") -> Response:
    """The current frame as PNG or JPEG."""
    ep = sim.get(episode_id)
    bgr = cv2.cvtColor(ep.frame(), cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1] if format == "png" else [cv2.IMWRITE_JPEG_QUALITY, 90]
    ok, buf = cv2.imencode(".png" if format == "png" else ".jpg", bgr, params)
    if not ok:
        raise InvalidInput(f"could not encode the frame as {format}")
    return Response(bytes(buf.tobytes()), media_type=f"image/{format}", headers={"X-GeoNav-Step": str(ep.step)})


@router.get("/episodes/{episode_id}/metrics", response_model=EpisodeMetrics)
async def read_metrics(sim: SimDep, episode_id: str) -> EpisodeMetrics:
    """NE, SR, OSR, SPL so far (evaluator-only; 409 for a custom episode without a target)."""
    return sim.get(episode_id).metrics()


@router.delete("/episodes/{episode_id}", status_code=204, response_class=Response)
async def delete_episode(sim: SimDep, state: StateDep, episode_id: str) -> Response:
    """Forget an episode."""
    sim.delete(episode_id)
    state.metrics.live.set(sim.live())
    return Response(status_code=204)
