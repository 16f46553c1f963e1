"""HTTP hardening on a real `geonav up` stack: auth on every protected route, body limits, traversal, CORS.

The protected routes are not hand-listed: they are every route of the orchestrator app that is not in
the public set below (probes, the OpenAPI schema and docs, the viewer's static pages), so a route
added later is checked too — and a route that turns up public without being listed fails the test.
The internal services (memory, simulator, reasoner, perception) are checked the same way against the
stack token, with only the probes open. Body limits are tried on every POST/PUT operation of every
service, with and without Content-Length. The bus side (logins and the per-role ACL) is in
test_stack_auth.py, on this module's kind of stack.
"""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator

import httpx
import pytest
from fastapi.routing import iter_route_contexts
from fastapi.testclient import TestClient

from services.orchestrator.app import create_app
from shared.settings import OrchestratorSettings
from tests.support import stack as harness
from tests.support.stack import StackHarness

pytestmark = [pytest.mark.integration]

TOKEN = f"tok-{uuid.uuid4().hex}"
LIMIT = 20_000
ORIGIN = "https://viewer.example"
PUBLIC = {"/live", "/health", "/metrics", "/openapi.json", "/docs", "/docs/oauth2-redirect", "/redoc", "/"}
PUBLIC_PREFIXES = ("/view/", "/static")
#: Service → its body limit in this stack (the simulator's and perception's are fixed at 1 MiB).
LIMITS = {"orchestrator": LIMIT, "memory": LIMIT, "reasoner": LIMIT, "simulator": 1 << 20, "perception": 1 << 20}


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    env = {
        "GEONAV_API_TOKEN": TOKEN,
        "GEONAV_ORCHESTRATOR_MAX_BODY_BYTES": str(LIMIT),
        "GEONAV_MEMORY_MAX_BODY_BYTES": str(LIMIT),
        "GEONAV_REASONER_MAX_BODY_BYTES": str(LIMIT),
        "GEONAV_ORCHESTRATOR_CORS_ORIGINS": f'["{ORIGIN}"]',
    }
    with harness.running(tmp_path_factory.mktemp("security"), workers=1, world_dir=world, env=env) as h:
        yield h


def _routes() -> list[tuple[str, str]]:
    """(method, path) of every route of the orchestrator app, as it is built (nothing hand-listed)."""
    app = create_app(OrchestratorSettings(api_token=TOKEN))
    out = []
    for route in iter_route_contexts(app.routes):
        if route.methods is None:  # a mount (the viewer's static files)
            out.append(("GET", f"{route.path}/app.css"))
        else:
            out += [(m, str(route.path)) for m in sorted(route.methods - {"HEAD"})]
    return out


def _public(path: str) -> bool:
    return path in PUBLIC or path.startswith(PUBLIC_PREFIXES)


def _concrete(path: str) -> str:
    return re.sub(r"\{[^}]+\}", "synthetic_block_0", path).replace("/episodes/synthetic_block_0", "/episodes/ep-x")


def test_every_protected_route_answers_401_without_the_token(stack):
    routes = _routes()
    protected = [(m, p) for m, p in routes if not _public(p)]
    assert len(protected) >= 15 and all(p.startswith("/v1/") for _, p in protected), protected
    with httpx.Client(base_url=stack.url, timeout=30) as c:
        for method, path in protected:
            url = _concrete(path)
            body: dict[str, object] = {"json": {}} if method == "POST" else {}
            for headers, params in (
                ({}, {}),
                ({"Authorization": f"Bearer {TOKEN}x"}, {}),
                ({"Authorization": TOKEN}, {}),  # no "Bearer " scheme
                ({}, {"access_token": TOKEN[:-1]}),
            ):
                r = c.request(method, url, headers=headers, params=params, **body)  # type: ignore[arg-type]
                assert r.status_code == 401, (method, path, headers, params, r.status_code)
                assert r.json()["error"]["code"] == "unauthorized"
                assert r.headers["www-authenticate"].startswith("Bearer")
                assert TOKEN not in r.text
            if method != "GET":  # the query-string token is for EventSource/<img> GETs only
                r = c.request(method, url, params={"access_token": TOKEN}, **body)  # type: ignore[arg-type]
                assert r.status_code == 401, (method, path)
            r = c.request(method, url, headers={"Authorization": f"Bearer {TOKEN}"}, **body)  # type: ignore[arg-type]
            assert r.status_code != 401, (method, path)
        for method, path in routes:
            if _public(path) and "{" not in path:
                assert c.request(method, path).status_code != 401, path
    spec = httpx.get(f"{stack.url}/openapi.json", timeout=10).json()
    documented = {(m.upper(), p) for p, item in spec["paths"].items() for m in item}
    assert documented <= set(routes)


