"""The hf backend on a tiny random LLaVA built in code: constrained replies, batching, health, bad input.

The model (tests/support/tiny_vlm.py) is saved with ``save_pretrained`` into a tmp dir once per
module and loaded through the service's own path (``AutoProcessor`` + ``AutoModelForImageTextToText``).
Its weights are random: every reply is valid only because decoding is constrained by the schema.
"""

from __future__ import annotations

import asyncio
import base64
import io
import math
import os
from pathlib import Path
from typing import Any

import httpx
import pytest

from services.reasoner.app import create_app
from services.reasoner.hf.grammar import Limits, decoding_schema
from services.reasoner.hf.model import HfModelError, inspect_model_dir, load_model
from services.reasoner.llm.replies import ChainReply, DecisionReply, ParseReply, PlanReply, parse_reply
from shared.schemas import Action, Decision
from shared.settings import ReasonerSettings
from tests.support.tiny_vlm import build_tiny_vlm
from tests.unit.reasoner.helpers import BOUNDS, LANDMARKS

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

pytestmark = [pytest.mark.anyio]

ACTIONS = {a.value for a in Action}
TEXT = "The white car parked north of the One Stop building"
LIMITS = Limits(max_text=24, max_items=4, number_range=(0, 400))


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tiny_vlm(tmp_path_factory.mktemp("tiny-vlm") / "model")


@pytest.fixture(scope="module")
def engine(model_dir: Path):
    from services.reasoner.hf.engine import HfEngine

    return HfEngine(load_model(inspect_model_dir(str(model_dir)), "cpu", "auto"), max_new_tokens=160, temperature=0)


def png_b64(w: int = 64, h: int = 48) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (w, h), (30, 140, 60)).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def hf_settings(model_dir: Path, **kw: Any) -> ReasonerSettings:
    base: dict[str, Any] = {
        "semantic_classes": False,
        "backend": "hf",
        "hf_model_dir": str(model_dir),
        "hf_max_text_chars": 24,
        "hf_max_items": 4,
        "hf_max_new_tokens": 160,
        "hf_threads": 1,
    }
    return ReasonerSettings(**{**base, **kw})


def decision_body(**kw: Any) -> dict[str, Any]:
    return {
        "episode_id": "ep-hf",
        "step": 0,
        "stage": "Navigate",
        "sub_goal": {"goal": "Navigate to One Stop", "strategy": "Navigate", "landmark": "One Stop"},
        "instruction": TEXT,
        "landmarks": [lm.json_dict() for lm in LANDMARKS],
        "map_bounds": BOUNDS.json_dict(),
        "pose": [30.0, 30.0, 55.0, math.pi / 2],
        "ground_level": 5.0,
        "rationale": {"distance_m": 240.0, "bearing_deg": 45.0, "compass": "northeast"},
        "scm_png_b64": png_b64(),
        **kw,
    }


async def wait_health(c: httpx.AsyncClient, status: int, timeout: float = 60.0) -> httpx.Response:
    deadline = asyncio.get_running_loop().time() + timeout
    while True:
        r = await c.get("/health")
        if r.status_code == status or asyncio.get_running_loop().time() > deadline:
            return r
        await asyncio.sleep(0.05)


# --- the decoding schema ------------------------------------------------------------------------


def _walk(node: Any) -> list[dict[str, Any]]:
    if isinstance(node, list):
        return [n for x in node for n in _walk(x)]
    if not isinstance(node, dict):
        return []
    return [node, *(n for v in node.values() for n in _walk(v))]


@pytest.mark.parametrize("reply", [DecisionReply, PlanReply, ChainReply, ParseReply])
def test_decoding_schema_is_finite(reply):
    nodes = _walk(decoding_schema(reply, LIMITS))
    assert not any("$ref" in n for n in nodes)
    for n in nodes:
        if n.get("type") == "string" and "enum" not in n:
            assert n["pattern"].endswith(",24}$") or n["pattern"].endswith("}$"), n
        if n.get("type") == "array":
            assert n["maxItems"] <= 4 or n.get("minItems") == n["maxItems"], n
        assert n.get("type") != "number", n
        if n.get("type") == "integer":
            assert (n["minimum"], n["maximum"]) == (0, 400)
        if n.get("type") == "object":
            assert n["additionalProperties"] is False and set(n["required"]) == set(n["properties"])


# --- the engine on random weights -----------------------------------------------------------------


