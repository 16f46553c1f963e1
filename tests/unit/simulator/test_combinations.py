"""Every layout family × render style generates, deterministically; unknown parts are one-line errors."""

from __future__ import annotations

import hashlib

import pytest

from services.simulator.synth.combos import HELD_OUT, Combination
from services.simulator.synth.generate import SyntheticDataset
from services.simulator.synth.styles import STYLES
from services.simulator.synth.voices import VOICES
from shared.errors import InvalidInput

FAMILIES = ("grid", "suburban", "mixed")

pytestmark = pytest.mark.slow


def _digest(ds: SyntheticDataset) -> str:
    h = hashlib.sha256()
    for b in ds.blocks:
        h.update(b.raster.tobytes())
        for e in b.episodes:
            h.update(e.instruction.encode())
    return h.hexdigest()


@pytest.mark.parametrize("family", FAMILIES)
def test_each_family_generates_in_every_style(family: str):
    digests = set()
    for style in sorted(STYLES):
        ds = SyntheticDataset(seed=4, blocks=1, size_m=200.0, combo=Combination(family, style, "plain"))
        assert ds.episodes(), f"{family}/{style}: no episodes"
        digests.add(_digest(ds))
    assert len(digests) == len(STYLES)  # each style is its own look


def test_same_seed_same_bytes_for_a_non_default_combination():
    c = Combination("suburban", "overcast", "local")
    a = SyntheticDataset(seed=9, blocks=1, size_m=200.0, combo=c)
    b = SyntheticDataset(seed=9, blocks=1, size_m=200.0, combo=c)
    assert _digest(a) == _digest(b)


def test_every_voice_writes_the_same_world_with_other_words():
    rasters, texts = set(), set()
    for voice in sorted(VOICES):
        ds = SyntheticDataset(seed=4, blocks=1, size_m=200.0, combo=Combination("grid", "classic", voice))
        rasters.add(ds.blocks[0].raster.tobytes())
        texts.add(tuple(e.instruction for e in ds.episodes()))
    assert len(rasters) == 1 and len(texts) == len(VOICES)


@pytest.mark.parametrize("part", ["family", "style", "voice"])
def test_an_unknown_part_is_refused_naming_it(part: str):
    kw = {"family": "grid", "style": "classic", "voice": "plain", part: "nope"}
    with pytest.raises(InvalidInput, match=f"unknown {part} 'nope'"):
        Combination(**kw).validated()


def test_the_held_out_combination_is_a_real_one():
    assert HELD_OUT.validated() == HELD_OUT
    assert HELD_OUT.held_out and not Combination().held_out
