"""The HTTP API (in-process, no bus) and the MemoryClient against it."""

from __future__ import annotations

import httpx
import pytest
from fastapi.testclient import TestClient

from services.memory.app import create_app
from services.memory.scm.layers import unpack_explored
from services.memory.toyscene import batch, lawnmower, toy_city
from shared.clients.memory import MemoryClient
from shared.errors import Conflict, InvalidInput, NotFound
from shared.schemas import Operation, QueryRequest, ScmLayers
from shared.schemas.memory import MemoryEpisodeInit
from shared.settings import MemorySettings

SCENE = toy_city(4, lots=2, n_rows=2, per_row=6)
POSES = lawnmower(SCENE, stride=60.0)
INIT = MemoryEpisodeInit(priors=SCENE.priors)
CHAIN = [
    {"method": "get_geonode_by_name", "args": ["Lot A Parking"]},
    {"method": "get_child_nodes", "kwargs": {"relation_type": "contains"}},
    {"method": "filter_by_class", "args": ["vehicle"]},
]


def post_batch(c: TestClient, step: int, episode: str = "e1") -> httpx.Response:
    body = batch(episode, step, SCENE.objects, POSES[step]).to_bytes()
    return c.post(f"/v1/episodes/{episode}/detections", content=body, headers={"content-type": "application/json"})


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(MemorySettings(data_dir=tmp_path), use_bus=False)) as c:
        yield c


def test_episode_lifecycle(client):
    assert client.get("/health").status_code == 200
    r = client.post("/v1/episodes/e1", json=INIT.json_dict())
    assert r.status_code == 201 and r.json()["created"] is True
    assert client.post("/v1/episodes/e1", json=INIT.json_dict()).status_code == 200
    other = MemoryEpisodeInit(priors=SCENE.priors, scm_enabled=False)
    assert client.post("/v1/episodes/e1", json=other.json_dict()).status_code == 409
    assert client.get("/v1/episodes").json() == ["e1"]
    for step in range(3):
        assert post_batch(client, step).json()["step"] == step
    summary = client.get("/v1/episodes/e1/summary").json()
    assert summary["last_applied_step"] == 2 and summary["nodes_per_layer"]["landmark"] == len(SCENE.priors.landmarks)
    assert client.delete("/v1/episodes/e1").status_code == 204
    assert client.get("/v1/episodes/e1/summary").status_code == 404


