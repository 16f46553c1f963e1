"""Layout families: how a block's streets and plots are laid out (``--family``).

A family turns an empty :class:`~services.simulator.synth.scene.Scene` into a populated one. The
painter, describer, checker and writer work on any family's scene alike, because every family
writes the same object attributes (road, side, row, slot, lot, house, …) and exact geometry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from services.simulator.synth.names import NamePool
from services.simulator.synth.scene import Scene
from services.simulator.synth.sizes import SizeTable
from shared.registry import Registry


class LayoutFamily(ABC):
    """Fills one block; all randomness comes from ``rng`` so a seed fixes the block."""

    def __init__(self, rng: np.random.Generator, scene: Scene, names: NamePool, sizes: SizeTable) -> None:
        self.rng = rng
        self.scene = scene
        self.names = names
        self.sizes = sizes

    @abstractmethod
    def build(self) -> Scene: ...


FAMILIES: Registry[LayoutFamily] = Registry("layout family", LayoutFamily)


def family_named(name: str) -> type[LayoutFamily]:
    """The registered family (the built-in ones are imported first, whatever the caller imported)."""
    builtin_families()
    return FAMILIES.get(name)


def builtin_families() -> list[str]:
    """Register the families that ship with the generator; returns every registered name."""
    from services.simulator.synth import layout, mixed, suburban  # noqa: F401  (they register themselves)

    return FAMILIES.names()
