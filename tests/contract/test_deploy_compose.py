"""deploy/compose.yaml against the code: commands, ports, healthchecks, settings, scaling, GPU profile.

No Docker engine runs here, so the file is read the way compose reads it (YAML merge keys, then
``${VAR}`` interpolation with the ``:-`` and ``:?`` forms) and every value the code cares about is
checked. The healthcheck commands themselves are run against a local HTTP server and socket.
"""

from __future__ import annotations

import http.server
import json
import os
import re
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest
import yaml

from services.cli.serve import ALL_SERVICES, HTTP_SERVICES
from shared.settings import DEFAULT_PORTS
from tests.support.deploy import load_settings_table

REPO = Path(__file__).resolve().parents[2]
COMPOSE = REPO / "deploy" / "compose.yaml"
GPU_WORKER = "perception-worker-gpu"
VLLM = "vllm"  # an inference engine, not a geonav process: its own tests below
POSTGRES = "postgres"  # the scale profile's database, not a geonav process: its own test below
REPLICA = "orchestrator-2"  # the scale profile's second orchestrator
MEMORY_REPLICA = "memory-2"  # and its second memory
SIM_REPLICA = "simulator-2"  # and its second simulator
SCALE = {"POSTGRES_PASSWORD": "pgpw", "ORCHESTRATOR_DATABASE_URL": "postgresql://geonav:pgpw@postgres:5432/geonav"}
VAR = re.compile(
    r"\$\$|\$\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?])(?P<arg>[^}]*))?\}|\$(?P<bare>[A-Za-z_]\w*)"
)


table = load_settings_table()


class MissingVariable(Exception):
    pass


def interpolate(value: Any, env: dict[str, str]) -> Any:
    if isinstance(value, dict):
        return {k: interpolate(v, env) for k, v in value.items()}
    if isinstance(value, list):
        return [interpolate(v, env) for v in value]
    if not isinstance(value, str):
        return value

    def sub(m: re.Match[str]) -> str:
        if m.group(0) == "$$":
            return "$"
        name = m.group("name") or m.group("bare")
        op, arg = m.group("op"), m.group("arg") or ""
        current = env.get(name)
        missing = current is None or (current == "" and op is not None and op.startswith(":"))
        if op in (":-", "-"):
            return arg if missing else str(current)
        if op in (":?", "?"):
            if missing:
                raise MissingVariable(f"{name}: {arg}")
            return str(current)
        return current or ""

    return VAR.sub(sub, value)


def variables(value: Any) -> Iterator[str]:
    if isinstance(value, dict):
        for v in value.values():
            yield from variables(v)
    elif isinstance(value, list):
        for v in value:
            yield from variables(v)
    elif isinstance(value, str):
        for m in VAR.finditer(value):
            if m.group(0) != "$$":
                yield m.group("name") or m.group("bare")


RAW = yaml.safe_load(COMPOSE.read_text())
#: What `geonav secrets` writes to compose.env (services/cli/deploy_secrets.py), with fixed values.
SECRETS = {
    "GEONAV_API_TOKEN": "t0ken",
    "GEONAV_STACK_TOKEN": "st4ck",
    "SECRETS_GID": "1000",
    **{
        f"ZENOH_PASSWORD_{role.upper().replace('-', '_')}": f"pw-{role}"
        for role in (
            "simulator",
            "perception",
            "memory",
            "reasoner",
            "orchestrator",
            "cli",
            "perception-worker",
            "router",
        )
    },
}


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    doc: dict[str, Any] = interpolate(RAW, SECRETS)
    return doc


