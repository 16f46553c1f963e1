"""``geonav secrets --out DIR``: the credentials of a compose deployment, made once, kept out of git.

Compose cannot run code at ``up``, so what `geonav up` generates per stack is generated here ahead of
time, into a 0700 directory (``deploy/secrets/`` is git-ignored):

- ``compose.env`` (0600): the API token, the stack token and one Zenoh password per role, for
  ``docker compose --env-file deploy/secrets/compose.env``;
- ``zenoh-users.txt`` and ``router-acl.json5``: the router's usrpwd dictionary and its config (the
  per-role ACL of :func:`stack_acl.deploy_config`), bind-mounted into the router. They are 0644 so
  that the router's uid in its container can read them; the 0700 directory keeps other host users out.

Workers scale without fixed ids in compose, so they share the ``perception-worker`` login.
"""

from __future__ import annotations

import argparse
import json
import secrets
from pathlib import Path

from services.cli.stack_acl import DEPLOY_HEADER, DEPLOY_ROLES, LINK_ROUTER, SHARED_WORKER, deploy_config
from services.cli.stack_layout import StackError
from services.cli.stack_secrets import write_private

USERS_IN_CONTAINER = "/run/geonav/zenoh-users.txt"
FILES = ("compose.env", "zenoh-users.txt", "router-acl.json5")


def env_name(user: str) -> str:
    """The compose variable holding ``user``'s password: ``ZENOH_PASSWORD_PERCEPTION_WORKER``…"""
    return "ZENOH_PASSWORD_" + user.upper().replace("-", "_")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("secrets", help="generate the tokens and Zenoh logins of a compose deployment")
    p.add_argument("--out", type=Path, default=Path("deploy/secrets"), help="directory (created 0700)")
    p.add_argument("--force", action="store_true", help="replace existing files (every login changes)")
    p.set_defaults(handler=_secrets)


def write_deploy_secrets(out: Path, *, force: bool = False) -> dict[str, str]:
    """Write the three files; returns the compose variables (name → value)."""
    existing = [f for f in FILES if (out / f).exists()]
    if existing and not force:
        raise StackError(f"{out} already holds {', '.join(existing)} (--force replaces every credential)")
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    out.chmod(0o700)
    users = [*DEPLOY_ROLES, SHARED_WORKER, LINK_ROUTER]
    passwords = {u: secrets.token_urlsafe(24) for u in users}
    variables = {
        "GEONAV_API_TOKEN": secrets.token_urlsafe(32),
        "GEONAV_STACK_TOKEN": secrets.token_urlsafe(32),
        **{env_name(u): p for u, p in passwords.items()},
    }
    write_private(out / "compose.env", "".join(f"{k}={v}\n" for k, v in variables.items()))
    config = deploy_config()
    config["transport"]["auth"]["usrpwd"]["dictionary_file"] = USERS_IN_CONTAINER
    for name, text in (
        ("zenoh-users.txt", "".join(f"{u}:{p}\n" for u, p in passwords.items())),
        ("router-acl.json5", DEPLOY_HEADER + json.dumps(config, indent=2) + "\n"),
    ):
        write_private(out / name, text)
        (out / name).chmod(0o644)  # read through the bind mount by the router's uid (the dir is 0700)
    return variables


def _secrets(args: argparse.Namespace) -> int:
    write_deploy_secrets(args.out, force=args.force)
    print(f"wrote {', '.join(FILES)} to {args.out}: docker compose --env-file {args.out / 'compose.env'} ...")
    return 0
