"""Mutual TLS on a real router with what `geonav secrets` makes: the compose router's own config.

The router loads the generated ``router-acl.json5`` (per-role ACL, ``enable_mtls``) with only its
paths pointed from the container's ``/etc/geonav/tls`` and ``/run/geonav`` at the generated files,
and listens on ``tls/127.0.0.1:<port>``. A session with a certificate of the stack CA and its login
exchanges a message; one without a certificate, with a certificate of another CA, over plain TCP or
without a login cannot open a session.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest
import zenoh

from services.cli.deploy_certs import Identity, make_certificates
from services.cli.deploy_secrets import USERS_IN_CONTAINER, write_deploy_secrets
from services.cli.stack_acl import DEPLOY_TLS, TLS_DIR
from shared import topics
from shared.bus import Bus
from shared.errors import BusError
from shared.settings import BusSettings
from tests.support.procs import Proc, free_port, wait_tcp

pytestmark = [pytest.mark.integration, pytest.mark.anyio]


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path, dict[str, str]]]:
    out = tmp_path_factory.mktemp("tls") / "secrets"
    variables = write_deploy_secrets(out, workers=1)
    tls = out / "tls"
    conf = zenoh.Config.from_file(str(out / "router-acl.json5"))
    conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(out / "zenoh-users.txt")))
    here = {"ca.pem": tls / "ca.pem", "tls.crt": tls / "router.pem", "tls.key": tls / "router.key"}
    for key, value in DEPLOY_TLS.items():
        if isinstance(value, str):
            conf.insert_json5(f"transport/link/tls/{key}", json.dumps(str(here[value.removeprefix(TLS_DIR + "/")])))
    config = out / "router-here.json5"
    config.write_text(str(conf))
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    proc = Proc(
        ["serve", "router", "--zenoh", endpoint, "--id", "tls"],
        env={"GEONAV_ROUTER_CONFIG_FILE": str(config)},
        log=out.parent / "router.log",
    ).start()
    try:
        wait_tcp(port)
    except TimeoutError:
        proc.stop()
        raise RuntimeError(proc.output()) from None
    yield endpoint, out, variables
    proc.stop()


def settings(endpoint: str, out: Path, role: str, password: str | None, *, cert_dir: Path | None = None) -> BusSettings:
    certs = cert_dir or out / "tls"
    return BusSettings(
        endpoint=endpoint,
        user=role if password else None,
        password=password,
        tls_root_ca=out / "tls" / "ca.pem",
        tls_certificate=certs / f"{role}.pem",
        tls_private_key=certs / f"{role}.key",
        lease_ms=1000,
    )


@pytest.fixture
async def sessions(deployment) -> AsyncIterator[tuple[Bus, Bus]]:
    endpoint, out, variables = deployment
    perception = await Bus.open(settings(endpoint, out, "perception", variables["ZENOH_PASSWORD_PERCEPTION"]), "p")
    memory = await Bus.open(settings(endpoint, out, "memory", variables["ZENOH_PASSWORD_MEMORY"]), "m")
    yield perception, memory
    await perception.close()
    await memory.close()


async def test_a_session_with_a_certificate_of_the_stack_ca_exchanges_messages(sessions):
    perception, memory = sessions
    sub = memory.subscribe(topics.detections_all())
    for _ in range(100):  # until the subscription has reached the router; then the first put arrives
        await perception.put(topics.detections("e1"), b"over mTLS")
        try:
            msg = await asyncio.wait_for(sub.__aiter__().__anext__(), 0.2)  # a fresh iterator each try
        except TimeoutError:
            continue
        assert msg.payload == b"over mTLS"
        return
    raise AssertionError("no message over TLS in 20 s")


async def test_sessions_without_a_valid_certificate_cannot_open(deployment, tmp_path):
    endpoint, out, variables = deployment
    password = variables["ZENOH_PASSWORD_MEMORY"]
    other_ca = tmp_path / "other"
    make_certificates(other_ca, [Identity("memory", ("memory",))])
    attempts = {
        "no certificate": BusSettings(
            endpoint=endpoint, user="memory", password=password, tls_root_ca=out / "tls" / "ca.pem"
        ),
        "another CA's certificate": settings(endpoint, out, "memory", password, cert_dir=other_ca),
        "plain TCP": BusSettings(endpoint=endpoint.replace("tls/", "tcp/"), user="memory", password=password),
        "a valid certificate but no login": settings(endpoint, out, "memory", None),
    }
    for what, attempt in attempts.items():
        with pytest.raises(BusError, match="cannot reach the Zenoh router"):
            await Bus.open(attempt, what)
            raise AssertionError(f"a session with {what} opened")


def test_the_router_config_names_the_container_paths_compose_mounts(deployment):
    _, out, _ = deployment
    tls = json.loads(zenoh.Config.from_file(str(out / "router-acl.json5")).get_json("transport/link/tls"))
    assert tls["enable_mtls"] is True and tls["listen_certificate"] == f"{TLS_DIR}/tls.crt"
    assert (
        json.loads(
            zenoh.Config.from_file(str(out / "router-acl.json5")).get_json("transport/auth/usrpwd/dictionary_file")
        )
        == USERS_IN_CONTAINER
    )


def test_tls_settings_become_zenoh_keys_and_a_router_listens_with_its_certificate(tmp_path):
    from shared.bus import build_config
    from shared.errors import ConfigError

    files = {
        "tls_root_ca": tmp_path / "ca.pem",
        "tls_certificate": tmp_path / "c.pem",
        "tls_private_key": tmp_path / "c.key",
    }
    client = json.loads(build_config(BusSettings(**files)).get_json("transport/link/tls"))
    assert client["root_ca_certificate"] == str(files["tls_root_ca"]) and client["enable_mtls"] is True
    assert client["connect_certificate"] == str(files["tls_certificate"]) and client["listen_certificate"] is None
    router = json.loads(build_config(BusSettings(**files), mode="router").get_json("transport/link/tls"))
    assert router["listen_private_key"] == str(files["tls_private_key"]) and router["enable_mtls"] is True
    with pytest.raises(ConfigError, match="go together"):
        build_config(BusSettings(tls_certificate=files["tls_certificate"]))
    (tmp_path / "pw").write_text("s3cret\n")
    conf = build_config(BusSettings(user="worker-w0", password_file=tmp_path / "pw"))
    assert json.loads(conf.get_json("transport/auth/usrpwd/password")) == "s3cret"
