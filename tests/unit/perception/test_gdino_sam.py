"""The ``gdino_sam`` backend with tiny random models, loaded through the service's own code path."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from services.perception.backends.gdino_sam import caption_of, nms
from services.perception.detector import create_detector
from shared.errors import ConfigError, InvalidInput
from shared.schemas.observation import ObservationHeader
from shared.schemas.vocab import ObjectClass
from shared.settings import PerceptionWorkerSettings


def _settings(dirs, **kw):
    gd, sam = dirs
    return PerceptionWorkerSettings(backend="gdino_sam", gdino_dir=gd, sam_dir=sam, device="cpu", **kw)


def _frames(n, size=512):
    rng = np.random.default_rng(5)
    frames = [rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for _ in range(n)]
    headers = [
        ObservationHeader(episode_id="e", step=i, pose=(10.0, 20.0, 60.0, 0.4), ground_level=10.0, image_size=size)
        for i in range(n)
    ]
    return frames, headers


@pytest.fixture(scope="module")
def detector(tiny_model_dirs):
    d = create_detector(_settings(tiny_model_dirs, box_threshold=0.0, text_threshold=0.0, max_detections=12))
    d.warmup()
    return d


def test_warm_detector_is_ready_and_batched_detections_are_valid(detector):
    assert detector.readiness() is None and detector.device == "cpu"
    frames, headers = _frames(2)
    out = detector.detect(frames, headers, ["dark red car", "parking lot"])
    assert len(out) == 2
    assert any(out)
    gsd = headers[0].gsd_m
    for dets in out:
        assert len(dets) <= 12
        for d in dets:
            assert d.phrase in ("dark red car", "parking lot")
            assert d.label in (ObjectClass.CAR, ObjectClass.PARKING_LOT)
            side = max(d.box_px[2] - d.box_px[0], d.box_px[3] - d.box_px[1]) * gsd
            assert side < 50.0 * 1.1 + 6 * gsd  # the 50 m rule (the mask stays within its box + margin)
            assert len(d.world_polygon) >= 3 and d.embedding and d.color is not None


def test_batches_equal_single_frames(detector):
    frames, headers = _frames(2)
    batched = detector.detect(frames, headers, ["car"])
    single = [detector.detect([f], [h], ["car"])[0] for f, h in zip(frames, headers, strict=True)]
    flat = [[c for d in ds for c in d.centroid] for ds in batched]
    assert [len(ds) for ds in batched] == [len(ds) for ds in single]
    for a, b in zip(flat, [[c for d in ds for c in d.centroid] for ds in single], strict=True):
        assert a == pytest.approx(b, abs=1e-3)


def test_thresholds_drop_everything_at_one(tiny_model_dirs):
    d = create_detector(_settings(tiny_model_dirs, box_threshold=1.0, text_threshold=1.0))
    frames, headers = _frames(1)
    assert d.detect(frames, headers, ["car"]) == [[]]


def test_box_size_rule_in_metres(tiny_model_dirs):
    d = create_detector(_settings(tiny_model_dirs, box_threshold=0.0, text_threshold=0.0, max_box_side_m=3.0))
    frames, headers = _frames(1)
    gsd = headers[0].gsd_m
    for det in d.detect(frames, headers, ["car"])[0]:
        assert max(det.box_px[2] - det.box_px[0], det.box_px[3] - det.box_px[1]) * gsd < 3.0 * 1.1 + 6 * gsd


def test_empty_labels_are_invalid_input(detector):
    frames, headers = _frames(1)
    with pytest.raises(InvalidInput):
        detector.detect(frames, headers, [])
    assert not detector.accepts_empty_labels


def test_missing_or_incomplete_model_directory_names_the_path(tiny_model_dirs, tmp_path):
    gd, sam = tiny_model_dirs
    with pytest.raises(ConfigError, match=str(tmp_path / "nope")):
        create_detector(_settings((tmp_path / "nope", sam)))
    broken = tmp_path / "broken"
    shutil.copytree(gd, broken)
    (broken / "model.safetensors").unlink()
    with pytest.raises(ConfigError, match=rf"{broken}.*weights"):
        create_detector(_settings((broken, sam)))
    with pytest.raises(ConfigError, match="GEONAV_WORKER_SAM_DIR"):
        create_detector(PerceptionWorkerSettings(backend="gdino_sam", gdino_dir=gd))


def test_caption_spans_and_nms():
    caption, spans = caption_of(["Dark  Red car", "parking lot"])
    assert caption == "dark red car . parking lot ."
    assert [caption[a:b] for a, b in spans] == ["dark red car", "parking lot"]
    boxes = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [20, 20, 30, 30]], dtype=np.float64)
    assert nms(boxes, np.array([0.9, 0.8, 0.7]), 0.5) == [0, 2]
