"""What a router hop, a TLS link and the ACL cost: round trips through real router processes.

    .venv/bin/python deploy/bench_links.py [--quick] [--json]

Topologies (each a fresh set of `geonav serve router` processes on loopback):
  one-router    pinger -> router -> echo                       (one host)
  two-routers   pinger -> router A -> router B -> echo         (multi-host, plain TCP link)
  tls-link      the same with the A-B link in mutual TLS        (deploy/zenoh/tls examples)
  acl-router    one router with usrpwd logins + the example ACL (deploy/zenoh/auth)
The pinger publishes on the detections key as the perception role and the echo (a separate
process, logged in as memory) answers on its applied key, so the ACL case checks the real rules.
Shared memory is off everywhere, as between hosts; loopback has no network latency, so these are
the software costs of each hop. Figures: median and p90 round-trip time in microseconds.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402
from pydantic import SecretStr  # noqa: E402

from services.bench.procs import free_port, wait_tcp  # noqa: E402
from shared import topics  # noqa: E402
from shared.bus import build_config  # noqa: E402
from shared.settings import BusSettings  # noqa: E402

PING = topics.detections("bench")
PONG = topics.applied("bench")
PAYLOADS = {"2KiB": 2048, "768KiB-frame": 512 * 512 * 3}
ZENOH = REPO / "deploy" / "zenoh"
NO_SHM = {"GEONAV_ZENOH_SHARED_MEMORY": "false"}
Login = tuple[str, str] | None


def render(example: Path, out: Path, overrides: dict[str, Any]) -> Path:
    conf = zenoh.Config.from_file(str(example))
    for key, value in overrides.items():
        conf.insert_json5(key, json.dumps(value))
    out.write_text(str(conf))
    return out


@contextmanager
def router(name: str, config: Path, listen: list[str], log: Path, env: dict[str, str] | None = None) -> Iterator[None]:
    environment = {
        **os.environ,
        **NO_SHM,
        "GEONAV_ROUTER_CONFIG_FILE": str(config),
        "GEONAV_ROUTER_LISTEN": json.dumps(listen),
        **(env or {}),
    }
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.cli", "serve", "router", "--id", name],
            cwd=REPO,
            env=environment,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    try:
        wait_tcp(int(listen[-1].rsplit(":", 1)[1]))
        yield
    finally:
        proc.terminate()
        proc.wait(10)


def settings(endpoint: str, login: tuple[str, str] | None) -> BusSettings:
    if login is None:
        return BusSettings(endpoint=endpoint, shared_memory=False)
    return BusSettings(endpoint=endpoint, shared_memory=False, user=login[0], password=SecretStr(login[1]))


@contextmanager
def echo(endpoint: str, login: tuple[str, str] | None) -> Iterator[None]:
    env = {**os.environ, **NO_SHM, "GEONAV_ZENOH_ENDPOINT": endpoint}
    if login:  # the real mechanism: GEONAV_ZENOH_USER / GEONAV_ZENOH_PASSWORD
        env.update(GEONAV_ZENOH_USER=login[0], GEONAV_ZENOH_PASSWORD=login[1])
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve()), "--echo"], cwd=REPO, env=env, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        raise RuntimeError("echo did not start")
    try:
        yield
    finally:
        proc.terminate()
        proc.wait(10)


def run_echo() -> None:
    session = zenoh.open(build_config(BusSettings()))  # everything from GEONAV_ZENOH_*
    pub = session.declare_publisher(PONG, congestion_control=zenoh.CongestionControl.BLOCK)
    session.declare_subscriber(PING, lambda s: pub.put(s.payload))
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    threading.Event().wait()


def round_trips(endpoint: str, login: Login, size: int, n: int, listen_login: Login = None) -> dict[str, float]:
    """``listen_login``: the role that may read the echo's acks (under the ACL only the orchestrator
    may; the pinger puts as perception), on a second session; None: the pinger's own session."""
    session = zenoh.open(build_config(settings(endpoint, login)))
    ears = zenoh.open(build_config(settings(endpoint, listen_login))) if listen_login else session
    try:
        got = threading.Event()
        ears.declare_subscriber(PONG, lambda _s: got.set())
        pub = session.declare_publisher(PING, congestion_control=zenoh.CongestionControl.BLOCK)
        payload = secrets.token_bytes(size)
        deadline = time.monotonic() + 20
        while not got.is_set():  # until the echo's subscription has crossed every router
            if time.monotonic() > deadline:
                raise RuntimeError("no echo")
            pub.put(payload)
            got.wait(0.1)
        samples = []
        for i in range(n + 20):
            got.clear()
            t0 = time.perf_counter_ns()
            pub.put(payload)
            if not got.wait(5):
                raise RuntimeError("a round trip was lost")
            if i >= 20:
                samples.append((time.perf_counter_ns() - t0) / 1000)
    finally:  # an open session's threads would keep the process alive after an error
        if ears is not session:
            ears.close()  # type: ignore[no-untyped-call]
        session.close()  # type: ignore[no-untyped-call]
    samples.sort()
    return {"median_us": round(statistics.median(samples), 1), "p90_us": round(samples[int(0.9 * len(samples))], 1)}


