"""deploy/Dockerfile, deploy/Dockerfile.gpu and .dockerignore, checked without a Docker engine.

What can be checked by reading them: the files they copy exist and are not ignored, the entry point
is the project's real console script, the command is one the CLI accepts, base images and packages
are pinned, torch comes from the official index before the project, the final user is not root,
and every GEONAV_* variable set is a setting the process reads.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import re
import shlex
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from services.cli.serve import ALL_SERVICES
from shared.settings import DEFAULT_PORTS
from tests.support.deploy import load_settings_table

REPO = Path(__file__).resolve().parents[2]
IMAGES = {"cpu": REPO / "deploy" / "Dockerfile", "gpu": REPO / "deploy" / "Dockerfile.gpu"}
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
UID = 10001  # also runAsUser in deploy/k8s (test_deploy_k8s)


table = load_settings_table()


@dataclass(frozen=True)
class Instr:
    op: str
    args: str


def instructions(path: Path) -> list[Instr]:
    """The Dockerfile's instructions, continuation lines joined, comments dropped."""
    out, buf = [], ""
    for line in path.read_text().splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if s.endswith("\\"):
            buf += s[:-1] + " "
            continue
        op, _, rest = (buf + s).partition(" ")
        out.append(Instr(op.upper(), rest.strip()))
        buf = ""
    assert not buf, f"{path}: dangling continuation"
    return out


def global_args(instrs: list[Instr]) -> dict[str, str]:
    out = {}
    for i in instrs:
        if i.op == "FROM":
            break
        if i.op == "ARG" and "=" in i.args:
            k, v = i.args.split("=", 1)
            out[k] = v
    return out


def stages(instrs: list[Instr]) -> list[list[Instr]]:
    out: list[list[Instr]] = []
    for i in instrs:
        if i.op == "FROM":
            out.append([])
        if out:
            out[-1].append(i)
    return out


def expand(text: str, values: dict[str, str]) -> str:
    return re.sub(r"\$\{(\w+)\}|\$(\w+)", lambda m: values.get(m.group(1) or m.group(2), m.group(0)), text)


def exec_form(args: str) -> list[str]:
    value = json.loads(args)
    assert isinstance(value, list) and all(isinstance(v, str) for v in value)
    return value


def stage_args(stage: list[Instr], base: dict[str, str]) -> dict[str, str]:
    values = dict(base)
    for i in stage:
        if i.op == "ARG":
            k, _, v = i.args.partition("=")
            values[k] = v or base.get(k, "")
    return values


def env_of(stage: list[Instr]) -> dict[str, str]:
    out = {}
    for i in stage:
        if i.op == "ENV":
            for token in shlex.split(i.args):
                k, _, v = token.partition("=")
                out[k] = v
    return out


@pytest.fixture(scope="module", params=sorted(IMAGES))
def image(request: pytest.FixtureRequest) -> tuple[str, list[Instr]]:
    return request.param, instructions(IMAGES[request.param])


# --- .dockerignore ---------------------------------------------------------------------------


GLOB = {"**/": "(?:.*/)?", "**": ".*", "*": "[^/]*", "?": "[^/]"}  # .dockerignore (Go filepath.Match + **)


def ignore_patterns() -> list[tuple[bool, re.Pattern[str]]]:
    out = []
    for line in (REPO / ".dockerignore").read_text().splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        negate = s.startswith("!")
        s = s.lstrip("!").strip("/")
        rx = "".join(GLOB.get(tok, re.escape(tok)) for tok in re.findall(r"\*\*/|\*\*|\*|\?|[^*?]+", s))
        out.append((negate, re.compile(rx + "$")))
    return out


def ignored(rel: str, patterns: list[tuple[bool, re.Pattern[str]]]) -> bool:
    """Docker's rule: the last matching pattern wins; a pattern matching a directory covers its files."""
    parts = rel.split("/")
    result = False
    for negate, rx in patterns:
        if any(rx.match("/".join(parts[:n])) for n in range(1, len(parts) + 1)):
            result = not negate
    return result


def test_dockerignore_keeps_the_sources_and_drops_the_rest():
    p = ignore_patterns()
    for kept in ("pyproject.toml", "README.md", "shared/bus.py", "services/cli/main.py", "deploy/zenoh/router.json5"):
        assert not ignored(kept, p), kept
    for dropped in (
        ".venv/bin/python",
        ".git/HEAD",
        "tests/conftest.py",
        ".geonav/run/x.pid",
        "services/__pycache__/a.pyc",
    ):
        assert ignored(dropped, p), dropped
    assert ignored("deploy/zenoh/tls/router-a.key", p) and ignored("deploy/zenoh/auth/users.txt", p)


def test_every_copied_file_exists_and_reaches_the_build(image):
    _, instrs = image
    p = ignore_patterns()
    for i in instrs:
        if i.op != "COPY" or "--from=" in i.args:
            continue
        *sources, _dest = [t for t in shlex.split(i.args) if not t.startswith("--")]
        for src in sources:
            path = REPO / src
            assert path.exists(), f"COPY {src}: no such file"
            files = [path] if path.is_file() else [f for f in path.rglob("*.py")]
            assert files, src
            for f in files:
                rel = f.relative_to(REPO).as_posix()
                assert "__pycache__" in rel or not ignored(rel, p), f"{rel} is excluded by .dockerignore"


# --- the images --------------------------------------------------------------------------------


