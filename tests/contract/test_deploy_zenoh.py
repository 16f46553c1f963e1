"""deploy/zenoh: the example configurations load in zenoh 1.x and the ACL matches shared/topics.py.

zenoh refuses unknown keys when it parses a configuration, so loading each file is a real check of
the key names. The ACL checks evaluate the example's rules for each role the way the router does
for one message (explicit deny > explicit allow > default) — the real router is exercised by
tests/integration/test_zenoh_acl.py.
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Any

import pytest
import zenoh

from shared import topics
from shared.bus import build_config
from shared.settings import BusSettings

REPO = Path(__file__).resolve().parents[2]
ZENOH = REPO / "deploy" / "zenoh"
FILES = sorted(ZENOH.rglob("*.json5"))
ROUTER_FILES = [f for f in FILES if f.name != "client.json5"]
ACL = json.loads(zenoh.Config.from_file(str(ZENOH / "auth" / "router-acl.json5")).get_json("access_control"))
SERVICES = ("simulator", "perception", "perception-worker", "memory", "reasoner", "orchestrator")
#: Keys whose producer is exactly one role (besides a linked router, which relays everything).
EXCLUSIVE = {
    topics.observation("e1"): ("simulator", "put"),
    topics.sim_step_rpc(): ("simulator", "declare_queryable"),
    topics.sim_republish_rpc(): ("simulator", "declare_queryable"),
    topics.frame("e1", 1): ("simulator", "declare_queryable"),
    topics.detections("e1"): ("perception", "put"),
    topics.worker_job("w1"): ("perception-worker", "declare_queryable"),
    topics.applied("e1"): ("memory", "put"),
}


def name(path: Path) -> str:
    return path.relative_to(ZENOH).as_posix()


@pytest.mark.parametrize("path", FILES, ids=name)
def test_every_example_loads_through_the_settings(path):
    conf = zenoh.Config.from_file(str(path))  # unknown keys are an error here
    if path in ROUTER_FILES:
        assert json.loads(conf.get_json("mode")) == "router"
        # listen/endpoints come from GEONAV_ROUTER_LISTEN; a value here would be overwritten
        assert conf.get_json("listen/endpoints") == zenoh.Config().get_json("listen/endpoints")
        built = build_config(BusSettings(config_file=path), mode="router", listen=["tcp/127.0.0.1:7447"])
    else:
        built = build_config(BusSettings(config_file=path, endpoint="tls/geonav-a.example.org:7448"))
    assert json.loads(built.get_json("scouting/multicast/enabled")) is False


def test_certificate_paths_live_under_etc_geonav_zenoh_tls():
    for path in FILES:
        tls = json.loads(zenoh.Config.from_file(str(path)).get_json("transport/link/tls"))
        for key, value in tls.items():
            if key.endswith(("_certificate", "_private_key")) and value is not None:
                assert value.startswith("/etc/geonav/zenoh/tls/"), (name(path), key)


def test_router_b_examples_dial_router_a():
    for sub in ("multihost", "tls"):
        a = zenoh.Config.from_file(str(ZENOH / sub / "router-a.json5"))
        b = zenoh.Config.from_file(str(ZENOH / sub / "router-b.json5"))
        assert json.loads(a.get_json("connect/endpoints")) == []
        (dial,) = json.loads(b.get_json("connect/endpoints"))
        assert dial.startswith(("tcp/" if sub == "multihost" else "tls/") + "geonav-a.example.org:")
        assert json.loads(b.get_json("connect/exit_on_failure"))["router"] is False


# --- the access-control example ----------------------------------------------------------------


def rules_of(user: str) -> list[dict[str, Any]]:
    subjects = {s["id"] for s in ACL["subjects"] if user in (s.get("usernames") or [])}
    ids = {r for p in ACL["policies"] if subjects & set(p["subjects"]) for r in p["rules"]}
    return [r for r in ACL["rules"] if r["id"] in ids]


def allowed(user: str, message: str, key: str, flow: str = "ingress") -> bool:
    """The decision for one message from (ingress) or to (egress) ``user``'s session."""
    k = zenoh.KeyExpr(key)
    hits = [
        r
        for r in rules_of(user)
        if message in r["messages"]
        and flow in (r.get("flows") or ["ingress", "egress"])
        and any(zenoh.KeyExpr(e).includes(k) for e in r["key_exprs"])
    ]
    if any(r["permission"] == "deny" for r in hits):
        return False
    return bool(hits) or ACL["default_permission"] == "allow"


