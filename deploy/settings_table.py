"""The environment variables each GeoNav process reads, derived from the settings classes themselves.

    .venv/bin/python deploy/settings_table.py            # the markdown tables on stdout
    .venv/bin/python deploy/settings_table.py --write    # refresh them in deploy/README.md
    .venv/bin/python deploy/settings_table.py --check    # exit 1 when deploy/README.md is stale

Names come from each class's ``env_prefix`` + field name (pydantic-settings matches them without
regard to case), aliases (``GEONAV_API_TOKEN``) replace the prefixed name, and nested groups are
read as ``<PREFIX><GROUP>__<FIELD>`` (or the whole group as JSON in ``<PREFIX><GROUP>``). The
``bus`` field of a service is not settable through the service prefix: ``geonav serve`` always
builds it from ``GEONAV_ZENOH_*``. The notes are the comments next to each field in the source.
The contract tests (tests/contract/test_deploy_*.py) use :func:`env_names` to reject any variable in
the compose file or the Kubernetes manifests that no process reads.
"""

from __future__ import annotations

import argparse
import ast
import enum
import inspect
import io
import json
import sys
import textwrap
import tokenize
import types
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(REPO))

import annotated_types  # noqa: E402
from pydantic import AliasChoices, BaseModel, SecretStr  # noqa: E402
from pydantic.fields import FieldInfo  # noqa: E402
from pydantic_core import PydanticUndefined  # noqa: E402
from pydantic_settings import BaseSettings  # noqa: E402

import shared.settings as settings_mod  # noqa: E402

README = REPO / "deploy" / "README.md"
BEGIN, END = "<!-- settings-table:begin -->", "<!-- settings-table:end -->"

#: The settings class of each process ``geonav serve <process>`` runs.
PROCESSES: dict[str, str] = {
    "router": "RouterSettings",
    "simulator": "SimulatorSettings",
    "perception": "PerceptionSettings",
    "memory": "MemorySettings",
    "reasoner": "ReasonerSettings",
    "orchestrator": "OrchestratorSettings",
    "perception-worker": "PerceptionWorkerSettings",
}
#: The router builds its Zenoh settings from RouterSettings (services/router/main.py); of
#: ``GEONAV_ZENOH_*`` only these still reach it from the environment.
ROUTER_ZENOH_FIELDS = ("user", "password", "shared_memory")
#: Notes for the fields every HTTP service inherits from ServiceSettings (they carry no comment).
COMMON_NOTES = {
    "host": "bind address; 0.0.0.0 in a container",
    "port": "HTTP port (/live, /health, /metrics and the API)",
    "data_dir": "where the service keeps its files",
    "log_level": "",
    "instance_id": "id in the liveliness token geonav/@live/<service>/<id>",
}


@dataclass(frozen=True)
class Setting:
    env: str
    type: str
    default: str
    note: str


def settings_class(name: str) -> type[BaseSettings]:
    cls = getattr(settings_mod, name)
    assert isinstance(cls, type) and issubclass(cls, BaseSettings)
    return cls


def _prefix(cls: type[BaseSettings]) -> str:
    return str(cls.model_config.get("env_prefix", ""))


def _model_type(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model a field holds (None for plain values)."""
    for candidate in (annotation, *get_args(annotation)):
        if isinstance(candidate, type) and issubclass(candidate, BaseModel):
            return candidate
    return None


def _alias_names(info: FieldInfo) -> list[str] | None:
    alias = info.validation_alias
    if isinstance(alias, str):
        return [alias]
    if isinstance(alias, AliasChoices):
        return [c for c in alias.choices if isinstance(c, str)]
    return None


def _fields(cls: type[BaseSettings], *, only: tuple[str, ...] | None = None) -> Iterator[Setting]:
    prefix = _prefix(cls)
    for name, info in cls.model_fields.items():
        if only is not None and name not in only:
            continue
        model = _model_type(info.annotation)
        if model is not None and issubclass(model, BaseSettings):
            continue  # `bus`: always built from GEONAV_ZENOH_* by `geonav serve`
        note = _note(cls, name)
        aliases = _alias_names(info)
        if aliases is not None:
            for alias in aliases:
                yield Setting(alias.upper(), _type_name(info), _default(info), note)
            continue
        env = f"{prefix}{name}".upper()
        if model is not None:
            subfields = ", ".join(model.model_fields)
            yield Setting(env, f"JSON object ({model.__name__})", "see fields", note or "a group of settings")
            yield Setting(f"{env}__<FIELD>", "one field of the group", "", f"FIELD is one of: {subfields}")
            continue
        yield Setting(env, _type_name(info), _default(info), note)


def process_settings(process: str) -> list[Setting]:
    """Every variable ``geonav serve <process>`` reads, its own first, then the Zenoh link's."""
    own = list(_fields(settings_class(PROCESSES[process])))
    only = ROUTER_ZENOH_FIELDS if process == "router" else None
    return own + list(_fields(settings_class("BusSettings"), only=only))


def env_names(process: str) -> set[str]:
    """The variable names ``process`` reads; a nested group field is ``<GROUP>__<FIELD>``."""
    names: set[str] = set()
    cls = settings_class(PROCESSES[process])
    for s in process_settings(process):
        if s.env.endswith("__<FIELD>"):
            group = s.env.removesuffix("__<FIELD>")
            field_name = group.removeprefix(_prefix(cls).upper()).lower()
            model = _model_type(cls.model_fields[field_name].annotation)
            assert model is not None
            names.update(f"{group}__{sub}".upper() for sub in model.model_fields)
        else:
            names.add(s.env)
    return names


# --- rendering ------------------------------------------------------------------------------


def _type_name(info: FieldInfo) -> str:
    text = _annotation_name(info.annotation)
    bounds = []
    for meta in info.metadata:
        for attr, sign in (("ge", "≥"), ("gt", ">"), ("le", "≤"), ("lt", "<")):
            value = getattr(meta, attr, None) if isinstance(meta, annotated_types.BaseMetadata) else None
            if value is not None:
                bounds.append(f"{sign}{value}")
    return f"{text} {' '.join(bounds)}" if bounds else text


def _annotation_name(annotation: Any) -> str:
    origin = get_origin(annotation)
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        inner = " or ".join(_annotation_name(a) for a in args)
        return f"{inner} (optional)" if len(args) < len(get_args(annotation)) else inner
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in get_args(annotation))
    if origin is list:
        (item,) = get_args(annotation)
        return f"JSON list of {_annotation_name(item)}"
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return "one of " + ", ".join(str(m.value) for m in annotation)
    if annotation is SecretStr:
        return "secret"
    if annotation is Path:
        return "path"
    return getattr(annotation, "__name__", str(annotation))


