"""The fake OpenAI server's script semantics (in-process; the integration tests run it as a process)."""

from __future__ import annotations

import json
from typing import Any

import httpx
import pytest

from services.reasoner.tools.fake_openai import Script, create_app, main

pytestmark = pytest.mark.anyio
CHAT = {"model": "m", "messages": [{"role": "user", "content": "Navigate please"}]}


def client(script: dict[str, Any]) -> httpx.AsyncClient:
    app = create_app(Script.model_validate(script))
    return httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://fake")


async def test_replies_in_order_then_exhausted():
    script = {"replies": [{"kind": "json", "content": {"a": 1}}, {"kind": "text", "text": "oops"}]}
    async with client(script) as c:
        r1 = (await c.post("/v1/chat/completions", json=CHAT)).json()
        assert json.loads(r1["choices"][0]["message"]["content"]) == {"a": 1}
        assert r1["usage"]["prompt_tokens"] > 0 and r1["choices"][0]["finish_reason"] == "stop"
        r2 = (await c.post("/chat/completions", json=CHAT)).json()
        assert r2["choices"][0]["message"]["content"] == "oops"
        r3 = await c.post("/v1/chat/completions", json=CHAT)
        assert r3.status_code == 503
        log = (await c.get("/_fake/requests")).json()["requests"]
        assert [e["reply"] for e in log] == [0, 1, None] and log[0]["body"]["model"] == "m"


async def test_status_truncated_long_match_and_times():
    script = {
        "replies": [
            {"kind": "status", "status": 429, "headers": {"Retry-After": "3"}},
            {"kind": "truncated", "content": {"reasoning": "abcdefgh", "actions": ["north"]}},
            {"kind": "long", "chars": 5000, "usage": {"prompt_tokens": 7, "completion_tokens": 9}},
            {"kind": "json", "content": {"ok": True}, "match": "Search", "times": -1},
        ]
    }
    async with client(script) as c:
        r = await c.post("/v1/chat/completions", json=CHAT)
        assert r.status_code == 429 and r.headers["retry-after"] == "3"
        r = (await c.post("/v1/chat/completions", json=CHAT)).json()
        assert r["choices"][0]["finish_reason"] == "length"
        with pytest.raises(ValueError):
            json.loads(r["choices"][0]["message"]["content"])
        r = (await c.post("/v1/chat/completions", json=CHAT)).json()
        assert len(r["choices"][0]["message"]["content"]) > 5000 and r["usage"]["completion_tokens"] == 9
        search = {**CHAT, "messages": [{"role": "user", "content": "Search now"}]}
        for _ in range(3):
            assert (await c.post("/v1/chat/completions", json=search)).json()["choices"][0]["message"]["content"]
        assert (await c.post("/v1/chat/completions", json=CHAT)).status_code == 503  # no match left for it


async def test_structured_output_can_be_refused_and_script_replaced():
    async with client({"structured_output": False, "replies": [{"kind": "json", "content": {}}]}) as c:
        r = await c.post("/v1/chat/completions", json={**CHAT, "response_format": {"type": "json_schema"}})
        assert r.status_code == 400 and "response_format" in r.text
        assert (await c.post("/v1/chat/completions", json=CHAT)).status_code == 200
        r = await c.post("/_fake/script", json={"replies": [{"kind": "text", "text": "new"}]})
        assert r.status_code == 200 and (await c.get("/_fake/requests")).json()["requests"] == []
        r = await c.post("/_fake/script", json={"replies": [{"kind": "nope"}]})
        assert r.status_code == 422
        assert (await c.get("/v1/models")).json()["data"][0]["id"] == "fake"


def test_bad_script_file_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "s.json"
    bad.write_text('{"replies": [{"kind": "teleport"}]}')
    assert main(["--port", "1", "--script", str(bad)]) == 2
    assert capsys.readouterr().err.startswith("fake_openai: error: bad script")
    assert main(["--port", "1", "--script", str(tmp_path / "missing.json")]) == 2
