"""``geonav serve <service>``: run one service in the foreground."""

from __future__ import annotations

import argparse
import asyncio
import importlib
import logging
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from shared.errors import ConfigError
from shared.listen import bind_socket, server_config

HTTP_SERVICES = ("simulator", "perception", "memory", "reasoner", "orchestrator")
ALL_SERVICES = ("router", *HTTP_SERVICES, "perception-worker")


@dataclass(frozen=True)
class ServiceSpec:
    app_factory: str  # "module:function"
    settings_class: str


SPECS = {
    "simulator": ServiceSpec("services.simulator.app:create_app", "SimulatorSettings"),
    "perception": ServiceSpec("services.perception.app:create_app", "PerceptionSettings"),
    "memory": ServiceSpec("services.memory.app:create_app", "MemorySettings"),
    "reasoner": ServiceSpec("services.reasoner.app:create_app", "ReasonerSettings"),
    "orchestrator": ServiceSpec("services.orchestrator.app:create_app", "OrchestratorSettings"),
}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "serve",
        help="run one service in the foreground",
        description="Run one service. Settings come from GEONAV_<SERVICE>_* environment variables; "
        "the flags below override the most common ones.",
    )
    p.add_argument("service", help=f"one of: {', '.join(ALL_SERVICES)}")
    p.add_argument("--host", help="bind address (HTTP services)")
    p.add_argument("--port", type=int, help="HTTP port (default 8101..8105 by service; worker: none)")
    p.add_argument("--id", dest="instance_id", help="instance id (liveliness token); perception-worker id")
    p.add_argument("--backend", help="perception-worker detector backend (default: classical)")
    p.add_argument("--zenoh", dest="endpoint", help="router endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--data-dir", help="data directory (default .geonav/data)")
    p.set_defaults(handler=_serve)


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in ("host", "port", "instance_id", "data_dir"):
        value = getattr(args, name)
        if value is not None:
            out[name] = value
    return out


def _bus_settings(args: argparse.Namespace) -> Any:
    from shared.settings import BusSettings

    return BusSettings(endpoint=args.endpoint) if args.endpoint else BusSettings()


def _build_settings(cls_name: str, args: argparse.Namespace) -> Any:
    import shared.settings as settings_mod

    cls = getattr(settings_mod, cls_name)
    try:
        return cls(**_overrides(args), bus=_bus_settings(args))
    except ValidationError as exc:
        e = exc.errors()[0]
        raise ConfigError(f"bad setting {'.'.join(str(p) for p in e['loc'])}: {e['msg']}") from None


def _serve(args: argparse.Namespace) -> int:
    if args.service not in ALL_SERVICES:
        raise ConfigError(f"unknown service {args.service!r} (choose from {', '.join(ALL_SERVICES)})")
    try:
        if args.service == "router":
            return _serve_router(args)
        if args.service == "perception-worker":
            return _serve_worker(args)
        return asyncio.run(_serve_http(args.service, args))
    except ValidationError as exc:
        e = exc.errors()[0]
        raise ConfigError(f"bad setting {'.'.join(str(p) for p in e['loc'])}: {e['msg']}") from None


def _serve_router(args: argparse.Namespace) -> int:
    from services.router.main import run_router
    from shared.settings import RouterSettings

    kw: dict[str, Any] = {}
    if args.endpoint:
        kw["listen"] = [args.endpoint]
    if args.instance_id:
        kw["instance_id"] = args.instance_id
    asyncio.run(run_router(RouterSettings(**kw)))
    return 0


def _serve_worker(args: argparse.Namespace) -> int:
    from services.perception.worker import run_worker
    from shared.settings import PerceptionWorkerSettings

    kw: dict[str, Any] = {"bus": _bus_settings(args)}
    if args.instance_id:
        kw["worker_id"] = args.instance_id
    if args.backend:
        kw["backend"] = args.backend
    if args.port is not None:
        kw["port"] = args.port
    try:
        settings = PerceptionWorkerSettings(**kw)
    except ValidationError as exc:
        e = exc.errors()[0]
        raise ConfigError(f"bad setting {'.'.join(str(p) for p in e['loc'])}: {e['msg']}") from None
    asyncio.run(run_worker(settings))
    return 0


class _StartupErrorFilter(logging.Filter):
    """Once a startup GeoNavError is recorded, drop uvicorn's traceback: the CLI prints one line."""

    def __init__(self, holder: dict[str, BaseException]) -> None:
        super().__init__()
        self.holder = holder

    def filter(self, record: logging.LogRecord) -> bool:
        return "error" not in self.holder


async def _serve_http(service: str, args: argparse.Namespace) -> int:
    import uvicorn
    from fastapi import FastAPI

    spec = SPECS[service]
    settings = _build_settings(spec.settings_class, args)
    module_name, func = spec.app_factory.split(":")
    app: FastAPI = getattr(importlib.import_module(module_name), func)(settings)
    sock = bind_socket(settings.host, settings.port)
    server = uvicorn.Server(server_config(app))
    holder: dict[str, BaseException] = {}
    app.state.startup_error_holder = holder
    logging.getLogger("uvicorn.error").addFilter(_StartupErrorFilter(holder))
    try:
        await server.serve(sockets=[sock])
    except SystemExit:  # uvicorn exits 3 on a failed lifespan start-up; report the cause instead
        pass
    finally:
        sock.close()
    err = holder.get("error")
    if err is not None:
        raise err
    if not server.started:
        raise ConfigError(f"{service} failed to start (see the log above)")
    return 0
