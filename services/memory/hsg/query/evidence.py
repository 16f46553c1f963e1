"""How much a candidate satisfies a step, as a likelihood in (0, 1], and the answer's confidence.

The scored executor (:mod:`.scored`) multiplies each candidate's evidence over the steps (a sum of
logs). A candidate that meets a step's strict reading scores 1. One that does not scores what its
loosest acceptable reading is worth — the same ladder the paper's relaxation walks, each rung a
smaller factor — or, where the step can measure it, a likelihood:

* colour: the share of the node's colour observations (votes, or the detector's top-3 colour
  distributions summed over sightings) that name the wanted colour, ``min(1, share / 0.35)``;
  failing that ``FAMILY`` × the share of its family, an unread colour ``UNREAD``, else ``MISREAD``;
* a compass side of a landmark: ``HALF`` × the logistic of the signed margin in metres (a car on
  a road is on its south side when it is south of the road's middle there);
* an ordinal: the position one either side ``SPREAD``; nearest_to: ``exp(-Δd / NEAR_TAU_M)``.

A constraint no reading satisfies costs ``DROPPED``; the target class stays a hard filter and a
landmark that is not on the map ends the query (reported, not guessed).

Weights were chosen so that on a graph whose colours are right the answer is the one the strict
chain with the paper's relaxation gave (a widened count before a doubted colour: ``SPREAD`` >
``FAMILY``), and so that a misread colour (``MISREAD``) costs more than a looser reading of a
relation (rung 1) but less than a relation no reading satisfies (``DROPPED``); the worlds they were
checked on are in docs/tuning-ledger.md.
"""

from __future__ import annotations

import math

import shapely

from services.memory.hsg.colors import family
from services.memory.hsg.nodes import Node, ObjectNode
from services.memory.hsg.rules import ELONGATED_ASPECT, principal_axes
from shared.geometry import COMPASS_VECTORS
from shared.schemas.vocab import Color

#: A relaxed reading's factor, by rung of the step's ladder (1st, 2nd, 3rd and later).
RUNG_WEIGHTS = (0.3, 0.1, 0.03)
#: No reading of the constraint holds (the paper's "constraint dropped").
DROPPED = 0.01
#: An ordinal: the position one either side of the counted one (people miscount).
SPREAD = 0.5
#: An ordinal past the end of the count: the last one.
CLAMP = 0.3
#: Colour: a share of this size is full evidence (a gray car read as silver in 6 of 10 frames is
#: still "the gray car" people see).
COLOUR_FULL_SHARE = 0.35
#: Colour: the wanted colour's family only (white for silver), an object nobody read a colour of,
#: and an object read as another colour (perception misreads: a red car read as gray).
FAMILY = 0.25
UNREAD = 0.15
MISREAD = 0.05
#: Half the weight of a strict pass at most for a side measured only by its margin.
HALF = 0.5
#: The logistic's scale for a side's margin (metres).
SIDE_SCALE_M = 2.0
#: nearest_to: a candidate this much farther than the nearest is e times less likely.
NEAR_TAU_M = 20.0


def rung_weight(rung: int) -> float:
    """The factor of the ``rung``-th (0-based) relaxed reading."""
    return RUNG_WEIGHTS[min(rung, len(RUNG_WEIGHTS) - 1)]


def logistic(x: float) -> float:
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    z = math.exp(x)
    return z / (1.0 + z)


def colour_shares(node: Node) -> dict[str, float]:
    """The node's colour observations as shares (top-3 distributions when sightings carried them)."""
    if not isinstance(node, ObjectNode):
        return {}
    obs = node.color_mass or node.color_votes
    total = sum(obs.values())
    return {k: v / total for k, v in obs.items()} if total > 0 else {}


def colour_likelihood(node: Node, want: Color) -> float:
    """How likely the node is of colour ``want`` given what was seen of it (1 for a clear reading)."""
    shares = colour_shares(node)
    if not shares:
        if isinstance(node, ObjectNode) and node.color is None:
            return UNREAD
        if node.color is want:  # a landmark's own colour, when it has one
            return 1.0
        return DROPPED if node.color is None else MISREAD
    exact = min(1.0, shares.get(want.value, 0.0) / COLOUR_FULL_SHARE)
    kin = sum(s for k, s in shares.items() if Color(k) in family(want) and k != want.value)
    return max(exact, FAMILY * min(1.0, kin / COLOUR_FULL_SHARE), MISREAD)


def side_margin(landmark: Node, point: tuple[float, float], direction: str) -> float:
    """How far (metres) ``point`` lies on the ``direction`` side of the landmark (< 0: the other side).

    For a line-like landmark (a road) the margin is measured from the middle of the road across
    ``point`` along the direction, so a car on the road is on its south side when it is south of the
    road's middle there; for a compact one from its centroid.
    """
    ux, uy = COMPASS_VECTORS[direction]
    _, _, aspect = principal_axes(landmark)
    if aspect < ELONGATED_ASPECT:
        cx, cy = landmark.centroid
        return (point[0] - cx) * ux + (point[1] - cy) * uy
    reach = 2.0 * landmark.radius + 1.0
    line = shapely.LineString(
        [(point[0] - ux * reach, point[1] - uy * reach), (point[0] + ux * reach, point[1] + uy * reach)]
    )
    cut = shapely.intersection(line, landmark.geom)
    parts = [g for g in shapely.get_parts(cut) if not g.is_empty and g.length > 0]
    if not parts:
        return 0.0
    p = shapely.Point(point)
    seg = min(parts, key=lambda g: float(g.distance(p)))
    m = seg.interpolate(0.5, normalized=True)
    return float((point[0] - m.x) * ux + (point[1] - m.y) * uy)


def confidence(best: float, runner_up: float | None) -> float:
    """The answer's confidence in [0, 1] from the log scores of the winner and the runner-up.

    ``exp(best)`` is how well the winner fits the description (1 when every step held strictly);
    ``tanh((best - runner_up) / 2)`` is the winner's share against the runner-up rescaled from
    [½, 1] to [0, 1] (0 for a tie, 1 with no runner-up).
    """
    fit = math.exp(min(best, 0.0))
    sep = 1.0 if runner_up is None or runner_up == -math.inf else math.tanh(max(best - runner_up, 0.0) / 2.0)
    return max(0.0, min(1.0, fit * sep))
