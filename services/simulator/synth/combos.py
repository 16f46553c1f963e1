"""World combinations (layout family × render style × annotator voice) and the one held out.

The held-out combination is the honest test of generalisation: no threshold, weight or rule may be
tuned on its family, its style or its voice, and no test asserts a number on it. Tuning uses the
other combinations' ``train``/``val_*`` splits only (see ``docs/tuning-ledger.md``). When a change is
made because of what the held-out combination showed, the commit says so and this declaration
moves to a new combination.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from shared.errors import InvalidInput


@dataclass(frozen=True, slots=True)
class Combination:
    family: str = "grid"
    style: str = "classic"
    voice: str = "plain"

    def validated(self) -> Combination:
        """This combination, or :class:`InvalidInput` naming the unknown part and the known ones."""
        from services.simulator.synth.family import builtin_families
        from services.simulator.synth.styles import STYLES
        from services.simulator.synth.voices import VOICES

        for what, value, known in (
            ("family", self.family, builtin_families()),
            ("style", self.style, sorted(STYLES)),
            ("voice", self.voice, sorted(VOICES)),
        ):
            if value not in known:
                raise InvalidInput(f"unknown {what} {value!r} (known: {', '.join(known)})")
        return self

    @property
    def label(self) -> str:
        return f"{self.family}/{self.style}/{self.voice}"

    @property
    def held_out(self) -> bool:
        """True when any part is the held-out one: tuning on any of them would leak into the test."""
        return self.family == HELD_OUT.family or self.style == HELD_OUT.style or self.voice == HELD_OUT.voice


#: Declared once, here; the benchmark report marks it and refuses to call a tuned combination held-out.
HELD_OUT = Combination(family="mixed", style="dusk", voice="rambler")


def all_combinations(families: list[str], styles: list[str], voices: list[str]) -> list[Combination]:
    return [Combination(f, s, v) for f, s, v in itertools.product(families, styles, voices)]
