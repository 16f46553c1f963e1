"""Where a `geonav up` stack lives: ports, endpoint, workers and public environment (``stack.json``).

``stack.json`` is meant to be read (by ``geonav status``, the benches, a person): it holds no secret.
Secret values given with ``--env`` (a name that looks like a token, password, secret or key) are
only *named* here (``secret_env``) and kept in the 0600 secrets file of :mod:`services.cli.stack_secrets`.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

from shared.errors import ConfigError, GeoNavError
from shared.settings import DEFAULT_PORTS, DEFAULT_ROUTER_ENDPOINT

HTTP_ORDER = ("simulator", "perception", "memory", "reasoner", "orchestrator")
MARKER = "services.cli"
#: Worker ids are w0..w63: the lowest free index is always taken, so a login exists for each one.
MAX_WORKERS = 64
#: ``--env`` names whose values never reach stack.json (matched anywhere in the upper-cased name).
_SECRET_NAME = re.compile(r"TOKEN|PASSWORD|PASSWD|SECRET|CREDENTIAL|(^|_)(API_)?KEY(_|$)")


class StackError(GeoNavError):
    code = "stack_error"


def is_secret_name(name: str) -> bool:
    return _SECRET_NAME.search(name.upper()) is not None


@dataclass
class StackLayout:
    run_dir: Path
    endpoint: str = DEFAULT_ROUTER_ENDPOINT
    host: str = "127.0.0.1"
    ports: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_PORTS))
    data_dir: Path = Path(".geonav/data")
    workers: list[str] = field(default_factory=list)
    worker_backend: str = "classical"
    env: dict[str, str] = field(default_factory=dict)
    secret_env: list[str] = field(default_factory=list)  # names only; the values are in the secrets file
    #: Values of ``secret_env`` between ``build_layout`` and the first ``start_stack``; never saved.
    pending_secrets: dict[str, str] = field(default_factory=dict, repr=False, compare=False)

    def url(self, service: str) -> str:
        return f"http://{self.host}:{self.ports[service]}"

    def save(self) -> None:
        data = asdict(self)
        del data["pending_secrets"]
        data["run_dir"] = str(self.run_dir)
        data["data_dir"] = str(self.data_dir)
        (self.run_dir / "stack.json").write_text(json.dumps(data, indent=2))

    @classmethod
    def load(cls, run_dir: Path) -> StackLayout | None:
        path = run_dir / "stack.json"
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text())
            data["run_dir"] = Path(data["run_dir"])
            data["data_dir"] = Path(data["data_dir"])
            data.pop("pending_secrets", None)
            return cls(**data)
        except (ValueError, TypeError, KeyError) as exc:
            raise StackError(f"{path} is unreadable ({exc}); remove it or run `geonav down`") from None


def parse_env(items: list[str]) -> dict[str, str]:
    env = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--env expects KEY=VALUE, got {item!r}")
        env[key] = value
    return env


def build_layout(args: argparse.Namespace) -> StackLayout:
    if args.perception_workers < 1 or args.perception_workers > MAX_WORKERS:
        # perception's /health is 503 without a live worker, so a stack needs at least one to be up
        raise ConfigError(f"--perception-workers must be between 1 and {MAX_WORKERS}")
    env = parse_env(args.env)
    secret = {k: v for k, v in env.items() if is_secret_name(k)}
    for key, value in secret.items():
        if not value.strip():  # an empty token would read as "auth on" and let an empty bearer through
            raise ConfigError(f"--env {key}= is empty: give it a value or leave it out")
    ports = {name: args.base_port + i for i, name in enumerate(HTTP_ORDER)}
    layout = StackLayout(
        run_dir=args.run_dir,
        endpoint=args.endpoint,
        ports=ports,
        data_dir=args.data_dir,
        workers=[f"w{i}" for i in range(args.perception_workers)],
        worker_backend=args.worker_backend,
        env={k: v for k, v in env.items() if k not in secret},
        secret_env=sorted(secret),
        pending_secrets=secret,
    )
    layout.env.setdefault("GEONAV_ZENOH_ENDPOINT", layout.endpoint)
    for name in ("simulator", "perception", "memory", "reasoner"):
        layout.env.setdefault(f"GEONAV_ORCHESTRATOR_{name.upper()}_URL", layout.url(name))
    return layout


def argv_of(layout: StackLayout, name: str) -> list[str]:
    """The ``python -m services.cli`` argv of process ``name`` (``router``, a service, ``worker-<id>``)."""
    if name == "router":
        return ["serve", "router", "--zenoh", layout.endpoint]
    if name.startswith("worker-"):
        wid = name.removeprefix("worker-")
        return [
            "serve",
            "perception-worker",
            "--id",
            wid,
            "--backend",
            layout.worker_backend,
            "--zenoh",
            layout.endpoint,
        ]
    if name not in HTTP_ORDER:
        raise StackError(f"no process {name!r} in this stack")
    port = str(layout.ports[name])
    return [
        "serve",
        name,
        "--host",
        layout.host,
        "--port",
        port,
        "--zenoh",
        layout.endpoint,
        "--data-dir",
        str(layout.data_dir),
    ]


def all_names(layout: StackLayout) -> list[str]:
    """Every process of the stack, in stop order: workers, services last to first, the router."""
    return [*(f"worker-{w}" for w in layout.workers), *reversed(HTTP_ORDER), "router"]
