"""The public REST API under /v1 (OpenAPI documented)."""

from __future__ import annotations

import asyncio
import json
import uuid
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response
from fastapi.responses import StreamingResponse
from pydantic import BaseModel

from services.orchestrator.api.deps import BackendsDep, HubDep, PoolDep, StoreDep, require_token
from services.orchestrator.runner.episode import sim_spec
from services.orchestrator.storage import Event
from shared.errors import InvalidInput
from shared.schemas import EpisodeAccepted, EpisodePage, EpisodeRequest, EpisodeState, EpisodeView
from shared.schemas.base import EpisodeId
from shared.service import ERROR_RESPONSES

router = APIRouter(prefix="/v1", tags=["episodes"], dependencies=[Depends(require_token)], responses=ERROR_RESPONSES)

IdempotencyKey = Annotated[str | None, Header(alias="Idempotency-Key", max_length=200)]


class TrajectoryPoint(BaseModel):
    step: int
    pose: list[float]
    action: str | None = None
    stage: str | None = None
    fenced: bool = False
    distance_to_goal: float | None = None


class Trajectory(BaseModel):
    episode_id: str
    points: list[TrajectoryPoint]


class TraceEntry(BaseModel):
    seq: int
    kind: str
    data: dict[str, Any]


class Trace(BaseModel):
    episode_id: str
    entries: list[TraceEntry]


class CancelReply(BaseModel):
    id: str
    status: EpisodeState


@router.post("/episodes", status_code=202, response_model=EpisodeAccepted)
async def create_episode(
    body: EpisodeRequest,
    response: Response,
    store: StoreDep,
    pool: PoolDep,
    backends: BackendsDep,
    idempotency_key: IdempotencyKey = None,
) -> EpisodeAccepted:
    """Accept an episode (a dataset id or a custom task); it runs in the background.

    An unknown map or dataset episode is a 404 and a start pose outside the map or its altitude
    band a 422, here rather than in the run (the simulator is asked; when it cannot answer the
    episode is accepted and its run checks). A replay with the same ``Idempotency-Key`` returns the
    original answer; the same key with a different body is a 409. A full run queue is a 429 with
    ``Retry-After``.
    """
    view = store.find_idempotent(idempotency_key, body) if idempotency_key else None
    if view is None:
        pool.admit()
        store.storable(body)  # the local refusals first: they need no other service
        await backends.check_episode(sim_spec(body, None))
        view = store.insert(f"ep-{uuid.uuid4().hex[:12]}", body, idem_key=idempotency_key)
        pool.submit(view.id)
    url = f"/v1/episodes/{view.id}"
    response.headers["Location"] = url
    # A replay answers exactly what the first request got (the episode's live state is one GET away).
    return EpisodeAccepted(id=view.id, status=EpisodeState.QUEUED, url=url)


@router.get("/episodes", response_model=EpisodePage)
async def list_episodes(
    store: StoreDep,
    status: EpisodeState | None = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    cursor: Annotated[str | None, Query(max_length=32)] = None,
) -> EpisodePage:
    """Episodes, newest first; pass ``next_cursor`` back as ``cursor`` for the next page."""
    after: int | None = None
    if cursor is not None:
        if not cursor.isdigit():
            raise InvalidInput("cursor must be the next_cursor of a previous page")
        after = int(cursor)
    items, nxt = store.page(status=status, limit=limit, cursor=after)
    return EpisodePage(items=items, next_cursor=str(nxt) if nxt is not None else None)


@router.get("/episodes/{episode_id}", response_model=EpisodeView)
async def read_episode(episode_id: EpisodeId, store: StoreDep, hub: HubDep) -> EpisodeView:
    """Status, stage, step, pose; metrics when done; reasoner calls and tokens."""
    view = store.get(episode_id)
    if hub.is_live(episode_id):
        live = _live_fields(hub, episode_id)
        view = view.model_copy(update=live)
    return view


