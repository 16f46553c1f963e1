"""The one asyncio bridge over zenoh-python 1.x.

zenoh-python is synchronous with callbacks on Zenoh-owned threads. This module is the only place
that touches those threads:

- callbacks copy the payload out of the sample and hand it to the event loop with
  ``call_soon_threadsafe`` (no asyncio object is touched on a Zenoh thread);
- awaitable gets use ``Callback(on_reply, on_done, indirect=False)`` and resolve a future on the
  drop callback (which also fires on timeout);
- queryables run an async handler on the loop with ``run_coroutine_threadsafe`` and ``drop()`` the
  query when done so the final reply goes out at once;
- sessions are opened and closed in ``asyncio.to_thread``; large BLOCK puts go through a thread,
  never block the loop;
- every declared entity (tokens, subscribers, queryables) is referenced here until ``close()``:
  dropping the Python object undeclares it.

Subscriptions have a bounded queue with an explicit overflow policy; a payload that fails schema
validation is logged with its key, counted and dropped (:meth:`Subscription.models`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, TypeVar

import zenoh
from pydantic import BaseModel, ValidationError

from shared.errors import BusError, BusTimeout, ConfigError, GeoNavError
from shared.settings import BusSettings

log = logging.getLogger("geonav.bus")

M = TypeVar("M", bound=BaseModel)

#: Payloads above this size are put from a worker thread when congestion control is BLOCK.
LARGE_PAYLOAD_BYTES = 64 * 1024


class Overflow(StrEnum):
    """What a full subscription queue does with a new sample."""

    DROP_OLDEST = "drop_oldest"  # keep the newest (streams where only fresh data matters)
    DROP_NEWEST = "drop_newest"  # keep what is queued (the new sample is counted and dropped)


@dataclass(frozen=True, slots=True)
class BusMessage:
    key: str
    payload: bytes
    attachment: bytes | None
    deleted: bool = False


@dataclass(frozen=True, slots=True)
class Reply:
    key: str
    payload: bytes
    attachment: bytes | None
    ok: bool


@dataclass(frozen=True, slots=True)
class IncomingQuery:
    key: str
    parameters: str
    payload: bytes
    attachment: bytes | None


@dataclass(frozen=True, slots=True)
class Answer:
    payload: bytes
    attachment: bytes | None = None


@dataclass(frozen=True, slots=True)
class LivenessEvent:
    key: str
    alive: bool


def build_config(settings: BusSettings, *, mode: str | None = None, listen: list[str] | None = None) -> zenoh.Config:
    """zenoh.Config from settings: client of the router by default, multicast scouting off."""
    try:
        conf = zenoh.Config.from_file(str(settings.config_file)) if settings.config_file else zenoh.Config()
        the_mode = mode or settings.mode
        conf.insert_json5("mode", json.dumps(the_mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/delay", "0")
        conf.insert_json5("transport/link/tx/lease", str(int(settings.lease_ms)))
        conf.insert_json5("transport/shared_memory/enabled", json.dumps(settings.shared_memory))
        endpoints = [settings.endpoint, *settings.connect]
        if the_mode == "router":
            conf.insert_json5("listen/endpoints", json.dumps(listen or [settings.endpoint]))
            if settings.connect:
                conf.insert_json5("connect/endpoints", json.dumps(settings.connect))
        else:
            conf.insert_json5("connect/endpoints", json.dumps(endpoints))
            if listen:
                conf.insert_json5("listen/endpoints", json.dumps(listen))
        password = _password(settings)
        if settings.user and password:
            conf.insert_json5("transport/auth/usrpwd/user", json.dumps(settings.user))
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
        for key, value in _tls(settings, router=the_mode == "router").items():
            conf.insert_json5(f"transport/link/tls/{key}", json.dumps(value))
    except (zenoh.ZError, OSError, ValueError) as exc:
        raise ConfigError(f"invalid Zenoh configuration: {exc}") from exc
    return conf


def _password(settings: BusSettings) -> str | None:
    if settings.password is not None:
        return settings.password.get_secret_value()
    if settings.password_file is not None:
        return settings.password_file.read_text().strip() or None  # OSError: a ConfigError above
    return None


def _tls(settings: BusSettings, *, router: bool) -> dict[str, str | bool]:
    """The ``transport/link/tls`` keys of the TLS settings (none set: the config file's stay).

    A certificate means mutual TLS: zenoh sends a client certificate only with ``enable_mtls``,
    and a router given one also listens with it and requires one from every TLS client.
    """
    cert, key = settings.tls_certificate, settings.tls_private_key
    if (cert is None) != (key is None):
        raise ValueError("GEONAV_ZENOH_TLS_CERTIFICATE and GEONAV_ZENOH_TLS_PRIVATE_KEY go together")
    out: dict[str, str | bool] = {}
    if settings.tls_root_ca is not None:
        out["root_ca_certificate"] = str(settings.tls_root_ca)
    if cert is not None and key is not None:
        out |= {"connect_certificate": str(cert), "connect_private_key": str(key), "enable_mtls": True}
        if router:
            out |= {"listen_certificate": str(cert), "listen_private_key": str(key)}
    return out


class Subscription:
    """An async iterator over samples of a key expression, with a bounded queue."""

    def __init__(self, loop: asyncio.AbstractEventLoop, key: str, maxsize: int, overflow: Overflow) -> None:
        self.key = key
        self.dropped = 0
        self.received = 0
        self.invalid = 0
        self._loop = loop
        self._queue: asyncio.Queue[BusMessage | None] = asyncio.Queue(maxsize)
        self._overflow = overflow
        self._handle: Any = None

    def _on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh thread
        att = sample.attachment
        msg = BusMessage(
            key=str(sample.key_expr),
            payload=sample.payload.to_bytes(),
            attachment=att.to_bytes() if att is not None else None,
            deleted=sample.kind == zenoh.SampleKind.DELETE,
        )
        try:
            self._loop.call_soon_threadsafe(self._push, msg)
        except RuntimeError:  # the loop closed during shutdown; the sample has no reader any more
            pass

    def _push(self, msg: BusMessage | None) -> None:  # loop thread
        if msg is not None:
            self.received += 1
        if self._queue.full():
            if msg is None or self._overflow is Overflow.DROP_OLDEST:
                self._queue.get_nowait()
                self.dropped += 1
            else:
                self.dropped += 1
                return
        self._queue.put_nowait(msg)

    def close(self) -> None:
        if self._handle is not None:
            try:
                self._handle.undeclare()
            except zenoh.ZError:
                log.debug("subscriber %s already undeclared", self.key)
            self._handle = None
        self._push(None)

    def __aiter__(self) -> AsyncIterator[BusMessage]:
        return self._iter()

    async def _iter(self) -> AsyncIterator[BusMessage]:
        while True:
            msg = await self._queue.get()
            if msg is None:
                return
            yield msg

    async def models(self, model: type[M]) -> AsyncIterator[tuple[BusMessage, M]]:
        """Validated messages; a schema violation is logged with the key and dropped."""
        async for msg in self:
            try:
                yield msg, model.model_validate_json(msg.payload)
            except ValidationError as exc:
                self.invalid += 1
                log.warning("dropped invalid %s on %s: %s", model.__name__, msg.key, _first_error(exc))


class LivelinessWatch:
    """Appear/disappear events of the liveliness tokens under a key expression."""

    def __init__(self, loop: asyncio.AbstractEventLoop, key: str) -> None:
        self.key = key
        self.alive: set[str] = set()
        self._sub = Subscription(loop, key, 10_000, Overflow.DROP_NEWEST)

    def __aiter__(self) -> AsyncIterator[LivenessEvent]:
        return self._iter()

    async def _iter(self) -> AsyncIterator[LivenessEvent]:
        async for msg in self._sub:
            if msg.deleted:
                self.alive.discard(msg.key)
            else:
                self.alive.add(msg.key)
            yield LivenessEvent(msg.key, not msg.deleted)

    def close(self) -> None:
        self._sub.close()


@dataclass
class _Declared:
    tokens: list[Any] = field(default_factory=list)
    subscriptions: list[Subscription] = field(default_factory=list)
    queryables: list[Any] = field(default_factory=list)
    tasks: set[asyncio.Future[Any]] = field(default_factory=set)


class Bus:
    """An open Zenoh session bound to an event loop."""

    def __init__(self, session: zenoh.Session, loop: asyncio.AbstractEventLoop, name: str) -> None:
        self.name = name
        self._session = session
        self._loop = loop
        self._declared = _Declared()
        self._closed = False

    @classmethod
    async def open(
        cls, settings: BusSettings, name: str, *, mode: str | None = None, listen: list[str] | None = None
    ) -> Bus:
        """Open a session off the loop; a router that cannot be reached is a :class:`BusError`."""
        conf = build_config(settings, mode=mode, listen=listen)
        try:
            session = await asyncio.to_thread(zenoh.open, conf)
        except zenoh.ZError as exc:
            target = ", ".join(listen or [settings.endpoint])
            what = "listen on" if (mode or settings.mode) == "router" else "reach the Zenoh router at"
            raise BusError(f"cannot {what} {target}: {zenoh_message(exc)}") from exc
        return cls(session, asyncio.get_running_loop(), name)

    @property
    def session(self) -> zenoh.Session:
        return self._session

    def zid(self) -> str:
        return str(self._session.info.zid())

    def connected_routers(self) -> int:
        return len(list(self._session.info.routers_zid()))

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for sub in self._declared.subscriptions:
            sub.close()
        for t in list(self._declared.tasks):
            t.cancel()
        self._declared = _Declared()
        await asyncio.to_thread(self._session.close)

    # --- pub/sub -----------------------------------------------------------------------------

    async def put(
        self,
        key: str,
        payload: bytes,
        *,
        attachment: bytes | None = None,
        drop: bool = False,
        express: bool = False,
    ) -> None:
        """Publish. ``drop=True`` (streams) never blocks; BLOCK puts of large data run in a thread."""
        cc = zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK
        try:
            if not drop and len(payload) > LARGE_PAYLOAD_BYTES:
                await asyncio.to_thread(
                    self._session.put,
                    key,
                    payload,
                    attachment=attachment,
                    congestion_control=cc,
                    express=express,
                )
            else:
                self._session.put(key, payload, attachment=attachment, congestion_control=cc, express=express)
        except zenoh.ZError as exc:
            raise BusError(f"put on {key} failed: {zenoh_message(exc)}") from exc

    def subscribe(self, key: str, *, maxsize: int = 1024, overflow: Overflow = Overflow.DROP_NEWEST) -> Subscription:
        sub = Subscription(self._loop, key, maxsize, overflow)
        try:
            sub._handle = self._session.declare_subscriber(key, zenoh.handlers.Callback(sub._on_sample, indirect=False))
        except zenoh.ZError as exc:
            raise BusError(f"cannot subscribe to {key}: {exc}") from exc
        self._declared.subscriptions.append(sub)
        return sub

    # --- query/reply -------------------------------------------------------------------------

    async def get(
        self,
        selector: str,
        *,
        payload: bytes | None = None,
        attachment: bytes | None = None,
        timeout: float = 2.0,
        fan_out: bool = False,
        first_ok: bool = False,
    ) -> list[Reply]:
        """Query and await every reply (``fan_out`` asks all matching queryables, unconsolidated).

        ``first_ok``: return as soon as one queryable answers ok, without waiting for the others to
        finish (replicas of which only the owner of the thing asked answers: a peer that died
        without the router noticing yet would otherwise hold the call until ``timeout``). Replies
        that arrive later are not returned; error replies are, when no ok reply comes at all.
        """
        fut: asyncio.Future[None] = self._loop.create_future()
        replies: list[Reply] = []

        def on_reply(reply: zenoh.Reply) -> None:  # Zenoh thread
            if reply.ok is not None:
                s = reply.ok
                att = s.attachment
                replies.append(Reply(str(s.key_expr), s.payload.to_bytes(), att.to_bytes() if att else None, True))
                if first_ok:
                    on_done()
            elif reply.err is not None:
                replies.append(Reply(selector, reply.err.payload.to_bytes(), None, False))

        def on_done() -> None:  # Zenoh thread, after the last reply (or the timeout)
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(_resolve, fut)

        target = zenoh.QueryTarget.ALL if fan_out else zenoh.QueryTarget.BEST_MATCHING
        try:
            self._session.get(
                selector,
                zenoh.handlers.Callback(on_reply, on_done, indirect=False),
                payload=payload,
                attachment=attachment,
                timeout=timeout,
                target=target,
                consolidation=zenoh.ConsolidationMode.NONE,
            )
        except zenoh.ZError as exc:
            raise BusError(f"get {selector} failed: {exc}") from exc
        try:
            await asyncio.wait_for(fut, timeout + 1.0)
        except TimeoutError:
            raise BusTimeout(f"get {selector} did not finalise within {timeout + 1.0:.1f}s") from None
        if first_ok:  # a snapshot: the Zenoh thread may still append; the ok reply first
            return sorted(list(replies), key=lambda r: not r.ok)
        return replies

    def declare_queryable(
        self, key: str, handler: Callable[[IncomingQuery], Awaitable[Answer | None]], *, complete: bool = True
    ) -> None:
        """Serve queries on ``key`` with an async handler; errors become ``reply_err`` JSON.

        A handler that returns None sends no reply at all: the query is finalised for this
        queryable, so a querier asking every replica hears only from the one that answers.
        """

        def on_query(query: zenoh.Query) -> None:  # Zenoh thread
            try:
                fut = asyncio.run_coroutine_threadsafe(self._answer(query, handler), self._loop)
            except RuntimeError:
                query.drop()  # type: ignore[no-untyped-call]
                return
            self._declared.tasks.add(fut)  # type: ignore[arg-type]
            fut.add_done_callback(self._declared.tasks.discard)  # type: ignore[arg-type]

        try:
            q = self._session.declare_queryable(
                key, zenoh.handlers.Callback(on_query, indirect=False), complete=complete
            )
        except zenoh.ZError as exc:
            raise BusError(f"cannot declare queryable {key}: {exc}") from exc
        self._declared.queryables.append(q)

    def declare_direct_queryable(self, key: str, handler: Callable[[IncomingQuery], Answer]) -> None:
        """Serve queries on ``key`` with a *synchronous* handler run on the Zenoh thread itself.

        For lookups that must not wait behind the event loop (the simulator's frame store answers
        a worker while the loop renders the next step): the handler may only read thread-safe
        state and must not block. Errors become ``reply_err`` JSON as in :meth:`declare_queryable`.
        """

        def on_query(query: zenoh.Query) -> None:  # Zenoh thread
            try:
                _reply(query, handler(_incoming(query)))
            except Exception as exc:
                _reply_failure(query, key, exc)
            finally:
                query.drop()  # type: ignore[no-untyped-call]

        try:
            q = self._session.declare_queryable(key, zenoh.handlers.Callback(on_query, indirect=False), complete=True)
        except zenoh.ZError as exc:
            raise BusError(f"cannot declare queryable {key}: {exc}") from exc
        self._declared.queryables.append(q)

    async def _answer(self, query: zenoh.Query, handler: Callable[[IncomingQuery], Awaitable[Answer | None]]) -> None:
        try:
            _reply(query, await handler(_incoming(query)))
        except Exception as exc:
            _reply_failure(query, str(query.key_expr), exc)
        finally:
            query.drop()  # type: ignore[no-untyped-call]

    # --- liveliness --------------------------------------------------------------------------

    def declare_token(self, key: str) -> None:
        try:
            self._declared.tokens.append(self._session.liveliness().declare_token(key))
        except zenoh.ZError as exc:
            raise BusError(f"cannot declare liveliness token {key}: {exc}") from exc

    def watch_liveliness(self, key: str) -> LivelinessWatch:
        """Watch tokens under ``key``; current tokens arrive first (history)."""
        watch = LivelinessWatch(self._loop, key)
        try:
            watch._sub._handle = self._session.liveliness().declare_subscriber(
                key, zenoh.handlers.Callback(watch._sub._on_sample, indirect=False), history=True
            )
        except zenoh.ZError as exc:
            raise BusError(f"cannot watch liveliness {key}: {exc}") from exc
        self._declared.subscriptions.append(watch._sub)
        return watch

    async def alive_tokens(self, key: str, timeout: float = 1.0) -> list[str]:
        """Snapshot of the liveliness tokens alive now under ``key``."""
        fut: asyncio.Future[None] = self._loop.create_future()
        keys: list[str] = []

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                keys.append(str(reply.ok.key_expr))

        def on_done() -> None:
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(_resolve, fut)

        self._session.liveliness().get(key, zenoh.handlers.Callback(on_reply, on_done, indirect=False), timeout=timeout)
        await asyncio.wait_for(fut, timeout + 1.0)
        return sorted(keys)


def _resolve(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)


def zenoh_message(exc: BaseException) -> str:
    """A ZError's message without the Rust source location zenoh appends."""
    return re.sub(r"\s*at /\S+?\.rs:\d+\.?", "", str(exc)).strip()


def _first_error(exc: ValidationError) -> str:
    e = exc.errors()[0]
    return f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}"


