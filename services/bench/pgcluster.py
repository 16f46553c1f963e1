"""A throwaway PostgreSQL cluster: Debian's server binaries, a temp directory, loopback.

A tool of the scaling bench (:mod:`services.bench.scale`) and of the tests (``tests/support/postgres.py``
re-exports it). Why a real server and not a mock: what the PostgreSQL store relies on (row locks with SKIP LOCKED,
unique violations as conflicts, transactions across connections) is exactly what a mock would
pretend. ``initdb`` refuses to run as root, so as root the cluster belongs to the ``postgres`` system
user (created by the Debian package); otherwise to whoever runs the tests. ``fsync=off``: the
cluster dies with the test, and durability across a crash of the *server* is not what is tested.
"""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path


def server_bindir() -> Path | None:
    """Where Debian's PostgreSQL server binaries are, or None when the server is not installed."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(Path(p).parts[-3]))
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    return Path(initdb).resolve().parent if initdb else None


def unavailable_reason() -> str | None:
    """Why a cluster cannot be started here (None: it can)."""
    if server_bindir() is None:
        return "PostgreSQL server binaries not installed (make postgres installs Debian's package)"
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no postgres system user to own the cluster"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Cluster:
    root: Path
    port: int
    bindir: Path
    user: str = "geonav"

    def dsn(self, database: str = "geonav") -> str:
        return f"postgresql://{self.user}@127.0.0.1:{self.port}/{database}"

    def _run(self, *argv: str, check: bool = True) -> subprocess.CompletedProcess[str]:
        prefix = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        return subprocess.run(
            [*prefix, str(self.bindir / argv[0]), *argv[1:]], capture_output=True, text=True, check=check, timeout=60
        )

    def start(self) -> None:
        data, sock = self.root / "data", self.root / "sock"
        if os.geteuid() == 0:
            shutil.chown(self.root, "postgres")
        self._run("initdb", "-D", str(data), "-U", self.user, "--auth=trust", "-E", "UTF8", "--no-sync")
        sock.mkdir()
        if os.geteuid() == 0:
            shutil.chown(sock, "postgres")
        options = f"-p {self.port} -k {sock} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=200"
        self._run("pg_ctl", "-D", str(data), "-o", options, "-l", str(self.root / "server.log"), "-w", "start")
        self._run("createdb", "-h", "127.0.0.1", "-p", str(self.port), "-U", self.user, "geonav")

    def create_database(self, name: str) -> str:
        self._run("createdb", "-h", "127.0.0.1", "-p", str(self.port), "-U", self.user, name)
        return self.dsn(name)

    def stop(self, mode: str = "immediate") -> None:
        self._run("pg_ctl", "-D", str(self.root / "data"), "-m", mode, "-w", "stop", check=False)

    def restart(self) -> None:
        """Stop and start the same cluster (the database-down fault)."""
        self.stop()
        data, sock = self.root / "data", self.root / "sock"
        options = f"-p {self.port} -k {sock} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=200"
        self._run("pg_ctl", "-D", str(data), "-o", options, "-l", str(self.root / "server.log"), "-w", "start")


@contextlib.contextmanager
def throwaway_cluster() -> Iterator[Cluster]:
    bindir = server_bindir()
    assert bindir is not None, unavailable_reason()
    root = Path(tempfile.mkdtemp(prefix="geonav-pg-"))
    os.chmod(root, 0o755)
    cluster = Cluster(root=root, port=_free_port(), bindir=bindir)
    try:
        cluster.start()
        yield cluster
    finally:
        cluster.stop()
        shutil.rmtree(root, ignore_errors=True)
