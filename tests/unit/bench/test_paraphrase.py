"""``geonav bench paraphrase``: the rewrite fixture, the substitution, scoring on a tiny world, the CLI's refusals."""

from __future__ import annotations

import pytest

from services.bench.localize import Scorer
from services.bench.paraphrase import (
    ParaphraseSet,
    Rewrite,
    held_out_parts,
    load_paraphrases,
    markdown,
    score_paraphrases,
    substitute,
    summarise,
)
from services.cli.main import main
from services.reasoner.parsing import InstructionParser
from services.simulator.synth.checker import Kind
from services.simulator.synth.generate import SyntheticDataset


def test_the_fixture_has_several_rewrites_for_every_kind_the_generator_uses():
    suite = load_paraphrases()
    assert set(suite.kinds) == set(Kind)
    assert all(len(rws) >= 2 for rws in suite.kinds.values())
    across = {rw.name for rw in suite.kinds[Kind.ACROSS_FROM]}
    assert {"on the other side of the street from", "opposite", "facing"} <= across


def test_substitution_rewrites_the_phrase_and_keeps_the_rest():
    rw = Rewrite(pattern=r"\bacross the (?:street|road) from\b", rewrite="on the other side of the street from")
    text = "The building with a red roof across the street from Lloyds Pharmacy. It is near the edge of the map."
    assert substitute(text, rw) == (
        "The building with a red roof on the other side of the street from Lloyds Pharmacy. "
        "It is near the edge of the map."
    )
    assert substitute("A car park next to BMTR.", rw) is None
    groups = Rewrite(pattern=r"\bwith a ([a-z-]+) roof\b", rewrite=r"whose roof is \1")
    assert (
        substitute("A house with a dark-red roof on Glebe Road.", groups)
        == "A house whose roof is dark-red on Glebe Road."
    )
    capital = Rewrite(pattern=r"\bbehind\b", rewrite="at the back of")
    assert substitute("Behind Boots, the white van.", capital) == "At the back of Boots, the white van."


@pytest.fixture(scope="module")
def tiny() -> SyntheticDataset:
    return SyntheticDataset(seed=11, blocks=1, size_m=200.0)


def test_scoring_on_a_tiny_world(tiny):
    suite = ParaphraseSet(
        about="",
        kinds={
            Kind.CLASS: [Rewrite(pattern=r"\b(house|home)\b", rewrite="property")],
            Kind.COLOR: [Rewrite(pattern=r"\b([a-z]+)-roofed\b", rewrite=r"\1-topped")],
        },
    )
    parser = InstructionParser()
    rows = score_paraphrases(tiny, parser, suite, limit=3)
    assert rows and all(r.kind in ("class", "color") for r in rows)
    assert sum(r.kind == "class" for r in rows) <= 3 and sum(r.kind == "color" for r in rows) <= 3
    episodes = {e.episode_id: e for e in tiny.episodes(split=None)}
    scorer = Scorer(tiny, parser)
    for r in rows:
        ep = episodes[r.episode_id]
        assert r.kind in {c["kind"] for c in ep.constraints}
        assert scorer.score(ep).success == r.before
    summary = summarise(rows, suite)
    assert summary["rows"] == len(rows)
    fam = summary["by_kind"]["class"]["families"]["property"]
    assert fam["n"] == sum(r.kind == "class" for r in rows)
    assert fam["drop"] == round(fam["before"] - fam["after"], 4)
    assert "| class | property |" in markdown(summary)


def test_held_out_parts_are_refused(capsys):
    assert held_out_parts("grid", "classic", "plain") == []
    assert held_out_parts("mixed", "classic", "rambler") == ["mixed", "rambler"]
    code = main(["bench", "paraphrase", "--seed", "5", "--style", "dusk"])
    err = capsys.readouterr().err.strip()
    assert code == 1 and "dusk" in err and "held out" in err
