"""Readiness follows the episode database: a real PostgreSQL server stopped and started again.

While the server is down ``/health`` is 503 and names the store and why (what a Kubernetes
readiness probe or a compose healthcheck acts on), ``/live`` stays 200 (the process is fine; a
restart would not help), and a submission is refused with 503 rather than accepted unpersisted.
Once the server is back the same process is ready again, without a restart. The other services
are a socket that never answers: nothing here runs an episode.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from services.bench.procs import free_port
from services.orchestrator.app import create_app
from services.orchestrator.readiness import StoreReadiness
from shared.errors import Unavailable
from shared.settings import BusSettings, OrchestratorSettings
from tests.support.postgres import Cluster, throwaway_cluster, unavailable_reason
from tests.support.procs import RouterProcess

pytestmark = [pytest.mark.integration]


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    if (why := unavailable_reason()) is not None:
        pytest.skip(why)
    with throwaway_cluster() as c:
        yield c


@pytest.fixture(scope="module")
def router() -> Iterator[RouterProcess]:
    proc = RouterProcess(f"tcp/127.0.0.1:{free_port()}").start()
    yield proc
    proc.stop()


@pytest.fixture
def api(cluster: Cluster, router: RouterProcess, tmp_path) -> Iterator[TestClient]:  # type: ignore[no-untyped-def]
    hole = socket.socket()
    hole.bind(("127.0.0.1", 0))
    hole.listen(100)
    url = f"http://127.0.0.1:{hole.getsockname()[1]}"
    settings = OrchestratorSettings(
        data_dir=tmp_path,
        bus=BusSettings(endpoint=router.endpoint),
        database_url=cluster.dsn(),
        simulator_url=url,
        perception_url=url,
        memory_url=url,
        reasoner_url=url,
    )
    try:
        with TestClient(create_app(settings)) as client:
            yield client
    finally:
        hole.close()
        cluster.restart()  # whatever the test did, the next one finds the server up


def wait_health(client: TestClient, status: int) -> dict[str, object]:
    """/health until it answers ``status`` (the check asks the store at most once a second)."""
    import time

    deadline = time.monotonic() + 10
    while True:
        r = client.get("/health")
        if r.status_code == status:
            body: dict[str, object] = r.json()
            return body
        assert time.monotonic() < deadline, r.text
        time.sleep(0.2)


def test_health_is_503_with_the_reason_while_the_database_is_down(api: TestClient, cluster: Cluster) -> None:
    assert api.get("/health").status_code == 200
    cluster.stop()
    body = wait_health(api, 503)
    (reason,) = [r for r in body["reasons"] if str(r).startswith("store: ")]  # type: ignore[attr-defined]
    assert "episode database" in reason and f"port={cluster.port}" in reason
    assert api.get("/live").status_code == 200
    refused = api.post("/v1/episodes", json={"dataset_episode": "m:1:0", "max_steps": 5})
    assert refused.status_code == 503 and refused.json()["error"]["code"] == "unavailable"
    cluster.restart()
    assert wait_health(api, 200)["reasons"] == []


class _FlakyStore:
    """Just the one call the check makes, answering from a script."""

    def __init__(self) -> None:
        self.calls = 0
        self.down = False

    def schema_version(self) -> int:
        self.calls += 1
        if self.down:
            raise Unavailable("episode database host=db unreachable: connection refused")
        return 3


def test_the_check_asks_the_store_at_most_once_per_interval() -> None:
    now = [0.0]
    store = _FlakyStore()
    check = StoreReadiness(store, every_s=1.0, clock=lambda: now[0])  # type: ignore[arg-type]
    assert check() is None and store.calls == 1
    store.down = True
    assert check() is None and store.calls == 1  # within the interval: the last answer
    now[0] = 1.0
    assert check() == "episode database host=db unreachable: connection refused" and store.calls == 2
    store.down = False
    now[0] = 2.5
    assert check() is None and store.calls == 3