async def wait_for_router(settings: BusSettings, name: str, *, timeout: float = 10.0) -> Bus:
    """Open a session, retrying until the router answers (compose/k8s start order)."""
    deadline = time.monotonic() + timeout
    delay = 0.1
    while True:
        try:
            return await Bus.open(settings, name)
        except BusError:
            if time.monotonic() + delay > deadline:
                raise
            await asyncio.sleep(delay)
            delay = min(delay * 2, 1.0)


def _incoming(query: zenoh.Query) -> IncomingQuery:
    payload, att = query.payload, query.attachment
    return IncomingQuery(
        str(query.key_expr),
        str(query.parameters),
        payload.to_bytes() if payload else b"",
        att.to_bytes() if att else None,
    )


def _reply(query: zenoh.Query, answer: Answer | None) -> None:
    """``None`` sends no reply: a replica that does not own the episode stays silent."""
    if answer is not None:
        query.reply(query.key_expr, answer.payload, attachment=answer.attachment)


def _reply_failure(query: zenoh.Query, key: str, exc: Exception) -> None:
    """A handler's failure as ``reply_err`` JSON: a GeoNavError keeps its code, anything else is logged."""
    if isinstance(exc, GeoNavError):
        body = {"code": exc.code, "message": exc.message}
    else:
        log.exception("queryable %s failed", key)
        body = {"code": "internal", "message": str(exc)[:500]}
    query.reply_err(json.dumps(body).encode())
