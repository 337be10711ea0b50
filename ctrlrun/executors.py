"""Where many independent runs execute: here, in a local process pool, or on Dask.

``run_tasks`` calls ``function(task)`` for every task and hands each result to
``on_done(index, result)`` in this process as it arrives (any order); callers place
results by index, so the output never depends on the executor. ``function`` and the
tasks must pickle (a module-level function, plain data) for anything but serial runs.
Dask (``distributed``) is the optional ``ctrlrun[dask]`` extra, imported only when asked.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from types import ModuleType
from typing import Any, TypeVar

from ctrlrun.errors import ExecutorError, OptionError

__all__ = ["CONNECT_TIMEOUT", "SERIAL", "Executor", "choose_executor", "run_tasks"]

T = TypeVar("T")
R = TypeVar("R")

#: Seconds to wait for a Dask scheduler to answer before giving up (exit 3).
CONNECT_TIMEOUT = 10.0

# Automatic chunks: about this many per worker (load balance), each of at most
# _MAX_CHUNK tasks (progress and interrupts stay responsive).
_CHUNKS_PER_WORKER = 4
_MAX_CHUNK = 64

# What the local pool's forkserver imports once for all its workers: what a run needs
# (the run itself imports it lazily), beside the default, the main module.
_PRELOAD = ("__main__", "ctrlrun.pipeline", "ctrlrun.report.writer")

# A LocalCluster's scheduler always serves HTTP (health, metrics; no dashboard here):
# on loopback, at a free port, so it never clashes with another cluster's 8787.
_LOOPBACK_HTTP = {"dashboard_address": "127.0.0.1:0"}


# Tasks a remote Dask cluster is assumed to run at once before its workers are known.
_REMOTE_SLOTS_GUESS = 8


@dataclass(frozen=True)
class Executor:
    """How to run tasks: ``workers`` local processes (1 runs them here, in order), or Dask.

    ``dask_address`` (``tcp://host:8786``) sends them to a running Dask scheduler, whose
    workers must have ctrlrun installed and see the same files; ``dask_local`` starts a
    Dask ``LocalCluster`` of that many single-threaded worker processes on loopback for
    the run. ``workers`` is ignored with either.
    """

    workers: int = 1
    dask_address: str | None = None
    dask_local: int | None = None

    @property
    def label(self) -> str:
        """Where the runs went, for the summary line."""
        if self.dask_address is not None:
            return f"Dask at {self.dask_address}"
        if self.dask_local is not None:
            return f"Dask LocalCluster of {self.dask_local}"
        return "serial" if self.workers <= 1 else f"process pool of {self.workers}"

    @property
    def parallelism(self) -> int:
        """How many tasks run at once, as far as it is known before connecting (a remote
        scheduler's workers are counted only once connected: taken as 8 here)."""
        if self.dask_address is not None:
            return _REMOTE_SLOTS_GUESS
        return self.dask_local if self.dask_local is not None else max(self.workers, 1)

    @property
    def uses_dask(self) -> bool:
        return self.dask_address is not None or self.dask_local is not None


#: One task after another in this process.
SERIAL = Executor()


def choose_executor(workers: int | None, dask_address: str | None,
                    dask_local: int | None) -> Executor:
    """The executor the command-line options ask for; ``workers`` None means all cores.

    Raises
    ------
    OptionError
        When more than one of ``--workers``, ``--dask`` and ``--dask-local`` is given, or
        Dask is asked for and not installed (checked here, before anything runs).
    """
    given = [name for name, value in (("--workers", workers), ("--dask", dask_address),
                                      ("--dask-local", dask_local)) if value is not None]
    if len(given) > 1:
        raise OptionError(f"{' and '.join(given)} exclude each other: give one of them")
    if dask_address is not None or dask_local is not None:
        _import_distributed(given[0])
        return Executor(dask_address=dask_address, dask_local=dask_local)
    return Executor(workers if workers is not None else os.cpu_count() or 1)


def run_tasks(function: Callable[[T], R], tasks: Sequence[T], executor: Executor,
              on_done: Callable[[int, R], Any], chunk_size: int | None = None) -> None:
    """Run ``function`` on every task with ``executor``; ``on_done(i, result)`` for each.

    Tasks travel to workers in chunks of ``chunk_size`` (None: a few chunks per worker,
    for many small tasks; 1 for long ones, so each result arrives as it is done).

    Raises
    ------
    OptionError
        Dask asked for and not installed, or a malformed scheduler address.
    ExecutorError
        The Dask scheduler cannot be reached, or a worker process died mid-task.
    """
    if not tasks:
        return
    if executor.uses_dask:
        _run_dask(function, tasks, executor, on_done, chunk_size)
    elif executor.workers <= 1 or len(tasks) <= 1:
        for index, task in enumerate(tasks):
            on_done(index, function(task))
    else:
        _run_pool(function, tasks, executor.workers, on_done, chunk_size)


def _chunks(count: int, workers: int, chunk_size: int | None) -> list[range]:
    """Index ranges covering ``range(count)`` in order, each of ``chunk_size`` (or automatic)."""
    size = chunk_size or max(1, min(_MAX_CHUNK, count // (workers * _CHUNKS_PER_WORKER)))
    return [range(start, min(start + size, count)) for start in range(0, count, size)]


def _run_chunk(function: Callable[[T], R], chunk: Sequence[T]) -> list[R]:
    """``function`` of each task of a chunk, in a worker."""
    return [function(task) for task in chunk]


def _which(chunk: range, count: int) -> str:
    """'task 3 of 40' or 'tasks 3-5 of 40' (1-based), for error messages."""
    if len(chunk) == 1:
        return f"task {chunk.start + 1} of {count}"
    return f"tasks {chunk.start + 1}-{chunk.stop} of {count}"


def _run_pool(function: Callable[[T], R], tasks: Sequence[T], workers: int,
              on_done: Callable[[int, R], Any], chunk_size: int | None) -> None:
    """The tasks in a local process pool; on an interrupt, queued tasks are dropped."""
    chunks = _chunks(len(tasks), workers, chunk_size)
    # Workers start from a clean process (forkserver; spawn where there is none), not a
    # fork of this one with its progress-bar thread (which may deadlock).
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if context.get_start_method() == "forkserver":
        # Workers fork from one server that has imported what runs need, instead of each
        # importing it again; it takes effect when the server starts (this process's first pool).
        context.set_forkserver_preload(list(_PRELOAD))
    pool = ProcessPoolExecutor(max_workers=min(workers, len(chunks)), mp_context=context)
    try:
        futures = {pool.submit(_run_chunk, function, [tasks[i] for i in chunk]): chunk
                   for chunk in chunks}
        for future in as_completed(futures):
            chunk = futures[future]
            try:
                results = future.result()
            except BrokenProcessPool as error:
                raise ExecutorError(
                    f"a worker process died (killed, or out of memory) while running "
                    f"{_which(chunk, len(tasks))} in the process pool of {workers}",
                    stage="execute") from error
            for index, result in zip(chunk, results, strict=True):
                on_done(index, result)
    finally:
        # Ctrl-C / SIGTERM: chunks not started are cancelled, running ones finish (each
        # task writes its own output atomically), and no worker outlives this call.
        pool.shutdown(wait=True, cancel_futures=True)


def _run_dask(function: Callable[[T], R], tasks: Sequence[T], executor: Executor,
              on_done: Callable[[int, R], Any], chunk_size: int | None) -> None:
    """The tasks on a Dask cluster, one future per chunk, handed back as they complete."""
    distributed = _import_distributed("--dask" if executor.dask_address else "--dask-local")
    with _dask_client(distributed, executor, len(tasks)) as client:
        slots = sum(client.nthreads().values()) or 1
        chunks = _chunks(len(tasks), slots, chunk_size)
        # pure=False: each chunk gets its own key, so equal chunks are never merged.
        futures = client.map(functools.partial(_run_chunk, function),
                             [[tasks[i] for i in chunk] for chunk in chunks], pure=False)
        chunk_of = {future.key: chunk for future, chunk in zip(futures, chunks, strict=True)}
        try:
            for future in distributed.as_completed(futures):
                chunk = chunk_of[future.key]
                try:
                    results = future.result()
                except distributed.KilledWorker as error:
                    raise ExecutorError(
                        f"Dask workers died running {_which(chunk, len(tasks))} "
                        f"({executor.label})", stage="execute") from error
                except distributed.comm.CommClosedError as error:
                    raise ExecutorError(f"lost the Dask scheduler ({executor.label}): {error}",
                                        stage="execute") from error
                for index, result in zip(chunk, results, strict=True):
                    on_done(index, result)
        finally:
            client.cancel(futures)


def _import_distributed(option: str) -> ModuleType:
    """The ``distributed`` module, or OptionError naming ``option`` and the extra."""
    try:
        import distributed
    except ImportError as error:
        raise OptionError(f"{option} needs Dask, which is not installed: "
                          "pip install 'ctrlrun[dask]'") from error
    return distributed


@contextmanager
def _dask_client(distributed: ModuleType, executor: Executor, count: int) -> Iterator[Any]:
    """A ``distributed.Client`` for ``executor``, closed (with its LocalCluster) afterwards.

    A LocalCluster gets at most ``count`` workers: one per task is the most it can use.
    """
    if executor.dask_local is not None:
        with distributed.LocalCluster(n_workers=min(executor.dask_local, count),
                                      threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=None, scheduler_kwargs=_LOOPBACK_HTTP,
                                      silence_logs=logging.ERROR) as cluster, \
                distributed.Client(cluster) as client:
            yield client
        return
    try:
        client = distributed.Client(executor.dask_address, timeout=CONNECT_TIMEOUT)
    except ValueError as error:  # a malformed address, before any connection
        raise OptionError(f"--dask {executor.dask_address}: {error}") from error
    except (OSError, TimeoutError) as error:
        raise ExecutorError(f"cannot reach the Dask scheduler at {executor.dask_address} "
                            f"within {CONNECT_TIMEOUT:g} s; is it running, and is the "
                            "address right?", stage="execute") from error
    with client:
        yield client
