"""Counting houses from a corner on what perception saw: fragments, yards and missed houses."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from services.memory.hsg.query.steps_ordinal import OrdinalStep
from services.memory.hsg.row_count import RowMember, count_row
from shared.schemas.query import SelectOrdinal

PLOT_M = 10.0  # houses 8 m long on 10 m plots, the first centroid 6 m from the corner road


def house(k: int, *, across: float = 12.0, area: float = 56.0, length: float = 8.0, shift: float = 0.0) -> RowMember:
    return RowMember(f"h{k}{'' if shift == 0 else f'+{shift}'}", 6.0 + PLOT_M * k + shift, across, area, length, (2, k))


def positions(members: list[RowMember], *, plots: bool = True) -> dict[str, int]:
    return {m.id: k for k, m in count_row(members, plots=plots)}


def test_a_clean_row_counts_one_two_three():
    row = [house(k) for k in range(6)]
    assert positions(row) == {f"h{k}": k + 1 for k in range(6)}


def test_a_roof_fragment_and_a_chimney_do_not_shift_the_count():
    row = [house(k) for k in range(6)]
    row.append(RowMember("chimney", 6.0 + PLOT_M * 2 + 2.0, 11.0, 6.0, 2.0, (2, 90)))
    row.append(house(3, area=20.0, length=4.0, shift=2.5))  # a piece of house 3's roof
    got = positions(row)
    assert "chimney" not in got and got["h5"] == 6 and got["h3"] == 4


def test_a_paved_yard_between_the_houses_and_the_kerb_is_off_the_row():
    row = [house(k) for k in range(6)] + [RowMember("yard", 6.0 + PLOT_M * 1.5, 4.0, 50.0, 8.0, (2, 91))]
    got = positions(row)
    assert "yard" not in got and got["h4"] == 5


def test_a_house_perception_missed_keeps_its_number():
    row = [house(k) for k in range(6) if k != 2]
    assert positions(row)["h4"] == 5


def test_a_missed_first_house_keeps_the_second_one_second():
    row = [house(k) for k in range(1, 6)]
    assert positions(row)["h1"] == 2


def test_a_side_street_is_a_gap_not_missed_houses():
    row = [house(k) for k in range(5)] + [house(k, shift=25.0) for k in range(5, 8)]
    assert positions(row)["h5+25.0"] == 6


def test_the_row_beyond_the_next_corner_is_not_renumbered_from_afar():
    row = [house(k, shift=100.0) for k in range(5)]
    assert [k for k, _ in count_row(row, plots=True)] == [1, 2, 3, 4, 5]


def test_parked_cars_are_counted_as_seen():
    cars = [RowMember(f"c{k}", 5.0 + 6.0 * k + (12.0 if k >= 2 else 0.0), 5.0, 8.0, 4.5, (2, k)) for k in range(5)]
    assert positions(cars, plots=False) == {f"c{k}": k + 1 for k in range(5)}


@given(st.lists(st.floats(0.0, 400.0), min_size=0, max_size=30), st.booleans())
def test_positions_rise_and_every_counted_member_is_an_input(alongs, plots):
    row = [RowMember(f"m{i}", a, 10.0, 50.0, 7.0, (2, i)) for i, a in enumerate(alongs)]
    got = count_row(row, plots=plots)
    ks = [k for k, _ in got]
    assert ks == sorted(set(ks)) and all(k >= 1 for k in ks)
    assert {m.id for _, m in got} <= {m.id for m in row}


def test_a_row_split_into_two_bands_either_side_of_the_median_counts_nothing_and_never_crashes():
    """Two bands of members 20 m apart across the road: each band is off the median row, so the
    count has no members; a count clamped to the last one then picks nothing instead of failing."""
    row = [house(k, across=0.0) for k in range(2)] + [house(k + 2, across=20.0) for k in range(2)]
    counted = count_row(row, plots=True)
    assert counted == []
    step = OrdinalStep(SelectOrdinal(position=3, from_landmark="Elm Way"), clamp=True)
    assert step._pick_counted(counted) == []