def _live_fields(hub: Any, episode_id: str) -> dict[str, Any]:
    for event in reversed(hub.history(episode_id)):
        if event.kind == "step":
            d = event.data
            return {
                "step": d["step"],
                "pose": tuple(d["pose"]),
                "stage": d.get("stage"),
                "distance_to_goal": d.get("distance_to_goal"),
            }
    return {}


@router.post("/episodes/{episode_id}/cancel", response_model=CancelReply)
async def cancel_episode(episode_id: EpisodeId, pool: PoolDep) -> CancelReply:
    """Cancel a queued or running episode (409 when it has already ended)."""
    return CancelReply(id=episode_id, status=await pool.cancel(episode_id))


@router.get("/episodes/{episode_id}/trajectory", response_model=Trajectory)
async def read_trajectory(episode_id: EpisodeId, store: StoreDep, hub: HubDep) -> Trajectory:
    """Every pose of the episode so far, start included."""
    store.get(episode_id)
    points = []
    for e in hub.history(episode_id):
        if e.kind == "start":
            points.append(TrajectoryPoint(step=0, pose=e.data["start_pose"]))
        elif e.kind == "step":
            points.append(TrajectoryPoint(**{k: e.data.get(k) for k in TrajectoryPoint.model_fields if k in e.data}))
    return Trajectory(episode_id=episode_id, points=points)


@router.get("/episodes/{episode_id}/trace", response_model=Trace)
async def read_trace(episode_id: EpisodeId, store: StoreDep, hub: HubDep) -> Trace:
    """The plan, stage changes and every decision (reasoning, actions, query trace)."""
    store.get(episode_id)
    keep = {"plan", "stage", "decision", "hold", "fallback", "start", "end", "status"}
    return Trace(
        episode_id=episode_id,
        entries=[TraceEntry(seq=e.seq, kind=e.kind, data=e.data) for e in hub.history(episode_id) if e.kind in keep],
    )


@router.get("/episodes/{episode_id}/events")
async def stream_events(
    episode_id: EpisodeId,
    request: Request,
    store: StoreDep,
    hub: HubDep,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID", max_length=20)] = None,
    after: Annotated[int, Query(ge=-1)] = -1,
) -> StreamingResponse:
    """Server-sent events: one per step and per decision; replays from ``Last-Event-ID``/``after``."""
    store.get(episode_id)
    start = int(last_event_id) if last_event_id and last_event_id.isdigit() else after

    async def stream() -> AsyncIterator[bytes]:
        seen, idle = start, 0.0
        while True:
            if hub.is_live(episode_id):  # run here: the hub's history, then its live events
                async for e in _live(hub, episode_id, seen, request):
                    if e is KEEPALIVE:
                        yield b": keep-alive\n\n"
                        continue
                    seen = e.seq
                    yield _sse(e.seq, e.kind, e.data)
                if store.status_of(episode_id) not in (EpisodeState.QUEUED, EpisodeState.RUNNING):
                    break
                continue  # taken over by another replica: follow it through the store
            # ended, queued, or run by another replica: the store's events, followed until it ends
            active = store.status_of(episode_id) in (EpisodeState.QUEUED, EpisodeState.RUNNING)
            for e in store.events(episode_id, after=seen):
                # Each check lets the loop run once, so a client gone mid-replay is noticed at the
                # next event; without it the whole history is written into a dead socket (asyncio
                # logs one warning per write).
                if await request.is_disconnected():
                    return
                seen, idle = e.seq, 0.0
                yield _sse(e.seq, e.kind, e.data)
            if not active:
                break
            await asyncio.sleep(FOLLOW_POLL_S)
            if await request.is_disconnected():
                return
            idle += FOLLOW_POLL_S
            if idle >= KEEPALIVE_S:
                idle = 0.0
                yield b": keep-alive\n\n"
        if not await request.is_disconnected():
            yield _sse(seen, "eof", {"status": store.status_of(episode_id).value})

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})