def services(doc: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The geonav processes (the vLLM engine and PostgreSQL are left out)."""
    return {k: v for k, v in doc["services"].items() if k not in (VLLM, POSTGRES)}


def served(svc: dict[str, Any]) -> str:
    cmd = svc["command"]
    assert cmd[0] == "serve" and len(cmd) == 2, cmd
    assert cmd[1] in ALL_SERVICES
    return str(cmd[1])


def environment(svc: dict[str, Any]) -> dict[str, str | None]:
    env = svc.get("environment", {})
    assert isinstance(env, dict), "use the mapping form of environment"
    return {k: (None if v is None else str(v)) for k, v in env.items()}


def test_every_process_is_a_geonav_serve_command(compose):
    s = services(compose)
    assert {served(v) for v in s.values()} == set(ALL_SERVICES)
    for name, svc in s.items():
        assert served(svc) == {
            GPU_WORKER: "perception-worker",
            REPLICA: "orchestrator",
            MEMORY_REPLICA: "memory",
            SIM_REPLICA: "simulator",
        }.get(name, name)


def test_workers_scale_no_fixed_names_or_host_ports(compose):
    for name, svc in services(compose).items():
        assert "container_name" not in svc, name
        if served(svc) == "perception-worker":
            assert "ports" not in svc and "hostname" not in svc, name
            assert "GEONAV_WORKER_WORKER_ID" not in environment(svc)  # <hostname>-<pid>: unique per container
    published = {n for n, svc in services(compose).items() if svc.get("ports")}
    assert published == {"router", "orchestrator", REPLICA}
    for name in published:
        for mapping in services(compose)[name]["ports"]:
            assert mapping.startswith("127.0.0.1:"), f"{name} is published beyond loopback by default"


def test_the_api_token_is_required():
    without = {k: v for k, v in SECRETS.items() if k != "GEONAV_API_TOKEN"}
    with pytest.raises(MissingVariable, match="GEONAV_API_TOKEN"):
        interpolate(RAW, without)
    with pytest.raises(MissingVariable):
        interpolate(RAW, {**without, "GEONAV_API_TOKEN": ""})
    for required in ("GEONAV_STACK_TOKEN", "ZENOH_PASSWORD_MEMORY"):  # the internal bearer, a bus login
        with pytest.raises(MissingVariable, match=required):
            interpolate(RAW, {k: v for k, v in SECRETS.items() if k != required})


def tls_mounts(identity: str) -> dict[str, str]:
    """Container path -> host file of one identity's TLS material (what `geonav secrets` writes)."""
    return {
        "/etc/geonav/tls/ca.pem": "./secrets/tls/ca.pem",
        "/etc/geonav/tls/tls.crt": f"./secrets/tls/{identity}.pem",
        "/etc/geonav/tls/tls.key": f"./secrets/tls/{identity}.key",
    }


def test_every_process_speaks_mutual_tls_with_only_its_own_key(compose, tmp_path):
    """Each container mounts read-only the stack CA and its own key and certificate, files that
    `geonav secrets` writes, readable through the host user's group; the router requires a
    certificate (enable_mtls in the config `geonav secrets` writes)."""
    import stat

    import zenoh

    from services.cli.deploy_secrets import write_deploy_secrets
    from services.cli.stack_acl import DEPLOY_TLS

    variables = write_deploy_secrets(tmp_path / "secrets", workers=1)
    conf = zenoh.Config.from_file(str(tmp_path / "secrets" / "router-acl.json5"))
    assert json.loads(conf.get_json("transport/link/tls")) | DEPLOY_TLS == json.loads(
        conf.get_json("transport/link/tls")
    )
    assert variables["SECRETS_GID"] == str(os.getgid())
    for name, svc in services(compose).items():
        identity = "router" if served(svc) == "router" else served(svc)
        assert svc["group_add"] == [SECRETS["SECRETS_GID"]], name
        mounts = {v.split(":")[1]: (v.split(":")[0], v.split(":")[2:]) for v in svc["volumes"] if "/tls/" in v}
        assert {k: v[0] for k, v in mounts.items()} == tls_mounts(identity), name
        assert all(v[1] == ["ro"] for v in mounts.values()), name
        for host in tls_mounts(identity).values():
            path = tmp_path / host.removeprefix("./")
            assert path.is_file() and stat.S_IMODE(path.stat().st_mode) == 0o640, (name, host)
        if identity != "router":
            env = environment(svc)
            assert env["GEONAV_ZENOH_ENDPOINT"] == "tls/router:7447"
            assert {env[f"GEONAV_ZENOH_TLS_{k}"] for k in ("ROOT_CA", "CERTIFICATE", "PRIVATE_KEY")} == set(
                tls_mounts(identity)
            )


def test_every_process_logs_in_to_the_bus_as_its_role(compose):
    """The router loads the per-role ACL made by `geonav secrets`; each process has its role's login."""
    from services.cli.deploy_secrets import env_name

    for name, svc in services(compose).items():
        process = served(svc)
        env = environment(svc)
        if process == "router":
            assert env["GEONAV_ROUTER_CONFIG_FILE"] == "/run/geonav/router-acl.json5"
            mounts = {v.split(":")[1]: v.split(":")[0] for v in svc["volumes"]}
            assert mounts == {
                "/run/geonav/router-acl.json5": "./secrets/router-acl.json5",
                "/run/geonav/zenoh-users.txt": "./secrets/zenoh-users.txt",
                **tls_mounts("router"),
            }
            continue
        assert env["GEONAV_ZENOH_USER"] == process, name
        assert env["GEONAV_ZENOH_PASSWORD"] == SECRETS[env_name(process)], name


def test_variables_are_settings_the_process_reads(compose, monkeypatch):
    for name, svc in services(compose).items():
        process = served(svc)
        env = environment(svc)
        unknown = set(env) - table.env_names(process)
        assert not unknown, f"{name}: no process reads {sorted(unknown)}"
        for var in list(os.environ):
            if var.startswith("GEONAV_"):
                monkeypatch.delenv(var)
        for var, value in env.items():
            if value is not None:  # a null value is passed through from the shell only when set there
                monkeypatch.setenv(var, value)
        settings = table.settings_class(table.PROCESSES[process])()
        if process in HTTP_SERVICES:
            assert settings.host == "0.0.0.0", name
        if process != "router":
            assert table.settings_class("BusSettings")().endpoint == "tls/router:7447", name
    for var in variables(RAW):
        if var.startswith("GEONAV_"):
            assert any(var in table.env_names(p) for p in table.PROCESSES), f"${{{var}}} is not a setting"


def test_the_orchestrator_finds_the_other_services(compose):
    env = environment(services(compose)["orchestrator"])
    assert env["GEONAV_API_TOKEN"] == "t0ken"
    for name in ("simulator", "perception", "memory", "reasoner"):
        assert env[f"GEONAV_ORCHESTRATOR_{name.upper()}_URL"] == f"http://{name}:{DEFAULT_PORTS[name]}"


def test_start_order_waits_for_health(compose):
    s = services(compose)
    for name, svc in s.items():
        deps = svc.get("depends_on", {})
        assert isinstance(deps, dict), name
        for dep, cond in deps.items():
            assert cond == {"condition": "service_healthy"}, (name, dep)
            assert "healthcheck" in compose["services"][dep]
        if name != "router":
            assert "router" in deps, name
    assert set(s["orchestrator"]["depends_on"]) == {"router", *HTTP_SERVICES} - {"orchestrator"}
    assert set(s[REPLICA]["depends_on"]) == {*s["orchestrator"]["depends_on"], POSTGRES}


def probe_target(svc: dict[str, Any]) -> tuple[str, int]:
    code = svc["healthcheck"]["test"]
    assert code[:2] == ["CMD", "python"] or code[:2] == ["CMD", "python3"], code  # the slim image has no curl
    assert code[2] == "-c", code
    m = re.search(r"http://127\.0\.0\.1:(\d+)(/\w+)", code[3]) or re.search(r"\('127\.0\.0\.1', (\d+)\)", code[3])
    assert m is not None, code[3]
    return (m.group(2) if m.lastindex == 2 else "tcp"), int(m.group(1))


def test_healthchecks_probe_each_process_where_it_serves(compose):
    for name, svc in services(compose).items():
        process = served(svc)
        path, port = probe_target(svc)
        env = environment(svc)
        if process == "router":
            # a TCP connect to the TLS listener (no handshake): enough to tell the port is open
            assert path == "tcp" and f"tls/0.0.0.0:{port}" in yaml.safe_load(env["GEONAV_ROUTER_LISTEN"] or "[]")
        elif process == "perception-worker":
            assert path == "/health" and env["GEONAV_WORKER_PORT"] == str(port), name
        else:
            assert path == "/health" and port == DEFAULT_PORTS[process], name


class _Health(http.server.BaseHTTPRequestHandler):
    status = 200

    def do_GET(self) -> None:
        self.send_response(self.status if self.path == "/health" else 404)
        self.end_headers()

    def log_message(self, *args: Any) -> None:
        pass


def run_probe(svc: dict[str, Any], port: int) -> int:
    code = svc["healthcheck"]["test"][3]
    code = re.sub(r"127\.0\.0\.1:\d+", f"127.0.0.1:{port}", code)
    code = re.sub(r"\('127\.0\.0\.1', \d+\)", f"('127.0.0.1', {port})", code)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=30).returncode


