"""Annotator voices: the same proved constraints in four writers' words.

Each voice is generated on small worlds (1 m per pixel: descriptions do not depend on the raster)
and read the way the rest of the system reads it: every description still singles out its target,
names its landmarks, and carries its voice's habits. ``plain`` must stay byte-identical.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import re

import numpy as np
import pytest
from rapidfuzz import fuzz

from services.simulator.synth import voices
from services.simulator.synth.checker import GroundTruth, Kind, parse_constraints, singles_out
from services.simulator.synth.combos import Combination
from services.simulator.synth.describe import Describer
from services.simulator.synth.frames import hand_of
from services.simulator.synth.generate import SyntheticDataset
from services.simulator.world import DatasetEpisode
from shared.errors import ConfigError

OPPOSITE = {"west": "east", "east": "west", "north": "south", "south": "north"}
VOICES = ("plain", "local", "guide", "rambler")
#: sha256 of the instructions of ``SyntheticDataset(seed=5, blocks=2, size_m=240)`` before voices.
PLAIN_INSTRUCTIONS_SHA = "ea6388b6e4624e8fc37f60c1e75fb7c312ab9ef8139f2f189021a012d41ecdb0"


def _generate(voice: str, seed: int = 5, blocks: int = 2) -> SyntheticDataset:
    return SyntheticDataset(seed=seed, blocks=blocks, size_m=240.0, mpp=1.0, combo=Combination(voice=voice))


@pytest.fixture(scope="module")
def worlds() -> dict[str, SyntheticDataset]:
    return {v: _generate(v) for v in VOICES}


def _episodes(d: SyntheticDataset) -> list[DatasetEpisode]:
    return [e for b in d.blocks for e in b.episodes]


def _texts(d: SyntheticDataset) -> list[str]:
    return [e.instruction for e in _episodes(d)]


def test_plain_is_unchanged(worlds: dict[str, SyntheticDataset]) -> None:
    h = hashlib.sha256()
    for text in _texts(worlds["plain"]):
        h.update(text.encode())
    assert h.hexdigest() == PLAIN_INSTRUCTIONS_SHA


@pytest.mark.parametrize("voice", VOICES)
def test_each_voice_is_deterministic_per_seed(voice: str, worlds: dict[str, SyntheticDataset]) -> None:
    assert _texts(_generate(voice)) == _texts(worlds[voice])
    assert _texts(_generate(voice, seed=6)) != _texts(worlds[voice])


def test_voices_say_the_same_constraints_in_other_words(worlds: dict[str, SyntheticDataset]) -> None:
    block = worlds["plain"].blocks[0]
    gt = GroundTruth(block.objects)
    writers = {v: Describer(gt, block.scene.bounds, np.random.default_rng(1), voices.voice_named(v)) for v in VOICES}
    n = 0
    for obj_id, descs in block.descriptions.items():
        for desc in descs:
            said = {v: w.write(gt.by_id[obj_id], desc.constraints) for v, w in writers.items()}
            assert len({d.text for d in said.values()}) == len(VOICES), [d.text for d in said.values()]
            for d in said.values():
                assert d.constraints == desc.constraints
                assert set(desc.landmarks) <= set(d.landmarks)
                assert d.surroundings == desc.surroundings
            n += 1
    assert n >= 40


@pytest.mark.parametrize("voice", VOICES)
def test_every_voice_singles_out_and_keeps_its_fields(voice: str, worlds: dict[str, SyntheticDataset]) -> None:
    d = worlds[voice]
    for b in d.blocks:
        gt = GroundTruth(b.objects)
        for e in b.episodes:
            assert singles_out(parse_constraints(e.constraints), gt, e.object_id), e.instruction
            text = e.instruction.lower()
            names = {c["landmark"] for c in e.constraints if "landmark" in c} | {
                c[k] for c in e.constraints for k in ("road", "road2") if k in c
            }
            assert names <= set(e.landmark_names), (e.instruction, e.landmark_names)
            # names and nouns may carry one slip ("Lild" for "Lidl" scores 75)
            assert max(fuzz.partial_ratio(n.lower(), text) for n in e.landmark_names) >= 75, e.instruction
            assert fuzz.partial_ratio(e.target_phrase.split()[-1].lower(), text) >= 75, e.instruction


def test_local_writes_british(worlds: dict[str, SyntheticDataset]) -> None:
    texts = [t.lower() for t in _texts(worlds["local"])]
    joined = " ".join(texts)
    for american in ("gray", "driveway", "parking lot", "across the street", "truck"):
        assert american not in joined, american
    for british in ("car park", "grey", " drive ", "please"):
        assert british in joined, british
    assert re.search(r"\b(semi|terrace|detached|end-of-terrace)\b", joined)
    assert re.search(r"\b(opposite|over the road|pavement|kerb|round the back|next door)\b", joined)


def test_guide_gives_egocentric_frames_that_are_true(worlds: dict[str, SyntheticDataset]) -> None:
    side_texts, ego = 0, 0
    for e in _episodes(worlds["guide"]):
        side = next((c["direction"] for c in e.constraints if c["kind"] == Kind.ROAD_SIDE.value), None)
        if side is None:
            continue
        side_texts += 1
        hand = re.search(r"\b(?:your|the) (left|right)\b|\b(left|right)-hand side", e.instruction)
        if hand is None:
            continue
        ego += 1
        heading = re.search(r"heading (north|south|east|west)", e.instruction)
        end = re.search(r"from its (north|south|east|west) end", e.instruction)
        going = heading.group(1) if heading else OPPOSITE[end.group(1)] if end else None
        if going is not None:  # a hand is only checkable against a stated heading
            assert hand_of(going, side) == (hand.group(1) or hand.group(2)), e.instruction
    assert side_texts >= 8
    assert ego >= 0.6 * side_texts


def test_rambler_runs_on_lower_case_with_hedges(worlds: dict[str, SyntheticDataset]) -> None:
    texts = _texts(worlds["rambler"])
    assert all(t == t.lower() for t in texts)
    assert sum(". " not in t for t in texts) >= 0.95 * len(texts)  # one run-on, not sentences
    assert sum(bool(re.search(r"\b(i think|kind of|like|so its)\b", t)) for t in texts) >= 0.3 * len(texts)


def test_rambler_slips_at_the_measured_rate(monkeypatch: pytest.MonkeyPatch) -> None:
    """Slips per word against a quiet copy of the voice (the same words, no slips)."""
    noisy = _episodes(_generate("rambler", seed=3, blocks=6))
    quiet_voice = dataclasses.replace(
        voices.VOICES["rambler"],
        noise=voices.Noise(name=(0.0, 0.0, 0.0, 0.0), lower_first=1.0, typo=0.0, per_word=True),
    )
    monkeypatch.setitem(voices.VOICES, "rambler", quiet_voice)
    quiet = _episodes(_generate("rambler", seed=3, blocks=6))
    assert [e.episode_id for e in noisy] == [e.episode_id for e in quiet]
    slips, words = 0, 0
    for a, b in zip(noisy, quiet, strict=True):
        wa, wb = a.instruction.split(), b.instruction.split()
        words += len(wb)
        slips += sum(op[0] != "equal" for op in difflib.SequenceMatcher(a=wb, b=wa, autojunk=False).get_opcodes())
    assert len(noisy) >= 250
    # The real texts' slips per word: names, other words, doubled words, lost spaces (voices.py).
    real = (13 + 3 + 2 + 2) / 7002
    assert 0.5 * real <= slips / words <= 2.0 * real, slips / words


def test_unknown_voice_is_refused() -> None:
    with pytest.raises(ConfigError, match="known: guide, local, plain, rambler"):
        voices.voice_named("pirate")
