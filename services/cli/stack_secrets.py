"""Per-stack credentials of `geonav up`, kept 0600 under ``<run-dir>/secrets/`` (a 0700 directory).

``up`` generates, for this stack only:

- a Zenoh password per login (each service role, ``cli`` and one per worker slot w0..w63), written
  as the router's usrpwd dictionary ``zenoh-users.txt``;
- ``router.json5``, the router's config: the usrpwd dictionary plus :func:`stack_acl.access_control`,
  laid over ``GEONAV_ROUTER_CONFIG_FILE`` when one is given (TLS, links);
- the stack token (``GEONAV_STACK_TOKEN``) that the internal HTTP APIs require;
- the values of secret ``--env`` variables (``GEONAV_API_TOKEN``…), which stack.json only names.

Each process gets its own login and the stack token in its environment when it is spawned
(:meth:`StackSecrets.env_for`); the router gets only the config path. ``down`` removes the directory,
so a new stack never reuses old credentials.
"""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from services.cli.stack_acl import SERVICE_ROLES, access_control, worker_user
from services.cli.stack_layout import MAX_WORKERS, StackError, StackLayout
from shared.errors import ConfigError

SECRETS_DIR = "secrets"
SECRETS_FILE = "stack-secrets.json"
USERS_FILE = "zenoh-users.txt"
ROUTER_FILE = "router.json5"
WORKER_SLOTS = [f"w{i}" for i in range(MAX_WORKERS)]


def secrets_dir(run_dir: Path) -> Path:
    return run_dir / SECRETS_DIR


def write_private(path: Path, text: str) -> None:
    """Write ``text`` so that only the owner can read it, also when the file existed with another mode."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, text.encode())
    finally:
        os.close(fd)


@dataclass
class StackSecrets:
    stack_token: str
    passwords: dict[str, str]  # Zenoh login → password
    env: dict[str, str] = field(default_factory=dict)  # secret --env values
    router_base: str | None = None  # the GEONAV_ROUTER_CONFIG_FILE the ACL was laid over

    @classmethod
    def generate(cls, layout: StackLayout) -> StackSecrets:
        users = [*SERVICE_ROLES, *(worker_user(w) for w in WORKER_SLOTS)]
        given = layout.pending_secrets.get("GEONAV_STACK_TOKEN")  # `--env GEONAV_STACK_TOKEN=...` wins
        return cls(
            stack_token=given or secrets.token_urlsafe(32),
            passwords={u: secrets.token_urlsafe(24) for u in users},
            env=dict(layout.pending_secrets),
            router_base=layout.env.get("GEONAV_ROUTER_CONFIG_FILE"),
        )

    # --- files ------------------------------------------------------------------------------

    def save(self, run_dir: Path) -> None:
        folder = secrets_dir(run_dir)
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        folder.chmod(0o700)
        body = {"stack_token": self.stack_token, "passwords": self.passwords, "env": self.env}
        write_private(folder / SECRETS_FILE, json.dumps({**body, "router_base": self.router_base}, indent=2))
        write_private(folder / USERS_FILE, "".join(f"{u}:{p}\n" for u, p in self.passwords.items()))
        write_private(folder / ROUTER_FILE, self._router_config(folder / USERS_FILE))

    def _router_config(self, users: Path) -> str:
        try:
            conf = zenoh.Config.from_file(self.router_base) if self.router_base else zenoh.Config()
            conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(users.resolve())))
            conf.insert_json5("access_control", json.dumps(access_control(WORKER_SLOTS)))
        except (zenoh.ZError, OSError, ValueError) as exc:
            raise ConfigError(f"cannot build the router's access control: {exc}") from exc
        return str(conf)

    @classmethod
    def load(cls, run_dir: Path) -> StackSecrets:
        path = secrets_dir(run_dir) / SECRETS_FILE
        try:
            data = json.loads(path.read_text())
            return cls(
                stack_token=str(data["stack_token"]),
                passwords={str(k): str(v) for k, v in data["passwords"].items()},
                env={str(k): str(v) for k, v in data.get("env", {}).items()},
                router_base=data.get("router_base"),
            )
        except FileNotFoundError:
            raise StackError(f"{path} is missing: this run directory was not started by `geonav up`") from None
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            raise StackError(f"{path} is unreadable ({exc}); run `geonav down` and `geonav up` again") from None

    @staticmethod
    def remove(run_dir: Path) -> None:
        folder = secrets_dir(run_dir)
        if folder.is_dir():
            for path in folder.iterdir():
                path.unlink(missing_ok=True)
            folder.rmdir()

    # --- what each process gets -------------------------------------------------------------

    def login(self, user: str) -> tuple[str, str]:
        try:
            return user, self.passwords[user]
        except KeyError:
            raise StackError(f"no Zenoh login for {user!r} in this stack") from None

    def env_for(self, name: str, run_dir: Path) -> dict[str, str]:
        """Environment of process ``name`` (``router``, a service, ``worker-<id>``): its secrets only."""
        if name == "router":
            return {"GEONAV_ROUTER_CONFIG_FILE": str((secrets_dir(run_dir) / ROUTER_FILE).resolve())}
        if name == "supervisor":  # reads this file itself when it restarts a process
            return {}
        user, password = self.login(name)
        return {
            **self.env,
            "GEONAV_STACK_TOKEN": self.stack_token,
            "GEONAV_ZENOH_USER": user,
            "GEONAV_ZENOH_PASSWORD": password,
        }
