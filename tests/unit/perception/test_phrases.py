"""Open-vocabulary phrases → object classes and colour words."""

from __future__ import annotations

import pytest

from services.perception.phrases import DEFAULT_LABELS, labels_by_class, phrase_class, phrase_color
from shared.schemas.vocab import Color, ObjectClass


@pytest.mark.parametrize(
    ("phrase", "cls"),
    [
        ("dark red car", ObjectClass.CAR),
        ("the car in the parking lot", ObjectClass.CAR),
        ("parking lot", ObjectClass.PARKING_LOT),
        ("car park", ObjectClass.PARKING_LOT),
        ("white van", ObjectClass.VAN_TRUCK),
        ("lorry", ObjectClass.VAN_TRUCK),
        ("roof of a house", ObjectClass.BUILDING),
        ("buiding", ObjectClass.BUILDING),  # a typo
        ("green lawn", ObjectClass.GROUND),
        ("Trees", ObjectClass.TREE_VEGETATION),
        ("main street", ObjectClass.ROAD),
        ("xyzzy", ObjectClass.OTHER),
        ("", ObjectClass.OTHER),
    ],
)
def test_phrase_class(phrase, cls):
    assert phrase_class(phrase) is cls


@pytest.mark.parametrize(
    ("phrase", "color"),
    [("dark red car", Color.DARK_RED), ("red car", Color.RED), ("grey van", Color.GRAY), ("a car", None)],
)
def test_phrase_color(phrase, color):
    assert phrase_color(phrase) == color


def test_first_label_per_class_and_defaults_cover_every_class():
    assert labels_by_class(["dark red car", "white car", "parking lot"]) == {
        ObjectClass.CAR: "dark red car",
        ObjectClass.PARKING_LOT: "parking lot",
    }
    assert set(labels_by_class(DEFAULT_LABELS)) == set(ObjectClass) - {ObjectClass.OTHER}
