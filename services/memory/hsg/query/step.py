"""The step interface and the registry that binds a parameter model to its step."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from typing import ClassVar

from services.memory.hsg.query.context import Context, Ids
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


StepFactory = Callable[[OpParams], Step]
STEPS: dict[type[OpParams], StepFactory] = {}


def step_for(params_type: type[OpParams]) -> Callable[[StepFactory], StepFactory]:
    def deco(factory: StepFactory) -> StepFactory:
        STEPS[params_type] = factory
        return factory

    return deco
