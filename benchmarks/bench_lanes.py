"""Batched rollout with ``evaluator="c"``: the lane-batched C loop against its peers.

The loops of benchmarks/bench_batch.py's Monte Carlo (experiments/pid_mass_spring_damper.yaml,
m, b, k uniform ±20 %, 5 s at 1 kHz: 5001 samples), rolled out by ``simulate_batch`` four
ways in one process:

* lanes: ``simulate_batch(..., evaluator="c")`` — every variant in one call of the
  lane-batched C loop (``ctrlrun.sim.native_lanes``), the divergence flagged in C;
* each: ``simulate`` of every variant through the scalar compiled C loop (what
  ``simulate_batch`` did before the lanes, and still does where a period has no lane form);
* batch axis: ``simulate_batch(..., evaluator="vm")``, the period on a NumPy batch axis
  (from ``batch_rollout._BATCH_AXIS_FROM`` = 200 variants; below, each loop on the VM);
* C only: the lane-batched C call alone, on warm output arrays (no Python around it);
* rows only: ``rollout_outputs(..., evaluator="c")``, the lanes writing only y, y before
  the sample and u (what the sweep's metrics read), one (variants, samples) array each.

The results are checked equal first (bitwise, lanes against each), then times and the
ratios of paired rounds (``timing.paired_ratios``) are printed.

Run: .venv/bin/python benchmarks/bench_lanes.py [--variants 1000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("CTRLRUN_CACHE_DIR", tempfile.mkdtemp(prefix="ctrlrun-bench-"))

import numpy as np
from bench_batch import variants
from timing import median_time, paired_ratios

from ctrlrun.compile import compile_experiment
from ctrlrun.sim import batch_rollout
from ctrlrun.sim.engine import loop_layout, rollout_structure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    pipelines = [compile_experiment(e) for e in variants(args.variants, "c")[0]]
    loops = ([p.sampled_plant for p in pipelines], [p.x0 for p in pipelines],
             [p.controller for p in pipelines], [p.signals for p in pipelines])

    def lanes() -> list:
        return batch_rollout.simulate_batch(*loops, evaluator="c")

    def each() -> list:
        return batch_rollout._compiled_each(*loops, 1e9)

    def batch_axis() -> list:
        return batch_rollout.simulate_batch(*loops, evaluator="vm")

    def rows() -> batch_rollout.BatchOutputs:
        return batch_rollout.rollout_outputs(*loops, evaluator="c")

    fast, slow, recorded = lanes(), each(), rows()
    assert all(a.backend == "c" and np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
               for a, b in zip(fast, slow, strict=True)), "lanes differ from each alone"
    assert all(np.array_equal(recorded.y[i], a.y[0]) and np.array_equal(recorded.u[i], a.u[0])
               and np.array_equal(recorded.y_before_sample[i], a.y_before_sample[0])
               for i, a in enumerate(fast)), "rows differ from the whole record"
    c_only = _c_only(loops)
    n = args.variants
    print(f"{n} variants x {pipelines[0].signals.t.size} samples")
    print(f"  lanes       {median_time(lanes, 3):8.3f} s")
    print(f"  each        {median_time(each, 1):8.3f} s")
    print(f"  batch axis  {median_time(batch_axis, 1):8.3f} s")
    print(f"  C only      {median_time(c_only, 3):8.3f} s")
    print(f"  rows only   {median_time(rows, 3):8.3f} s")
    ratios = paired_ratios(rows, lanes, args.rounds, fast_repeats=3)
    print(f"  lanes / rows only: {np.median(ratios):.1f}x (rounds: "
          + ", ".join(f"{r:.1f}" for r in ratios) + ")")
    for name, peer in (("each", each), ("batch axis", batch_axis)):
        ratios = paired_ratios(lanes, peer, args.rounds, fast_repeats=3)
        print(f"  {name} / lanes: {np.median(ratios):.1f}x (rounds: "
              + ", ".join(f"{r:.1f}" for r in ratios) + ")")


def _c_only(loops: tuple) -> object:
    """The lane-batched C call alone on warm arrays: a function of no arguments."""
    plants, x0s, controllers, signals = loops
    template, key, _ = rollout_structure(plants[0], controllers[0])
    layout, n_periods = loop_layout(plants[0], controllers[0], signals[0])
    states = np.array(batch_rollout._initial_states(plants, x0s, controllers, signals))
    scan, why = batch_rollout._lane_scan(key, template, layout, states.shape[1])
    assert scan is not None, why
    function, lanes, sizes, _ = scan.args
    values = batch_rollout.parameter_values(plants, controllers)
    arrays = [[s.r, s.noise, s.d_in, s.d_out] for s in signals]
    table = np.array([a.ctypes.data for row in arrays for a in row], dtype=np.uintp)
    blocks = len(signals) // lanes  # whole blocks only: no padding here
    a = np.zeros((blocks * lanes, n_periods, sizes[3]))
    b = np.zeros((blocks * lanes, n_periods, sizes[4]))
    flagged = np.zeros(blocks * lanes, dtype=np.uint8)
    a[...], b[...] = 0.0, 0.0  # touched: the pages are mapped before timing

    def run() -> None:
        function(blocks, n_periods, signals[0].t.size, states.ctypes.data, table.ctypes.data,
                 values.ctypes.data, a.ctypes.data, b.ctypes.data, 1e9, flagged.ctypes.data)

    return run


if __name__ == "__main__":
    main()
