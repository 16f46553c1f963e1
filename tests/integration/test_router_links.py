"""Two real router processes linked by the deploy/zenoh examples, a client session on each.

This is the multi-host set-up on one machine: host B (say, a GPU box) runs perception workers
behind its own router, host A the rest. The examples are used as shipped except for the endpoints
and certificate paths, which point at free loopback ports and certificates made here with openssl.
"""

from __future__ import annotations

import asyncio
import json
import shutil
import subprocess
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh

from shared import topics
from shared.bus import Answer, Bus, IncomingQuery, Subscription
from shared.errors import BusError
from shared.settings import BusSettings
from tests.support.procs import REPO, Proc, free_port, wait_tcp

pytestmark = [pytest.mark.integration, pytest.mark.anyio]

ZENOH = REPO / "deploy" / "zenoh"


def render(example: Path, out: Path, overrides: dict[str, Any]) -> Path:
    """The example with some keys replaced (zenoh itself parses and checks both)."""
    conf = zenoh.Config.from_file(str(example))
    for key, value in overrides.items():
        conf.insert_json5(key, json.dumps(value))
    out.write_text(str(conf))
    return out


def router(name: str, config: Path, listen: list[str], tmp: Path, env: dict[str, str] | None = None) -> Proc:
    return Proc(
        ["serve", "router", "--id", name],
        env={
            "GEONAV_ROUTER_CONFIG_FILE": str(config),
            "GEONAV_ROUTER_LISTEN": json.dumps(listen),
            "GEONAV_ROUTER_LEASE_MS": "1000",
            **(env or {}),
        },
        log=tmp / f"{name}.log",
    ).start()


def port_of(endpoint: str) -> int:
    return int(endpoint.rsplit(":", 1)[1])


def started(proc: Proc, endpoint: str) -> Proc:
    try:
        wait_tcp(port_of(endpoint))
    except TimeoutError:
        proc.stop()
        raise RuntimeError(proc.output()) from None
    return proc


@pytest.fixture
async def sessions() -> AsyncIterator[Callable[..., Awaitable[Bus]]]:
    opened: list[Bus] = []

    async def open_on(endpoint: str, **kw: Any) -> Bus:
        bus = await Bus.open(BusSettings(endpoint=endpoint, lease_ms=1000, **kw), "test")
        opened.append(bus)
        return bus

    yield open_on
    for bus in opened:
        await bus.close()


async def until(check: Callable[[], Awaitable[bool]], timeout: float = 15.0, every: float = 0.1) -> None:
    deadline = asyncio.get_running_loop().time() + timeout
    while not await check():
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError("condition not met in time")
        await asyncio.sleep(every)


async def crosses(sender: Bus, receiver_sub: Subscription, key: str) -> None:
    """Put on ``key`` until the subscription on the other router gets it (declarations propagate)."""

    async def arrived() -> bool:
        await sender.put(key, b"across")
        try:
            msg = await asyncio.wait_for(receiver_sub.__aiter__().__anext__(), 0.2)
        except TimeoutError:
            return False
        return msg.payload == b"across" and msg.key == key

    await until(arrived)


async def assert_linked(a: Bus, b: Bus) -> None:
    """What the stack needs across hosts: pub/sub both ways, worker discovery and frame jobs."""
    dets = a.subscribe(topics.detections_all())
    obs = b.subscribe(topics.observations_all())
    await crosses(b, dets, topics.detections("e1"))
    await crosses(a, obs, topics.observation("e1"))

    async def detect(q: IncomingQuery) -> Answer:
        return Answer(b"batch for " + q.payload)

    b.declare_queryable(topics.worker_job("gpu-0"), detect)
    b.declare_token(topics.liveliness("perception-worker", "gpu-0"))

    async def worker_seen() -> bool:
        return topics.liveliness("perception-worker", "gpu-0") in await a.alive_tokens(
            topics.liveliness_of("perception-worker")
        )

    await until(worker_seen)
    replies = await a.get(topics.worker_job("gpu-0"), payload=b"frame 7")
    assert [r.payload for r in replies] == [b"batch for frame 7"]


async def test_routers_linked_by_the_multihost_examples(tmp_path, sessions):
    a_ep, b_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    conf_a = render(ZENOH / "multihost" / "router-a.json5", tmp_path / "a.json5", {})
    conf_b = render(ZENOH / "multihost" / "router-b.json5", tmp_path / "b.json5", {"connect/endpoints": [a_ep]})
    # B first: it keeps dialling A (timeout_ms -1, exit_on_failure false), so start order is free.
    rb = started(router("router-b", conf_b, [b_ep], tmp_path), b_ep)
    ra = None
    try:
        await asyncio.sleep(0.5)
        assert rb.alive(), rb.output()
        ra = started(router("router-a", conf_a, [a_ep], tmp_path), a_ep)
        a, b = await sessions(a_ep), await sessions(b_ep)

        async def b_linked() -> bool:
            return topics.liveliness("router", "router-b") in await a.alive_tokens(topics.liveliness_of("router"))

        await until(b_linked)
        await assert_linked(a, b)

        rb.stop()  # host B goes away: its workers leave the pool seen from host A

        async def worker_gone() -> bool:
            return not await a.alive_tokens(topics.liveliness_of("perception-worker"))

        await until(worker_gone)
    finally:
        rb.stop()
        if ra is not None:
            ra.stop()


