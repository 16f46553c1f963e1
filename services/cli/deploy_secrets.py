"""``geonav secrets --out DIR``: the credentials of a compose or Kubernetes deployment, made once, kept out of git.

Compose cannot run code at ``up``, so what `geonav up` generates per stack is generated here ahead of
time, into a 0700 directory (``deploy/secrets/`` is git-ignored):

- ``compose.env`` (0600): the API token, the stack token, one Zenoh password per role and the group
  id the containers read the mounted files with, for ``docker compose --env-file``;
- ``zenoh-users.txt``: every login's ``user:password`` (the router's usrpwd dictionary, also the
  Kubernetes Secret's ``zenoh-users``), and ``router-acl.json5``: the compose router's config
  (the per-role ACL of :func:`stack_acl.deploy_config` on mutual TLS);
- ``tls/``: the stack CA's certificate and a key and certificate per router and per role
  (``<role>.pem`` / ``<role>.key``, names and subjectAltNames the compose service and the Kubernetes
  Service names), for compose's read-only mounts and the Kubernetes Secret ``geonav-tls``;
- ``worker-logins/``: for each of ``--workers`` StatefulSet ordinals, that worker's password,
  certificate and key (the Kubernetes Secret ``geonav-worker-logins``; each pod's init container
  copies its own and nothing else).

Files are 0600, except those compose bind-mounts into its containers: a bind mount keeps the host's
owner and mode and compose cannot change them, and the containers run as uid 10001, so those are
0640 and every compose service joins the host user's group (``group_add: SECRETS_GID``). The
0700 directories keep every other host user out either way.

Compose workers scale without fixed ids (``--scale``), so there they share the ``perception-worker``
login and certificate (docs/reliability.md says what that leaves open).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
from pathlib import Path

from services.cli.deploy_certs import Identity, make_certificates, service_hosts
from services.cli.stack_acl import (
    DEPLOY_HEADER,
    DEPLOY_ROLES,
    K8S_WORKERS,
    LINK_ROUTER,
    SHARED_WORKER,
    deploy_config,
    k8s_worker_ids,
    worker_user,
)
from services.cli.stack_layout import StackError
from services.cli.stack_secrets import write_private

USERS_IN_CONTAINER = "/run/geonav/zenoh-users.txt"
FILES = ("compose.env", "zenoh-users.txt", "router-acl.json5", "tls", "worker-logins")
#: The identities compose mounts into a container (the router and every compose service).
COMPOSE_IDENTITIES = (LINK_ROUTER, *(r for r in DEPLOY_ROLES if r != "cli"), SHARED_WORKER)
#: Names the router is always reached by besides its service names: the health check and tests.
ROUTER_LOCAL_NAMES = ("localhost", "127.0.0.1")
GROUP_READABLE = 0o640


def env_name(user: str) -> str:
    """The compose variable holding ``user``'s password: ``ZENOH_PASSWORD_PERCEPTION_WORKER``…"""
    return "ZENOH_PASSWORD_" + user.upper().replace("-", "_")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("secrets", help="generate the tokens, Zenoh logins and TLS certificates of a deployment")
    p.add_argument("--out", type=Path, default=Path("deploy/secrets"), help="directory (created 0700)")
    p.add_argument("--force", action="store_true", help="replace existing files (every credential changes)")
    p.add_argument(
        "--workers",
        type=int,
        default=K8S_WORKERS,
        help=f"Kubernetes worker logins, one per StatefulSet ordinal (1..{K8S_WORKERS}, the router's ACL)",
    )
    p.add_argument(
        "--router-name",
        action="append",
        default=[],
        metavar="HOST",
        help="another name or address the router is dialled at (host A of a multi-host set-up); repeatable",
    )
    p.set_defaults(handler=_secrets)


def write_deploy_secrets(
    out: Path, *, force: bool = False, workers: int = K8S_WORKERS, router_names: tuple[str, ...] = ()
) -> dict[str, str]:
    """Write every file above; returns the compose variables (name → value)."""
    if not 1 <= workers <= K8S_WORKERS:
        raise StackError(f"--workers must be 1..{K8S_WORKERS}: the Kubernetes router's ACL names that many")
    existing = [f for f in FILES if (out / f).exists()]
    if existing and not force:
        raise StackError(f"{out} already holds {', '.join(existing)} (--force replaces every credential)")
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    out.chmod(0o700)
    for folder in ("tls", "worker-logins"):  # no certificate of an earlier CA stays behind
        shutil.rmtree(out / folder, ignore_errors=True)
    worker_ids = k8s_worker_ids(workers)
    users = [*DEPLOY_ROLES, SHARED_WORKER, LINK_ROUTER, *(worker_user(w) for w in worker_ids)]
    passwords = {u: secrets.token_urlsafe(24) for u in users}
    variables = {
        "GEONAV_API_TOKEN": secrets.token_urlsafe(32),
        "GEONAV_STACK_TOKEN": secrets.token_urlsafe(32),
        "SECRETS_GID": str(os.getgid()),
        **{env_name(u): passwords[u] for u in (*DEPLOY_ROLES, SHARED_WORKER, LINK_ROUTER)},
    }
    write_private(out / "compose.env", "".join(f"{k}={v}\n" for k, v in variables.items()))
    config = deploy_config(USERS_IN_CONTAINER, tls=True)
    for name, text in (
        ("zenoh-users.txt", "".join(f"{u}:{p}\n" for u, p in passwords.items())),
        ("router-acl.json5", DEPLOY_HEADER + json.dumps(config, indent=2) + "\n"),
    ):
        write_private(out / name, text)
        (out / name).chmod(GROUP_READABLE)
    _write_tls(out / "tls", router_names)
    _write_worker_logins(out / "worker-logins", worker_ids, passwords)
    return variables


def _write_tls(folder: Path, router_names: tuple[str, ...]) -> None:
    router = Identity(LINK_ROUTER, service_hosts(LINK_ROUTER, (*ROUTER_LOCAL_NAMES, *router_names)))
    roles = [Identity(r, service_hosts(r)) for r in (*DEPLOY_ROLES, SHARED_WORKER)]
    for path in make_certificates(folder, [router, *roles]):
        if path.stem in (*COMPOSE_IDENTITIES, "ca"):
            path.chmod(GROUP_READABLE)


def _write_worker_logins(folder: Path, worker_ids: list[str], passwords: dict[str, str]) -> None:
    """One password, certificate and key per ordinal, named by the pod (``perception-worker-3.key``)."""
    make_certificates(folder, [Identity(worker_user(w), (w,)) for w in worker_ids])
    for wid in worker_ids:
        user = worker_user(wid)
        (folder / f"{user}.pem").rename(folder / f"{wid}.pem")
        (folder / f"{user}.key").rename(folder / f"{wid}.key")
        write_private(folder / f"{wid}.password", passwords[user] + "\n")


def _secrets(args: argparse.Namespace) -> int:
    write_deploy_secrets(args.out, force=args.force, workers=args.workers, router_names=tuple(args.router_name))
    print(f"wrote {', '.join(FILES)} to {args.out}: docker compose --env-file {args.out / 'compose.env'} ...")
    return 0
