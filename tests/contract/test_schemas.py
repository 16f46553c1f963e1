"""Schema contracts: JSON round trips, strictness, versions."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

import shared.schemas as s
from shared.errors import InvalidInput
from shared.frames import decode_frame, encode_frame, pack_observation, unpack_observation
from shared.schemas.detection import JobReceipt

SAMPLES: list[s.Message] = [
    s.Envelope(episode_id="ep-1", step=3, seq=9, producer="simulator", schema_ref="observation/v1"),
    s.Envelope(episode_id="ep-1", step=3, producer="memory", run_token="Tq3_-" * 8),
    s.StepCall(episode_id="ep-1", action=s.Action.NORTH, expect_step=4, run_token="Tq3_-" * 8),
    JobReceipt(worker_id="w0", job_id=17),
    s.ObservationHeader(episode_id="ep-1", step=0, pose=(1.0, 2.0, 55.0, 0.5), ground_level=5.0, image_size=512),
    s.Detection(
        label=s.ObjectClass.CAR,
        score=0.9,
        box_px=[1, 2, 3, 4],
        world_polygon=[(0, 0), (4, 0), (4, 2)],
        centroid=(2.0, 1.0),
        color=s.Color.DARK_RED,
        embedding=[0.1, 0.2],
    ),
    s.DetectionBatch(episode_id="e", step=1, pose=(0, 0, 50, 0), ground_level=0, image_size=512),
    s.Landmark(name="Walsall Road", category=s.LandmarkCategory.ROAD, polygon=[(0, 0), (100, 0), (100, 10), (0, 10)]),
    s.ParsedInstruction.model_validate(
        {
            "target": {"class": "car", "colors": ["white"]},
            "landmarks": ["Davey Road"],
            "primary_landmark": "Davey Road",
            "relations": ["on_road"],
            "op_chain": [{"method": "get_geonode_by_name", "args": ["Davey Road"]}],
        }
    ),
    s.Plan(sub_goals=[s.SubGoal(goal="Navigate near X", strategy=s.Strategy.NAVIGATE)]),
    s.Decision(reasoning="north", actions=[s.Action.NORTH] * 3),
    s.QueryResult(found=False, trace_text="nothing"),
    s.AppliedAck(episode_id="e", step=4),
    s.EpisodeRequest(dataset_episode="synthetic_block_0:12:0"),
    s.StepResult(episode_id="e", step=1, pose=(0, 0, 50, 0), done=False),
]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_json_round_trip(msg):
    again = type(msg).from_bytes(msg.to_bytes())
    assert again == msg
    assert type(msg).schema_id().endswith(f"/v{type(msg).schema_version}")


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_unknown_fields_are_rejected(msg):
    data = msg.json_dict()
    data["surprise"] = 1
    with pytest.raises(ValidationError):
        type(msg).model_validate(data)


def test_non_finite_pose_is_rejected():
    with pytest.raises(ValidationError, match="finite"):
        s.ObservationHeader(episode_id="e", step=0, pose=(math.nan, 0, 50, 0), ground_level=0, image_size=512)


def test_unknown_strategy_is_rejected_but_locate_is_an_alias():
    assert s.SubGoal(goal="g", strategy="Locate").strategy is s.Strategy.LOCALIZE
    with pytest.raises(ValidationError):
        s.SubGoal(goal="g", strategy="Teleport")


def test_episode_request_needs_exactly_one_source():
    with pytest.raises(ValidationError):
        s.EpisodeRequest()
    with pytest.raises(ValidationError):
        s.EpisodeRequest(
            dataset_episode="m:1:0",
            custom={"map_name": "m", "instruction": "x", "start_pose": [0, 0, 50, 0]},
        )


def test_instruction_length_limit():
    with pytest.raises(ValidationError):
        s.ParseRequest(instruction="x" * 2001)


def test_chain_errors_name_the_step():
    with pytest.raises(s.ChainError, match="step 1"):
        s.bind_chain(s.parse_chain([{"method": "filter_by_class", "args": ["car"]}, {"method": "eval", "args": []}]))
    with pytest.raises(s.ChainError, match=r"step 0.*unknown relation"):
        s.bind_chain(s.parse_chain([{"method": "get_child_nodes", "kwargs": {"relation_type": "overlaps"}}]))


def test_every_edge_relation_is_queryable():
    for rel in s.EdgeRelation:
        s.bind_chain(s.parse_chain([{"method": "get_child_nodes", "kwargs": {"relation_type": rel.value}}]))


@pytest.mark.parametrize("enc", list(s.FrameEncoding))
def test_observation_payload_round_trip(enc):
    import numpy as np

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
    header = s.ObservationHeader(
        episode_id="e", step=2, pose=(0, 0, 50, 0), ground_level=0, image_size=64, encoding=enc
    )
    h2, frame = unpack_observation(pack_observation(header, encode_frame(rgb, enc)))
    assert h2 == header
    out = decode_frame(frame, enc, 64)
    if enc is not s.FrameEncoding.JPEG:
        assert (out == rgb).all()


def test_bad_frames_are_invalid_input():
    with pytest.raises(InvalidInput):
        decode_frame(b"\x00" * 10, s.FrameEncoding.RAW, 64)
    with pytest.raises(InvalidInput):
        decode_frame(b"not a jpeg", s.FrameEncoding.JPEG, 64)
    with pytest.raises(InvalidInput):
        unpack_observation(b"\xff\xff\xff\xff{}")
