"""deploy/settings_table.py and deploy/README.md against the settings classes.

The other deploy tests reject any variable no process reads using ``env_names``; these tests check
that ``env_names`` itself tells the truth (pydantic-settings really reads those names, ``geonav
serve`` really ignores the service-prefixed ``bus`` group) and that the README is current.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

import pytest
from pydantic import BaseModel

from tests.support.deploy import load_settings_table

REPO = Path(__file__).resolve().parents[2]
README = REPO / "deploy" / "README.md"


table = load_settings_table()


@pytest.fixture
def clean_env(monkeypatch: pytest.MonkeyPatch) -> pytest.MonkeyPatch:
    for var in list(os.environ):
        if var.startswith("GEONAV_"):
            monkeypatch.delenv(var)
    return monkeypatch


def test_names_cover_each_process_and_nothing_else():
    from services.cli.serve import ALL_SERVICES

    assert set(table.PROCESSES) == set(ALL_SERVICES)
    orchestrator = table.env_names("orchestrator")
    assert {"GEONAV_API_TOKEN", "GEONAV_ORCHESTRATOR_API_TOKEN", "GEONAV_ORCHESTRATOR_PORT"} <= orchestrator
    assert "GEONAV_ORCHESTRATOR_BUS" not in orchestrator and "GEONAV_ZENOH_ENDPOINT" in orchestrator
    router = table.env_names("router")
    assert {"GEONAV_ROUTER_LISTEN", "GEONAV_ROUTER_CONFIG_FILE", "GEONAV_ZENOH_USER"} <= router
    assert "GEONAV_ZENOH_ENDPOINT" not in router  # the router listens; it never dials GEONAV_ZENOH_ENDPOINT
    worker = table.env_names("perception-worker")
    assert {"GEONAV_WORKER_BACKEND", "GEONAV_WORKER_GDINO_DIR", "GEONAV_ZENOH_ENDPOINT"} <= worker


def test_pydantic_settings_reads_those_names(clean_env):
    clean_env.setenv("GEONAV_API_TOKEN", "s3cret")
    clean_env.setenv("GEONAV_ROUTER_LISTEN", '["tcp/0.0.0.0:7447", "tls/0.0.0.0:7448"]')
    clean_env.setenv("GEONAV_WORKER_PORT", "8110")
    orch = table.settings_class("OrchestratorSettings")()
    assert orch.api_token.get_secret_value() == "s3cret"
    assert table.settings_class("RouterSettings")().listen == ["tcp/0.0.0.0:7447", "tls/0.0.0.0:7448"]
    assert table.settings_class("PerceptionWorkerSettings")().port == 8110


def nested_float_fields() -> list[tuple[str, str, str, float]]:
    """(process, group, field, default) for float fields of nested groups with a positive default."""
    out = []
    for process, cls_name in table.PROCESSES.items():
        cls = table.settings_class(cls_name)
        for group, info in cls.model_fields.items():
            model = info.annotation
            if isinstance(model, type) and issubclass(model, BaseModel) and model.__name__ != "BusSettings":
                for fname, f in model.model_fields.items():
                    if f.annotation is float and isinstance(f.default, float) and f.default > 0:
                        out.append((process, group, fname, f.default))
                        break
    return out


def test_nested_group_fields_are_read_with_the_double_underscore(clean_env):
    for process, group, fname, default in nested_float_fields():
        cls = table.settings_class(table.PROCESSES[process])
        var = f"{table._prefix(cls)}{group}__{fname}".upper()
        assert var in table.env_names(process)
        clean_env.setenv(var, str(default / 2))
        assert getattr(getattr(cls(), group), fname) == default / 2, var


def test_geonav_serve_builds_the_bus_from_geonav_zenoh_only(clean_env):
    from services.cli.serve import _build_settings

    clean_env.setenv("GEONAV_ZENOH_ENDPOINT", "tcp/router:7447")
    clean_env.setenv("GEONAV_SIMULATOR_BUS__ENDPOINT", "tcp/ignored:1")
    args = argparse.Namespace(host=None, port=None, instance_id=None, data_dir=None, endpoint=None)
    assert _build_settings("SimulatorSettings", args).bus.endpoint == "tcp/router:7447"
    assert "GEONAV_SIMULATOR_BUS__ENDPOINT" not in table.env_names("simulator")


def test_the_readme_settings_tables_are_current():
    current = README.read_text()
    assert current == table.readme_with_table(current, table.markdown()), (
        "deploy/README.md is stale: run .venv/bin/python deploy/settings_table.py --write"
    )


def test_the_readme_names_real_files_and_real_settings():
    text = README.read_text()
    for path in sorted(set(re.findall(r"(?<![\w/.])((?:deploy|tests|shared|services)/[\w./*-]*[\w*])", text))):
        found = list(REPO.glob(path)) if "*" in path else [REPO / path]
        assert found and all(f.exists() for f in found), f"deploy/README.md mentions {path}, which does not exist"
    every = set().union(*(table.env_names(p) for p in table.PROCESSES))
    for var in sorted(set(re.findall(r"\bGEONAV_[A-Z0-9_]+[A-Z0-9]\b", text))):
        if not var.endswith("__"):
            assert var in every or var.rstrip("_") in every, f"deploy/README.md names {var}, which no process reads"
    assert re.search(r"^## (\d+\. )?What is checked by tests and what is not$", text, re.M)
