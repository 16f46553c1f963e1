"""The tuning ledger (``docs/tuning-ledger.md``): which worlds were used to choose thresholds and rules.

Read so that a report can label a tuned world's numbers as training numbers and refuse to present
one as held-out; the file stays a table people edit in the same commit as the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from services.simulator.synth.combos import Combination
from shared.errors import ConfigError

LEDGER = Path(__file__).resolve().parents[2] / "docs" / "tuning-ledger.md"
COLUMNS = ("seed", "family", "style", "voice", "split", "what was chosen", "commit")


@dataclass(frozen=True, slots=True)
class Entry:
    seed: str
    family: str
    style: str
    voice: str
    split: str
    what: str
    commit: str

    def covers(self, seed: int, combo: Combination, split: str) -> bool:
        return all(
            mine in ("*", theirs)
            for mine, theirs in (
                (self.seed, str(seed)),
                (self.family, combo.family),
                (self.style, combo.style),
                (self.voice, combo.voice),
                (self.split, split),
            )
        )


def read_ledger(path: Path = LEDGER) -> list[Entry]:
    """The ledger's rows; a malformed table is a :class:`ConfigError` naming the line."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the tuning ledger ({e.strerror})") from None
    rows = [ln for ln in lines if ln.startswith("|")]
    if not rows or tuple(c.strip() for c in rows[0].strip("|").split("|")) != COLUMNS:
        raise ConfigError(f"{path}: the table must start with the columns {' | '.join(COLUMNS)}")
    out = []
    for n, line in enumerate(rows[2:], 3):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != len(COLUMNS):
            raise ConfigError(f"{path}: table row {n} has {len(cells)} cells, expected {len(COLUMNS)}")
        out.append(Entry(*cells))
    return out


def tuned_on(seed: int, combo: Combination, split: str, entries: list[Entry] | None = None) -> list[Entry]:
    """The ledger rows that make (seed, combination, split) a training world."""
    return [e for e in (read_ledger() if entries is None else entries) if e.covers(seed, combo, split)]
