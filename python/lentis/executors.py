"""Where the items of a batch run: in this process one after another
("serial"), on a thread pool ("thread", the default: the kernel releases the
GIL), in spawned worker processes ("process"), on a Dask cluster (a
``distributed.Client``) or on any ``concurrent.futures.Executor``. Each
yields the items as they finish; on KeyboardInterrupt the items not started
are cancelled and the running ones waited for and handed over, so that none
that wrote its images is left out of the manifest.

Worker processes never outlive their parent: multiprocessing gives every
spawned child a sentinel of its parent (``multiprocessing.parent_process()``,
ready once the parent has exited, however it ended), and a daemon thread in
each worker waits on it and ends the process (the kernel releases the GIL
during a render, so the thread runs then too).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import threading
import uuid
from collections.abc import Mapping
from typing import Any, Callable, Iterator, Optional

from . import _validate as v
from .render import available_cores
from .sweeps import _safe

__all__ = ["EXECUTORS", "outcomes", "consume", "worker_init"]

Task = Callable[[dict], dict]


def worker_init() -> None:
    """Initializer of the process pool's workers: end when the parent process ends."""
    parent = multiprocessing.parent_process()
    if parent is None:       # not a multiprocessing child (an executor's initializer run here)
        return
    if not parent.is_alive():
        os._exit(1)
    threading.Thread(target=_end_with, args=(parent,), name="lentis-parent-watch", daemon=True).start()


def _end_with(parent: Any) -> None:
    parent.join()            # waits on the parent's sentinel
    os._exit(1)


def _is_dask_client(obj: Any) -> bool:
    return type(obj).__module__.startswith("distributed") and hasattr(obj, "submit") and hasattr(obj, "gather")


Outcome = tuple[int, dict, Optional[dict], Optional[BaseException]]


def _serial(fn: Task, tasks: list) -> Iterator[Outcome]:
    for i, task in tasks:
        try:
            res, exc = fn(task), None
        except Exception as e:  # noqa: BLE001 - passed on to the loop, which raises or records it
            res, exc = None, e
        yield i, task, res, exc


def _pooled(pool: cf.Executor, fn: Task, tasks: list, own: bool) -> Iterator[Outcome]:
    """Items as they finish. On an interrupt (raised here while waiting, or
    thrown in by the consumer) the items not started are cancelled, the
    running ones waited for, and every finished one not yet handed over is
    yielded before the interrupt goes on, so no written image is left out of
    the manifest."""
    futures: dict = {}
    handed: set = set()
    try:
        for i, task in tasks:
            futures[pool.submit(fn, task)] = (i, task)
        try:
            for fut in cf.as_completed(futures):
                i, task = futures[fut]
                handed.add(fut)
                exc = fut.exception()
                yield i, task, (fut.result() if exc is None else None), exc
        except KeyboardInterrupt:
            yield from _finished_after_interrupt(futures, handed)
            raise
    finally:
        for fut in futures:
            fut.cancel()
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def _finished_after_interrupt(futures: Mapping[Any, tuple[int, dict]], handed: set) -> Iterator[Outcome]:
    for fut in futures:
        fut.cancel()
    for fut, (i, task) in futures.items():
        if fut in handed or fut.cancelled():
            continue
        try:
            res = fut.result()
        except BaseException:  # noqa: BLE001 - interrupted or failed too: nothing to record
            continue
        yield i, task, res, None


def _dask(client: Any, fn: Task, tasks: list) -> Iterator[Outcome]:
    from distributed import as_completed
    futures = {}
    try:
        for i, task in tasks:
            key = f"lentis-render-{_safe(task['name'])[:60]}-{uuid.uuid4().hex[:8]}"
            futures[client.submit(fn, task, key=key, pure=False)] = (i, task)
        for fut in as_completed(list(futures)):
            i, task = futures[fut]
            exc = fut.exception() if fut.status == "error" else None
            yield i, task, (fut.result() if exc is None else None), exc
    finally:
        pending = [f for f in futures if not f.done()]
        if pending:
            client.cancel(pending)


EXECUTORS = ("thread", "process", "serial")


def outcomes(executor: Any, fn: Task, tasks: list, workers: Optional[int], threads: int) -> Iterator[Outcome]:
    """``fn(task)`` of every ``(i, task)``, as ``(i, task, result, exception)`` in the order they finish, on
    the executor asked for."""
    if isinstance(executor, str):
        v.choice(executor, "executor", EXECUTORS)
        if executor == "serial":
            return _serial(fn, tasks)
        n = workers if workers is not None else max(1, available_cores() // threads)
        n = max(1, min(v.integer(n, "workers", lo=1, hi=4096), len(tasks)))
        if executor == "thread":
            return _pooled(cf.ThreadPoolExecutor(max_workers=n), fn, tasks, own=True)
        spawn = multiprocessing.get_context("spawn")
        return _pooled(cf.ProcessPoolExecutor(max_workers=n, mp_context=spawn, initializer=worker_init), fn, tasks,
                       own=True)
    if _is_dask_client(executor):
        return _dask(executor, fn, tasks)
    if isinstance(executor, cf.Executor):
        return _pooled(executor, fn, tasks, own=False)
    raise TypeError(f"executor must be 'thread', 'process', 'serial', a dask.distributed.Client "
                    f"or a concurrent.futures.Executor, got {executor!r}")


def consume(outcomes: Iterator[Outcome], recorder: Callable[..., None], errors: str) -> None:
    """Record each outcome in the order the executor hands them over."""
    for i, task, res, exc in outcomes:
        if exc is not None and errors == "raise":
            raise exc
        try:
            recorder(i, task, res, exc)
        except KeyboardInterrupt:
            for rest in _handed_over(outcomes):
                recorder(*rest)
            raise


def _handed_over(outcomes: Iterator[Outcome]) -> Iterator[Outcome]:
    """After an interrupt while recording: what else the executor finished
    (thrown into _pooled, which cancels, waits and hands those over)."""
    if not hasattr(outcomes, "throw"):
        return
    try:
        yield outcomes.throw(KeyboardInterrupt)
        yield from outcomes
    except (KeyboardInterrupt, StopIteration):
        return
