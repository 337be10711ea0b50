"""Where many independent runs execute: here, in a local process pool, or on Dask.

``run_tasks`` calls ``function(task)`` for every task and hands each result to
``on_done(index, result)`` in this process as it arrives (any order); callers place
results by index, so the output never depends on the executor. ``function`` and the
tasks must pickle (a module-level function, plain data) for anything but serial runs.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, TypeVar

__all__ = ["Executor", "run_tasks"]

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Executor:
    """How to run tasks: ``workers`` local processes (1 runs them here, in order)."""

    workers: int = 1

    @property
    def label(self) -> str:
        """What the progress line and the report say about where the runs went."""
        return "serial" if self.workers <= 1 else f"process pool of {self.workers}"


def run_tasks(function: Callable[[T], R], tasks: Sequence[T], executor: Executor,
              on_done: Callable[[int, R], Any]) -> None:
    """Run ``function`` on every task with ``executor``; ``on_done(i, result)`` for each."""
    if executor.workers <= 1 or len(tasks) <= 1:
        for index, task in enumerate(tasks):
            on_done(index, function(task))
        return
    # Workers start from a clean process (forkserver; spawn where there is none), not a
    # fork of this one with its progress-bar thread (which may deadlock).
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    with ProcessPoolExecutor(max_workers=min(executor.workers, len(tasks)),
                             mp_context=context) as pool:
        futures = {pool.submit(function, task): i for i, task in enumerate(tasks)}
        for future in as_completed(futures):
            on_done(futures[future], future.result())