def test_the_healthcheck_commands_tell_ready_from_unready(compose):
    s = services(compose)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Health)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        port = server.server_address[1]
        _Health.status = 200
        assert run_probe(s["orchestrator"], port) == 0
        _Health.status = 503
        assert run_probe(s["orchestrator"], port) != 0
    finally:
        server.shutdown()
        server.server_close()
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        port = listener.getsockname()[1]
        assert run_probe(s["router"], port) == 0
    assert run_probe(s["router"], port) != 0  # closed now


def mounts(svc: dict[str, Any]) -> dict[str, tuple[str, bool]]:
    """container path -> (source, read-only)."""
    out = {}
    for v in svc.get("volumes", []):
        source, target, *mode = v.split(":")
        out[target] = (source, mode == ["ro"])
    return out


def files(env: dict[str, str | None]) -> dict[str, str | None]:
    """The environment with a ``sqlite://`` database URL read as the file it names (``_DB_PATH``)."""
    out = dict(env)
    for var, value in env.items():
        if value is not None and value.startswith("sqlite://"):
            out[var.removesuffix("_DATABASE_URL") + "_DB_PATH"] = urlsplit(value).path
    return out


def test_data_and_sqlite_files_live_on_volumes(compose):
    declared = set(compose["volumes"])
    for name, svc in services(compose).items():
        m = mounts(svc)
        for source, _ in m.values():
            assert source in declared or source.startswith(("./", "/")), (name, source)
        for var, value in files(environment(svc)).items():
            if value is not None and var.endswith(("_DATA_DIR", "_DB_PATH")):
                (hit,) = [t for t in m if value == t or value.startswith(t + "/")]
                # the second simulator generates its world on a volume of its own (never two writers)
                data = f"{SIM_REPLICA}-data" if name == SIM_REPLICA else "data"
                assert m[hit][0] == ("state" if var.endswith("_DB_PATH") else data), (name, var)


