"""Batched margins speed: the reported margins and disk margins of the sweep benchmark's
stable sampled loops at once, against ``margins`` and ``disk_margins`` one loop at a time.

The loops are those of benchmarks/bench_batch.py (the PID on mass-spring-dampers, m, b, k
uniform ±20 %, 1 kHz). The batch (``loop_groups``, ``reported_margins``,
``batched_disk_margins``: polynomial roots in u = 4·sin²(ωh/2)) is timed on all of them;
the per-loop functions on a slice, scaled to the same count. Answers are checked to
agree first (1e-12); the ratio is also taken in paired rounds (five batched runs, then one
per-loop run, back to back), so that both see the same load on a shared machine.

Run from the repository root:
OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_batch_margins.py
[--variants 1000]
"""

from __future__ import annotations

import argparse
import math

import bench_batch
from timing import median_time, paired_ratios

from ctrlrun.analysis.batch_disk_margins import batched_disk_margins
from ctrlrun.analysis.batch_margins import REPORTED, loop_groups, reported_margins
from ctrlrun.analysis.disk_margins import disk_margins
from ctrlrun.analysis.frequency import Loop, margins
from ctrlrun.analysis.sampled_loop import sampled_loop_model
from ctrlrun.analysis.stability import closed_loop_stability
from ctrlrun.compile import compile_experiment

# Loops the per-loop reference runs on (its time is scaled to the batch's count).
_SLICE = 50


def stable_loops(count: int) -> list[Loop]:
    """The sampled loop models of the stable variants among ``count``."""
    experiments, _ = bench_batch.variants(count)
    loops = []
    for experiment in experiments:
        pipeline = compile_experiment(experiment)
        if closed_loop_stability(pipeline.plant, pipeline.controller).stable:
            loops.append(sampled_loop_model(pipeline.plant, pipeline.controller).loop)
    return loops


def batched(loops: list[Loop]) -> tuple[list, list]:
    """The batch, as ctrlrun.batched runs it."""
    groups = loop_groups(loops)
    return reported_margins(loops, groups), batched_disk_margins(loops, groups)


def per_loop(loops: list[Loop]) -> list:
    """The per-loop reference."""
    return [(margins(loop), disk_margins(loop)) for loop in loops]


def check(loops: list[Loop]) -> None:
    """The batch equals the per-loop functions on the slice, to 1e-12."""
    values, disks = batched(loops[:_SLICE])
    for value, disk, (reference, disk_reference) in zip(values, disks, per_loop(loops[:_SLICE]),
                                                       strict=True):
        pairs = [(value[name], getattr(reference, name)) for name in REPORTED]
        pairs += [(disk.disk_margin, disk_reference.disk_margin),
                  (disk.disk_margin_rad_s, disk_reference.disk_margin_rad_s)]
        for got, expected in pairs:
            assert got == expected or math.isclose(got, expected, rel_tol=1e-12), (got, expected)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=1000, help="loops of the Monte Carlo")
    loops = stable_loops(parser.parse_args().variants)
    check(loops)
    batch_time = median_time(lambda: batched(loops), 5)
    scale = len(loops) / _SLICE
    reference_time = median_time(lambda: per_loop(loops[:_SLICE]), 1) * scale
    print(f"{len(loops)} stable loops: batched {batch_time:.3f} s, per loop "
          f"{reference_time:.2f} s (from {_SLICE}), ratio {reference_time / batch_time:.0f}")
    ratios = paired_ratios(lambda: batched(loops), lambda: per_loop(loops[:_SLICE]), 3)
    print("paired ratios:", ", ".join(f"{r * scale:.0f}" for r in ratios))


if __name__ == "__main__":
    main()