async def _live(hub: Any, episode_id: str, after: int, request: Request) -> AsyncIterator[Event]:
    """A run of this replica: what it emitted so far, then each new event until it ends.

    Subscribed before the history is read, so no event falls between the two (seq dedups)."""
    q = hub.subscribe(episode_id)
    try:
        for e in hub.history(episode_id, after=after):
            if await request.is_disconnected():
                return
            after = e.seq
            yield e
        while True:
            if await request.is_disconnected():
                return
            try:
                event = await asyncio.wait_for(q.get(), KEEPALIVE_S)
            except TimeoutError:
                yield KEEPALIVE
                continue
            if event is None:
                return
            if event.seq > after:
                after = event.seq
                yield event
    finally:
        hub.unsubscribe(episode_id, q)


KEEPALIVE_S = 15.0  # a comment line this often on a quiet live stream
KEEPALIVE = Event(-2, "keep-alive", {})
FOLLOW_POLL_S = 1.0  # how often the store is read for a run of another replica


def _sse(seq: int, kind: str, data: dict[str, Any]) -> bytes:
    return f"id: {seq}\nevent: {kind}\ndata: {json.dumps(data, separators=(',', ':'))}\n\n".encode()


@router.get("/episodes/{episode_id}/scm.png", response_class=Response)
async def read_scm(
    episode_id: EpisodeId, store: StoreDep, backends: BackendsDep, size: Annotated[int, Query(ge=64, le=4096)] = 1024
) -> Response:
    """The schematic cognitive map as the reasoner sees it."""
    store.get(episode_id)
    return Response(await backends.scm_png(episode_id, size), media_type="image/png")


@router.get("/episodes/{episode_id}/hsg")
async def read_hsg(episode_id: EpisodeId, store: StoreDep, backends: BackendsDep) -> Response:
    """The hierarchical scene graph as node-link JSON."""
    store.get(episode_id)
    return Response(await backends.hsg(episode_id), media_type="application/json")


@router.get("/episodes/{episode_id}/hsg/summary")
async def read_hsg_summary(episode_id: EpisodeId, store: StoreDep, backends: BackendsDep) -> Response:
    """Nodes per layer and object counts of the episode's scene graph."""
    store.get(episode_id)
    return Response(await backends.memory_summary(episode_id), media_type="application/json")


@router.get("/episodes/{episode_id}/frame.jpg", response_class=Response)
async def read_frame(episode_id: EpisodeId, store: StoreDep, backends: BackendsDep) -> Response:
    """The current camera frame of a running episode (404 once the episode has ended)."""
    store.get(episode_id)
    return Response(await backends.frame(episode_id), media_type="image/jpeg", headers={"Cache-Control": "no-store"})


@router.get("/maps")
async def list_maps(backends: BackendsDep) -> Response:
    """Maps the simulator serves."""
    return Response(await backends.maps(), media_type="application/json")


#: No leading dot: a map named "." or ".." put into the simulator's URL would address another route.
MapName = Annotated[str, Path(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]*$")]


@router.get("/maps/{map_name}/episodes")
async def list_map_episodes(
    map_name: MapName,
    backends: BackendsDep,
    split: Annotated[str | None, Query(max_length=32)] = None,
    difficulty: Annotated[str | None, Query(max_length=16)] = None,
) -> Response:
    """Dataset episodes of a map (from the simulator)."""
    params = {k: v for k, v in (("split", split), ("difficulty", difficulty)) if v}
    return Response(await backends.map_episodes(map_name, params), media_type="application/json")


@router.get("/maps/{map_name}/priors")
async def read_map_priors(map_name: MapName, backends: BackendsDep) -> Response:
    """The map's landmarks with contours, bounds and ground level."""
    return Response(await backends.map_priors(map_name), media_type="application/json")


@router.get("/maps/{map_name}/orthophoto", response_class=Response)
async def read_orthophoto(map_name: MapName, backends: BackendsDep) -> Response:
    """The map's orthophoto (PNG)."""
    return Response(
        await backends.orthophoto(map_name), media_type="image/png", headers={"Cache-Control": "max-age=3600"}
    )