def test_the_gpu_profile_reserves_a_gpu_for_gpu_workers(compose):
    s = services(compose)
    gpu = s[GPU_WORKER]
    assert gpu["profiles"] == ["gpu"]
    assert [n for n, svc in s.items() if "gpu" in svc.get("profiles", [])] == [GPU_WORKER]
    (device,) = gpu["deploy"]["resources"]["reservations"]["devices"]
    assert device["driver"] == "nvidia" and "gpu" in device["capabilities"] and device["count"] >= 1
    env = environment(gpu)
    assert env["GEONAV_WORKER_BACKEND"] == "gdino_sam" and env["GEONAV_WORKER_REQUIRE_CUDA"] == "true"
    assert gpu["build"]["dockerfile"] == "deploy/Dockerfile.gpu"
    m = mounts(gpu)
    for var in ("GEONAV_WORKER_GDINO_DIR", "GEONAV_WORKER_SAM_DIR"):
        value = env[var]
        assert value is not None
        assert any(value.startswith(t + "/") and ro for t, (_, ro) in m.items()), var
    assert "deploy" not in s["perception-worker"]  # the CPU worker reserves nothing


def test_images_build_from_the_repository(compose):
    for name, svc in services(compose).items():
        build = svc["build"]
        context = (COMPOSE.parent / build["context"]).resolve()
        assert context == REPO, name
        assert (context / build["dockerfile"]).is_file(), name
    # the image bakes in the plain router config (for `docker run` without secrets); compose mounts the
    # per-role ACL that `geonav secrets` made instead (test_every_process_logs_in_to_the_bus_as_its_role)
    assert (
        "COPY deploy/zenoh/router.json5 /etc/geonav/zenoh/router.json5" in (REPO / "deploy" / "Dockerfile").read_text()
    )


