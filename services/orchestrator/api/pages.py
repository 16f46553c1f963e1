"""The web viewer: two static pages and their assets, packaged with the service (no CDN, no build)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

STATIC = Path(__file__).resolve().parent.parent / "static"

router = APIRouter(include_in_schema=False)


@router.get("/")
async def index_page() -> FileResponse:
    return FileResponse(STATIC / "index.html")


@router.get("/view/{episode_id}")
async def episode_page() -> FileResponse:
    """The episode page reads its id from the URL path itself."""
    return FileResponse(STATIC / "episode.html")


def mount_viewer(app: FastAPI) -> None:
    app.include_router(router)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