def _bearer(stack: StackHarness, service: str) -> dict[str, str]:
    """The public token for the orchestrator, the stack token for the internal services."""
    return {"Authorization": f"Bearer {TOKEN if service == 'orchestrator' else stack.stack_token}"}


INTERNAL = {
    "simulator": "services.simulator.app",
    "perception": "services.perception.app",
    "memory": "services.memory.app",
    "reasoner": "services.reasoner.app",
}


def _internal_routes(service: str) -> list[tuple[str, str]]:
    """(method, path) of every route of an internal service's app, as it is built."""
    import importlib

    import shared.settings as settings_mod

    cls = getattr(settings_mod, f"{service.capitalize()}Settings")
    app = importlib.import_module(INTERNAL[service]).create_app(cls(stack_token="x"))
    out = []
    for route in iter_route_contexts(app.routes):
        if route.methods is not None:
            out += [(m, str(route.path)) for m in sorted(route.methods - {"HEAD"})]
    return out


@pytest.mark.parametrize("service", sorted(INTERNAL))
def test_internal_apis_need_the_stack_token(stack, service):
    """Every route but /live, /health, /metrics: 401 with WWW-Authenticate without the stack token."""
    routes = _internal_routes(service)
    guarded = [(m, p) for m, p in routes if p not in ("/live", "/health", "/metrics")]
    assert any(p.startswith("/v1/") for _, p in guarded) and ("GET", "/openapi.json") in guarded
    wrong = [
        {},
        {"Authorization": "Bearer"},
        {"Authorization": f"Bearer {TOKEN}"},
        {"Authorization": stack.stack_token},
    ]
    with httpx.Client(base_url=stack.layout.url(service), timeout=30) as c:
        for method, path in guarded:
            body: dict[str, object] = {"json": {}} if method in ("POST", "PUT") else {}
            for headers in wrong:  # nothing, a bearer without token, the public API's token, no scheme
                r = c.request(method, _concrete(path), headers=headers, **body)  # type: ignore[arg-type]
                assert r.status_code == 401, (service, method, path, headers, r.status_code)
                assert r.headers["www-authenticate"].startswith("Bearer"), (service, path)
                assert r.json()["error"]["code"] == "unauthorized"
        for probe in ("/live", "/health", "/metrics"):
            assert c.get(probe).status_code == 200, (service, probe)
        assert c.get("/openapi.json", headers=stack.internal).status_code == 200


def test_the_memory_of_a_finished_episode_cannot_be_wiped_without_the_token(stack):
    """The finding: DELETE /v1/episodes/<id> on memory (8103) wiped a scene graph; now it is 401."""
    memory = stack.layout.url("memory")
    init = {"priors": {"map_name": "synthetic_block_0"}}
    with httpx.Client(base_url=memory, timeout=30) as c:
        assert c.delete("/v1/episodes/ep-guarded").status_code == 401
        assert c.post("/v1/episodes/ep-guarded", json=init).status_code == 401
        assert c.get("/v1/episodes").status_code == 401
        listed = c.get("/v1/episodes", headers=stack.internal)
        assert listed.status_code == 200 and "ep-guarded" not in listed.json()


def test_bodies_over_the_limit_are_413_on_every_service(stack):
    tried = 0
    with httpx.Client(timeout=60) as c:
        for service, limit in LIMITS.items():
            base = stack.layout.url(service)
            auth = {**_bearer(stack, service), "Content-Type": "application/json"}
            spec = c.get(f"{base}/openapi.json", headers=auth).json()
            for path, item in spec["paths"].items():
                for method in ("post", "put"):
                    if method not in item:
                        continue
                    url = base + _concrete(path)
                    big = b'{"x": "' + b"a" * (limit + 10) + b'"}'
                    r = c.request(method.upper(), url, content=big, headers=auth)
                    assert r.status_code == 413, (service, method, path, r.status_code, r.text[:200])
                    assert r.json()["error"]["code"] == "payload_too_large"

                    def chunks(data: bytes = big) -> Iterator[bytes]:  # no Content-Length: counted as it arrives
                        for i in range(0, len(data), 8192):
                            yield data[i : i + 8192]

                    tried += 1
                    if "requestBody" not in item[method]:
                        continue  # a route without a body never reads one: nothing to count
                    r = c.request(method.upper(), url, content=chunks(), headers=auth)
                    assert r.status_code == 413, (service, method, path, "chunked", r.status_code, r.text[:200])
                    assert r.json()["error"]["code"] == "payload_too_large"
    assert tried >= 8


