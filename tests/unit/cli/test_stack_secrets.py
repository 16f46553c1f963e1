"""The secrets of a `geonav up` stack, without starting it: what goes where, with which mode."""

from __future__ import annotations

import argparse
import json
import stat
from pathlib import Path

import pytest
import zenoh

from services.cli.stack_acl import SERVICE_ROLES, access_control, worker_user
from services.cli.stack_layout import StackLayout, build_layout, is_secret_name
from services.cli.stack_secrets import ROUTER_FILE, SECRETS_FILE, USERS_FILE, StackSecrets, secrets_dir
from shared import topics
from shared.errors import ConfigError


def _args(run_dir: Path, *env: str) -> argparse.Namespace:
    return argparse.Namespace(
        run_dir=run_dir,
        perception_workers=2,
        worker_backend="classical",
        endpoint="tcp/127.0.0.1:7447",
        base_port=8101,
        data_dir=run_dir / "data",
        env=list(env),
    )


@pytest.mark.parametrize(
    ("name", "secret"),
    [
        ("GEONAV_API_TOKEN", True),
        ("OPENAI_API_KEY", True),
        ("HF_TOKEN", True),
        ("GEONAV_ZENOH_PASSWORD", True),
        ("GEONAV_MEMORY_MERGE_RHO", False),
        ("GEONAV_SIMULATOR_WORLD_DIR", False),
        ("GEONAV_REASONER_KEYWORDS", False),
    ],
)
def test_secret_names(name, secret):
    assert is_secret_name(name) is secret


def test_secret_env_is_named_in_stack_json_and_kept_in_the_0600_file(tmp_path):
    layout = build_layout(_args(tmp_path, "GEONAV_API_TOKEN=tok-123", "GEONAV_MEMORY_MERGE_RHO=0.5"))
    layout.run_dir.mkdir(exist_ok=True)
    StackSecrets.generate(layout).save(layout.run_dir)
    layout.save()
    saved = (tmp_path / "stack.json").read_text()
    assert "tok-123" not in saved
    assert json.loads(saved)["secret_env"] == ["GEONAV_API_TOKEN"]
    loaded = StackLayout.load(tmp_path)
    assert loaded is not None and loaded.env["GEONAV_MEMORY_MERGE_RHO"] == "0.5" and not loaded.pending_secrets
    secrets = StackSecrets.load(tmp_path)
    assert secrets.env == {"GEONAV_API_TOKEN": "tok-123"}
    assert stat.S_IMODE(secrets_dir(tmp_path).stat().st_mode) == 0o700
    for name in (SECRETS_FILE, USERS_FILE, ROUTER_FILE):
        assert stat.S_IMODE((secrets_dir(tmp_path) / name).stat().st_mode) == 0o600


