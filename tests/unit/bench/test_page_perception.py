"""The perception page renders the per-style evaluation with the held-out style marked."""

from __future__ import annotations

from services.bench import page_perception


def style_row(style: str, held_out: bool, car_recall: float) -> dict[str, object]:
    return {
        "style": style,
        "held_out": held_out,
        "frames": 200,
        "classes": {
            "car": {"precision": 0.9, "recall": car_recall, "color_accuracy": 0.8, "color_top3": 0.95},
            "building": {"precision": 0.7, "recall": 0.9, "color_accuracy": 0.8, "color_top3": 0.9},
        },
    }


def test_one_row_per_style_and_the_held_out_one_is_marked():
    figures = {
        "styles": {
            "seed": 61,
            "family": "grid",
            "backend": "classical",
            "styles": [style_row("classic", False, 0.81), style_row("dusk", True, 0.55)],
        }
    }
    page = page_perception.render(figures)
    assert "### Per render style (seed 61, family grid" in page
    rows = [line for line in page.splitlines() if line.startswith("| classic") or line.startswith("| dusk")]
    assert rows[0].startswith("| classic | 200 | 0.900 | 0.810 |")
    assert rows[1].startswith("| dusk (**held-out**) | 200 | 0.900 | 0.550 |")
    assert "| – | – |" in rows[0]  # no van figures in this run: dashes, not zeros


def test_a_page_without_style_runs_renders_as_before():
    assert "Per render style" not in page_perception.render({"runs": []})
