"""Run tokens: issued unguessable, validated where they travel, compared without shortcuts."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from shared import runtoken
from shared.schemas import Envelope, MemoryEpisodeInit, SimEpisodeCreate, StepCall
from shared.schemas.priors import BoundsModel, GeoPriors

PRIORS = GeoPriors(map_name="m", bounds=BoundsModel(x_min=0, y_min=0, x_max=100, y_max=100), ground_level=0)


def test_tokens_are_fresh_and_fit_the_schema():
    assert MemoryEpisodeInit(priors=PRIORS, run_token="a" * 16).run_token == "a" * 16  # the valid shape passes
    tokens = {runtoken.issue() for _ in range(1000)}
    assert len(tokens) == 1000
    for t in list(tokens)[:50]:
        assert Envelope(episode_id="e", step=0, run_token=t).run_token == t


@pytest.mark.parametrize(
    "bad",
    ["short", "x" * 129, "a" * 20 + "/" + "b" * 20, "a" * 20 + " " + "b" * 20, "a" * 20 + "=" * 3, "ä" * 20],
    ids=["too_short", "too_long", "slash", "space", "padding", "non_ascii"],
)
def test_a_malformed_token_is_refused_wherever_it_travels(bad):
    for make in (
        lambda: Envelope(episode_id="e", step=0, run_token=bad),
        lambda: StepCall(episode_id="e", action="north", run_token=bad),
        lambda: SimEpisodeCreate(dataset_episode="m:1:0", run_token=bad),
        lambda: MemoryEpisodeInit(priors=PRIORS, run_token=bad),
    ):
        with pytest.raises(ValidationError):
            make()


def test_refusal_names_the_reason_and_an_unset_token_checks_nothing():
    token = runtoken.issue()
    assert runtoken.refusal(token, token) is None
    assert runtoken.refusal(token, None) == "no_token"
    assert runtoken.refusal(token, "") == "no_token"
    assert runtoken.refusal(token, token[:-1]) == "wrong_token"
    assert runtoken.refusal(token, runtoken.issue()) == "wrong_token"
    assert runtoken.refusal(None, None) is None and runtoken.refusal(None, token) is None


def test_the_token_stays_out_of_reprs():
    token = runtoken.issue()
    for msg in (
        Envelope(episode_id="e", step=0, run_token=token),
        StepCall(episode_id="e", action="north", run_token=token),
        SimEpisodeCreate(dataset_episode="m:1:0", run_token=token),
    ):
        assert token not in repr(msg) and token in msg.model_dump_json()
