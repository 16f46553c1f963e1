"""Reading and checking the regression floors of ``tests/regression/floors.json``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

FLOORS = Path(__file__).with_name("floors.json")


def floor(name: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(FLOORS.read_text())[name]
    return data


def check(name: str, episodes: int, successes: int) -> None:
    """Fail when the set changed size or its success count fell below the recorded floor."""
    f = floor(name)
    assert episodes == f["episodes"], f"{name}: {episodes} episodes, the floor was recorded on {f['episodes']}"
    assert successes >= f["successes"], (
        f"{name}: {successes}/{episodes} successes, below the floor of {f['successes']} "
        "(lower it in tests/regression/floors.json in the same commit, with the reason)"
    )