def test_acl_denies_by_default_and_refers_to_what_it_defines():
    assert ACL["enabled"] is True and ACL["default_permission"] == "deny"
    rule_ids = {r["id"] for r in ACL["rules"]}
    subject_ids = {s["id"] for s in ACL["subjects"]}
    for p in ACL["policies"]:
        assert set(p["rules"]) <= rule_ids and set(p["subjects"]) <= subject_ids, p["id"]
    assert {u for s in ACL["subjects"] for u in s["usernames"]} == {*SERVICES, "cli", "router"}


@pytest.mark.parametrize("key", sorted(EXCLUSIVE))
def test_each_protected_key_has_exactly_one_producer(key):
    owner, message = EXCLUSIVE[key]
    producers = {u for u in (*SERVICES, "cli") if allowed(u, message, key)}
    assert producers == {owner}
    assert allowed("router", message, key)  # a linked router relays it


def key_functions() -> list[tuple[str, str]]:
    """Every concrete key shared/topics.py can build (wildcards and parsers left out)."""
    out = []
    for fname, fn in inspect.getmembers(topics, inspect.isfunction):
        if fn.__module__ != topics.__name__ or fname.startswith("_") or fname.endswith(("_all", "_of")):
            continue
        params = list(inspect.signature(fn).parameters)
        if fname in ("chunk", "parse_liveliness", "parse_frame", "episode_of"):
            continue
        key = fn(*(["perception" if p == "service" else 1 if p == "seq" else "x1" for p in params]))
        if isinstance(key, str) and key.startswith(topics.PREFIX + "/"):
            out.append((fname, key))
    return out


def test_every_key_the_stack_builds_has_a_producer_in_the_acl():
    """A new key family in shared/topics.py also needs a rule in deploy/zenoh/auth/router-acl.json5."""
    assert len(key_functions()) >= 7
    for fname, key in key_functions():
        producers = [
            u
            for u in (*SERVICES, "cli")
            for m in ("put", "declare_queryable", "liveliness_token")
            if allowed(u, m, key)
        ]
        assert producers, f"topics.{fname}() -> {key}: no role may produce it under the example ACL"


@pytest.mark.parametrize("role", SERVICES)
def test_each_role_declares_only_its_own_liveliness_token(role):
    for other in SERVICES:
        assert allowed(role, "liveliness_token", topics.liveliness(other, "x1")) is (other == role), other


#: What each role reads: the subscriptions and queries its code declares (issue 19: every login
#: could query anywhere, so a forged step query moved a UAV).
READS = {
    "simulator": (set(), set()),
    "perception": ({topics.observations_all()}, {topics.worker_job("w1")}),
    "perception-worker": (set(), {topics.frame("e1", 1)}),
    "memory": ({topics.detections_all()}, set()),
    "reasoner": (set(), set()),
    "orchestrator": ({topics.applied_all()}, {topics.sim_step_rpc(), topics.sim_republish_rpc()}),
    "cli": (set(), set()),
}
WATCHED = (topics.observations_all(), topics.detections_all(), topics.applied_all())
ASKED = (topics.worker_job("w1"), topics.sim_step_rpc(), topics.sim_republish_rpc(), topics.frame("e1", 1))


@pytest.mark.parametrize("user", [*SERVICES, "cli"])
def test_each_role_reads_only_what_it_consumes_and_is_served(user):
    subscribes, queries = READS[user]
    for key in WATCHED:
        assert allowed(user, "declare_subscriber", key) is (key in subscribes), key
        assert allowed(user, "put", key.replace("*", "e1"), flow="egress")  # delivered once subscribed
    for key in ASKED:
        assert allowed(user, "query", key) is (key in queries), key
    assert not allowed(user, "declare_subscriber", "geonav/**") and not allowed(user, "query", "geonav/**")
    assert allowed(user, "reply", topics.worker_job("w1"), flow="egress")
    assert allowed(user, "liveliness_query", topics.liveliness_of("perception-worker"))
    assert allowed(user, "declare_liveliness_subscriber", topics.liveliness_all())
    assert allowed(user, "liveliness_token", topics.liveliness("perception-worker", "w1"), flow="egress")
    assert not allowed(user, "put", "elsewhere/x")  # nothing outside geonav/