def test_the_host_b_override_makes_the_router_dial_host_a(monkeypatch):
    override = yaml.safe_load((REPO / "deploy" / "compose.host-b.yaml").read_text())
    assert set(override["services"]) == {"router"}
    with pytest.raises(MissingVariable, match="ROUTER_A"):
        interpolate(override, SECRETS)
    env = environment(interpolate(override, {**SECRETS, "ROUTER_A": "host-a.example.org:7447"})["services"]["router"])
    assert env["GEONAV_ZENOH_USER"] == "router" and env["GEONAV_ZENOH_PASSWORD"] == "pw-router"
    assert set(env) <= table.env_names("router")
    for var in list(os.environ):
        if var.startswith("GEONAV_"):
            monkeypatch.delenv(var)
    monkeypatch.setenv("GEONAV_ROUTER_CONNECT", str(env["GEONAV_ROUTER_CONNECT"]))
    assert table.settings_class("RouterSettings")().connect == ["tls/host-a.example.org:7447"]


def test_the_gpu_profile_serves_the_reasoner_model_through_vllm(compose):
    vllm = compose["services"][VLLM]
    assert vllm["profiles"] == ["gpu"]
    assert vllm["image"].startswith("vllm/vllm-openai:v") and "latest" not in vllm["image"]
    (device,) = vllm["deploy"]["resources"]["reservations"]["devices"]
    assert device["driver"] == "nvidia" and "gpu" in device["capabilities"] and device["count"] >= 1
    args = dict(a.removeprefix("--").split("=", 1) for a in vllm["command"])
    env = environment(vllm)
    assert env["HF_HUB_OFFLINE"] == "1" and env["TRANSFORMERS_OFFLINE"] == "1"  # no download at start
    m = mounts(vllm)
    assert m[args["model"]][1] is True, "the weights are mounted read-only"
    assert json.loads(args["limit-mm-per-prompt"])["image"] >= 2  # the SCM PNG and the camera JPEG
    path, port = probe_target(vllm)
    assert path == "/health" and port == int(args["port"])
    assert vllm["healthcheck"]["start_period"].endswith("s")
    # the reasoner reaches it by settings only: backend, base URL and model pass through from the shell
    reasoner = environment(compose["services"]["reasoner"])
    for var in ("GEONAV_REASONER_BACKEND", "GEONAV_REASONER_LLM_BASE_URL", "GEONAV_REASONER_LLM_MODEL"):
        assert var in reasoner
    header = COMPOSE.read_text()
    assert f"GEONAV_REASONER_LLM_BASE_URL=http://{VLLM}:{args['port']}/v1" in header
    assert f"GEONAV_REASONER_LLM_MODEL={args['served-model-name']}" in header


