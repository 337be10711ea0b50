"""Trajectory metrics of the sweep's Monte Carlo: batched against per variant.

The variants of bench_batch.py (the seed PID loop, m, b and k uniform ±20 %, 5 s at
1 kHz, unit step and a 5 N load step at 4 s), rolled out once; then every variant's step,
error and effort metrics two ways, in one process:

* ``output_metrics`` per variant (what ``pipeline.trajectory_metrics`` calls);
* ``batched_output_metrics`` over all variants at once.

The answers are checked equal first (bitwise: values, settling band, notes), then the
ratio is taken in paired rounds (``timing.paired_ratios``).

Run: .venv/bin/python benchmarks/bench_batch_response.py [--variants 1000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from bench_batch import variants
from timing import median_time, paired_ratios

from ctrlrun.analysis.batch_response import batched_output_metrics
from ctrlrun.analysis.response import output_metrics
from ctrlrun.compile import compile_experiment
from ctrlrun.sim.batch_rollout import simulate_batch


def main() -> None:
    """Roll the Monte Carlo out, check both ways agree, print times and ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    experiments, _ = variants(args.variants, "c")
    pipelines = [compile_experiment(e) for e in experiments]
    runs = simulate_batch([p.sampled_plant for p in pipelines], [p.x0 for p in pipelines],
                          [p.controller for p in pipelines], [p.signals for p in pipelines],
                          evaluator="c")
    t, r = runs[0].t, pipelines[0].signals.r[0]
    y, u = np.stack([run.y[0] for run in runs]), np.stack([run.u[0] for run in runs])
    y_before = np.stack([run.y_before_sample[0] for run in runs])
    reference, disturbances = experiments[0].reference, experiments[0].disturbances
    stable = [True] * len(runs)

    def per_variant() -> list:
        return [output_metrics(t, r[None], y[i][None], u[i][None], reference, disturbances,
                               closed_loop_stable=True, y_before_sample=y_before[i][None])
                for i in range(len(runs))]

    def batched() -> list:
        return batched_output_metrics(t, r, y, u, reference, disturbances,
                                      closed_loop_stable=stable, y_before_sample=y_before)

    assert batched() == per_variant(), "batched_output_metrics differs from output_metrics"
    print(f"{len(runs)} variants, {t.size} samples, rollout backend {runs[0].backend}")
    print(f"output_metrics per variant: {median_time(per_variant, 1):.3f} s")
    print(f"batched_output_metrics:     {median_time(batched, 5):.4f} s")
    ratios = paired_ratios(batched, per_variant, args.rounds)
    print("ratio per-variant / batched, paired rounds: "
          + ", ".join(f"{ratio:.1f}x" for ratio in ratios))


if __name__ == "__main__":
    main()
