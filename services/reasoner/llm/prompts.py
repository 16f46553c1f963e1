"""Prompt templates (one file per stage and version, in ``services/reasoner/prompts``) and messages.

Templates use ``$name`` placeholders (:class:`string.Template`); lines starting with ``#`` are the
file's header comment. The instruction is inserted once, JSON-quoted with ``<`` and ``>`` escaped,
between ``<instruction>`` tags, so nothing in it can close the tag or pose as prompt text; the
system prompt says it is data. Images travel as ``data:`` URLs (the SCM PNG, the camera JPEG).
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from string import Template
from typing import Any

from services.reasoner.parsing import ParseDetail
from shared.errors import ConfigError
from shared.schemas.actions import Action
from shared.schemas.decision import DecisionRequest
from shared.schemas.priors import Landmark
from shared.schemas.vocab import Color, EdgeRelation, ObjectClass, Relation

PROMPT_DIR = Path(__file__).resolve().parent.parent / "prompts"
STAGES = ("system", "plan", "navigate", "search", "localize", "parse")
MAX_LISTED_LANDMARKS = 48
MAX_LISTED_OBJECTS = 40

ROLES = {
    "plan": "Now you act as the planner (stage scheduler) that splits the task into sub-goals.",
    "navigate": "Now you guide the UAV to a landmark (Navigate stage) with a top-down sketch map.",
    "search": "Now you explore near the landmark to find the target (Search stage).",
    "localize": "Now you write the scene-graph query that selects the target (Localize stage).",
    "parse": "Now you extract the structure of the target description.",
}


@lru_cache(maxsize=64)
def template(stage: str, version: str) -> Template:
    path = PROMPT_DIR / f"{stage}.{version}.txt"
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ConfigError(f"prompt template {path.name} not found ({exc.strerror})") from None
    return Template("\n".join(line for line in lines if not line.startswith("#")).strip())


def render(stage: str, version: str, **values: object) -> str:
    try:
        return template(stage, version).substitute({k: str(v) for k, v in values.items()})
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"prompt {stage}.{version} needs a value for {exc}") from None


def quote(instruction: str) -> str:
    """The instruction as inert data: a JSON string that cannot close the tag around it."""
    return json.dumps(instruction, ensure_ascii=False).replace("<", "\\u003c").replace(">", "\\u003e")


def system(stage: str, version: str) -> dict[str, Any]:
    return {"role": "system", "content": render("system", version, role=ROLES[stage])}


def _vocab(enum: Any) -> str:
    return ", ".join(m.value for m in enum)


def landmark_lines(landmarks: list[Landmark]) -> str:
    if not landmarks:
        return "(none)"
    return "\n".join(
        f"- {quote(lm.name)} — {lm.category.value} — {lm.center.x:.0f}, {lm.center.y:.0f}"
        for lm in landmarks[:MAX_LISTED_LANDMARKS]
    )


def name_list(names: list[str], first: list[str]) -> str:
    """Names for the prompt: those the offline parser found first, then the rest, bounded."""
    ordered = list(dict.fromkeys([*first, *names]))[:MAX_LISTED_LANDMARKS]
    return ", ".join(quote(n) for n in ordered) or "(none)"


def plan_messages(
    instruction: str, landmarks: list[Landmark], detail: ParseDetail, version: str
) -> list[dict[str, Any]]:
    parsed = detail.parsed.model_dump_json(by_alias=True, exclude={"op_chain"})
    user = render("plan", version, landmarks=landmark_lines(landmarks), parsed=parsed, instruction=quote(instruction))
    return [system("plan", version), {"role": "user", "content": user}]


def chain_messages(instruction: str, names: list[str], detail: ParseDetail, version: str) -> list[dict[str, Any]]:
    user = render(
        "localize",
        version,
        relations=_vocab(EdgeRelation),
        classes=_vocab(ObjectClass),
        colors=_vocab(Color),
        landmarks=name_list(names, detail.parsed.landmarks),
        instruction=quote(instruction),
    )
    return [system("localize", version), {"role": "user", "content": user}]


def parse_messages(instruction: str, names: list[str], detail: ParseDetail, version: str) -> list[dict[str, Any]]:
    user = render(
        "parse",
        version,
        classes=_vocab(ObjectClass),
        colors=_vocab(Color),
        relations=_vocab(Relation),
        landmarks=name_list(names, detail.parsed.landmarks),
        instruction=quote(instruction),
    )
    return [system("parse", version), {"role": "user", "content": user}]


def _objects(req: DecisionRequest) -> str:
    if req.scm is None or not req.scm.objects:
        return "(none listed)"
    objs = sorted(req.scm.objects, key=lambda o: -o.confidence)[:MAX_LISTED_OBJECTS]
    return "; ".join(
        f"{o.color.value + ' ' if o.color else ''}{o.object_class.value} at ({o.position.x:.0f}, {o.position.y:.0f})"
        for o in objs
    )


def decision_messages(req: DecisionRequest, stage: str, version: str, *, camera: bool) -> list[dict[str, Any]]:
    b = req.map_bounds
    r = req.rationale
    rationale = r.text or ""
    if r.distance_m is not None:
        rationale += f" Distance to the landmark region: {r.distance_m:.0f} m"
        if r.bearing_deg is not None:
            rationale += f", bearing {r.bearing_deg:.0f}° ({r.compass or ''})"
        rationale += "."
    if r.explored_fraction is not None:
        rationale += f" Explored: {r.explored_fraction:.0%} of the search area."
    view = "unknown"
    if r.view_field is not None:
        (x0, y0), (x1, y1) = r.view_field
        view = f"[({x0:.0f}, {y0:.0f}), ({x1:.0f}, {y1:.0f})]"
    text = render(
        stage,
        version,
        # Sub-goals may come from an LLM plan of the same untrusted text: quoted as data too.
        goal=quote(req.sub_goal.goal),
        desired_state=quote(req.sub_goal.desired_state or "(none given)"),
        rationale=rationale.strip() or "(none)",
        x=f"{req.pose.x:.1f}",
        y=f"{req.pose.y:.1f}",
        altitude=f"{req.pose.z - req.ground_level:.0f}",
        x_min=f"{b.x_min:.0f}",
        x_max=f"{b.x_max:.0f}",
        y_min=f"{b.y_min:.0f}",
        y_max=f"{b.y_max:.0f}",
        view_field=view,
        objects=_objects(req),
        stage_steps=req.stage_steps,
        actions=_vocab(Action),
        max_actions=req.max_actions,
        instruction=quote(req.instruction),
    )
    content: list[dict[str, Any]] = [{"type": "text", "text": text}]
    if req.scm_png_b64:
        content.append({"type": "image_url", "image_url": {"url": f"data:image/png;base64,{req.scm_png_b64}"}})
    if camera and req.camera_jpeg_b64:
        content.append({"type": "image_url", "image_url": {"url": f"data:image/jpeg;base64,{req.camera_jpeg_b64}"}})
    return [system(stage, version), {"role": "user", "content": content}]