def test_detections_out_of_order_and_duplicates(client):
    client.post("/v1/episodes/e1", json=INIT.json_dict())
    r = post_batch(client, 1)
    assert r.status_code == 202 and r.json()["buffered"] is True
    assert post_batch(client, 0).status_code == 200
    assert client.get("/v1/episodes/e1/summary").json()["next_step"] == 2
    r = post_batch(client, 0)
    assert r.status_code == 200 and r.json()["duplicate"] is True
    body = batch("e2", 0, SCENE.objects, POSES[0]).to_bytes()
    r = client.post("/v1/episodes/e1/detections", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and "path names" in r.json()["error"]["message"]
    assert post_batch(client, 0, "unknown").status_code == 404


def test_reads(client):
    client.post("/v1/episodes/e1", json=INIT.json_dict())
    for step in range(2):
        post_batch(client, step)
    r = client.get("/v1/episodes/e1/scm.png", params={"size": 512})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png" and r.content[:4] == b"\x89PNG"
    assert client.get("/v1/episodes/e1/scm.png", params={"size": 10}).status_code == 422
    assert client.get("/v1/episodes/e1/scm.png", params={"window": 150}).status_code == 200
    layers = ScmLayers.model_validate(client.get("/v1/episodes/e1/scm", params={"cell_m": 4}).json())
    assert layers.cell_m == 4 and unpack_explored(layers).any()
    hsg = client.get("/v1/episodes/e1/hsg", params={"polygons": True}).json()
    assert hsg["nodes"][0]["id"] == "block" and hsg["nodes"][-1]["polygon"]
    assert hsg["counts"]["object"] == len([n for n in hsg["nodes"] if n["layer"] == "object"])


def test_query_and_its_errors(client):
    client.post("/v1/episodes/e1", json=INIT.json_dict())
    post_batch(client, 0)
    r = client.post("/v1/episodes/e1/query", json={"chain": CHAIN})
    assert r.status_code == 200 and r.json()["found"] and "Query completed" not in r.text
    bad = [CHAIN[0], {"method": "filter_by_class", "args": ["spaceship"]}]
    r = client.post("/v1/episodes/e1/query", json={"chain": bad})
    assert r.status_code == 422 and r.json()["error"]["message"].startswith("chain step 1:")
    assert r.json()["error"]["details"]["step"] == 1
    r = client.post("/v1/episodes/e1/query", json={"chain": [CHAIN[0], {"method": "__class__", "args": []}]})
    assert r.status_code == 422 and "chain.1.method" in r.json()["error"]["message"]
    r = client.post("/v1/episodes/e1/query", json={"chain": [{"method": "get_child_nodes", "args": ["x", "y"]}]})
    assert r.status_code == 422 and "step 0" in r.json()["error"]["message"]


def test_a_query_answers_the_trace_only_when_asked(client):
    client.post("/v1/episodes/e1", json=INIT.json_dict())
    post_batch(client, 0)
    full = client.post("/v1/episodes/e1/query", params={"trace": "true"}, json={"chain": CHAIN}).json()
    compact = client.post("/v1/episodes/e1/query", json={"chain": CHAIN}).json()
    assert "Query completed" in full["trace_text"] and len(full["trace"]) == len(CHAIN)
    assert "trace" not in compact and "trace_text" not in compact
    assert compact == {k: v for k, v in full.items() if k not in ("trace", "trace_text")}
    assert client.post("/v1/episodes/e1/query", params={"trace": "false"}, json={"chain": CHAIN}).json() == compact


def test_ablation_flags(client):
    client.post("/v1/episodes/e1", json=MemoryEpisodeInit(priors=SCENE.priors, hsg_enabled=False).json_dict())
    assert client.post("/v1/episodes/e1/query", json={"chain": CHAIN}).status_code == 409
    client.post("/v1/episodes/e2", json=MemoryEpisodeInit(priors=SCENE.priors, scm_enabled=False).json_dict())
    assert client.get("/v1/episodes/e2/scm.png").status_code == 409
    assert client.get("/v1/episodes/e2/scm").status_code == 409


def test_metrics_count_batches(client):
    client.post("/v1/episodes/e1", json=INIT.json_dict())
    post_batch(client, 0)
    text = client.get("/metrics").text
    assert 'memory_batches_total{outcome="applied"} 1.0' in text


@pytest.mark.anyio
async def test_the_client_covers_every_endpoint(tmp_path):
    app = create_app(MemorySettings(data_dir=tmp_path), use_bus=False)
    async with app.router.lifespan_context(app):
        mc = MemoryClient("http://memory", transport=httpx.ASGITransport(app=app))
        try:
            assert (await mc.init_episode("e1", INIT)).created
            ack = await mc.apply_detections(batch("e1", 0, SCENE.objects, POSES[0]))
            assert ack.step == 0 and not ack.duplicate
            assert await mc.list_episodes() == ["e1"]
            assert (await mc.summary("e1")).last_applied_step == 0
            assert (await mc.scm_png("e1", size=256, window_m=120)).startswith(b"\x89PNG")
            layers = await mc.scm_layers("e1", cell_m=2)
            assert unpack_explored(layers).shape == (layers.height, layers.width)
            view = await mc.hsg("e1", polygons=True, embeddings=True)
            assert any(n.embedding for n in view.nodes)
            res = await mc.query("e1", QueryRequest.model_validate({"chain": CHAIN}))
            assert res.found and res.trace == [] and res.trace_text == ""
            traced = await mc.query("e1", QueryRequest.model_validate({"chain": CHAIN}), trace=True)
            assert len(traced.trace) == len(CHAIN) and traced.model_copy(update={"trace": [], "trace_text": ""}) == res
            res2 = await mc.query_chain("e1", [Operation.model_validate(op) for op in CHAIN], relax=False, trace=True)
            assert res2.node_id == res.node_id and res2.trace_text
            with pytest.raises(InvalidInput):
                await mc.query("e1", QueryRequest.model_validate({"chain": [{"method": "nearest_to", "args": []}]}))
            with pytest.raises(Conflict):
                await mc.init_episode("e1", MemoryEpisodeInit(priors=SCENE.priors, first_step=3))
            await mc.delete_episode("e1")
            with pytest.raises(NotFound):
                await mc.summary("e1")
        finally:
            await mc.aclose()


class _NoBus:
    """The orchestrator's backends subscribe to acks at construction; this test sends none."""

    def subscribe(self, *_: object, **__: object) -> object:
        return object()


@pytest.mark.anyio
async def test_the_orchestrator_backends_ask_for_the_trace_only_when_they_show_it(tmp_path):
    from services.orchestrator.backends import Backends
    from shared.clients.base import ServiceClient
    from shared.settings import OrchestratorSettings

    app = create_app(MemorySettings(data_dir=tmp_path), use_bus=False)
    async with app.router.lifespan_context(app):
        backends = Backends(OrchestratorSettings(), _NoBus())  # type: ignore[arg-type]
        await backends.memory.aclose()
        backends.memory = ServiceClient("http://memory", transport=httpx.ASGITransport(app=app))
        try:
            mc = MemoryClient("http://memory", transport=httpx.ASGITransport(app=app))
            await mc.init_episode("e1", INIT)
            await mc.apply_detections(batch("e1", 0, SCENE.objects, POSES[0]))
            await mc.aclose()
            request = QueryRequest.model_validate({"chain": CHAIN})
            compact = await backends.query("e1", request)
            traced = await backends.query("e1", request, trace=True)
            assert compact.found and compact.trace_text == "" and "Query completed" in traced.trace_text
            assert traced.model_copy(update={"trace": [], "trace_text": ""}) == compact
        finally:
            await backends.close()
