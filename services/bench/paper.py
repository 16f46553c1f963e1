"""The GeoNav paper's numbers (``../shared/seed/geonav-paper.tex``), printed only as a reference column.

They come from the real CityNav imagery (Cambridge and Birmingham orthophotos) with GPT-4o; our
numbers come from synthetic worlds with the offline backend, so a row compares the structure of the
result, not its value. Values are (NE m, SR %, OSR %, SPL %); Table 5 has no OSR (None).
"""

from __future__ import annotations

Metrics = tuple[float, float, float | None, float]

SOURCE = "GeoNav paper, real CityNav imagery (GPT-4o)"

#: Table 1: agent → split → metrics.
TABLE1: dict[str, dict[str, Metrics]] = {
    "random": {
        "test_unseen": (208.8, 0.0, 1.4, 0.0),
        "val_unseen": (223.0, 0.0, 1.4, 0.0),
        "val_seen": (222.3, 0.0, 0.9, 0.0),
    },
    "greedy": {
        "test_unseen": (105.6, 1.6, 3.2, 1.0),
        "val_unseen": (103.0, 0.0, 4.9, 0.0),
        "val_seen": (78.8, 0.0, 2.7, 0.0),
    },
    "geonav": {
        "test_unseen": (73.5, 25.9, 41.6, 16.0),
        "val_unseen": (64.1, 16.9, 35.5, 9.9),
        "val_seen": (58.6, 21.8, 39.9, 12.3),
    },
}

#: Table 2 (test unseen): agent → difficulty → metrics (the paper prints greedy's Table 1 row here).
TABLE2: dict[str, dict[str, Metrics]] = {
    "random": {"easy": (165.2, 0.0, 0.0, 0.0), "medium": (248.6, 0.0, 0.0, 0.0), "hard": (453.3, 0.0, 0.0, 0.0)},
    "greedy": {"easy": (105.6, 1.6, 3.2, 1.0), "medium": (103.0, 0.0, 4.9, 0.0), "hard": (78.8, 0.0, 2.7, 0.0)},
    "geonav": {"easy": (66.1, 26.1, 40.1, 15.2), "medium": (53.8, 22.9, 39.6, 17.1), "hard": (68.9, 16.7, 22.9, 12.5)},
}

#: Table 3 (validation seen): row → metrics, rows in the paper's order.
TABLE3: dict[str, Metrics] = {
    "SCM": (73.9, 15.5, 30.0, 7.4),
    "SCM+HSG": (55.10, 17.78, 57.78, 10.43),
    "SCM+MNS": (55.74, 17.78, 44.44, 10.07),
    "HSG+MNS": (53.47, 8.89, 55.56, 5.46),
    "SCM+HSG+MNS": (59.86, 26.53, 73.47, 12.05),
}

#: Table 5: altitude (m) → (GSD m/px as printed, NE, SR, SPL).
TABLE5: dict[int, tuple[float, float, float, float]] = {
    20: (4.17e-2, 49.41, 16.67, 13.64),
    50: (1.04e-1, 59.86, 26.53, 10.43),
    80: (1.67e-1, 99.48, 7.14, 1.68),
    100: (2.08e-1, 113.17, 7.14, 2.22),
}


def fmt(m: Metrics | None) -> str:
    """``NE / SR / OSR / SPL`` for a reference cell ("–" when the paper has no such row)."""
    if m is None:
        return "–"
    return " / ".join("–" if v is None else f"{v:g}" for v in m)
