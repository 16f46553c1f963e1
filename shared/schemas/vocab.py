"""Closed vocabularies shared by parser, detectors, memory and reasoner."""

from __future__ import annotations

from enum import StrEnum


class ObjectClass(StrEnum):
    """Target / object classes (CityRefer's classes plus what an urban detector sees)."""

    BUILDING = "building"
    CAR = "car"
    VAN_TRUCK = "van_truck"
    PARKING_LOT = "parking_lot"
    ROAD = "road"
    GROUND = "ground"  # lawns, green space, open ground
    TREE_VEGETATION = "tree_vegetation"
    OTHER = "other"


VEHICLE_CLASSES = frozenset({ObjectClass.CAR, ObjectClass.VAN_TRUCK})


class Color(StrEnum):
    """Colour names (the parser normalises to these; detectors name colours with them)."""

    WHITE = "white"
    BLACK = "black"
    GRAY = "gray"
    SILVER = "silver"
    RED = "red"
    DARK_RED = "dark_red"
    BLUE = "blue"
    LIGHT_BLUE = "light_blue"
    DARK_BLUE = "dark_blue"
    GREEN = "green"
    YELLOW = "yellow"
    ORANGE = "orange"
    BROWN = "brown"
    BEIGE = "beige"
    PINK = "pink"
    PURPLE = "purple"
    GOLD = "gold"


class Relation(StrEnum):
    """Relation tags the instruction parser extracts from text."""

    ON_ROAD = "on_road"
    IN_FRONT_OF = "in_front_of"
    BEHIND = "behind"
    NEXT_TO = "next_to"
    BETWEEN = "between"
    ACROSS_FROM = "across_from"
    CORNER = "corner"
    NORTH_OF = "north_of"
    SOUTH_OF = "south_of"
    EAST_OF = "east_of"
    WEST_OF = "west_of"
    LEFT_OF = "left_of"
    RIGHT_OF = "right_of"
    INSIDE = "inside"
    NEAR = "near"
    ORDINAL = "ordinal"
    ROW = "row"
    EDGE_OF_MAP = "edge_of_map"


class EdgeRelation(StrEnum):
    """Relations the scene graph creates as edges — every one of them is queryable."""

    CONTAINS = "contains"
    ADJACENT_TO = "adjacent_to"
    NEAR_CORNER = "near_corner"
    NORTH_OF = "north_of"
    NORTHEAST_OF = "northeast_of"
    EAST_OF = "east_of"
    SOUTHEAST_OF = "southeast_of"
    SOUTH_OF = "south_of"
    SOUTHWEST_OF = "southwest_of"
    WEST_OF = "west_of"
    NORTHWEST_OF = "northwest_of"
    SAME_ROW = "same_row"
    ACROSS_FROM = "across_from"
    PART_OF = "part_of"  # block → landmark hierarchy


DIRECTION_RELATIONS = (
    EdgeRelation.EAST_OF,
    EdgeRelation.NORTHEAST_OF,
    EdgeRelation.NORTH_OF,
    EdgeRelation.NORTHWEST_OF,
    EdgeRelation.WEST_OF,
    EdgeRelation.SOUTHWEST_OF,
    EdgeRelation.SOUTH_OF,
    EdgeRelation.SOUTHEAST_OF,
)


class LandmarkCategory(StrEnum):
    """Normalised landmark kinds (raw CityRefer ``object_type`` strings are kept beside)."""

    ROAD = "road"
    BUILDING = "building"
    PARKING_LOT = "parking_lot"
    GREEN_SPACE = "green_space"
    POI = "poi"
    OTHER = "other"


class Strategy(StrEnum):
    """The stage of a sub-goal (paper §4.1: Σ = {Navigate, Search, Localize})."""

    NAVIGATE = "Navigate"
    SEARCH = "Search"
    LOCALIZE = "Localize"


class Split(StrEnum):
    TRAIN = "train"
    VAL_SEEN = "val_seen"
    VAL_UNSEEN = "val_unseen"
    TEST_UNSEEN = "test_unseen"


class Difficulty(StrEnum):
    EASY = "easy"
    MEDIUM = "medium"
    HARD = "hard"


#: Difficulty thresholds on the start→target 2D distance (metres), ARCHITECTURE §3.
DIFFICULTY_EDGES_M = (120.0, 180.0)


def difficulty_of(distance_m: float) -> Difficulty:
    if distance_m < DIFFICULTY_EDGES_M[0]:
        return Difficulty.EASY
    if distance_m < DIFFICULTY_EDGES_M[1]:
        return Difficulty.MEDIUM
    return Difficulty.HARD
