"""The advanced controller families against the seed tutorial's own Euler loops.

Each case is a module ``benchmarks/advanced_<family>.py`` holding ``EXPERIMENT`` (the
experiment file of the case), ``seed_loop()`` (the seed's loop for the same case, copied
from the tutorial where it has one, else a plain NumPy loop in its style, as ``NOTE``
says) returning ``t`` and the first output (key ``OUTPUT``, default ``y``) on its own
grid. In one process, for
each case: the seed loop's wall time; ``ctrlrun.run`` of the experiment (simulation,
analysis, metrics and checks), first run (CasADi functions built and the loop traced)
and repeat run; the ratio seed / repeat run; and how far the two responses are apart
(the seed integrates with forward Euler, ctrlrun exactly or with RK4, so they agree to
the seed's O(h), not to round-off). Medians of repeats; paired rounds give the ratio.

Run: .venv/bin/python benchmarks/bench_advanced.py [family ...]
"""

from __future__ import annotations

import importlib
import platform
import statistics
import sys
import time
from pathlib import Path
from types import ModuleType

import numpy as np
from timing import median_time, paired_ratios

import ctrlrun
from ctrlrun.pipeline import run
from ctrlrun.result import Result
from ctrlrun.spec import load

ROOT = Path(__file__).resolve().parents[1]
ROUNDS = 5


def cases(names: list[str]) -> list[tuple[str, ModuleType]]:
    """The case modules asked for (all of them by default), by family name."""
    found = sorted(p.stem.removeprefix("advanced_")
                   for p in Path(__file__).parent.glob("advanced_*.py"))
    return [(name, importlib.import_module(f"advanced_{name}")) for name in names or found]


def response_gap(result: Result, seed: dict[str, np.ndarray], compared: str) -> float:
    """max |y_ctrlrun − y_seed| of the first output on the seed's grid (ctrlrun's output
    interpolated); ``compared`` names it in the seed's record."""
    t = result.timeseries.t
    y = result.timeseries["y" if "y" in result.timeseries.signals else "y1"]
    inside = seed["t"] <= t[-1]
    return float(np.max(np.abs(np.interp(seed["t"][inside], t, y) - seed[compared][inside])))


def measure(name: str, case: ModuleType) -> dict[str, float | str]:
    """Times and agreement of one case."""
    experiment = load(ROOT / case.EXPERIMENT)
    start = time.perf_counter()
    result = run(experiment)
    first = time.perf_counter() - start
    seed = case.seed_loop()
    repeat = median_time(lambda: run(experiment), 5)
    seed_time = median_time(case.seed_loop, 5)
    ratios = paired_ratios(lambda: run(experiment), case.seed_loop, ROUNDS, fast_repeats=3)
    return {"family": name, "note": case.NOTE, "samples": seed["t"].size,
            "seed_s": seed_time, "first_s": first, "repeat_s": repeat,
            "ratio": statistics.median(ratios),
            "gap": response_gap(result, seed, getattr(case, "OUTPUT", "y")),
            "checks": "all held" if result.passed else "a check failed"}


def main() -> None:
    print(f"ctrlrun {ctrlrun.__version__}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, {platform.machine()}")
    print("| family | seed loop | samples | seed loop time | ctrlrun first run | "
          "ctrlrun repeat run | seed / ctrlrun (paired) | max |Δy| | checks |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, case in cases(sys.argv[1:]):
        row = measure(name, case)
        print(f"| {row['family']} | {row['note']} | {row['samples']} | "
              f"{row['seed_s'] * 1e3:.1f} ms | {row['first_s'] * 1e3:.0f} ms | "
              f"{row['repeat_s'] * 1e3:.1f} ms | {row['ratio']:.2f}× | {row['gap']:.2e} | "
              f"{row['checks']} |", flush=True)


if __name__ == "__main__":
    main()
