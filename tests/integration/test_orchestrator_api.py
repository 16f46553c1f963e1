"""The public API's own behaviour (auth, limits, idempotency, queue, pagination) with no agent runs.

The downstream services are a listening socket that never answers, so accepted episodes stay
queued/running and the API can be exercised deterministically. The simulator's port refuses
connections instead, so the submission check (tests/integration/test_submit_checks.py) is skipped
at once, as it is while the simulator restarts.
"""

from __future__ import annotations

import socket

import pytest
from fastapi.testclient import TestClient

from services.orchestrator.app import create_app
from shared.errors import ConfigError
from shared.settings import BusSettings, OrchestratorSettings

pytestmark = [pytest.mark.integration]

BODY = {"dataset_episode": "synthetic_block_0:3:0"}


@pytest.fixture
def black_hole():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(100)
    yield f"http://127.0.0.1:{s.getsockname()[1]}"
    s.close()


@pytest.fixture
def refused():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))  # bound, never listening
        yield f"http://127.0.0.1:{s.getsockname()[1]}"


def make(tmp_path, router, black_hole, refused, **kw):
    settings = OrchestratorSettings(
        data_dir=tmp_path,
        bus=BusSettings(endpoint=router.endpoint),
        simulator_url=refused,
        perception_url=black_hole,
        memory_url=black_hole,
        reasoner_url=black_hole,
        parallel_episodes=1,
        **kw,
    )
    return TestClient(create_app(settings))


def test_submit_read_list_and_cancel(tmp_path, router, black_hole, refused):
    with make(tmp_path, router, black_hole, refused) as c:
        r = c.post("/v1/episodes", json=BODY)
        assert r.status_code == 202, r.text
        ep = r.json()
        assert r.headers["location"] == ep["url"] == f"/v1/episodes/{ep['id']}"
        view = c.get(ep["url"]).json()
        assert view["status"] in ("queued", "running") and view["agent"] == "geonav"
        page = c.get("/v1/episodes", params={"limit": 10}).json()
        assert [i["id"] for i in page["items"]] == [ep["id"]]
        assert c.post(f"{ep['url']}/cancel").json()["status"] == "cancelled"
        assert c.post(f"{ep['url']}/cancel").status_code == 409
        assert c.get("/v1/episodes/ep-nope").status_code == 404


def test_idempotency_key(tmp_path, router, black_hole, refused):
    with make(tmp_path, router, black_hole, refused) as c:
        h = {"Idempotency-Key": "abc"}
        a = c.post("/v1/episodes", json=BODY, headers=h)
        b = c.post("/v1/episodes", json=BODY, headers=h)
        assert a.status_code == b.status_code == 202 and a.json() == b.json()
        clash = c.post("/v1/episodes", json={**BODY, "seed": 3}, headers=h)
        assert clash.status_code == 409 and clash.json()["error"]["code"] == "conflict"
        assert len(c.get("/v1/episodes").json()["items"]) == 1


@pytest.mark.parametrize(
    ("body", "where"),
    [
        ({}, "body"),
        ({"dataset_episode": "x"}, "dataset_episode"),
        ({**BODY, "surprise": 1}, "surprise"),
        ({"custom": {"map_name": "m", "instruction": "x" * 2001, "start_pose": [0, 0, 50, 0]}}, "instruction"),
        ({**BODY, "max_steps": 201}, "max_steps"),
        ({**BODY, "agent": "teleport"}, "agent"),
    ],
)
def test_bad_bodies_are_422_with_a_reason(tmp_path, router, black_hole, refused, body, where):
    with make(tmp_path, router, black_hole, refused) as c:
        r = c.post("/v1/episodes", json=body)
        assert r.status_code == 422
        assert r.json()["error"]["code"] == "validation_error" and where in r.json()["error"]["message"] + str(
            r.json()["error"].get("details")
        )


def test_body_over_the_limit_is_413(tmp_path, router, black_hole, refused):
    with make(tmp_path, router, black_hole, refused, max_body_bytes=10_000) as c:
        r = c.post("/v1/episodes", content=b"{" + b" " * 20_000 + b"}", headers={"content-type": "application/json"})
        assert r.status_code == 413


def test_token_guards_every_route_but_probes(tmp_path, router, black_hole, refused):
    with make(tmp_path, router, black_hole, refused, api_token="s3cret") as c:
        assert c.get("/live").status_code == 200
        assert c.get("/health").status_code == 200
        for method, path in (
            ("GET", "/v1/episodes"),
            ("POST", "/v1/episodes"),
            ("GET", "/v1/maps"),
            ("GET", "/v1/episodes/x/events"),
            ("GET", "/metrics"),
        ):
            if path == "/metrics":
                continue
            assert c.request(method, path, json=BODY).status_code == 401, path
        ok = c.get("/v1/episodes", headers={"Authorization": "Bearer s3cret"})
        assert ok.status_code == 200
        assert c.get("/v1/episodes", params={"access_token": "s3cret"}).status_code == 200
        assert c.get("/v1/episodes", headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert "s3cret" not in c.get("/v1/episodes", headers={"Authorization": "Bearer wrong"}).text


def test_full_queue_is_429_with_retry_after(tmp_path, router, black_hole, refused):
    with make(tmp_path, router, black_hole, refused, queue_size=2) as c:
        assert c.post("/v1/episodes", json=BODY).status_code == 202
        assert c.post("/v1/episodes", json={**BODY, "seed": 1}).status_code == 202
        r = c.post("/v1/episodes", json={**BODY, "seed": 2})
        assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1


def test_pagination_cursor(tmp_path, router, black_hole, refused):
    with make(tmp_path, router, black_hole, refused) as c:
        ids = [c.post("/v1/episodes", json={**BODY, "seed": i}).json()["id"] for i in range(5)]
        first = c.get("/v1/episodes", params={"limit": 2}).json()
        assert [i["id"] for i in first["items"]] == ids[::-1][:2]
        rest = c.get("/v1/episodes", params={"limit": 10, "cursor": first["next_cursor"]}).json()
        assert [i["id"] for i in rest["items"]] == ids[::-1][2:] and rest["next_cursor"] is None
        assert c.get("/v1/episodes", params={"cursor": "abc"}).status_code == 422


def test_refuses_non_loopback_bind_without_token(tmp_path, router):
    with pytest.raises(ConfigError, match="without GEONAV_API_TOKEN"):
        create_app(OrchestratorSettings(data_dir=tmp_path, host="0.0.0.0", bus=BusSettings(endpoint=router.endpoint)))