def test_each_process_gets_its_own_login_and_the_router_only_its_config(tmp_path):
    layout = build_layout(_args(tmp_path, "GEONAV_API_TOKEN=tok-123"))
    layout.run_dir.mkdir(exist_ok=True)
    secrets = StackSecrets.generate(layout)
    secrets.save(tmp_path)
    memory = secrets.env_for("memory", tmp_path)
    worker = secrets.env_for("worker-w1", tmp_path)
    assert memory["GEONAV_ZENOH_USER"] == "memory" and worker["GEONAV_ZENOH_USER"] == "worker-w1"
    assert memory["GEONAV_ZENOH_PASSWORD"] != worker["GEONAV_ZENOH_PASSWORD"]
    assert memory["GEONAV_STACK_TOKEN"] == secrets.stack_token and memory["GEONAV_API_TOKEN"] == "tok-123"
    router = secrets.env_for("router", tmp_path)
    assert set(router) == {"GEONAV_ROUTER_CONFIG_FILE"}
    conf = zenoh.Config.from_file(router["GEONAV_ROUTER_CONFIG_FILE"])  # what the router will load
    assert json.loads(conf.get_json("access_control"))["default_permission"] == "deny"
    users = Path(json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file"))).read_text().split()
    assert f"memory:{secrets.passwords['memory']}" in users and len(users) == len(SERVICE_ROLES) + 64
    assert StackSecrets.generate(layout).stack_token != secrets.stack_token  # fresh per stack
    StackSecrets.remove(tmp_path)
    assert not secrets_dir(tmp_path).exists()


def test_an_empty_secret_is_refused_before_anything_starts(tmp_path):
    with pytest.raises(ConfigError, match="GEONAV_API_TOKEN= is empty"):
        build_layout(_args(tmp_path, "GEONAV_API_TOKEN="))


def test_the_acl_names_every_login_and_gives_a_worker_only_its_own_keys():
    acl = access_control(["w0", "w1"])
    users = {u for s in acl["subjects"] for u in s["usernames"]}
    assert users == {*SERVICE_ROLES, "worker-w0", "worker-w1"}
    rules = {r["id"]: r for r in acl["rules"]}
    policy = next(p for p in acl["policies"] if p["id"] == worker_user("w1"))
    keys = {k for rid in policy["rules"] for k in rules[rid]["key_exprs"]}
    assert keys == {topics.worker_job("w1"), topics.liveliness("perception-worker", "w1"), "geonav/sim/frame/**"}
    asked = {k for rid in policy["rules"] if "query" in rules[rid]["messages"] for k in rules[rid]["key_exprs"]}
    assert asked == {"geonav/sim/frame/**"}  # a worker asks only for frames sent to it by reference
    asks_steps = {
        p["id"]
        for p in acl["policies"]
        for rid in p["rules"]
        if "query" in rules[rid]["messages"] and "geonav/sim/rpc/**" in rules[rid]["key_exprs"]
    }
    assert asks_steps == {"orchestrator"}
    puts_detections = {
        p["id"]
        for p in acl["policies"]
        for rid in p["rules"]
        if "put" in rules[rid]["messages"] and "geonav/perception/det/**" in rules[rid]["key_exprs"]
    }
    assert puts_detections == {"perception"}


def test_a_stack_token_given_with_env_is_the_stack_token(tmp_path):
    layout = build_layout(_args(tmp_path, "GEONAV_STACK_TOKEN=mine-0123456789"))
    secrets = StackSecrets.generate(layout)
    assert secrets.stack_token == "mine-0123456789"
    assert secrets.env_for("memory", tmp_path)["GEONAV_STACK_TOKEN"] == "mine-0123456789"


def test_geonav_secrets_writes_what_compose_interpolates(tmp_path):
    """compose.env holds every variable compose.yaml requires; the router files load in zenoh."""
    import re

    from services.cli.deploy_secrets import USERS_IN_CONTAINER, write_deploy_secrets
    from services.cli.stack_layout import StackError

    out = tmp_path / "secrets"
    variables = write_deploy_secrets(out)
    compose = (Path(__file__).resolve().parents[3] / "deploy" / "compose.yaml").read_text()
    required = set(re.findall(r"\$\{([A-Z0-9_]+):\?", compose))
    assert required <= set(variables), required - set(variables)
    env = dict(line.split("=", 1) for line in (out / "compose.env").read_text().splitlines())
    assert env == variables and len(set(variables.values())) == len(variables)
    assert stat.S_IMODE(out.stat().st_mode) == 0o700
    assert stat.S_IMODE((out / "compose.env").stat().st_mode) == 0o600
    conf = zenoh.Config.from_file(str(out / "router-acl.json5"))
    assert json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file")) == USERS_IN_CONTAINER
    users = dict(line.split(":", 1) for line in (out / "zenoh-users.txt").read_text().splitlines())
    assert users["memory"] == variables["ZENOH_PASSWORD_MEMORY"]
    with pytest.raises(StackError, match="--force"):
        write_deploy_secrets(out)
    assert write_deploy_secrets(out, force=True)["GEONAV_STACK_TOKEN"] != variables["GEONAV_STACK_TOKEN"]


@pytest.fixture(scope="module")
def deploy_secrets(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    from services.cli.deploy_secrets import write_deploy_secrets

    out = tmp_path_factory.mktemp("deploy") / "secrets"
    return out, write_deploy_secrets(out, workers=3, router_names=("geonav-a.example.org", "192.0.2.7"))


def _openssl(*args: str) -> str:
    import subprocess

    return subprocess.run(["openssl", *args], capture_output=True, text=True, check=True).stdout


def test_geonav_secrets_makes_a_stack_ca_and_a_certificate_per_router_and_role(deploy_secrets):
    from services.cli.deploy_secrets import COMPOSE_IDENTITIES

    out, _ = deploy_secrets
    tls = out / "tls"
    names = sorted(p.stem for p in tls.glob("*.pem") if p.stem != "ca")
    assert names == sorted(
        ["router", "simulator", "perception", "memory", "reasoner", "orchestrator", "cli", "perception-worker"]
    )
    for name in names:
        assert _openssl("verify", "-CAfile", str(tls / "ca.pem"), str(tls / f"{name}.pem")).strip().endswith("OK")
        text = _openssl("x509", "-in", str(tls / f"{name}.pem"), "-noout", "-text", "-subject")
        assert f"CN = {name}" in text
        assert "TLS Web Server Authentication, TLS Web Client Authentication" in text
        sans = set(
            _openssl("x509", "-in", str(tls / f"{name}.pem"), "-noout", "-ext", "subjectAltName")
            .split("\n")[1]
            .strip()
            .split(", ")
        )
        assert {
            f"DNS:{h}" for h in (name, f"{name}.geonav", f"{name}.geonav.svc", f"{name}.geonav.svc.cluster.local")
        } <= sans
        # only what compose bind-mounts is readable by the host user's group (the containers' uid)
        for path in (tls / f"{name}.pem", tls / f"{name}.key"):
            want = 0o640 if name in COMPOSE_IDENTITIES else 0o600
            assert stat.S_IMODE(path.stat().st_mode) == want, path
    router = _openssl("x509", "-in", str(tls / "router.pem"), "-noout", "-ext", "subjectAltName")
    for host in ("DNS:localhost", "IP Address:127.0.0.1", "DNS:geonav-a.example.org", "IP Address:192.0.2.7"):
        assert host in router
    ca = _openssl("x509", "-in", str(tls / "ca.pem"), "-noout", "-text")
    assert "CA:TRUE" in ca and "Certificate Sign" in ca
    assert not list(out.rglob("ca.key")), "the CA key is deleted once the leaves are signed"
    assert stat.S_IMODE(tls.stat().st_mode) == 0o700


def test_geonav_secrets_makes_one_login_per_kubernetes_worker(deploy_secrets):
    from services.cli.stack_acl import worker_user

    out, _ = deploy_secrets
    logins = out / "worker-logins"
    users = dict(line.split(":", 1) for line in (out / "zenoh-users.txt").read_text().splitlines())
    ids = [f"perception-worker-{i}" for i in range(3)]
    assert sorted(p.name for p in logins.iterdir()) == sorted(
        ["ca.pem", *(f"{w}.{ext}" for w in ids for ext in ("pem", "key", "password"))]
    )
    assert len({(logins / f"{w}.password").read_text() for w in ids}) == 3
    for wid in ids:
        assert users[worker_user(wid)] == (logins / f"{wid}.password").read_text().strip()
        assert f"CN = {worker_user(wid)}" in _openssl("x509", "-in", str(logins / f"{wid}.pem"), "-noout", "-subject")
        assert stat.S_IMODE((logins / f"{wid}.key").stat().st_mode) == 0o600
    assert worker_user("perception-worker-3") not in users


def test_geonav_secrets_refuses_more_workers_than_the_acl_names(tmp_path):
    from services.cli.deploy_secrets import write_deploy_secrets
    from services.cli.stack_acl import K8S_WORKERS
    from services.cli.stack_layout import StackError

    with pytest.raises(StackError, match="--workers"):
        write_deploy_secrets(tmp_path / "s", workers=K8S_WORKERS + 1)
    assert not (tmp_path / "s").exists()
