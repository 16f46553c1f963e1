"""Annotator voices: writers with distinct habits for the same facts (``--voice``).

A voice changes only the words (relation phrasings, British or American usage, frames of
reference, sentence length, typo rate), never which constraints a description states: every voice's
text is proved unique by the same checker.

- ``plain``: the original writer (sentence templates per relation set), byte-identical to before.
- ``local``: a polite British resident: drive, pavement, car park, opposite, grey, semi, terrace.
- ``guide``: gives directions: "the second house on your left as you turn into X from Y", read off
  the geometry by :mod:`~services.simulator.synth.frames`; allocentric where that is not clean.
- ``rambler``: one run-on lower-case sentence with hedges, typos and missing spaces at the rates
  measured on real CityNav text (see :data:`RAMBLER_NOISE`). The held-out voice
  (:data:`~services.simulator.synth.combos.HELD_OUT`): nothing is tuned on it.

Phrase banks and sentence assembly live in :mod:`~services.simulator.synth.phrasing`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from shared.errors import ConfigError

#: The look (or writer) of worlds generated before there was a choice; defaults stay byte-identical.
DEFAULT_VOICE = "plain"


@dataclass(frozen=True, slots=True)
class Noise:
    """How often a writer slips. Names keep the first letter and stay nearest to the right name."""

    #: Landmark names, cumulative thresholds of one roll: lower-cased, road type lower-cased, one
    #: typo, apostrophe dropped (the plain writer's 12 %, 5 %, 6 %, 3 %).
    name: tuple[float, float, float, float] = (0.12, 0.17, 0.23, 0.26)
    #: Chance the text starts lower-case.
    lower_first: float = 0.1
    #: Chance of one typo somewhere in the text (plain), or the chance per word (``per_word``).
    typo: float = 0.12
    per_word: bool = False
    #: Chance per word boundary that the space is lost ("onWalsall Road").
    missing_space: float = 0.0
    #: Chance per text that one short word is doubled ("the the").
    doubled: float = 0.0


@dataclass(frozen=True, slots=True)
class Voice:
    name: str
    #: One line for people (``geonav world generate --help``).
    summary: str
    noise: Noise = field(default_factory=Noise)
    #: "grey"/"gray" preference; "" takes either, as the plain writer does.
    spelling: str = ""


# Measured once on the 256 real CityNav val_unseen descriptions of birmingham_block_5 (7,002 word
# tokens, ``[A-Za-z']+``): every token missing from a general English word list was read in its
# text, and real-word slips were looked for among the words seen once.
# - Landmark names: 13 misspelt of 231 mentions of the three road stems (5.6 %).
# - Other words: 3 slips (two dropped or swapped letters, one "it's" for "its"), 0.04 % of tokens;
#   a doubled "the the" in 2 of 256 texts (0.8 %).
# - Lost spaces after a word or full stop: 2 (0.03 % of tokens).
# - Texts starting lower-case: 3.1 %; without a final full stop: 17.2 %.
# - Words per text: mean 27.4, median 25; per sentence 18.5; 0.58 commas, 0.77 "and" per text.
# - Egocentric frames are rare ("your left/right" in 0.8 % of texts, "if you come" 0.4 %), which is
#   why the guide is a voice of its own and not the default.
REAL_NAME_TYPO = 0.056
REAL_WORD_TYPO = 0.0004
REAL_MISSING_SPACE = 0.0003
REAL_DOUBLED_WORD = 0.008
REAL_WORDS_PER_TEXT = 27.4

#: The rambler slips at the measured rates (its lower case is a habit of its own, not a slip).
RAMBLER_NOISE = Noise(
    name=(0.0, 0.0, REAL_NAME_TYPO, REAL_NAME_TYPO + 0.03),
    lower_first=1.0,
    typo=REAL_WORD_TYPO,
    per_word=True,
    missing_space=REAL_MISSING_SPACE,
    doubled=REAL_DOUBLED_WORD,
)

VOICES: dict[str, Voice] = {
    v.name: v
    for v in (
        Voice("plain", "the original writer: short sentences, American and British words mixed"),
        Voice(
            "local",
            "a polite British resident: drive, pavement, car park, opposite, semi, terrace, grey",
            Noise(name=(0.0, 0.04, 0.06, 0.08), lower_first=0.0, typo=0.04),
            spelling="grey",
        ),
        Voice(
            "guide",
            "gives directions: the second house on your left as you turn into X from Y",
            Noise(name=(0.05, 0.1, 0.13, 0.15), lower_first=0.02, typo=0.06),
            spelling="gray",
        ),
        Voice("rambler", "one long lower-case run-on with hedges, typos and lost spaces", RAMBLER_NOISE),
    )
}


def voice_named(name: str) -> Voice:
    try:
        return VOICES[name]
    except KeyError:
        known = ", ".join(sorted(VOICES))
        raise ConfigError(f"unknown annotator voice {name!r} (known: {known})") from None