async def test_routers_linked_by_settings_alone(tmp_path, sessions):
    """GEONAV_ROUTER_CONNECT on router B and the base router.json5 on both."""
    a_ep, b_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    base = ZENOH / "router.json5"
    ra = started(router("a", base, [a_ep], tmp_path), a_ep)
    rb = None
    try:
        rb = started(router("b", base, [b_ep], tmp_path, {"GEONAV_ROUTER_CONNECT": json.dumps([a_ep])}), b_ep)
        await assert_linked(await sessions(a_ep), await sessions(b_ep))
    finally:
        ra.stop()
        if rb is not None:
            rb.stop()


# --- TLS ------------------------------------------------------------------------------------


def openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=30)


def make_certs(d: Path) -> None:
    """A CA, router A's server certificate (for localhost) and client certificates for B and a client."""
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    openssl(
        "req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=GeoNav test CA", cwd=d
    )
    for name, san in (
        ("router-a", "DNS:localhost,IP:127.0.0.1"),
        ("router-b", "DNS:router-b"),
        ("client", "DNS:client"),
    ):
        openssl("req", *ec, "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}", cwd=d)
        (d / f"{name}.ext").write_text(f"subjectAltName={san}\n")
        sign = ["-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-days", "2", "-extfile", f"{name}.ext"]
        openssl("x509", "-req", "-in", f"{name}.csr", *sign, "-out", f"{name}.pem", cwd=d)


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command to make certificates")
async def test_tls_link_with_mutual_authentication(tmp_path, sessions):
    make_certs(tmp_path)
    c = {
        name: str(tmp_path / name)
        for name in ("ca.pem", "router-a.pem", "router-a.key", "router-b.pem", "router-b.key")
    }
    a_tcp, a_tls, b_ep = (
        f"tcp/127.0.0.1:{free_port()}",
        f"tls/localhost:{free_port()}",
        f"tcp/127.0.0.1:{free_port()}",
    )
    tls = "transport/link/tls/"
    conf_a = render(
        ZENOH / "tls" / "router-a.json5",
        tmp_path / "a.json5",
        {
            tls + "root_ca_certificate": c["ca.pem"],
            tls + "listen_certificate": c["router-a.pem"],
            tls + "listen_private_key": c["router-a.key"],
        },
    )
    conf_b = render(
        ZENOH / "tls" / "router-b.json5",
        tmp_path / "b.json5",
        {
            "connect/endpoints": [a_tls],
            tls + "root_ca_certificate": c["ca.pem"],
            tls + "connect_certificate": c["router-b.pem"],
            tls + "connect_private_key": c["router-b.key"],
        },
    )
    ra = started(router("router-a", conf_a, [a_tcp, a_tls.replace("localhost", "127.0.0.1")], tmp_path), a_tls)
    rb = None
    try:
        rb = started(router("router-b", conf_b, [b_ep], tmp_path), b_ep)
        a, b = await sessions(a_tcp), await sessions(b_ep)
        await assert_linked(a, b)

        # A service dialling the TLS listener with tls/client.json5 (CA + its own certificate).
        client_conf = render(
            ZENOH / "tls" / "client.json5",
            tmp_path / "client.json5",
            {
                tls + "root_ca_certificate": c["ca.pem"],
                tls + "connect_certificate": str(tmp_path / "client.pem"),
                tls + "connect_private_key": str(tmp_path / "client.key"),
            },
        )
        remote = await sessions(a_tls, config_file=client_conf)
        sub = b.subscribe(topics.applied_all())
        await crosses(remote, sub, topics.applied("e1"))

        # Without a client certificate (mTLS), or without the CA, or in plain TCP: refused.
        ca_only = render(
            ZENOH / "tls" / "client.json5",
            tmp_path / "ca-only.json5",
            {
                tls + "root_ca_certificate": c["ca.pem"],
                tls + "connect_certificate": None,
                tls + "connect_private_key": None,
                tls + "enable_mtls": False,
            },
        )
        with pytest.raises(BusError):
            await Bus.open(BusSettings(endpoint=a_tls, config_file=ca_only), "no-client-cert")
        with pytest.raises(BusError):
            await Bus.open(BusSettings(endpoint=a_tls), "no-ca")
        with pytest.raises(BusError):
            await Bus.open(BusSettings(endpoint=a_tls.replace("tls/", "tcp/")), "plain-tcp")
    finally:
        ra.stop()
        if rb is not None:
            rb.stop()
