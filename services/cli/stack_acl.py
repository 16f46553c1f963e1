"""The per-role Zenoh access-control list of a `geonav up` stack (zenoh 1.x ``access_control``).

Default deny. The router checks what a session *sends in* (ingress) against its login's role; what
it hands out (egress) is open under ``geonav/``, because a session only receives what its own,
checked, declarations asked for. Each role may only produce its own keys (shared/topics.py):

===================  ==========================================================================
simulator            puts observations; alone answers ``sim/rpc`` (step, republish) and ``sim/frame``
perception           the dispatcher: reads observations, asks worker jobs, alone puts detections
worker-<id>          answers its own job key, fetches frames sent by reference (``sim/frame``, the
                     simulator checks the run token) and declares its own liveliness token
memory               reads detections, puts acks under ``geonav/memory/``
reasoner             its own keys
orchestrator         reads acks, alone asks ``sim/rpc``; its own keys
cli                  liveliness only (``geonav status`` / ``scale`` count workers)
bench                ``geonav bench perf``'s probe: subscribes anywhere (read-only), its own keys
===================  ==========================================================================

Every role may watch liveliness. ``geonav/**`` does not cover ``geonav/@live/...`` (a chunk starting
with ``@`` only matches literally), hence the separate ``@live`` key expressions.

Deployments whose workers scale without fixed ids (compose ``--scale``) use one shared
``perception-worker`` login that may answer any job key, and a linked router logs in as ``router``:
``python -m services.cli.stack_acl`` prints that variant, which is deploy/zenoh/auth/router-acl.json5
(a test keeps the two equal). Kubernetes runs its workers as a StatefulSet, so each pod has a stable
name (``perception-worker-<ordinal>``) and its own login ``worker-perception-worker-<ordinal>``
(:func:`k8s_config`): there a worker may answer only its own job key, as under `geonav up`.
Both deployment variants listen and dial over mutual TLS (:data:`DEPLOY_TLS`).
"""

from __future__ import annotations

import json
import sys
from typing import Any

from shared import topics

ALL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
SERVICE_ROLES = ("simulator", "perception", "memory", "reasoner", "orchestrator", "cli", "bench")
#: The roles of a compose / Kubernetes deployment (no bench probe there).
DEPLOY_ROLES = ("simulator", "perception", "memory", "reasoner", "orchestrator", "cli")
SHARED_WORKER = "perception-worker"
LINK_ROUTER = "router"
LIVE_ALL = f"{topics.LIVE}/**"
_OWN = ["put", "delete", "declare_queryable", "reply"]
FRAMES = "geonav/sim/frame/**"  # topics.frame: frames held by the simulator for the assigned worker

#: role → [(messages, key expressions)] it may send in, besides watching liveliness.
_GRANTS: dict[str, list[tuple[list[str], list[str]]]] = {
    "simulator": [
        (["put"], ["geonav/sim/obs/**"]),
        (["declare_queryable", "reply"], ["geonav/sim/rpc/**", FRAMES]),
    ],
    "perception": [
        (["declare_subscriber"], ["geonav/sim/obs/**"]),
        (["query"], ["geonav/perception/worker/*/job/**"]),
        (["put"], ["geonav/perception/det/**"]),
    ],
    "memory": [
        (["declare_subscriber"], ["geonav/perception/det/**"]),
        (_OWN, ["geonav/memory/**"]),
    ],
    "reasoner": [(_OWN, ["geonav/reasoner/**"])],
    "orchestrator": [
        (["declare_subscriber"], ["geonav/memory/applied/**"]),
        (["query"], ["geonav/sim/rpc/**"]),
        (_OWN, ["geonav/orchestrator/**"]),
    ],
    "cli": [],
    "bench": [
        (["declare_subscriber"], ["geonav/**"]),
        (list(ALL_MESSAGES), ["geonav/bench/**"]),
    ],
}


