"""Schemathesis against the OpenAPI schema of every service of a real stack.

Every operation of every service gets a bounded number of generated requests: schema-valid ones
(positive) and schema-violating ones (negative). The checks: no 5xx; the status code, content type
and body are among those the schema documents for the operation (errors are ``ErrorBody``); a
request that violates the schema is refused with a 4xx. Failures are collected over all operations
and reported together (Hypothesis does not stop at the first), with a curl line to reproduce each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.core.failures import FailureGroup
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    negative_data_rejection,
    response_schema_conformance,
    status_code_conformance,
)

from tests.support import stack as harness
from tests.support.stack import StackHarness

pytestmark = [pytest.mark.integration]

SERVICES = ("orchestrator", "simulator", "memory", "reasoner", "perception")
EXAMPLES = {GenerationMode.POSITIVE: 10, GenerationMode.NEGATIVE: 5}
CHECKS = {
    GenerationMode.POSITIVE: [
        not_a_server_error,
        status_code_conformance,
        content_type_conformance,
        response_schema_conformance,
    ],
    GenerationMode.NEGATIVE: [not_a_server_error, negative_data_rejection, content_type_conformance],
}
#: Operations that are not request/response: an SSE stream stays open while its episode runs.
SKIP = {("GET", "/v1/episodes/{episode_id}/events")}


@dataclass
class Tally:
    requests: int = 0
    operations: int = 0
    failures: list[str] = field(default_factory=list)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[StackHarness]:
    world = harness.generate_world(tmp_path_factory.getbasetemp() / "geonav-world-seed7-b2")
    # accepted episodes run on the stack: keep them short and let many run at once
    env = {"GEONAV_ORCHESTRATOR_PARALLEL_EPISODES": "8"}
    with harness.running(tmp_path_factory.mktemp("openapi"), workers=1, world_dir=world, env=env) as h:
        yield h


def fuzz(base: str, headers: dict[str, str]) -> Tally:
    schema = schemathesis.openapi.from_url(f"{base}/openapi.json", headers=headers)
    tally = Tally()
    for result in schema.get_all_operations():
        op = result.ok()  # type: ignore[union-attr]  # an unreadable schema fails here, loudly
        if (op.method.upper(), op.path) in SKIP:
            continue
        tally.operations += 1
        for mode, n in EXAMPLES.items():
            try:
                _runner(op, mode, n, base, headers, tally)()
            except Unsatisfiable:
                assert mode is GenerationMode.NEGATIVE, f"no valid request for {op.method} {op.path}"
                # nothing in this operation can be made invalid (no parameters, no body)
    return tally


def _runner(
    op: Any, mode: GenerationMode, n: int, base: str, headers: dict[str, str], tally: Tally
) -> Callable[[], None]:
    @settings(
        max_examples=n,
        deadline=None,
        database=None,
        derandomize=True,  # the same requests every run: a failure reproduces
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(case=op.as_strategy(generation_mode=mode))
    def one(case: Any) -> None:
        tally.requests += 1
        try:
            case.call_and_validate(base_url=base, headers=headers, checks=CHECKS[mode], timeout=30)
        except (AssertionError, FailureGroup) as exc:
            text = " | ".join(line for line in str(exc).strip().splitlines() if line.strip())
            tally.failures.append(f"{mode.value} {op.method.upper()} {op.path}: {text[:3000]}")

    return one


@pytest.mark.parametrize("service", SERVICES)
def test_generated_requests_get_no_5xx_and_documented_responses(stack, service):
    tally = fuzz(stack.layout.url(service), stack.internal if service != "orchestrator" else {})
    print(f"\n{service}: {tally.requests} generated requests over {tally.operations} operations")
    assert tally.operations >= 3
    failures = sorted(set(tally.failures))
    assert not failures, f"{len(failures)} failing request kind(s):\n" + "\n\n".join(failures[:20])


def test_requests_that_ask_for_huge_grids_are_a_422_not_a_500(stack):
    """Found by the fuzzing above: map bounds from a request sized a numpy allocation (500, or GBs of RAM)."""
    huge = {"x_min": 0.0, "y_min": 0.0, "x_max": 1e7, "y_max": 1e7}
    priors = {"map_name": "m", "bounds": huge, "ground_level": 0.0, "landmarks": []}
    url = f"{stack.layout.url('memory')}/v1/episodes/ep-huge"
    r = httpx.post(url, json={"priors": priors}, headers=stack.internal, timeout=30)
    assert r.status_code == 422 and "bounds" in r.json()["error"]["message"], r.text
    decide = {
        "episode_id": "ep-huge",
        "step": 0,
        "stage": "Search",
        "sub_goal": {"goal": "search", "strategy": "Search"},
        "instruction": "the red car",
        "map_bounds": huge,
        "pose": [10.0, 10.0, 50.0, 0.0],
        "ground_level": 0.0,
        "rationale": {},
    }
    r = httpx.post(f"{stack.layout.url('reasoner')}/v1/decide", json=decide, headers=stack.internal, timeout=30)
    assert r.status_code == 422 and "map_bounds" in r.json()["error"]["message"], r.text


def test_a_landmark_whose_centroid_overflows_is_a_422_and_the_listing_survives(stack):
    """Found by the fuzzing above: finite corners whose area sums overflow gave a non-finite centroid,
    stored as null; the stored request then failed validation on every read of GET /v1/episodes (500)."""
    polygon = [[-1e300, 1e300], [1e300, 1e300], [1e300, -1e300], [-1e300, -1e300]]
    body = {
        "custom": {"map_name": "synthetic_block_0", "instruction": "the red car", "start_pose": [0, 0, 50, 0]},
        "priors": {
            "map_name": "synthetic_block_0",
            "bounds": {"x_min": 0, "y_min": 0, "x_max": 100, "y_max": 100},
            "ground_level": 0,
            "landmarks": [{"name": "huge", "polygon": polygon}],
        },
    }
    r = httpx.post(f"{stack.url}/v1/episodes", json=body, timeout=30)
    assert r.status_code == 422 and "centroid" in r.json()["error"]["message"], r.text
    assert httpx.get(f"{stack.url}/v1/episodes", timeout=30).status_code == 200
