"""The per-role Zenoh access-control list of a `geonav up` stack (zenoh 1.x ``access_control``).

Default deny. The router checks what a session *sends in* (ingress) against its login's role; what
it hands out (egress) is open under ``geonav/``, because a session only receives what its own,
checked, declarations asked for. Each role may only produce its own keys (shared/topics.py):

===================  ==========================================================================
simulator            puts observations; alone answers ``sim/rpc`` (step, republish)
perception           the dispatcher: reads observations, asks worker jobs, alone puts detections
worker-<id>          answers its own job key and declares its own liveliness token, nothing else
memory               reads detections, puts acks under ``geonav/memory/``
reasoner             its own keys
orchestrator         reads acks, alone asks ``sim/rpc``; its own keys
cli                  liveliness only (``geonav status`` / ``scale`` count workers)
bench                ``geonav bench perf``'s probe: subscribes anywhere (read-only), its own keys
===================  ==========================================================================

Every role may watch liveliness. ``geonav/**`` does not cover ``geonav/@live/...`` (a chunk starting
with ``@`` only matches literally), hence the separate ``@live`` key expressions.
"""

from __future__ import annotations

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
LIVE_ALL = f"{topics.LIVE}/**"
_OWN = ["put", "delete", "declare_queryable", "reply"]

#: role → [(messages, key expressions)] it may send in, besides watching liveliness.
_GRANTS: dict[str, list[tuple[list[str], list[str]]]] = {
    "simulator": [
        (["put"], ["geonav/sim/obs/**"]),
        (["declare_queryable", "reply"], ["geonav/sim/rpc/**"]),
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


def access_control(worker_ids: list[str]) -> dict[str, Any]:
    """The ``access_control`` section for the service roles and one login per worker id."""
    rules = [
        _rule("deliver", list(ALL_MESSAGES), ["geonav/**", LIVE_ALL], flows=("egress",)),
        _rule("watch-liveliness", ["declare_liveliness_subscriber", "liveliness_query"], [LIVE_ALL]),
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    users = [*SERVICE_ROLES, *(worker_user(w) for w in worker_ids)]
    subjects.append({"id": "stack", "usernames": users})
    policies.append({"id": "stack", "rules": ["deliver", "watch-liveliness"], "subjects": ["stack"]})
    for role in SERVICE_ROLES:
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
    for wid in worker_ids:
        user = worker_user(wid)
        job = topics.worker_job(wid)
        rules.append(_rule(f"{user}-serve", ["declare_queryable", "reply"], [job]))
        rules.append(_rule(f"{user}-token", ["liveliness_token"], [topics.liveliness("perception-worker", wid)]))
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "rules": [f"{user}-serve", f"{user}-token"], "subjects": [user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