def worker_user(worker_id: str) -> str:
    """The login of one perception worker (the process name in the run directory, too)."""
    return f"worker-{topics.chunk(worker_id)}"


def _rule(rid: str, messages: list[str], keys: list[str], flows: tuple[str, ...] = ("ingress",)) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "messages": messages, "flows": list(flows), "key_exprs": keys}


def access_control(
    worker_ids: list[str],
    *,
    roles: tuple[str, ...] = SERVICE_ROLES,
    shared_worker: bool = False,
    link_router: bool = False,
) -> dict[str, Any]:
    """The ``access_control`` section: ``roles``, one login per worker id, and optionally the shared
    worker login and a linked router's."""
    rules = [
        _rule("deliver", list(ALL_MESSAGES), ["geonav/**", LIVE_ALL], flows=("egress",)),
        _rule("watch-liveliness", ["declare_liveliness_subscriber", "liveliness_query"], [LIVE_ALL]),
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    users = [*roles, *([SHARED_WORKER] if shared_worker else []), *(worker_user(w) for w in worker_ids)]
    subjects.append({"id": "stack", "usernames": users})
    policies.append({"id": "stack", "rules": ["deliver", "watch-liveliness"], "subjects": ["stack"]})
    for role in roles:
        names = []
        for i, (messages, keys) in enumerate(_GRANTS[role]):
            names.append(f"{role}-{i}")
            rules.append(_rule(names[-1], messages, keys))
        if role not in ("cli", "bench"):
            names.append(f"{role}-token")
            rules.append(_rule(names[-1], ["liveliness_token"], [topics.liveliness_of(role)]))
        subjects.append({"id": role, "usernames": [role]})
        if names:
            policies.append({"id": role, "rules": names, "subjects": [role]})
    if shared_worker:
        rules.append(_rule(f"{SHARED_WORKER}-serve", ["declare_queryable", "reply"], ["geonav/perception/worker/**"]))
        rules.append(_rule(f"{SHARED_WORKER}-token", ["liveliness_token"], [topics.liveliness_of(SHARED_WORKER)]))
        rules.append(_rule(f"{SHARED_WORKER}-fetch", ["query"], [FRAMES]))
        subjects.append({"id": SHARED_WORKER, "usernames": [SHARED_WORKER]})
        rids = [f"{SHARED_WORKER}-serve", f"{SHARED_WORKER}-token", f"{SHARED_WORKER}-fetch"]
        policies.append({"id": SHARED_WORKER, "rules": rids, "subjects": [SHARED_WORKER]})
    if link_router:
        rules.append(_rule("link", list(ALL_MESSAGES), ["geonav/**", LIVE_ALL], flows=("ingress", "egress")))
        subjects.append({"id": LINK_ROUTER, "usernames": [LINK_ROUTER]})
        policies.append({"id": LINK_ROUTER, "rules": ["link"], "subjects": [LINK_ROUTER]})
    for wid in worker_ids:
        user = worker_user(wid)
        job = topics.worker_job(wid)
        rules.append(_rule(f"{user}-serve", ["declare_queryable", "reply"], [job]))
        rules.append(_rule(f"{user}-token", ["liveliness_token"], [topics.liveliness("perception-worker", wid)]))
        rules.append(_rule(f"{user}-fetch", ["query"], [FRAMES]))
        subjects.append({"id": user, "usernames": [user]})
        rids = [f"{user}-serve", f"{user}-token", f"{user}-fetch"]
        policies.append({"id": user, "rules": rids, "subjects": [user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


DEPLOY_HEADER = """\
// User/password logins and a per-role access-control list for a GeoNav router (zenoh 1.x).
// GENERATED by `python -m services.cli.stack_acl > deploy/zenoh/auth/router-acl.json5`
// (services/cli/stack_acl.py explains every rule); `geonav up` builds the same list per stack,
// with one login per worker id instead of the shared `perception-worker` login.
//
//   GEONAV_ROUTER_CONFIG_FILE=/etc/geonav/zenoh/auth/router-acl.json5
//   every service / worker:  GEONAV_ZENOH_USER=<its role>  GEONAV_ZENOH_PASSWORD=<its password>
//   a linked router (host B): GEONAV_ZENOH_USER=router      GEONAV_ZENOH_PASSWORD=...
//
// The dictionary holds one `user:password` per line (users.example.txt names the users); mount it
// from a secret. A session without valid credentials is refused when it opens; then every message
// a session sends in is checked against its role (default deny): only the simulator answers
// geonav/sim/rpc and only the orchestrator asks; only the dispatcher (`perception`) puts
// detections and asks worker jobs; workers only answer jobs; `cli` only watches liveliness.
"""


#: Where the Kubernetes router reads the usrpwd dictionary (the Secret's ``zenoh-users`` key).
K8S_USERS_FILE = "/etc/geonav/secrets/zenoh-users.txt"
#: How many StatefulSet ordinals have a login in Kubernetes (the CPU overlay's maxReplicas).
K8S_WORKERS = 16
K8S_WORKER_SET = "perception-worker"  # the StatefulSet, so its pods are perception-worker-<ordinal>
#: Where every deployed process finds its TLS material (a Secret's items in Kubernetes, read-only
#: bind mounts of ``geonav secrets``' files in compose): the stack CA, its own certificate and key.
TLS_DIR = "/etc/geonav/tls"
TLS_ROOT_CA, TLS_CERTIFICATE, TLS_PRIVATE_KEY = f"{TLS_DIR}/ca.pem", f"{TLS_DIR}/tls.crt", f"{TLS_DIR}/tls.key"
#: The router's TLS: it listens with its certificate and requires one signed by the stack CA from
#: every client (``enable_mtls``); as a dialling router (host B) it presents the same certificate
#: and checks that host A's names the host it dialled.
DEPLOY_TLS: dict[str, Any] = {
    "root_ca_certificate": TLS_ROOT_CA,
    "listen_certificate": TLS_CERTIFICATE,
    "listen_private_key": TLS_PRIVATE_KEY,
    "connect_certificate": TLS_CERTIFICATE,
    "connect_private_key": TLS_PRIVATE_KEY,
    "enable_mtls": True,
    "verify_name_on_connect": True,
    "close_link_on_expiration": True,
}


def k8s_worker_ids(count: int = K8S_WORKERS) -> list[str]:
    """The worker ids of a StatefulSet's pods: their pod names."""
    return [f"{K8S_WORKER_SET}-{i}" for i in range(count)]


def deploy_config(
    users_file: str = "/etc/geonav/zenoh/auth/users.txt", *, worker_ids: list[str] | None = None, tls: bool = False
) -> dict[str, Any]:
    """A deployed router's whole configuration: deploy/zenoh/auth/router-acl.json5 by default (shared
    worker login, no TLS); ``worker_ids`` gives each worker its own login instead of the shared one."""
    transport: dict[str, Any] = {"auth": {"usrpwd": {"dictionary_file": users_file}}}
    if tls:
        transport["link"] = {"tls": dict(DEPLOY_TLS)}
    acl = access_control(worker_ids or [], roles=DEPLOY_ROLES, shared_worker=not worker_ids, link_router=True)
    return {
        "mode": "router",
        "transport": transport,
        "access_control": acl,
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }


def k8s_config() -> dict[str, Any]:
    """The Kubernetes router's configuration (its ConfigMap's router-acl.json5): mutual TLS and one
    login per StatefulSet ordinal."""
    return deploy_config(K8S_USERS_FILE, worker_ids=k8s_worker_ids(), tls=True)


if __name__ == "__main__":
    sys.stdout.write(DEPLOY_HEADER + json.dumps(deploy_config(), indent=2) + "\n")
