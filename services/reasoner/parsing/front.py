"""Whether a sentence puts something at the front of the target ("a red car in front of it").

This stays a reading of its own, beside the noun-phrase walker of :mod:`.objects`, because it asks a
different question. The walker finds where one noun phrase begins (its boundary words are closed
classes: prepositions, verbs, articles); this asks what the object of "front" *refers to*: "in
front of it", "of this building" and "facing the house" are the target, "in front of the building
to the left of it" is another building. That is reference, not phrase extent: it needs the target
nouns and the words that move the reference elsewhere, which the walker has no use for. Folding
it in would make every noun phrase pay for an anaphora check that only the "has a car" reading uses.
"""

from __future__ import annotations

from collections.abc import Sequence

_THE_TARGET = frozenset({"it", "this", "the", "that", "its"})
_TARGET_NOUNS = frozenset({"building", "house", "home", "property", "one"})
_FRONT_AREAS = frozenset({"yard", "garden", "drive", "driveway", "lawn"})
_ELSEWHERE = frozenset({"to", "next", "beside", "left", "right", "of", "across", "opposite", "behind", "on"})


def at_its_front(words: Sequence[str]) -> bool:
    """The sentence puts something at the front of the target: "in front (of it / of this building)",
    "at the front", "in the front yard", "out front", "facing it / the house" — not "in front of the
    building to the left of it" (another building)."""
    n = len(words)
    for i, w in enumerate(words):
        nxt = words[i + 1] if i + 1 < n else ""
        if w == "front" and i > 0 and words[i - 1] in ("in", "out", "at", "the"):
            if nxt in _FRONT_AREAS or (words[i - 1] != "in" and nxt != "of"):
                return True  # "in the front yard", "out front", "at the front"
            if nxt != "of":
                return True  # "… a red car in front."
            return _is_the_target(words, i + 2)
        if w in ("facing", "faces") and _is_the_target(words, i + 1):
            return True
    return False


def _is_the_target(words: Sequence[str], k: int) -> bool:
    """ "it", "this building", "the house" at ``k`` — and not "the building next to it"."""
    if k >= len(words) or words[k] not in _THE_TARGET:
        return False
    if words[k] == "it":
        return True
    if k + 1 >= len(words) or words[k + 1] not in _TARGET_NOUNS:
        return False
    return k + 2 >= len(words) or words[k + 2] not in _ELSEWHERE