def test_the_scale_profile_runs_two_orchestrators_on_one_postgres():
    """`--profile scale`: postgres (the official Debian image, pinned, data on a volume, not published)
    and a second orchestrator; with ORCHESTRATOR_DATABASE_URL both replicas share that database under
    distinct owner names, each on its own loopback port."""
    doc = interpolate(RAW, {**SECRETS, **SCALE})
    s = doc["services"]
    assert s[REPLICA]["profiles"] == s[POSTGRES]["profiles"] == ["scale"]
    assert [n for n, svc in s.items() if "scale" in svc.get("profiles", [])] == [
        REPLICA,
        MEMORY_REPLICA,
        SIM_REPLICA,
        POSTGRES,
    ]
    a, b = environment(s["orchestrator"]), environment(s[REPLICA])
    assert (
        a["GEONAV_ORCHESTRATOR_DATABASE_URL"]
        == b["GEONAV_ORCHESTRATOR_DATABASE_URL"]
        == SCALE["ORCHESTRATOR_DATABASE_URL"]
    )
    owners = [
        env.get("GEONAV_ORCHESTRATOR_OWNER_ID") or table.settings_class("OrchestratorSettings")().owner_id
        for env in (a, b)
    ]
    assert len(set(owners)) == 2, owners  # one name would let both replicas renew the same leases
    assert {k: v for k, v in a.items() if k not in ("GEONAV_ORCHESTRATOR_OWNER_ID",)} == {
        k: v for k, v in b.items() if k != "GEONAV_ORCHESTRATOR_OWNER_ID"
    }, "the replicas differ in their owner name only"
    ports = [m.rsplit(":", 1)[0] for svc in (s["orchestrator"], s[REPLICA]) for m in svc["ports"]]
    assert len(set(ports)) == 2 and all(p.startswith("127.0.0.1:") for p in ports)
    assert "state" not in {src for src, _ in mounts(s[REPLICA]).values()}  # no SQLite file of its own
    pg = s[POSTGRES]
    image, _, tag = pg["image"].partition(":")
    assert image == "postgres" and tag[0].isdigit() and tag.endswith("-bookworm"), pg["image"]
    assert "ports" not in pg and "build" not in pg
    (data,) = [
        src
        for src, (tgt, _) in ((v.split(":")[0], (v.split(":")[1], 0)) for v in pg["volumes"])
        if tgt == "/var/lib/postgresql/data"
    ]
    assert data in doc["volumes"]
    dsn = urlsplit(SCALE["ORCHESTRATOR_DATABASE_URL"])
    env = environment(pg)
    assert (dsn.hostname, dsn.port) == (POSTGRES, 5432)
    assert (dsn.username, dsn.password, dsn.path) == (
        env["POSTGRES_USER"],
        env["POSTGRES_PASSWORD"],
        f"/{env['POSTGRES_DB']}",
    )
    assert pg["healthcheck"]["test"][:2] == ["CMD", "pg_isready"]


def test_without_the_database_url_the_default_stays_sqlite_and_the_replica_says_why():
    s = interpolate(RAW, SECRETS)["services"]
    url = environment(s["orchestrator"])["GEONAV_ORCHESTRATOR_DATABASE_URL"]
    assert url is not None and url.startswith("sqlite:///") and urlsplit(url).path.startswith("/var/lib/geonav/state/")
    other = urlsplit(environment(s[REPLICA])["GEONAV_ORCHESTRATOR_DATABASE_URL"] or "")
    assert other.scheme == "postgresql" and other.username == "set-ORCHESTRATOR_DATABASE_URL"
    assert environment(s[POSTGRES])["POSTGRES_PASSWORD"] == ""  # the image refuses to initialise
    from services.orchestrator.storage.postgres import redacted

    assert "set-ORCHESTRATOR_DATABASE_URL" in redacted(other.geturl())  # what its /health reason shows


