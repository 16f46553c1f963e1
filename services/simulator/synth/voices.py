"""Annotator voices: writers with distinct habits for the same facts (``--voice``).

A voice changes only the words (relation phrasings, British or American usage, frames of
reference, sentence length, typo rate), never which constraints a description states: every voice's
text is proved unique by the same checker.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.errors import ConfigError

#: The look (or writer) of worlds generated before there was a choice; defaults stay byte-identical.
DEFAULT_VOICE = "plain"


@dataclass(frozen=True, slots=True)
class Voice:
    name: str
    #: One line for people (``geonav world generate --help``).
    summary: str


VOICES: dict[str, Voice] = {
    v.name: v for v in (Voice("plain", "the original writer: short sentences, American and British words mixed"),)
}


def voice_named(name: str) -> Voice:
    try:
        return VOICES[name]
    except KeyError:
        known = ", ".join(sorted(VOICES))
        raise ConfigError(f"unknown annotator voice {name!r} (known: {known})") from None
