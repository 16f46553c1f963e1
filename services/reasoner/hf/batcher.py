"""A small async batcher: requests from concurrent episodes share one ``generate``.

The first job opens a batch; the batch closes when it holds ``max_batch`` jobs or ``max_wait_s``
has passed since it opened, and runs in a worker thread while the next one fills. One batch runs at
a time (one model). A caller that stops waiting (its deadline) cancels its future; a cancelled job
still queued is dropped before its batch runs. A failing batch fails each of its jobs.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

log = logging.getLogger("geonav.reasoner.hf")

J = TypeVar("J")
R = TypeVar("R")


@dataclass
class _Pending(Generic[J, R]):
    job: J
    future: asyncio.Future[R]


class Batcher(Generic[J, R]):
    def __init__(
        self,
        run: Callable[[Sequence[J]], Sequence[R]],
        *,
        max_batch: int,
        max_wait_s: float,
        on_batch: Callable[[int], None] | None = None,
    ) -> None:
        self._run = run
        self.max_batch = max_batch
        self.max_wait_s = max_wait_s
        self._on_batch = on_batch or (lambda n: None)
        self._queue: asyncio.Queue[_Pending[J, R]] = asyncio.Queue()
        self._task: asyncio.Task[None] | None = None

    async def submit(self, job: J) -> R:
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._loop(), name="hf-batcher")
        future: asyncio.Future[R] = asyncio.get_running_loop().create_future()
        await self._queue.put(_Pending(job, future))
        return await future

    async def _collect(self) -> list[_Pending[J, R]]:
        batch = [await self._queue.get()]
        deadline = asyncio.get_running_loop().time() + self.max_wait_s
        while len(batch) < self.max_batch:
            left = deadline - asyncio.get_running_loop().time()
            try:
                batch.append(self._queue.get_nowait() if left <= 0 else await asyncio.wait_for(self._queue.get(), left))
            except (TimeoutError, asyncio.QueueEmpty):
                break
        return [p for p in batch if not p.future.done()]

    async def _loop(self) -> None:
        while True:
            batch = await self._collect()
            if not batch:
                continue
            self._on_batch(len(batch))
            try:
                results = await asyncio.to_thread(self._run, [p.job for p in batch])
                if len(results) != len(batch):
                    raise RuntimeError(f"batch of {len(batch)} gave {len(results)} results")
            except Exception as exc:
                log.warning("hf batch of %d failed: %s: %s", len(batch), type(exc).__name__, exc)
                for p in batch:
                    if not p.future.done():
                        p.future.set_exception(exc)
                continue
            for p, r in zip(batch, results, strict=True):
                if not p.future.done():
                    p.future.set_result(r)

    async def aclose(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        while not self._queue.empty():
            p = self._queue.get_nowait()
            if not p.future.done():
                p.future.set_exception(RuntimeError("the hf backend is shutting down"))