def test_the_scale_profile_runs_two_memories_on_one_log():
    """With MEMORY_DATABASE_URL both memory replicas share that database under distinct owner names,
    each advertising the address the other forwards its episodes' asks to; without it `memory` keeps
    its SQLite file (an empty value is no database) and `memory-2` names the variable it lacks."""
    dsn = "postgresql://geonav:pgpw@postgres:5432/geonav"
    s = interpolate(RAW, {**SECRETS, **SCALE, "MEMORY_DATABASE_URL": dsn})["services"]
    a, b = environment(s["memory"]), environment(s[MEMORY_REPLICA])
    assert a["GEONAV_MEMORY_DATABASE_URL"] == b["GEONAV_MEMORY_DATABASE_URL"] == dsn
    owners = [env.get("GEONAV_MEMORY_OWNER_ID") or table.settings_class("MemorySettings")().owner_id for env in (a, b)]
    assert len(set(owners)) == 2, owners
    for name, env in (("memory", a), (MEMORY_REPLICA, b)):
        assert env["GEONAV_MEMORY_ADVERTISE_URL"] == f"http://{name}:8103"
    assert "ports" not in s[MEMORY_REPLICA] and POSTGRES in s[MEMORY_REPLICA]["depends_on"]
    assert "state" not in {src for src, _ in mounts(s[MEMORY_REPLICA]).values()}
    alone = interpolate(RAW, SECRETS)["services"]
    assert environment(alone["memory"])["GEONAV_MEMORY_DATABASE_URL"] == ""
    assert environment(alone["memory"])["GEONAV_MEMORY_DB_PATH"] == "/var/lib/geonav/state/memory.sqlite"
    other = urlsplit(environment(alone[MEMORY_REPLICA])["GEONAV_MEMORY_DATABASE_URL"] or "")
    assert other.scheme == "postgresql" and other.username == "set-MEMORY_DATABASE_URL"


def test_the_scale_profile_runs_two_simulators_on_memorys_database():
    """With MEMORY_DATABASE_URL both simulator replicas log their episodes in that database (tables
    sim_*) under distinct owner names, each advertising the address the other forwards its episodes'
    asks to, each with a data directory of its own (two generators never write one world); without
    it `simulator` keeps its episodes in memory and `simulator-2` names the variable it lacks."""
    dsn = "postgresql://geonav:pgpw@postgres:5432/geonav"
    s = interpolate(RAW, {**SECRETS, **SCALE, "MEMORY_DATABASE_URL": dsn})["services"]
    a, b = environment(s["simulator"]), environment(s[SIM_REPLICA])
    assert a["GEONAV_SIMULATOR_DATABASE_URL"] == b["GEONAV_SIMULATOR_DATABASE_URL"] == dsn
    assert a["GEONAV_SIMULATOR_DATABASE_URL"] == environment(s["memory"])["GEONAV_MEMORY_DATABASE_URL"]
    default = table.settings_class("SimulatorSettings")().owner_id
    owners = [env.get("GEONAV_SIMULATOR_OWNER_ID") or default for env in (a, b)]
    assert len(set(owners)) == 2, owners
    for name, env in (("simulator", a), (SIM_REPLICA, b)):
        assert env["GEONAV_SIMULATOR_ADVERTISE_URL"] == f"http://{name}:8101"
    assert "ports" not in s[SIM_REPLICA] and POSTGRES in s[SIM_REPLICA]["depends_on"]
    data = [mounts(svc)[a["GEONAV_SIMULATOR_DATA_DIR"]][0] for svc in (s["simulator"], s[SIM_REPLICA])]
    assert len(set(data)) == 2, data
    alone = interpolate(RAW, SECRETS)["services"]
    assert environment(alone["simulator"])["GEONAV_SIMULATOR_DATABASE_URL"] == ""
    other = urlsplit(environment(alone[SIM_REPLICA])["GEONAV_SIMULATOR_DATABASE_URL"] or "")
    assert other.scheme == "postgresql" and other.username == "set-MEMORY_DATABASE_URL"
