"""Batch scaling on variants the fast path cannot take: serial, a process pool of 2, Dask.

``n`` variants of experiments/nonlinear_pendulum_pid.yaml (the nonlinear inverted
pendulum under PID, 10 s at 1 kHz, analysis, metrics and checks included, no report
folders), each with its own gains set through the loader's overrides (kp from 4 to 8, kd
from 0.5 to 0.7), run by ``executors.run_tasks`` three ways in one process: serially here
(warmed by one variant first), in a local process pool of 2 (its forkserver started by a
first, timed, cold pool; the measured pool's workers still trace their loop once each)
and on a Dask LocalCluster of 2 started for the run (its start included: that is what
``--dask-local 2`` costs). Every executor's metrics and verdicts must equal the serial
ones exactly before a time is printed. Target (issue 10): serial / pool of 2 ≥ 1.7×.

``pool_scaling(n)`` returns the numbers, for benchmarks/bench_batch.py to fold in.

Run: .venv/bin/python benchmarks/bench_batch_pool.py [N]   (N variants, default 40)
"""

from __future__ import annotations

import os
import platform
import sys
import time
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np

from ctrlrun.executors import Executor, run_tasks

EXPERIMENT = Path(__file__).resolve().parent.parent / "experiments" / "nonlinear_pendulum_pid.yaml"
TARGET = 1.7


def variants(n: int) -> list[tuple[str, ...]]:
    """The ``--set`` overrides of ``n`` variants: kp 4 → 8 and kd 0.5 → 0.7 together."""
    return [(f"controller.kp={kp!r}", f"controller.kd={kd!r}")
            for kp, kd in zip(np.linspace(4.0, 8.0, n).tolist(),
                              np.linspace(0.5, 0.7, n).tolist(), strict=True)]


def variant_outcome(overrides: tuple[str, ...]) -> tuple[dict[str, Any], tuple[bool, ...]]:
    """Metrics and check verdicts of one variant (run in a worker)."""
    from ctrlrun.pipeline import run
    from ctrlrun.spec import load

    result = run(load(EXPERIMENT, overrides))
    return dict(result.metrics), tuple(check.passed for check in result.checks)


def timed_run(tasks: list[tuple[str, ...]], executor: Executor) -> tuple[float, list[Any]]:
    """Wall time (s) of running every task with ``executor``, and the outcomes in order."""
    outcomes: list[Any] = [None] * len(tasks)
    start = time.perf_counter()
    run_tasks(variant_outcome, tasks, executor, outcomes.__setitem__)
    return time.perf_counter() - start, outcomes


def _busy(count: int) -> float:
    """Wall time (s) of a pure-Python loop of ``count`` additions (no numpy, no I/O)."""
    start = time.perf_counter()
    total = 0
    for i in range(count):
        total += i
    return time.perf_counter() - start


def cpu_ceiling(rounds: int = 3, count: int = 10_000_000) -> float:
    """The most two processes can gain here: a busy loop twice in a row over the same two
    loops in a pool of 2 (the median of ``rounds``). On a machine whose second core is
    shared (a hyperthread, a busy host) it is below 2, and no pool can beat it."""
    ratios = []
    for _ in range(rounds):
        serial = _busy(count) + _busy(count)
        start = time.perf_counter()
        run_tasks(_busy, [count, count], Executor(2), lambda i, r: None, chunk_size=1)
        ratios.append(serial / (time.perf_counter() - start))
    return float(np.median(ratios))


def pool_scaling(n_variants: int = 40) -> dict[str, float]:
    """Wall times (s) of ``n_variants`` variants serial, in a pool of 2 and on Dask (2).

    Keys: ``serial_s``, ``pool_cold_start_s`` (a first pool of 2 running 2 variants: the
    forkserver's imports), ``pool_s``, ``dask_local_s`` (cluster start included), and
    ``pool_ratio`` / ``dask_ratio`` (serial time over each).
    """
    tasks = variants(n_variants)
    variant_outcome(tasks[0])  # warm: imports, CasADi functions, the traced loop
    serial_s, reference = timed_run(tasks, Executor(1))
    pool_cold_start_s, _ = timed_run(tasks[:2], Executor(2))
    pool_s, pooled = timed_run(tasks, Executor(2))
    dask_local_s, dasked = timed_run(tasks, Executor(dask_local=2))
    assert pooled == reference and dasked == reference, "an executor changed the outcomes"
    return {"variants": float(n_variants), "serial_s": serial_s,
            "pool_cold_start_s": pool_cold_start_s, "pool_s": pool_s,
            "dask_local_s": dask_local_s, "pool_ratio": serial_s / pool_s,
            "dask_ratio": serial_s / dask_local_s}


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    numbers = pool_scaling(n)
    print(f"# bench_batch_pool — {date.today()} — {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, python {platform.python_version()}, load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{n} variants of {EXPERIMENT.name} (kp, kd varied), same outcomes on every executor")
    print("| executor | wall time | per variant | serial / this |")
    print("|---|---|---|---|")
    for label, key in (("serial, here (warm)", "serial_s"), ("process pool of 2", "pool_s"),
                       ("Dask LocalCluster of 2, start included", "dask_local_s")):
        seconds = numbers[key]
        print(f"| {label} | {seconds:.2f} s | {seconds / n * 1e3:.1f} ms | "
              f"{numbers['serial_s'] / seconds:.2f}× |")
    print(f"\nprocess pool 1 → 2 workers: {numbers['pool_ratio']:.2f}× (target ≥ {TARGET}×); "
          f"its first, cold start (forkserver imports, 2 variants): "
          f"{numbers['pool_cold_start_s']:.2f} s; this machine's ceiling (a pure-Python "
          f"busy loop, serial / pool of 2): {cpu_ceiling():.2f}×")


if __name__ == "__main__":
    main()
