"""The step interface and the registry that binds a parameter model to its step."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import ClassVar

from services.memory.hsg.query.context import Context, Ids
from services.memory.hsg.query.evidence import DROPPED, rung_weight
from shared.schemas.query import OpMethod, OpParams


class Step(ABC):
    """One bound operation; relaxed variants come from :meth:`ladder`."""

    method: ClassVar[OpMethod]  # the operation it runs (the trace names it)
    backtrackable = False  # a filter: widening an upstream get_child_nodes may help it

    @abstractmethod
    def detail(self) -> str: ...

    @abstractmethod
    def run(self, ctx: Context, cur: Ids) -> Ids: ...

    def ladder(self, ctx: Context) -> Iterator[tuple[str, Step]]:
        """Relaxed variants of this step, most specific first (the drop is not one of them)."""
        return iter(())

    def evidence(self, ctx: Context, rejected: Ids) -> dict[str, Evidence]:
        """Evidence for the candidates the strict reading rejects (a filter's, per candidate): the
        first rung of the ladder that accepts each, weighted by rung, else DROPPED."""
        out: dict[str, Evidence] = {}
        left = list(rejected)
        for k, (note, relaxed) in enumerate(self.ladder(ctx)):
            if not left:
                break
            ok = set(relaxed.run(ctx, left))
            out |= {i: Evidence(rung_weight(k), note) for i in left if i in ok}
            left = [i for i in left if i not in ok]
        return out | {i: Evidence(DROPPED, "constraint dropped") for i in left}


@dataclass(frozen=True, slots=True)
class Evidence:
    """A step's likelihood for one candidate and how it was read."""

    weight: float
    note: str = ""


StepFactory = Callable[[OpParams], Step]
STEPS: dict[type[OpParams], StepFactory] = {}


def step_for(params_type: type[OpParams]) -> Callable[[StepFactory], StepFactory]:
    def deco(factory: StepFactory) -> StepFactory:
        STEPS[params_type] = factory
        return factory

    return deco
