from __future__ import annotations

import random

from services.cli.stack import port_free


def free_port_block(n: int, host: str = "127.0.0.1") -> int:
    """First port of ``n`` consecutive free ports (random base, so parallel runs rarely collide)."""
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20_000, 40_000)
        if all(port_free(host, base + i) for i in range(n)):
            return base
    raise RuntimeError("no block of free ports found")
