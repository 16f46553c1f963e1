"""``geonav parse "<instruction>" --landmarks "A;B;C" [--json]``: the parsed instruction and its op chain.

Runs the offline parser in-process (no stack needed); ``--url`` asks a running reasoner instead
(and ``--backend`` picks its backend there).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "parse",
        help="parse an instruction: target, landmarks, relations, operation chain",
        description="Parse a target description against landmark names (offline parser unless --url is given).",
    )
    p.add_argument("instruction", help="the target description (1..2000 characters; '-' reads stdin)")
    p.add_argument("--landmarks", default="", help='landmark names separated by ";", e.g. "One Stop;Walsall Road"')
    p.add_argument("--json", action="store_true", help="print the ParsedInstruction as JSON")
    p.add_argument("--url", help="a running reasoner, e.g. http://127.0.0.1:8104 (default: parse in-process)")
    p.add_argument("--backend", help="reasoner backend with --url (offline | llm)")
    p.add_argument("--no-semantic", action="store_true", help="do not load MiniLM for unknown nouns")
    p.set_defaults(handler=_parse)


def _request(args: argparse.Namespace) -> Any:
    from pydantic import ValidationError

    from services.cli.main import CliError
    from shared.schemas.instruction import ParseRequest

    text = sys.stdin.read() if args.instruction == "-" else args.instruction
    names = [n.strip() for n in args.landmarks.split(";") if n.strip()]
    try:
        return ParseRequest(instruction=text, landmarks=names, backend=args.backend)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise CliError(f"bad input: {where}: {e['msg']}") from None


def _parse(args: argparse.Namespace) -> int:
    req = _request(args)
    if args.url:
        parsed = _remote(args.url, req)
    else:
        from services.reasoner.parsing import InstructionParser
        from services.reasoner.semantic import shared_classifier

        parser = InstructionParser(None if args.no_semantic else shared_classifier())
        parsed = parser.parse(req.instruction, req.landmarks).parsed
    if args.json:
        print(parsed.model_dump_json(by_alias=True, indent=2))
    else:
        print(_text(parsed))
    return 0


def _remote(url: str, req: Any) -> Any:
    import asyncio
    import os

    from shared.clients.reasoner import ReasonerClient

    async def go() -> Any:
        # the reasoner of a `geonav up` stack wants the stack token (docs/reliability.md, "Trust model")
        async with ReasonerClient(url, token=os.environ.get("GEONAV_STACK_TOKEN") or None) as client:
            return await client.parse(req)

    return asyncio.run(go())


def _text(parsed: Any) -> str:
    from services.reasoner.policies.localize import chain_text

    t = parsed.target
    colours = ", ".join(c.value for c in t.colors) or "-"
    attrs = ", ".join(f"{k}={v}" for k, v in t.attributes.items()) or "-"
    lines = [
        f"target:      {t.object_class.value} (colours: {colours}; {attrs})",
        f"landmarks:   {'; '.join(parsed.landmarks) or '-'}",
        f"primary:     {parsed.primary_landmark or '-'}",
        f"relations:   {', '.join(r.value for r in parsed.relations) or '-'}",
    ]
    for s in parsed.surroundings:
        rel = s.relation.value if s.relation else "-"
        lines.append(f"surrounding: {s.object_class.value} ({', '.join(c.value for c in s.colors) or '-'}) {rel}")
    lines.append(f"op chain:    {chain_text(list(parsed.op_chain))}")
    for u in parsed.unused:  # found in the text, not carried by the chain
        said = f' "{u.phrase}"' if u.phrase else ""
        of = f" of {u.anchor}" if u.anchor else ""
        lines.append(f"unused:      {u.kind.value}{said}{of}: {u.reason}")
    return "\n".join(lines) + "\n" + json.dumps([op.json_dict() for op in parsed.op_chain])