@pytest.mark.parametrize("reply", [DecisionReply, PlanReply, ChainReply, ParseReply])
def test_random_weights_give_schema_valid_replies_under_the_grammar(engine, reply):
    messages = [
        {"role": "system", "content": "Answer with JSON."},
        {
            "role": "user",
            "content": [
                {"type": "text", "text": TEXT},
                {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{png_b64()}"}},
            ],
        },
    ]
    [result] = engine.generate([engine.render(messages, decoding_schema(reply, LIMITS))], max_new_tokens=600)
    assert result.finish == "stop", result
    value = parse_reply(result.text, reply, 32_000)
    if isinstance(value, DecisionReply):
        assert set(value.actions) <= ACTIONS
        if value.waypoint is not None:
            assert all(0 <= v <= 400 for v in value.waypoint)


def test_without_the_grammar_random_weights_give_no_json(engine):
    [result] = engine.generate([engine.render([{"role": "user", "content": TEXT}], None)], max_new_tokens=24)
    with pytest.raises(ValueError):
        parse_reply(result.text, DecisionReply, 32_000)


def test_a_batch_gives_one_valid_reply_per_row(engine):
    schema = decoding_schema(DecisionReply, LIMITS)
    jobs = [engine.render([{"role": "user", "content": f"{TEXT} {'x' * i}"}], schema) for i in range(3)]
    jobs.append(engine.render([{"role": "user", "content": TEXT}], decoding_schema(ChainReply, LIMITS)))
    results = engine.generate(jobs)
    assert [r.batch_size for r in results] == [4] * 4
    for r in results[:3]:
        assert set(parse_reply(r.text, DecisionReply, 32_000).actions) <= ACTIONS  # type: ignore[attr-defined]
    parse_reply(results[3].text, ChainReply, 32_000)
    assert len({r.prompt_tokens for r in results[:3]}) == 3  # left padding is not counted


# --- the service ----------------------------------------------------------------------------------


async def test_health_is_503_until_warm_then_decisions_come_from_the_model(model_dir):
    app = create_app(hf_settings(model_dir), use_bus=False)
    async with (
        app.router.lifespan_context(app),
        httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c,
    ):
        first = await c.get("/health")
        assert first.status_code == 503 and "backend: loading" in first.json()["reasons"][0]
        assert (await wait_health(c, 200)).status_code == 200
        r = await c.post("/v1/decide", json=decision_body())
        assert r.status_code == 200, r.text
        d = Decision.model_validate(r.json())
        assert d.backend == "hf" and d.fallback is None, d
        assert {a.value for a in d.actions} <= ACTIONS
        if d.waypoint is not None:
            assert BOUNDS.to_bounds().contains(*d.waypoint)
        assert d.usage.calls == 1 and d.usage.prompt_tokens > 0 and d.usage.completion_tokens > 0
        status = (await c.get("/v1/backends")).json()["hf"]
        assert status["state"] == "ready" and status["device"] == "cpu" and status["model_type"] == "llava"
        metrics = (await c.get("/metrics")).text
    assert 'reasoner_decision_seconds_count{backend="hf",stage="Navigate"} 1.0' in metrics
    assert 'reasoner_llm_tokens_total{kind="completion"}' in metrics
    assert 'reasoner_llm_calls_total{outcome="ok"} 1.0' in metrics


async def test_concurrent_episodes_share_a_batch(model_dir):
    app = create_app(hf_settings(model_dir, hf_batch_wait_ms=300), use_bus=False)
    async with (
        app.router.lifespan_context(app),
        httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r", timeout=60) as c,
    ):
        await wait_health(c, 200)
        rs = await asyncio.gather(*(c.post("/v1/decide", json=decision_body(episode_id=f"ep-{i}")) for i in range(4)))
        metrics = (await c.get("/metrics")).text
    ds = [Decision.model_validate(r.json()) for r in rs]
    assert all(d.backend == "hf" for d in ds), [d.fallback for d in ds]
    # the warm-up ran alone; the four decisions in one batch
    assert "reasoner_hf_batch_size_count 1.0" in metrics and "reasoner_hf_batch_size_sum 4.0" in metrics


@pytest.mark.parametrize(
    ("body", "settings_kw", "why"),
    [
        ({"scm_png_b64": base64.b64encode(b"not an image").decode()}, {}, "image rejected"),
        ({}, {"hf_max_new_tokens": 8}, "max tokens"),
    ],
    ids=["rejected-image", "max-tokens"],
)
async def test_bad_input_falls_back_to_the_offline_policy(model_dir, body, settings_kw, why):
    app = create_app(hf_settings(model_dir, **settings_kw), use_bus=False)
    async with (
        app.router.lifespan_context(app),
        httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c,
    ):
        await wait_health(c, 200)
        r = await c.post("/v1/decide", json=decision_body(**body))
    d = Decision.model_validate(r.json())
    assert d.backend == "offline" and d.fallback is not None and why in d.fallback, d.fallback
    assert d.actions and {a.value for a in d.actions} <= ACTIONS


async def test_cuda_required_and_absent_is_a_health_reason(model_dir):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    app = create_app(hf_settings(model_dir, hf_device="cuda"), use_bus=False)
    async with (
        app.router.lifespan_context(app),
        httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c,
    ):
        r = await wait_health(c, -1, timeout=5.0)  # stays 503
        d = Decision.model_validate((await c.post("/v1/decide", json=decision_body())).json())
    assert r.status_code == 503 and "CUDA required (GEONAV_REASONER_HF_DEVICE=cuda)" in r.json()["reasons"][0]
    assert d.backend == "offline" and "CUDA required" in (d.fallback or "")


@pytest.mark.parametrize(
    ("broken", "message"),
    [
        ("missing", "does not exist"),
        ("wrong_architecture", "'bert' is not an image-text-to-text architecture"),
        ("no_chat_template", "has no chat template"),
    ],
)
async def test_bad_model_directories_are_clear_start_up_errors(tmp_path, broken, message):
    path = tmp_path / "model"
    if broken != "missing":
        build_tiny_vlm(path, broken=broken)
    with pytest.raises(HfModelError, match=message):
        inspect_model_dir(str(path))
    app = create_app(hf_settings(path), use_bus=False)
    with pytest.raises(HfModelError, match=message):
        async with app.router.lifespan_context(app):
            pass


async def test_hf_named_per_request_with_a_bad_directory_falls_back(tmp_path):
    s = ReasonerSettings(semantic_classes=False, hf_model_dir=str(tmp_path / "nope"))
    app = create_app(s, use_bus=False)  # default backend offline: starts fine
    async with (
        app.router.lifespan_context(app),
        httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://r") as c,
    ):
        assert (await c.get("/health")).status_code == 200
        r = await c.post("/v1/decide", json=decision_body(backend="hf"))
    d = Decision.model_validate(r.json())
    assert d.backend == "offline" and "does not exist" in (d.fallback or "")
