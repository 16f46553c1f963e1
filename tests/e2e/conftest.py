"""One real stack (router, five services, two perception workers) shared by the e2e tests."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from services.cli.stack import StackLayout, build_layout, start_stack, stop_stack
from tests.support.ports import free_port_block
from tests.support.procs import free_port


@dataclass
class Stack:
    layout: StackLayout
    url: str
    data_dir: Path


@pytest.fixture(scope="session")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    root = tmp_path_factory.mktemp("stack")
    args = argparse.Namespace(
        run_dir=root / "run",
        perception_workers=2,
        worker_backend="classical",
        endpoint=f"tcp/127.0.0.1:{free_port()}",
        base_port=free_port_block(5),
        data_dir=root / "data",
        env=["GEONAV_ORCHESTRATOR_PARALLEL_EPISODES=4", "GEONAV_SIMULATOR_GENERATE_BLOCKS=4"],
    )
    layout = build_layout(args)
    start_stack(layout, timeout=240.0)
    try:
        yield Stack(layout, layout.url("orchestrator"), root / "data")
    finally:
        stop_stack(layout.run_dir, grace=5.0)
