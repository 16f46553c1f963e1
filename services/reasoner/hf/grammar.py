"""The JSON schema a reply is decoded under (the xgrammar processor that enforces it is in ``engine``).

The decoding schema is the reply model's own schema (:mod:`services.reasoner.llm.replies`) made
*finite*: refs inlined, every property required, no extra keys, every string and list bounded
(``hf_max_text_chars``, ``hf_max_items``, or the model's tighter bound), free text without quotes,
backslashes or control characters, and every number an integer in a range (the map's bounds for a
waypoint). A reply decoded under it always parses as the reply
model and always ends, so random weights give a valid reply and a real model cannot ramble; the
pydantic validation and the domain checks of the ``llm`` backend still run on it afterwards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from services.reasoner.llm.replies import Reply, rewrite_schema

#: Integers the grammar allows where the reply model has a number and the request gives no range.
NUMBER_RANGE = (-100_000, 100_000)
#: A character of free text: no quote, backslash or control character. A plain JSON "string" in
#: xgrammar 0.2.9 lets raw control characters through, which strict JSON (and pydantic) rejects.
TEXT_CHAR = r'[^"\\\x00-\x1f\x7f]'
_DROPPED = ("title", "description", "default", "examples", "format")


@dataclass(frozen=True)
class Limits:
    max_text: int  # characters in any free-text string
    max_items: int  # items in any list
    number_range: tuple[int, int] = NUMBER_RANGE  # inclusive


def decoding_schema(reply: type[Reply], limits: Limits) -> dict[str, Any]:
    """The reply model's schema with every string, list and number bounded (see the module doc)."""

    def bound(out: dict[str, Any]) -> dict[str, Any]:
        kind = out.get("type")
        if kind == "string" and "enum" not in out and "const" not in out:
            hi = min(int(out.get("maxLength", limits.max_text)), limits.max_text)
            lo = min(int(out.get("minLength", 0)), hi)
            return {"type": "string", "pattern": f"^{TEXT_CHAR}{{{lo},{hi}}}$"}
        if kind == "array":
            out["maxItems"] = min(int(out.get("maxItems", limits.max_items)), limits.max_items)
            if out.get("minItems", 0) > out["maxItems"]:
                out["maxItems"] = out["minItems"]
        elif kind in ("number", "integer"):
            lo, hi = limits.number_range
            return {"type": "integer", "minimum": lo, "maximum": hi}
        return out

    return rewrite_schema(reply, _DROPPED, bound)


def waypoint_range(x_min: float, y_min: float, x_max: float, y_max: float) -> tuple[int, int]:
    """One integer range covering both axes of the map (the decision check still tests each axis)."""
    return math.ceil(min(x_min, y_min)), math.floor(max(x_max, y_max))
