"""The chat requests the ``llm`` backend sends are ones vLLM's OpenAI-compatible server accepts.

The accepted shape is vLLM's own request model, ``vllm/entrypoints/openai/protocol.py``
(``ChatCompletionRequest``, ``ResponseFormat``, ``JsonSchemaResponseFormat``, whose ``schema`` key is
an alias) and the OpenAI chat content parts it takes (``text``, ``image_url`` with a ``data:`` URL),
encoded below as pydantic models. vLLM itself allows extra keys; these models forbid them, so a
misspelt field fails here instead of being ignored there. The schema in ``response_format`` must
also compile with xgrammar, vLLM's default structured-output backend. The bodies are captured from
the real backend (parse, plan, decision with both images, op chain) through a mock transport.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import httpx
import pytest
import yaml
from pydantic import BaseModel, ConfigDict, Field

from services.reasoner.app import create_app
from shared.settings import ReasonerSettings
from tests.unit.reasoner.helpers import BOUNDS, LANDMARKS

REPO = Path(__file__).resolve().parents[2]
TEXT = "The white car parked north of the One Stop building"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ImageUrl(_Strict):
    url: Annotated[str, Field(pattern=r"^data:image/(png|jpeg);base64,[A-Za-z0-9+/=]+$")]
    detail: Literal["auto", "low", "high"] | None = None


class ImagePart(_Strict):
    type: Literal["image_url"]
    image_url: ImageUrl


class TextPart(_Strict):
    type: Literal["text"]
    text: str


class Message(_Strict):
    role: Literal["system", "user", "assistant"]
    content: str | list[TextPart | ImagePart]


class JsonSchemaResponseFormat(_Strict):  # vLLM: name, description, schema (alias of json_schema), strict
    name: Annotated[str, Field(pattern=r"^[a-zA-Z0-9_-]{1,64}$")]
    description: str | None = None
    json_schema: dict[str, Any] = Field(alias="schema")
    strict: bool | None = None


class ResponseFormat(_Strict):
    type: Literal["text", "json_object", "json_schema"]
    json_schema: JsonSchemaResponseFormat | None = None


class ChatCompletionRequest(_Strict):
    model: str
    messages: Annotated[list[Message], Field(min_length=1)]
    max_tokens: Annotated[int, Field(ge=1)] | None = None
    max_completion_tokens: Annotated[int, Field(ge=1)] | None = None
    temperature: Annotated[float, Field(ge=0.0, le=2.0)] | None = None
    response_format: ResponseFormat | None = None


REPLIES = {
    "decide": {"reasoning": "north", "actions": ["north"], "waypoint": None, "stage_done": False},
    "plan": {
        "reasoning": "r",
        "summary": "s",
        "sub_goals": [
            {"goal": "Navigate to One Stop", "desired_state": "", "strategy": "Navigate", "landmark": "One Stop"},
            {"goal": "Localize the car", "desired_state": "", "strategy": "Localize", "landmark": None},
        ],
    },
    "opchain": {"reasoning": "r", "chain": [{"method": "filter_by_class", "args": ["car"]}]},
    "parse": {
        "reasoning": "r",
        "target_class": "car",
        "target_colors": ["white"],
        "landmarks": ["One Stop"],
        "primary_landmark": "One Stop",
        "surroundings": [],
        "relations": [],
    },
}


def vllm_reply(request: httpx.Request, sent: list[dict[str, Any]]) -> httpx.Response:
    body = json.loads(request.content)
    sent.append(body)
    name = body["response_format"]["json_schema"]["name"]
    return httpx.Response(
        200,
        json={  # vLLM's ChatCompletionResponse, as the client reads it
            "id": "chatcmpl-1",
            "object": "chat.completion",
            "created": 0,
            "model": body["model"],
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": json.dumps(REPLIES[name])},
                    "finish_reason": "stop",
                }
            ],
            "usage": {"prompt_tokens": 10, "completion_tokens": 5, "total_tokens": 15},
        },
    )


@pytest.fixture(scope="module")
def sent() -> list[dict[str, Any]]:
    import asyncio

    bodies: list[dict[str, Any]] = []
    settings = ReasonerSettings(
        semantic_classes=False,
        backend="llm",
        llm_base_url="http://vllm:8000/v1",
        llm_model="geonav-reasoner",
    )
    transport = httpx.MockTransport(lambda r: vllm_reply(r, bodies))
    app = create_app(settings, llm_transport=transport, use_bus=False)
    png = base64.b64encode(b"\x89PNG\r\n\x1a\n fake").decode()
    jpg = base64.b64encode(b"\xff\xd8\xff fake").decode()
    names = [lm.name for lm in LANDMARKS]
    decision = {
        "episode_id": "ep-vllm",
        "step": 0,
        "stage": "Navigate",
        "sub_goal": {"goal": "Navigate to One Stop", "strategy": "Navigate", "landmark": "One Stop"},
        "instruction": TEXT,
        "landmarks": [lm.json_dict() for lm in LANDMARKS],
        "map_bounds": BOUNDS.json_dict(),
        "pose": [30.0, 30.0, 55.0, math.pi / 2],
        "ground_level": 5.0,
        "rationale": {"distance_m": 240.0},
        "scm_png_b64": png,
        "camera_jpeg_b64": jpg,
    }

    async def main() -> None:
        async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c:
            for path, body in [
                ("/v1/parse", {"instruction": TEXT, "landmarks": names}),
                ("/v1/plan", {"instruction": TEXT, "landmarks": [lm.json_dict() for lm in LANDMARKS]}),
                ("/v1/decide", decision),
                ("/v1/opchain", {"instruction": TEXT, "landmarks": names}),
            ]:
                r = await c.post(path, json=body)
                assert r.status_code == 200, (path, r.text)

    asyncio.run(main())
    return bodies


def test_every_endpoint_asked_the_engine(sent):
    assert sorted(b["response_format"]["json_schema"]["name"] for b in sent) == sorted(REPLIES)


def test_the_bodies_validate_against_vllms_chat_completion_request(sent):
    for body in sent:
        req = ChatCompletionRequest.model_validate(body)
        assert req.model == "geonav-reasoner"
        assert req.max_tokens is not None and req.max_tokens == ReasonerSettings().llm_max_tokens
        fmt = req.response_format
        assert fmt is not None and fmt.type == "json_schema" and fmt.json_schema is not None
        assert fmt.json_schema.strict is True


def test_the_decision_carries_both_images_as_data_urls(sent):
    (decide,) = [b for b in sent if b["response_format"]["json_schema"]["name"] == "decide"]
    parts = ChatCompletionRequest.model_validate(decide).messages[-1].content
    assert isinstance(parts, list)
    urls = [p.image_url.url for p in parts if isinstance(p, ImagePart)]
    assert [u.split(";")[0] for u in urls] == ["data:image/png", "data:image/jpeg"]


def test_the_schemas_compile_with_xgrammar_vllms_default_backend(sent):
    import xgrammar as xgr

    for body in sent:
        schema = body["response_format"]["json_schema"]["schema"]
        xgr.Grammar.from_json_schema(json.dumps(schema), strict_mode=True)


@pytest.mark.parametrize("where", ["compose", "k8s"])
def test_the_requests_fit_what_the_deployed_engine_allows(sent, where):
    if where == "compose":
        args = yaml.safe_load((REPO / "deploy" / "compose.yaml").read_text())["services"]["vllm"]["command"]
    else:
        docs = yaml.safe_load_all((REPO / "deploy" / "k8s" / "vllm" / "vllm.yaml").read_text())
        (d,) = [o for o in docs if o and o["kind"] == "Deployment"]
        args = d["spec"]["template"]["spec"]["containers"][0]["args"]
    flags = dict(a.removeprefix("--").split("=", 1) for a in args)
    images = json.loads(flags["limit-mm-per-prompt"])["image"]
    for body in sent:
        assert body["max_tokens"] < int(flags["max-model-len"])
        parts = [p for m in body["messages"] if isinstance(m["content"], list) for p in m["content"]]
        assert sum(p["type"] == "image_url" for p in parts) <= images
