"""The grid index: a window wider than the occupied cells walks those cells, in the probe's order."""

from __future__ import annotations

import math
import random

from services.memory.hsg.index import GridIndex


def probed(grid: GridIndex, x: float, y: float, r: float) -> list[str]:
    """Every cell of the window in turn (what ``within`` did for every window)."""
    c = grid.cell_m
    out = []
    for i in range(math.floor((x - r) / c), math.floor((x + r) / c) + 1):
        for j in range(math.floor((y - r) / c), math.floor((y + r) / c) + 1):
            for key, (px, py, _) in grid._cells.get((i, j), {}).items():
                if (px - x) ** 2 + (py - y) ** 2 <= r * r:
                    out.append(key)
    return out


def test_wide_and_narrow_windows_list_the_points_in_the_probe_order() -> None:
    rng = random.Random(7)
    grid = GridIndex(8.0)
    for k in range(300):
        grid.put(f"o{k}", rng.uniform(-200, 200), rng.uniform(-200, 200))
    for k in range(0, 300, 7):  # some move, so insertion order and cell order differ
        grid.put(f"o{k}", rng.uniform(-200, 200), rng.uniform(-200, 200))
    for r in (3.0, 20.0, 90.0, 400.0):  # 400 m: far more cells than are occupied
        for _ in range(10):
            x, y = rng.uniform(-150, 150), rng.uniform(-150, 150)
            assert [k for k, *_ in grid.within(x, y, r)] == probed(grid, x, y, r)
