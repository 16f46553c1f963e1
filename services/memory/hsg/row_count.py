"""Counting along a row from a corner ("the 6th house from Calthorpe Place") on what perception saw.

A count over raw detections is off by every false piece: a roof split in two, a chimney or a car in
a driveway taken for a small roof, a paved yard beside the house. Each shifts every later position
by one, and the answer lands on the neighbour's neighbour. So before counting:

1. **off the row**: members whose offset across the road is far from the row's median offset
   (a yard between the houses and the kerb) are left out;
2. **fragments**: members under a third of the row's median footprint are left out;
3. **one per place**: members closer along the row than half the longer one's length, or two
   touching pieces no longer together than a typical house, are one place; the larger footprint
   stands for it.

Houses stand on plots of about one width, so for buildings a gap of about two plots is a house
perception missed; counting it keeps the later positions right (people count the houses they see,
and our detector misses about one in ten). Vehicles are counted as seen: a gap in a row of parked
cars is not a car.
"""

from __future__ import annotations

import itertools
import math
import statistics
from dataclasses import dataclass

FRAGMENT_AREA = 0.3  # of the row's median footprint
SAME_PLACE = 0.5  # of the longer member's length along the row
SPLIT_GAP_M = 1.0  # two pieces this close, together no longer than SPLIT_LENGTH houses, are one roof
SPLIT_LENGTH = 1.25
OFF_ROW_MIN_M = 3.0
OFF_ROW_SIZE = 0.6  # of the median member's size
MISSED_HOUSE = (0.75, 1.75)  # extra free space, in plots, that holds one house perception missed
MISSED_FIRST = (1.0, 2.0)  # the same before the first member (the corner has its own pavement)


@dataclass(frozen=True)
class RowMember:
    id: str
    along: float  # distance of the centroid from the corner landmark (m)
    across: float | None  # offset across the road the row follows (m), when a road is named
    area: float  # footprint (m²)
    length: float  # extent along the row (m)
    order_key: tuple[int, int]

    @property
    def size(self) -> float:
        return math.sqrt(max(self.area, 0.0))


def count_row(members: list[RowMember], *, plots: bool, lead: bool = True) -> list[tuple[int, RowMember]]:
    """The members that count, each with its 1-based position from the corner.

    ``lead=False`` reads no missed house before the first member: from a dead end the free space
    before the first house is the road's turning head, not a plot.
    """
    row = sorted(members, key=lambda m: (m.along, m.order_key))
    if len(row) >= 3:
        row = _on_the_row(row)
        row = _without_fragments(row)
    row = _one_per_place(row)
    if not plots or len(row) < 3:
        return list(enumerate(row, start=1))
    return _with_missed_houses(row, lead)


def _on_the_row(row: list[RowMember]) -> list[RowMember]:
    offsets = [m.across for m in row if m.across is not None]
    if len(offsets) < 3:
        return row
    mid = statistics.median(offsets)
    tol = max(OFF_ROW_MIN_M, OFF_ROW_SIZE * statistics.median(m.size for m in row))
    return [m for m in row if m.across is None or abs(m.across - mid) <= tol]


def _without_fragments(row: list[RowMember]) -> list[RowMember]:
    if len(row) < 3:
        return row
    floor = FRAGMENT_AREA * statistics.median(m.area for m in row)
    return [m for m in row if m.area >= floor]


def _one_per_place(row: list[RowMember]) -> list[RowMember]:
    typical = statistics.median(m.length for m in row) if row else 0.0
    out: list[RowMember] = []
    for m in row:
        if out and _same_place(out[-1], m, typical):
            if m.area > out[-1].area:
                out[-1] = m
            continue
        out.append(m)
    return out


def _same_place(a: RowMember, b: RowMember, typical: float) -> bool:
    """Centroids closer than half the longer one, or two touching pieces no longer than one house."""
    if b.along - a.along < SAME_PLACE * max(a.length, b.length):
        return True
    free = b.along - a.along - 0.5 * (a.length + b.length)
    return free < SPLIT_GAP_M and a.length + b.length + max(free, 0.0) <= SPLIT_LENGTH * typical


def _with_missed_houses(row: list[RowMember], lead: bool = True) -> list[tuple[int, RowMember]]:
    """Positions with one missed house counted where a gap (or the corner's lead) holds one more plot."""
    free = [b.along - a.along - 0.5 * (a.length + b.length) for a, b in itertools.pairwise(row)]
    spacing = statistics.median(free)
    plot = statistics.median(m.length for m in row) + spacing
    if plot <= 0:
        return list(enumerate(row, start=1))
    before = row[0].along - 0.5 * row[0].length
    pos = 1 + (_one_more(before - spacing, plot, MISSED_FIRST) if lead else 0)
    out = [(pos, row[0])]
    for gap, m in zip(free, row[1:], strict=True):
        pos += 1 + _one_more(gap - spacing, plot, MISSED_HOUSE)
        out.append((pos, m))
    return out


def _one_more(extra: float, plot: float, window: tuple[float, float]) -> int:
    """1 when ``extra`` free metres hold one more plot; a wider gap is a street or a yard, not a house."""
    return 1 if window[0] * plot <= extra < window[1] * plot else 0