def _default(info: FieldInfo) -> str:
    factory = info.default_factory
    if factory is not None:
        if getattr(factory, "__name__", "") == "default_instance_id":
            return "<hostname>-<pid>"
        value = factory()  # type: ignore[call-arg]
    else:
        value = info.default
    if value is PydanticUndefined:
        return "required"
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


def _note(cls: type[BaseSettings], name: str) -> str:
    for klass in cls.__mro__:
        if name in inspect.get_annotations(klass):
            return _comment_for(klass, name) or (
                COMMON_NOTES.get(name, "") if klass.__name__ == "ServiceSettings" else ""
            )
    return ""


def _comment_for(klass: type, name: str) -> str:
    """The comment at the end of a field's line, else the comment lines right above it."""
    source = textwrap.dedent(inspect.getsource(klass))
    comments = {
        tok.start[0]: tok.string.lstrip("#:").strip()
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.COMMENT
    }
    lines = source.splitlines()
    body = ast.parse(source).body[0]
    assert isinstance(body, ast.ClassDef)
    for node in body.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.target.id == name:
            end = node.end_lineno or node.lineno
            trailing = [comments[n] for n in range(node.lineno, end + 1) if n in comments]
            if trailing:
                return " ".join(trailing)
            above: list[str] = []
            n = node.lineno - 1
            while n in comments and lines[n - 1].lstrip().startswith("#"):
                above.insert(0, comments[n])
                n -= 1
            return " ".join(above)
    return ""


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _row(s: Setting) -> str:
    default = f"`{_cell(s.default)}`" if s.default else ""
    return f"| `{s.env}` | {_cell(s.type)} | {default} | {_cell(s.note)} |"


def markdown() -> str:
    out = []
    for process, cls_name in PROCESSES.items():
        cls = settings_class(cls_name)
        zenoh_note = (
            "; of the Zenoh link only user, password and shared memory"
            if process == "router"
            else "; then the Zenoh link (GEONAV_ZENOH_*)"
        )
        out.append(f"#### `geonav serve {process}` ({cls.__name__}{zenoh_note})\n")
        out.append("| variable | type | default | notes |")
        out.append("|---|---|---|---|")
        for s in process_settings(process):
            if s.env.startswith("GEONAV_ZENOH_") and process != "router":
                continue
            out.append(_row(s))
        out.append("")
    out.append("#### The Zenoh link of every process (BusSettings, `GEONAV_ZENOH_*`)\n")
    out.append("| variable | type | default | notes |")
    out.append("|---|---|---|---|")
    out.extend(_row(s) for s in _fields(settings_class("BusSettings")))
    return "\n".join(out) + "\n"


def readme_with_table(readme: str, table: str) -> str:
    head, sep, rest = readme.partition(BEGIN)
    _, sep2, tail = rest.partition(END)
    if not sep or not sep2:
        raise SystemExit(f"{README}: the markers {BEGIN} / {END} are missing")
    return f"{head}{BEGIN}\n{table}{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help=f"refresh the tables in {README.relative_to(REPO)}")
    group.add_argument("--check", action="store_true", help="exit 1 when the README's tables are stale")
    args = parser.parse_args(argv)
    table = markdown()
    if not (args.write or args.check):
        sys.stdout.write(table)
        return 0
    current = README.read_text()
    wanted = readme_with_table(current, table)
    if args.check:
        if current != wanted:
            sys.stderr.write(f"{README} is stale: run .venv/bin/python deploy/settings_table.py --write\n")
            return 1
        return 0
    README.write_text(wanted)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
