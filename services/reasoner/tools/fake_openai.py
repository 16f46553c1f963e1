"""A real local HTTP server speaking the OpenAI chat-completions protocol, replaying scripted replies.

Run::

    python -m services.reasoner.tools.fake_openai --port 18080 --script replies.json

and point a client at ``http://127.0.0.1:18080/v1``. Endpoints:

* ``POST /v1/chat/completions`` (also ``/chat/completions``) — answers from the script;
* ``GET /v1/models`` — one model, ``fake``;
* ``POST /_fake/script`` — replace the script (body: a script) and clear the request log;
* ``GET /_fake/requests`` — every chat request received since the last script load, in order
  (``{"requests": [{"body": ..., "reply": index or null}]}``);
* ``GET /_fake/health`` — 200.

Script format (JSON, validated; version 1)::

    {
      "version": 1,
      "structured_output": true,      # false: a request with response_format json_schema gets 400
      "exhausted": {...reply...},     # answers when no entry is left (default: 503 "script exhausted")
      "replies": [                    # used in order; each entry answers `times` requests
        {"kind": "json", "content": {"reasoning": "...", "actions": ["north"], ...}},
        {"kind": "text", "text": "not json at all"},                 # verbatim message content
        {"kind": "truncated", "content": {...}},                     # JSON cut in half, finish_reason=length
        {"kind": "long", "chars": 200000},                           # a huge content string
        {"kind": "status", "status": 429, "headers": {"Retry-After": "1"}, "body": {"error": {...}}},
        {"kind": "status", "status": 500},
        {"kind": "json", "content": {...}, "delay_s": 3.0},          # slow: waits before answering
        {"kind": "json", "content": {...}, "match": "Navigate", "times": -1}   # -1 = forever
      ]
    }

Entry fields: ``kind`` (json | text | truncated | long | status), ``content`` (json/truncated),
``text`` (text), ``chars`` (long), ``status``/``headers``/``body`` (status), ``delay_s`` (default 0),
``times`` (default 1, -1 = unlimited), ``match`` (a substring the request body's JSON text must
contain for this entry to be used; entries that do not match are skipped, not consumed),
``finish_reason`` (default "stop"; "length" for truncated), ``usage`` (``prompt_tokens``,
``completion_tokens``; default: about a token per 4 characters).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ConfigDict, Field, ValidationError


class Usage(BaseModel):
    model_config = ConfigDict(extra="forbid")
    prompt_tokens: Annotated[int, Field(ge=0)] = 0
    completion_tokens: Annotated[int, Field(ge=0)] = 0


class Entry(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["json", "text", "truncated", "long", "status"]
    content: Any = None
    text: str | None = None
    chars: Annotated[int, Field(ge=0, le=50_000_000)] = 100_000
    status: Annotated[int, Field(ge=100, le=599)] = 500
    headers: dict[str, str] = Field(default_factory=dict)
    body: Any = None
    delay_s: Annotated[float, Field(ge=0.0, le=600.0)] = 0.0
    times: Annotated[int, Field(ge=-1)] = 1
    match: str | None = None
    finish_reason: str | None = None
    usage: Usage | None = None


class Script(BaseModel):
    model_config = ConfigDict(extra="forbid")

    version: Literal[1] = 1
    description: str = ""
    structured_output: bool = True
    exhausted: Entry = Field(
        default_factory=lambda: Entry(kind="status", status=503, body={"error": {"message": "script exhausted"}})
    )
    replies: list[Entry] = Field(default_factory=list)


def load_script(path: Path) -> Script:
    return Script.model_validate_json(path.read_text(encoding="utf-8"))


class Replayer:
    def __init__(self, script: Script) -> None:
        self.load(script)

    def load(self, script: Script) -> None:
        self.script = script
        self.left = [e.times for e in script.replies]
        self.log: list[dict[str, Any]] = []

    def take(self, raw: str) -> tuple[Entry, int | None]:
        for i, entry in enumerate(self.script.replies):
            if self.left[i] == 0 or (entry.match is not None and entry.match not in raw):
                continue
            if self.left[i] > 0:
                self.left[i] -= 1
            return entry, i
        return self.script.exhausted, None


def _completion(content: str, entry: Entry, model: str, finish: str, prompt_chars: int) -> dict[str, Any]:
    usage = entry.usage or Usage(prompt_tokens=max(1, prompt_chars // 4), completion_tokens=max(1, len(content) // 4))
    return {
        "id": f"chatcmpl-fake-{time.monotonic_ns()}",
        "object": "chat.completion",
        "created": int(time.time()),
        "model": model,
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": finish}],
        "usage": {**usage.model_dump(), "total_tokens": usage.prompt_tokens + usage.completion_tokens},
    }


def answer(entry: Entry, body: dict[str, Any], raw: str) -> Response:
    model = str(body.get("model", "fake"))
    if entry.kind == "status":
        payload = entry.body if entry.body is not None else {"error": {"message": f"scripted {entry.status}"}}
        if isinstance(payload, str):
            return Response(payload, status_code=entry.status, headers=entry.headers, media_type="text/plain")
        return JSONResponse(payload, status_code=entry.status, headers=entry.headers)
    finish = entry.finish_reason or ("length" if entry.kind == "truncated" else "stop")
    if entry.kind == "json":
        content = json.dumps(entry.content)
    elif entry.kind == "truncated":
        full = json.dumps(entry.content)
        content = full[: max(1, len(full) // 2)]
    elif entry.kind == "long":
        content = json.dumps({"reasoning": "x" * entry.chars})
    else:
        content = entry.text or ""
    return JSONResponse(_completion(content, entry, model, finish, len(raw)), headers=entry.headers)


def create_app(script: Script) -> FastAPI:
    app = FastAPI(title="fake OpenAI", docs_url=None, redoc_url=None)
    replayer = Replayer(script)
    app.state.replayer = replayer

    async def chat(request: Request) -> Response:
        raw_bytes = await request.body()
        raw = raw_bytes.decode("utf-8", errors="replace")
        try:
            body = json.loads(raw)
        except ValueError:
            return JSONResponse({"error": {"message": "body is not JSON"}}, status_code=400)
        if not isinstance(body, dict) or not isinstance(body.get("messages"), list):
            return JSONResponse({"error": {"message": "messages is required"}}, status_code=400)
        fmt = body.get("response_format")
        if not replayer.script.structured_output and isinstance(fmt, dict) and fmt.get("type") == "json_schema":
            replayer.log.append({"body": body, "reply": "rejected response_format"})
            return JSONResponse(
                {"error": {"message": "response_format json_schema is not supported by this server"}}, status_code=400
            )
        entry, index = replayer.take(raw)
        replayer.log.append({"body": body, "reply": index})
        if entry.delay_s:
            await asyncio.sleep(entry.delay_s)
        return answer(entry, body, raw)

    app.add_api_route("/v1/chat/completions", chat, methods=["POST"])
    app.add_api_route("/chat/completions", chat, methods=["POST"])

    @app.get("/v1/models")
    async def models() -> dict[str, Any]:
        return {"object": "list", "data": [{"id": "fake", "object": "model", "owned_by": "geonav-tests"}]}

    @app.post("/_fake/script")
    async def set_script(request: Request) -> Response:
        try:
            replayer.load(Script.model_validate_json(await request.body()))
        except ValidationError as exc:
            return JSONResponse({"error": {"message": str(exc.errors()[0])}}, status_code=422)
        return JSONResponse({"ok": True, "replies": len(replayer.script.replies)})

    @app.get("/_fake/requests")
    async def requests() -> dict[str, Any]:
        return {"requests": replayer.log}

    @app.get("/_fake/health")
    async def health() -> dict[str, str]:
        return {"status": "ok"}

    return app


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="A fake OpenAI chat-completions server replaying a script.")
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--script", type=Path, help="replies script (JSON); default: an empty script")
    args = p.parse_args(argv)
    try:
        script = load_script(args.script) if args.script else Script()
    except OSError as exc:
        print(f"fake_openai: error: cannot read {args.script}: {exc.strerror}", file=sys.stderr)  # noqa: T201 — a CLI tool
        return 2
    except ValidationError as exc:
        e = exc.errors()[0]
        print(f"fake_openai: error: bad script: {'.'.join(map(str, e['loc']))}: {e['msg']}", file=sys.stderr)  # noqa: T201 — a CLI tool
        return 2
    import uvicorn

    print(f"fake_openai listening on http://{args.host}:{args.port}/v1", flush=True)  # noqa: T201 — a CLI tool
    uvicorn.run(create_app(script), host=args.host, port=args.port, log_level="warning", access_log=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
