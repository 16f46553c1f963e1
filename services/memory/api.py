"""HTTP API of the memory service (``/v1/episodes/...``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response
from fastapi.responses import JSONResponse

from services.memory.manager import EpisodeManager
from shared.errors import InvalidInput
from shared.schemas.decision import ScmLayers
from shared.schemas.detection import DetectionBatch
from shared.schemas.memory import AppliedAck, MemoryEpisodeInit, MemorySummary, SceneGraphView
from shared.schemas.query import QueryRequest, QueryResult
from shared.service import ERROR_RESPONSES

#: The header that carries a batch's run token over HTTP (on the bus it rides in the envelope).
RUN_TOKEN_HEADER = "X-GeoNav-Run-Token"

router = APIRouter(prefix="/v1/episodes", tags=["memory"], responses=ERROR_RESPONSES)


async def get_manager(request: Request) -> EpisodeManager:
    """``async`` so FastAPI calls it on the loop: a plain ``def`` dependency runs in its thread pool,
    a hand-off per request (two thread switches, the GIL passed back) for one attribute read."""
    manager = request.app.state.memory
    assert isinstance(manager, EpisodeManager)
    return manager


ManagerDep = Annotated[EpisodeManager, Depends(get_manager)]
EpisodeIdPath = Annotated[str, Path(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:\-]+$")]


async def get_loaded(episode_id: EpisodeIdPath, manager: ManagerDep) -> EpisodeManager:
    """The manager, with the path's episode rebuilt from the store if a restart left it unloaded and
    every acknowledged step folded in (a read never sees the state before an ack it followed)."""
    await manager.ensure(episode_id)
    await manager.settled(episode_id)
    return manager


LoadedDep = Annotated[EpisodeManager, Depends(get_loaded)]


def _json(body: str, status: int = 200) -> Response:
    return Response(content=body, media_type="application/json", status_code=status)


@router.get("", response_model=list[str])
async def list_episodes(manager: ManagerDep) -> list[str]:
    """Ids of the episodes memory holds."""
    return manager.episode_ids()


@router.post("/{episode_id}", response_model=MemorySummary, status_code=201, responses={200: {"model": MemorySummary}})
async def create_episode(episode_id: EpisodeIdPath, body: MemoryEpisodeInit, manager: ManagerDep) -> Response:
    """Initialise the SCM and HSG from the priors (201); the same body again is a no-op (200)."""
    summary = await manager.create(episode_id, body)
    return _json(summary.model_dump_json(), 201 if summary.created else 200)


@router.delete("/{episode_id}", status_code=204)
async def delete_episode(episode_id: EpisodeIdPath, manager: ManagerDep) -> Response:
    """Forget the episode (memory and store)."""
    await manager.delete(episode_id)
    return Response(status_code=204)


@router.get("/{episode_id}/summary", response_model=MemorySummary)
async def read_summary(episode_id: EpisodeIdPath, manager: LoadedDep) -> Response:
    """Nodes per layer, edges, last applied step, objects per class."""
    return _json(manager.summary(episode_id).model_dump_json())


@router.get(
    "/{episode_id}/scm.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "the schematic cognitive map"}},
)
async def read_scm_png(
    episode_id: EpisodeIdPath,
    manager: LoadedDep,
    request: Request,
    size: Annotated[int | None, Query(ge=64, le=4096, description="canvas side in pixels")] = None,
    window: Annotated[float | None, Query(gt=1.0, le=20_000.0, description="metres around the UAV")] = None,
) -> Response:
    """The SCM as a north-up PNG: the whole block, or a ``window`` (metres) around the UAV."""
    side = size or request.app.state.settings.scm.default_size
    return Response(content=await manager.read(episode_id, lambda m: m.png(side, window)), media_type="image/png")


@router.get("/{episode_id}/scm", response_model=ScmLayers)
async def read_scm_layers(
    episode_id: EpisodeIdPath,
    manager: LoadedDep,
    cell_m: Annotated[float | None, Query(ge=0.25, le=100.0, description="explored-grid cell size")] = None,
) -> Response:
    """The SCM as arrays: the explored grid (np.packbits, row 0 = north) and the object layer."""
    return _json(await manager.read(episode_id, lambda m: m.layers(cell_m).model_dump_json(by_alias=True)))


@router.get("/{episode_id}/hsg", response_model=SceneGraphView)
async def read_hsg(
    episode_id: EpisodeIdPath,
    manager: LoadedDep,
    polygons: bool = False,
    embeddings: bool = False,
) -> Response:
    """The HSG as node-link JSON (nodes by layer and creation order, edges sorted)."""
    return _json(
        await manager.read(episode_id, lambda m: m.hsg(polygons=polygons, embeddings=embeddings).model_dump_json())
    )


#: What an answer without ``?trace=true`` leaves out: the agent acts on the node, its place and the
#: confidences; the per-step trace is for people (the viewer, the bench), two thirds of the body.
TRACE_FIELDS: set[str] = {"trace", "trace_text"}


@router.post("/{episode_id}/query", response_model=QueryResult)
async def run_query(
    episode_id: EpisodeIdPath,
    body: QueryRequest,
    manager: LoadedDep,
    trace: Annotated[bool, Query(description="include the per-step trace and its text")] = False,
) -> Response:
    """Execute an operation chain (with relaxation); a chain that does not bind is a 422 naming the step.

    The answer carries the trace only when asked: a caller that does not read it parses an empty one."""
    result = await manager.query(episode_id, body)
    return _json(result.model_dump_json(exclude=None if trace else TRACE_FIELDS))


@router.post(
    "/{episode_id}/detections",
    response_model=AppliedAck,
    responses={202: {"model": AppliedAck, "description": "a future step, held until the earlier ones arrive"}},
)
async def apply_detections(
    episode_id: EpisodeIdPath,
    body: DetectionBatch,
    manager: ManagerDep,
    run_token: Annotated[str | None, Header(alias=RUN_TOKEN_HEADER, max_length=128)] = None,
) -> JSONResponse:
    """Apply one batch synchronously (logged before the ack, applied before the reply); the ack also
    goes out on the bus. An episode initialised with a run token takes a batch only with that token
    in ``X-GeoNav-Run-Token`` (401 otherwise), as on the bus."""
    if body.episode_id != episode_id:
        raise InvalidInput(f"the batch is for episode {body.episode_id!r}, the path names {episode_id!r}")
    ack = await manager.submit(body, run_token=run_token)
    return JSONResponse(ack.json_dict(), status_code=202 if ack.buffered else 200)
