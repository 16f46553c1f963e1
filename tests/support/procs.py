"""Real processes for integration tests: the router, a service, a worker."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx

from services.bench.procs import free_port, wait_tcp

REPO = Path(__file__).resolve().parents[2]


class Proc:
    """A ``python -m services.cli ...`` child with its output in a log file."""

    def __init__(self, argv: list[str], env: dict[str, str] | None = None, log: Path | None = None) -> None:
        self.argv = argv
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.log_path = log or Path(os.environ.get("TMPDIR", "/tmp")) / f"geonav-test-{os.getpid()}-{id(self)}.log"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> Proc:
        self._log = open(self.log_path, "wb")  # noqa: SIM115 — closed in stop()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "services.cli", *self.argv],
            cwd=REPO,
            env=self.env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        return self

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def signal(self, sig: int) -> None:
        assert self.proc is not None
        self.proc.send_signal(sig)

    def kill(self) -> None:
        if self.alive():
            self.signal(signal.SIGKILL)
            assert self.proc is not None
            self.proc.wait(5)

    def stop(self, grace: float = 5.0) -> None:
        if self.proc is None:
            return
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGCONT)
            self.signal(signal.SIGTERM)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.kill()
        self._log.close()

    def output(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""


class RouterProcess(Proc):
    def __init__(self, endpoint: str) -> None:
        self.endpoint = endpoint
        self.port = int(endpoint.rsplit(":", 1)[1])
        super().__init__(["serve", "router", "--zenoh", endpoint])

    def start(self) -> RouterProcess:
        super().start()
        wait_tcp(self.port)
        return self


class ServiceProcess(Proc):
    """An HTTP service on a free port, connected to ``endpoint``; ``start`` waits for /health."""

    def __init__(self, service: str, endpoint: str, *, data_dir: Path, env: dict[str, str] | None = None) -> None:
        self.service = service
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        argv = ["serve", service, "--port", str(self.port), "--zenoh", endpoint, "--data-dir", str(data_dir)]
        super().__init__(argv, env={"GEONAV_ZENOH_LEASE_MS": "1000", **(env or {})})

    def start(self, timeout: float = 60.0) -> ServiceProcess:
        super().start()
        self.wait_healthy(timeout)
        return self

    def wait_healthy(self, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not self.alive():
                raise RuntimeError(f"{self.service} exited:\n{self.output()[-3000:]}")
            try:
                if httpx.get(f"{self.url}/health", timeout=0.5).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise TimeoutError(f"{self.service} not healthy in {timeout}s:\n{self.output()[-3000:]}")


@contextlib.contextmanager
def fake_openai_server(log: Path | None = None) -> Iterator[str]:
    """The fault-scripting OpenAI-protocol server (``services.reasoner.tools.fake_openai``) as a real
    process on a free port; yields its base URL (without ``/v1``)."""
    port = free_port()
    with open(log or os.devnull, "wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.reasoner.tools.fake_openai", "--port", str(port)],
            cwd=REPO,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            wait_tcp(port, 30)
            yield f"http://127.0.0.1:{port}"
        finally:
            proc.terminate()
            proc.wait(10)
