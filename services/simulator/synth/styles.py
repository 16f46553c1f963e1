"""Render styles: coherent looks for the orthophoto (``--style``).

A style is data, not code: sun, shadows, materials, colour cast and sensor parameters that the
painter reads. Naming a style picks all of them together, so a world looks like one photograph
taken on one day by one camera, not a random mix.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.errors import ConfigError

#: The look (or writer) of worlds generated before there was a choice; defaults stay byte-identical.
DEFAULT_STYLE = "classic"


@dataclass(frozen=True, slots=True)
class RenderStyle:
    name: str
    #: One line for people (``geonav world generate --help``, the gallery).
    summary: str


STYLES: dict[str, RenderStyle] = {
    s.name: s for s in (RenderStyle("classic", "the original look: mid-morning sun from the south-west, mild texture"),)
}


def style_named(name: str) -> RenderStyle:
    try:
        return STYLES[name]
    except KeyError:
        known = ", ".join(sorted(STYLES))
        raise ConfigError(f"unknown render style {name!r} (known: {known})") from None
