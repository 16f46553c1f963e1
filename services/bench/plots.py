"""Figures for the reports (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.image import imread


def trajectories_over_orthophoto(
    ortho_png: bytes, priors: dict[str, Any], tracks: Sequence[tuple[list[list[float]], bool, str]], out: Path
) -> None:
    """Each track (poses, success, label) drawn over the map, green when it succeeded, red otherwise."""
    b = priors["bounds"]
    img = imread(io.BytesIO(ortho_png), format="png")
    fig, ax = plt.subplots(figsize=(9, 9), dpi=110)
    ax.imshow(img, extent=(b["x_min"], b["x_max"], b["y_min"], b["y_max"]))
    for lm in priors.get("landmarks", [])[:200]:
        xs = [p[0] for p in lm["polygon"]] + [lm["polygon"][0][0]]
        ys = [p[1] for p in lm["polygon"]] + [lm["polygon"][0][1]]
        ax.plot(xs, ys, color="white", lw=0.6, alpha=0.6)
    for poses, success, label in tracks:
        xs = [p[0] for p in poses]
        ys = [p[1] for p in poses]
        colour = "#21c05a" if success else "#ff3b30"
        ax.plot(xs, ys, color=colour, lw=1.8, alpha=0.9)
        ax.plot(xs[:1], ys[:1], "o", color="yellow", ms=5)
        ax.plot(xs[-1:], ys[-1:], "*", color=colour, ms=11, mec="black", mew=0.5)
        ax.annotate(label, (xs[-1], ys[-1]), fontsize=7, color="white", xytext=(4, 4), textcoords="offset points")
    ax.set_title(f"{priors.get('map_name', '')}: trajectories (yellow = start, ★ = stop; green = success)")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def grouped_bars(
    groups: Sequence[str], series: dict[str, Sequence[float]], *, ylabel: str, title: str, out: Path
) -> None:
    """Bars per group, one colour per series (e.g. distance to goal at the end of each stage)."""
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    n = max(1, len(series))
    width = 0.8 / n
    for i, (name, values) in enumerate(series.items()):
        xs = [g + (i - (n - 1) / 2) * width for g in range(len(groups))]
        ax.bar(xs, values, width=width, label=name)
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