def make_certs(d: Path) -> None:
    """A CA, router A's server certificate (for localhost) and router B's client certificate."""

    def openssl(*a: str) -> None:
        subprocess.run(["openssl", *a], cwd=d, check=True, capture_output=True, timeout=30)

    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    openssl("req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=bench CA")
    for name, san in (("router-a", "DNS:localhost,IP:127.0.0.1"), ("router-b", "DNS:router-b")):
        openssl("req", *ec, "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}")
        (d / f"{name}.ext").write_text(f"subjectAltName={san}\n")
        sign = ["-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-days", "2", "-extfile", f"{name}.ext"]
        openssl("x509", "-req", "-in", f"{name}.csr", *sign, "-out", f"{name}.pem")


def topology(name: str, tmp: Path, stack: ExitStack) -> tuple[str, str, Login, Login, Login]:
    """Start the routers of one topology; returns (pinger endpoint, echo endpoint, pinger, echo and
    ack-reader logins)."""
    a, b = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    if name == "one-router":
        stack.enter_context(router("a", ZENOH / "router.json5", [a], tmp / "a.log"))
        return a, a, None, None, None
    if name == "two-routers":
        conf_b = render(ZENOH / "multihost" / "router-b.json5", tmp / "b.json5", {"connect/endpoints": [a]})
        stack.enter_context(router("a", ZENOH / "multihost" / "router-a.json5", [a], tmp / "a.log"))
        stack.enter_context(router("b", conf_b, [b], tmp / "b.log"))
        return a, b, None, None, None
    if name == "tls-link":
        make_certs(tmp)
        tls_ep = f"tls/localhost:{free_port()}"
        t = "transport/link/tls/"
        ca = str(tmp / "ca.pem")
        conf_a = render(
            ZENOH / "tls" / "router-a.json5",
            tmp / "a.json5",
            {
                t + "root_ca_certificate": ca,
                t + "listen_certificate": str(tmp / "router-a.pem"),
                t + "listen_private_key": str(tmp / "router-a.key"),
            },
        )
        conf_b = render(
            ZENOH / "tls" / "router-b.json5",
            tmp / "b.json5",
            {
                "connect/endpoints": [tls_ep],
                t + "root_ca_certificate": ca,
                t + "connect_certificate": str(tmp / "router-b.pem"),
                t + "connect_private_key": str(tmp / "router-b.key"),
            },
        )
        stack.enter_context(router("a", conf_a, [a, tls_ep.replace("localhost", "127.0.0.1")], tmp / "a.log"))
        stack.enter_context(router("b", conf_b, [b], tmp / "b.log"))
        return a, b, None, None, None
    if name == "acl-router":
        logins = {u: secrets.token_hex(8) for u in ("perception", "memory", "orchestrator")}
        (tmp / "users.txt").write_text("".join(f"{u}:{p}\n" for u, p in logins.items()))
        conf = render(
            ZENOH / "auth" / "router-acl.json5",
            tmp / "acl.json5",
            {"transport/auth/usrpwd/dictionary_file": str(tmp / "users.txt")},
        )
        stack.enter_context(router("a", conf, [a], tmp / "a.log"))
        acks = ("orchestrator", logins["orchestrator"])
        return a, a, ("perception", logins["perception"]), ("memory", logins["memory"]), acks
    raise ValueError(name)


def run(quick: bool = False) -> dict[str, Any]:
    n = 100 if quick else 500
    names = ["one-router", "two-routers", "acl-router"]
    if shutil.which("openssl"):
        names.insert(2, "tls-link")
    results: dict[str, Any] = {"round_trips_per_figure": n}
    for name in names:
        with tempfile.TemporaryDirectory() as tmp, ExitStack() as stack:
            ping_ep, echo_ep, ping_login, echo_login, acks = topology(name, Path(tmp), stack)
            stack.enter_context(echo(echo_ep, echo_login))
            results[name] = {label: round_trips(ping_ep, ping_login, size, n, acks) for label, size in PAYLOADS.items()}
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="100 round trips per figure instead of 500")
    parser.add_argument("--json", action="store_true", help="JSON instead of a table")
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)  # the echo process
    args = parser.parse_args()
    if args.echo:
        run_echo()
        return 0
    results = run(args.quick)
    if args.json:
        sys.stdout.write(json.dumps(results, indent=2) + "\n")
        return 0
    sys.stdout.write("| topology | payload | median RTT (µs) | p90 RTT (µs) |\n|---|---|---|---|\n")
    for name, figures in results.items():
        if isinstance(figures, dict):
            for label, f in figures.items():
                sys.stdout.write(f"| {name} | {label} | {f['median_us']} | {f['p90_us']} |\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
