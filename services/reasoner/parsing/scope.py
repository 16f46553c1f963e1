"""The tokens of one parse and what was found in them, shared by the readers of each part of it."""

from __future__ import annotations

from dataclasses import dataclass

from services.reasoner.parsing.landmarks import Mention
from services.reasoner.parsing.objects import ObjMention
from services.reasoner.parsing.target import sentence_of


@dataclass(frozen=True, slots=True)
class Scope:
    """One instruction as the readers see it: words, object and landmark mentions, sentences.

    Why one object: the readers of surroundings, anchors and vehicle places each look at the same
    spans (the sentence a word is in, the words before a mention); passing one value keeps their
    signatures short and their reading of those spans the same.
    """

    words: list[str]
    objs: list[ObjMention]
    mentions: list[Mention]
    sents: list[tuple[int, int]]
    roads: dict[str, bool]  # landmark name → is a road

    @property
    def heads(self) -> set[int]:
        return {o.head for o in self.objs}

    def sentence(self, i: int) -> tuple[int, int]:
        """The (start, end) of the sentence holding token ``i``."""
        return sentence_of(self.sents, i)

    def is_road(self, name: str) -> bool:
        return self.roads.get(name, False)

    def mention(self, name: str) -> Mention:
        """The first mention of a grounded landmark."""
        return next(m for m in self.mentions if m.name == name)

    def masked(self) -> list[str]:
        """The words with every landmark mention blanked ("West Midlands ..." names no direction,
        "Hollybush Lane" is no lane of a car park)."""
        out = list(self.words)
        for m in self.mentions:
            out[m.start : m.end] = ["_"] * (m.end - m.start)
        return out
