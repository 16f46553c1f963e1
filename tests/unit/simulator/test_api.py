"""The simulator's HTTP API in process (no bus): endpoints, readiness, bad input."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from services.simulator.app import create_app
from shared.settings import SimulatorSettings


def wait_ready(c: TestClient, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if c.get("/health").status_code == 200:
            return
        time.sleep(0.02)
    raise TimeoutError(c.get("/health").text)


@pytest.fixture(scope="module")
def client(world_dir):
    app = create_app(SimulatorSettings(world_dir=world_dir, port=0), use_bus=False)
    with TestClient(app) as c:
        wait_ready(c)
        yield c


@pytest.fixture(scope="module")
def episode_id(client):
    return client.get("/v1/maps/synthetic_block_0/episodes").json()["items"][0]["id"]


def test_health_is_503_until_the_world_loads(tmp_path):
    settings = SimulatorSettings(world_dir=tmp_path / "absent", generate_if_missing=False, port=0)
    with TestClient(create_app(settings, use_bus=False)) as c:
        for _ in range(100):
            body = c.get("/health").json()
            if "failed" in " ".join(body["reasons"]):
                break
            time.sleep(0.02)
        r = c.get("/health")
        assert r.status_code == 503 and "does not exist" in r.json()["reasons"][0]
        r = c.get("/v1/maps")
        assert r.status_code == 503 and "could not be loaded" in r.json()["error"]["message"]
        assert c.get("/live").status_code == 200


def test_maps_episodes_priors(client):
    maps = client.get("/v1/maps").json()
    assert maps["dataset"] == "citynav" and [m["name"] for m in maps["maps"]] == [
        "synthetic_block_0",
        "synthetic_block_1",
    ]
    assert maps["maps"][0]["mpp"] == pytest.approx(0.25)
    eps = client.get("/v1/maps/synthetic_block_1/episodes", params={"split": "val_unseen", "difficulty": "hard"}).json()
    assert all(e["split"] == "val_unseen" and e["difficulty"] == "hard" for e in eps["items"])
    assert all("target" not in k for e in eps["items"] for k in e)
    page = client.get("/v1/maps/synthetic_block_0/episodes", params={"limit": 2, "offset": 1}).json()
    assert len(page["items"]) == 2 and page["total"] > 2
    priors = client.get("/v1/maps/synthetic_block_0/priors").json()
    assert priors["map_name"] == "synthetic_block_0" and len(priors["landmarks"]) >= 5
    assert {lm["category"] for lm in priors["landmarks"]} >= {"road", "building"}
    png = client.get("/v1/maps/synthetic_block_0/orthophoto")
    assert png.status_code == 200 and png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"


def test_episode_lifecycle(client, episode_id):
    r = client.post("/v1/episodes", json={"dataset_episode": episode_id, "episode_id": "life-1"})
    assert r.status_code == 201
    info = r.json()
    assert info["episode_id"] == "life-1" and info["dataset_episode"] == episode_id
    assert "target" not in str(sorted(info))  # the agent never gets the target
    assert info["start_pose"][2] - info["ground_level"] == pytest.approx(50.0)
    assert client.get("/v1/episodes/life-1").json() == info
    assert client.post("/v1/episodes", json={"dataset_episode": episode_id, "episode_id": "life-1"}).status_code == 409
    r = client.post("/v1/episodes/life-1/step", json={"action": "north"}).json()
    assert r["step"] == 1 and r["pose"][1] == pytest.approx(info["start_pose"][1] + 5.0) and not r["done"]
    assert r["frame_url"] == "/v1/episodes/life-1/frame" and r["evaluation"]["distance_to_goal"] > 0
    for fmt, magic in (("png", b"\x89PNG"), ("jpeg", b"\xff\xd8")):
        f = client.get("/v1/episodes/life-1/frame", params={"format": fmt})
        assert f.status_code == 200 and f.content[:2] == magic[:2] and f.headers["x-geonav-step"] == "1"
    assert client.get("/v1/episodes/life-1/frame", params={"format": "gif"}).status_code == 422
    m = client.get("/v1/episodes/life-1/metrics").json()
    assert m["steps"] == 1 and m["path_length"] == pytest.approx(5.0) and not m["done"] and len(m["distances"]) == 2
    assert client.post("/v1/episodes/life-1/step", json={"action": "stop"}).json()["stopped"] is True
    r = client.post("/v1/episodes/life-1/step", json={"action": "north"})
    assert r.status_code == 409 and "finished" in r.json()["error"]["message"]
    assert client.get("/v1/episodes/life-1/metrics").json()["done"] is True
    assert client.delete("/v1/episodes/life-1").status_code == 204
    assert client.get("/v1/episodes/life-1").status_code == 404


def test_step_limit_fence_and_custom_task(client):
    maps = client.get("/v1/maps").json()["maps"]
    b = maps[0]["bounds"]
    ground = maps[0]["ground_level"]
    start = [b["x_max"] - 2.0, b["y_min"] + 50.0, ground + 50.0, 0.0]
    custom = {"map_name": "synthetic_block_0", "instruction": "go east", "start_pose": start}
    r = client.post("/v1/episodes", json={"custom": custom, "max_steps": 2, "episode_id": "fence-1"})
    assert r.status_code == 201
    r = client.post("/v1/episodes/fence-1/step", json={"action": "east"}).json()
    assert r["fenced"] and r["pose"][0] == pytest.approx(b["x_max"]) and r["evaluation"]["distance_to_goal"] is None
    r = client.post("/v1/episodes/fence-1/step", json={"action": "west"}).json()
    assert r["done"] and not r["stopped"] and not r["fenced"]
    assert client.post("/v1/episodes/fence-1/step", json={"action": "west"}).status_code == 409
    assert client.get("/v1/episodes/fence-1/metrics").status_code == 409  # no target, no metrics


def test_gps_noise_is_seeded(client, episode_id):
    poses = []
    for i in range(2):
        eid = f"noise-{i}"
        client.post(
            "/v1/episodes", json={"dataset_episode": episode_id, "episode_id": eid, "gps_noise_m": 3.0, "seed": 9}
        )
        poses.append(
            [client.post(f"/v1/episodes/{eid}/step", json={"action": "east"}).json()["pose"] for _ in range(3)]
        )
    assert poses[0] == poses[1]
    m = client.get("/v1/episodes/noise-0/metrics").json()
    assert m["path_length"] == pytest.approx(15.0)  # measured on the true poses, not the noisy ones
    assert not np.allclose(np.diff(np.array(poses[0])[:, 0]), 5.0)


@pytest.mark.parametrize(
    ("body", "where"),
    [
        (
            {
                "dataset_episode": "synthetic_block_0:1:0",
                "custom": {"map_name": "x", "instruction": "i", "start_pose": [0, 0, 50, 0]},
            },
            "exactly one",
        ),
        ({"dataset_episode": "../../etc:1:0"}, "dataset_episode"),
        (
            {"custom": {"map_name": "synthetic_block_0", "instruction": "i", "start_pose": [0, 0, "nan", 0]}},
            "start_pose",
        ),
        ({"dataset_episode": "synthetic_block_0:1:0", "image_size": 10}, "image_size"),
        ({"dataset_episode": "synthetic_block_0:1:0", "extra": 1}, "extra"),
    ],
)
def test_bad_episode_requests_are_422(client, body, where):
    r = client.post("/v1/episodes", json=body)
    assert r.status_code == 422 and where in r.text


def test_custom_start_outside_the_map_is_422_with_the_reason(client):
    custom = {"map_name": "synthetic_block_0", "instruction": "i", "start_pose": [-500.0, 0.0, 60.0, 0.0]}
    r = client.post("/v1/episodes", json={"custom": custom})
    assert r.status_code == 422 and "outside the map bounds" in r.json()["error"]["message"]


def test_unknown_things_are_404(client):
    assert client.post("/v1/episodes", json={"dataset_episode": "synthetic_block_0:99999:0"}).status_code == 404
    custom = {"map_name": "nowhere", "instruction": "i", "start_pose": [0, 0, 50, 0]}
    assert client.post("/v1/episodes", json={"custom": custom}).status_code == 404
    for path in (
        "/v1/maps/nowhere/episodes",
        "/v1/maps/..%2F..%2Fetc%2Fpasswd/priors",
        "/v1/maps/%2E%2E/orthophoto",
        "/v1/maps/..%252F..%252Fetc/episodes",
        "/v1/maps/%2Fetc%2Fpasswd/orthophoto",
        "/v1/episodes/nope",
        "/v1/episodes/nope/frame",
    ):
        assert client.get(path).status_code == 404, path
    assert client.post("/v1/episodes/nope/step", json={"action": "stop"}).status_code == 404
    assert client.delete("/v1/episodes/nope").status_code == 404


def test_bad_actions_and_queries_are_422(client, episode_id):
    client.post("/v1/episodes", json={"dataset_episode": episode_id, "episode_id": "bad-1"})
    r = client.post("/v1/episodes/bad-1/step", json={"action": "fly"})
    assert r.status_code == 422 and "action" in r.json()["error"]["message"]
    assert client.post("/v1/episodes/bad-1/step", content=b"{not json").status_code == 422
    assert client.get("/v1/maps/synthetic_block_0/episodes", params={"split": "everything"}).status_code == 422
    assert client.get("/v1/maps/synthetic_block_0/episodes", params={"limit": 0}).status_code == 422


def test_metrics_endpoint_counts_steps(client):
    text = client.get("/metrics").text
    assert "sim_steps_total" in text and "sim_episodes_created_total" in text