TRAVERSALS = [
    "%2e%2e",
    "%2E%2E",
    "%2e",
    ".hidden",
    "..%2fsynthetic_block_0",
    "..%252f..%252fetc%252fpasswd",
    "%2e%2e%2f%2e%2e%2fetc%2fpasswd",
    "..%5c..%5cwindows",
    "%5c%5chost%5cshare",
    "C:%5cwindows",
    "synthetic_block_0%00",
    "synthetic_block_0%2f..%2f..",
    "~root",
    "%252e%252e",
]


@pytest.mark.parametrize("service", ["orchestrator", "simulator"])
def test_path_traversal_in_map_names_is_rejected(stack, service):
    base = stack.layout.url(service)
    with httpx.Client(timeout=30, headers=_bearer(stack, service)) as c:
        assert c.get(f"{base}/v1/maps/synthetic_block_0/priors").status_code == 200
        for name in TRAVERSALS:
            for tail in ("priors", "episodes", "orthophoto"):
                raw = f"/v1/maps/{name}/{tail}"
                req = c.build_request("GET", base)
                req.url = req.url.copy_with(raw_path=raw.encode())
                r = c.send(req)
                assert r.status_code in (404, 422), (service, raw, r.status_code, r.text[:200])
                assert r.json()["error"]["code"] in ("not_found", "validation_error")
                assert "root:" not in r.text


def test_traversal_in_dataset_and_custom_map_names_reads_no_file(stack):
    """Names in bodies are looked up, never joined into paths: a traversal name is an unknown map."""
    with httpx.Client(timeout=30) as c:
        sim = stack.layout.url("simulator")
        for body in (
            {"dataset_episode": "..:1:0"},
            {"dataset_episode": ".hidden:1:0"},
            {"custom": {"map_name": "..", "instruction": "the red car", "start_pose": [0, 0, 50, 0]}},
            {"custom": {"map_name": "...", "instruction": "the red car", "start_pose": [0, 0, 50, 0]}},
        ):
            r = c.post(f"{sim}/v1/episodes", json=body, headers=stack.internal)
            assert r.status_code in (404, 422), (body, r.status_code, r.text[:200])
        for body in ({"dataset_episode": "../../etc/passwd:1:0"}, {"dataset_episode": "a/b:1:0"}):
            r = c.post(f"{stack.url}/v1/episodes", json=body, headers={"Authorization": f"Bearer {TOKEN}"})
            assert r.status_code == 422, (body, r.status_code)


def test_cors_only_for_the_configured_origins(stack):
    preflight = {"Access-Control-Request-Method": "POST", "Access-Control-Request-Headers": "authorization"}
    with httpx.Client(base_url=stack.url, timeout=10) as c:
        ok = c.options("/v1/episodes", headers={"Origin": ORIGIN, **preflight})
        assert ok.status_code == 200 and ok.headers["access-control-allow-origin"] == ORIGIN
        assert "*" not in ok.headers.get("access-control-allow-origin", "")
        evil = c.options("/v1/episodes", headers={"Origin": "https://evil.example", **preflight})
        assert "access-control-allow-origin" not in evil.headers
        r = c.get("/v1/episodes", headers={"Origin": "https://evil.example", "Authorization": f"Bearer {TOKEN}"})
        assert r.status_code == 200 and "access-control-allow-origin" not in r.headers
        r = c.get("/v1/episodes", headers={"Origin": ORIGIN, "Authorization": f"Bearer {TOKEN}"})
        assert r.headers.get("access-control-allow-origin") == ORIGIN
        assert "access-control-allow-credentials" not in r.headers


def test_no_cors_at_all_by_default():
    c = TestClient(create_app(OrchestratorSettings()))  # no lifespan: the middleware alone answers
    r = c.options(
        "/v1/episodes",
        headers={"Origin": ORIGIN, "Access-Control-Request-Method": "GET"},
    )
    assert "access-control-allow-origin" not in r.headers
    assert "access-control-allow-origin" not in c.get("/live", headers={"Origin": ORIGIN}).headers