def test_base_images_are_pinned(image):
    kind, instrs = image
    values = global_args(instrs)
    names = set()
    for i in instrs:
        if i.op != "FROM":
            continue
        ref, *rest = expand(i.args, values).split()
        if rest:
            names.add(rest[-1])
        if ref in names:
            continue
        name, _, tag = ref.rpartition(":")
        assert name and re.search(r"\d+\.\d+", tag) and "latest" not in tag, f"{kind}: {ref} is not pinned"
    if kind == "cpu":
        assert values["PYTHON_IMAGE"].startswith("python:3.11.")  # pyproject: >=3.11,<3.12


def test_the_entry_point_is_the_geonav_console_script(image):
    from services.cli.main import build_parser

    kind, instrs = image
    final = stages(instrs)[-1]
    (entry,) = [exec_form(i.args) for i in final if i.op == "ENTRYPOINT"]
    (cmd,) = [exec_form(i.args) for i in final if i.op == "CMD"]
    assert entry == ["geonav"]
    module, _, func = PYPROJECT["project"]["scripts"]["geonav"].partition(":")
    assert callable(getattr(importlib.import_module(module), func))
    args = build_parser().parse_args(cmd)
    assert cmd[0] == "serve" and args.service in ALL_SERVICES
    if kind == "gpu":
        assert args.service == "perception-worker"


def test_the_final_user_is_not_root(image):
    kind, instrs = image
    final = stages(instrs)[-1]
    users = [i for i in final if i.op == "USER"]
    assert users, f"{kind}: no USER in the final stage"
    assert users[-1].args.split(":")[0] == str(UID)
    assert any(f"--uid {UID}" in i.args for i in final if i.op == "RUN")
    last_user = max(n for n, i in enumerate(final) if i.op == "USER")
    assert all(i.op != "RUN" for i in final[last_user:]), f"{kind}: switch to the user after the last RUN"


def installs(instrs: list[Instr]) -> list[list[str]]:
    """The argument lists of every `pip install` / `uv pip install` in RUN lines."""
    out = []
    for i in instrs:
        if i.op != "RUN":
            continue
        commands: list[list[str]] = [[]]
        for token in shlex.split(i.args):
            if token in ("&&", "||", ";"):
                commands.append([])
            else:
                commands[-1].append(token)
        for tokens in commands:
            if "install" in tokens and "pip" in tokens[: tokens.index("install")]:
                out.append(tokens[tokens.index("install") + 1 :])
    return out


def test_packages_are_pinned_and_torch_comes_first_from_the_official_index(image):
    kind, instrs = image
    build = stages(instrs)[-2]
    values = stage_args(build, global_args(instrs))
    lists = [[expand(t, values) for t in args] for args in installs(build)]
    torch_pin = next(d for d in PYPROJECT["project"]["dependencies"] if d.startswith("torch=="))
    torch_at = next(n for n, a in enumerate(lists) if torch_pin in a)
    project_at = next(n for n, a in enumerate(lists) if "." in a)
    assert torch_at < project_at
    index = lists[torch_at][lists[torch_at].index("--index-url") + 1]
    assert index.startswith("https://download.pytorch.org/whl/")
    if kind == "cpu":
        assert index == "https://download.pytorch.org/whl/cpu"
    for args in lists:
        skip = False
        for token in args:
            if skip:
                skip = False
                continue
            if token in ("--index-url", "--extra-index-url", "--python"):
                skip = True
                continue
            if token.startswith("-") or token == ".":
                continue
            assert re.fullmatch(r"[A-Za-z0-9_.\-]+==[0-9][\w.+]*", token), f"{kind}: {token} is not pinned"


def test_the_gpu_image_matches_cuda_and_never_downloads_models():
    instrs = instructions(IMAGES["gpu"])
    values = global_args(instrs)
    build = stages(instrs)[-2]
    index = stage_args(build, values)["TORCH_INDEX"]
    cuda = re.search(r"nvidia/cuda:(\d+)\.(\d+)", values["CUDA_IMAGE"])
    assert cuda is not None and index.endswith(f"/cu{cuda.group(1)}{cuda.group(2)}")
    text = IMAGES["gpu"].read_text()
    for word in ("snapshot_download", "hf_hub_download", "from_pretrained", "huggingface-cli", "wget ", "curl "):
        assert word not in text, word
    env = env_of(stages(instrs)[-1])
    assert env["HF_HUB_OFFLINE"] == "1" and env["TRANSFORMERS_OFFLINE"] == "1"
    assert env["GEONAV_WORKER_BACKEND"] == "gdino_sam" and env["GEONAV_WORKER_DEVICE"] == "cuda"
    assert env["GEONAV_WORKER_GDINO_DIR"].startswith("/models/") and env["GEONAV_WORKER_SAM_DIR"].startswith("/models/")


def test_image_variables_are_settings_and_ports_are_exposed(image):
    kind, instrs = image
    final = stages(instrs)[-1]
    env = env_of(final)
    process = "perception-worker" if kind == "gpu" else None
    for var in env:
        if var.startswith("GEONAV_"):
            assert process is not None and var in table.env_names(process), var
    exposed = {int(p) for i in final if i.op == "EXPOSE" for p in i.args.split()}
    assert 8110 in exposed  # the worker port compose and Kubernetes use
    if kind == "cpu":
        assert exposed >= {7447, *DEFAULT_PORTS.values()}
        assert env["HF_HUB_OFFLINE"] == "1"
        created = " ".join(i.args for i in final if i.op == "RUN")
        assert "/var/lib/geonav/data" in created and "/var/lib/geonav/state" in created  # volume mount points
