"""The operation-chain executor with the paper's relaxation (Algorithm 2) and a readable trace.

A chain from :mod:`shared.schemas.query` is bound to typed parameter models (``bind_chain``); each
bound operation becomes a :class:`Step` through a registry keyed by the parameter model's type, so
no method name is ever looked up with ``getattr``.

Execution starts from every landmark and object node. When a step empties the candidate set and
relaxation is on, that constraint is relaxed (one *trial* per relaxed step, at most ``max_trials``):

1. for a check right after an ordinal ("the 6th house from the corner … with a brown roof"), the
   count is widened first (position k → k ± 1) and the check re-run: people miscount more often
   than they misname a colour;
2. the step's own ladder, most specific first — a relation widens to its kin and then to
   geometric nearness (``adjacent_to → +near_corner,contains → … → near``), a colour widens to its
   family, then to unknown colours, a name lowers its fuzzy cut-off, an ordinal is widened by one
   position and then clamped;
3. for a filter, the nearest upstream ``get_child_nodes`` is widened instead and the steps in between
   re-run (a white car just outside the road polygon beats any car inside it);
4. the step is dropped (the candidates before it are kept — the paper's "fallback: 1 node", which may
   end on the landmark itself). The target class is never dropped for another: a class filter that
   finds nothing keeps only the landmarks among its input, so the answer is the anchor itself.

Steps that relate candidates to a *named landmark* (the front row of a road, across the road from a
building, in front of it, on a side of it, the junction of two roads, a count from a corner) use the
predicates at the end of :mod:`services.memory.hsg.rules`; what they derive per road is cached for
the graph's version. "In front of" an unnamed object (a house) reads that object's front the same
way, reaching to its road's centre line (:mod:`.steps_front`).

The answer is the candidate with the highest confidence (objects before landmarks, and a
landmark's own sighting last — a description names a landmark by its name; ties by sightings,
recency, then creation order); an empty result is ``found=False`` with the reason.

Layout: :mod:`.context` (the graph, caches, shared predicates), :mod:`.step` (the interface and
registry), one ``steps_*`` module per family of operations, :mod:`.executor` (relaxation and the
choice) and :mod:`.trace` (the readable trace). Importing the package registers every step.
"""

from services.memory.hsg.query.context import Context, graph_cache, owner_of, same_place
from services.memory.hsg.query.executor import QueryExecutor, choose
from services.memory.hsg.query.step import STEPS, Step, step_for
from services.memory.hsg.query.steps_attribute import AttributeStep
from services.memory.hsg.query.steps_children import ChildStep, across_road, near_nodes
from services.memory.hsg.query.steps_class import ClassStep
from services.memory.hsg.query.steps_name import NameStep
from services.memory.hsg.query.steps_nearest import NearestStep
from services.memory.hsg.query.steps_ordinal import OrdinalStep
from services.memory.hsg.query.steps_relation import Description, RelationStep

__all__ = [
    "STEPS",
    "AttributeStep",
    "ChildStep",
    "ClassStep",
    "Context",
    "Description",
    "NameStep",
    "NearestStep",
    "OrdinalStep",
    "QueryExecutor",
    "RelationStep",
    "Step",
    "across_road",
    "choose",
    "graph_cache",
    "near_nodes",
    "owner_of",
    "same_place",
    "step_for",
]
