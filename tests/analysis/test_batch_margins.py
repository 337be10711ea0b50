"""Batched margins of many sampled loops against ``margins`` of each, one by one.

Reference: ``ctrlrun.analysis.frequency.margins`` (Brent-refined polynomial and grid
crossings, bounded Brent for the peak), which the batch must reproduce to 1e-12 — it
finds the same crossings another way (companion-matrix roots in u = 4·sin²(ωh/2),
secant steps on the exact response). Loops
from the PID on mass-spring-dampers, a PI on a lag with a fractional dead time and a
lightly damped plant; a loop with whole samples of dead time is left to ``margins``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctrlrun.analysis.batch_margins import REPORTED, reported_margins
from ctrlrun.analysis.frequency import margins
from ctrlrun.analysis.sampled_loop import sampled_loop_model
from ctrlrun.analysis.stability import closed_loop_stability
from ctrlrun.compile import compile_experiment
from tests.conftest import make_experiment


def loop_of(plant: dict, controller: dict):
    """The sampled loop model of a plant and controller, and its stability verdict."""
    pipeline = compile_experiment(make_experiment(plant=plant, controller=controller,
                                                  simulation={"duration": 0.1, "dt": 0.001}))
    stable = closed_loop_stability(pipeline.plant, pipeline.controller).stable
    return sampled_loop_model(pipeline.plant, pipeline.controller).loop, stable


def pid(kp: float, ki: float, kd: float, h: float = 0.001) -> dict:
    return {"kind": "pid", "kp": kp, "ki": ki, "kd": kd, "sample_time": h,
            "derivative": {"on": "measurement", "filter_time_constant": 0.01}}


def msd_loops(count: int) -> list:
    rng = np.random.default_rng(3)
    loops = []
    for _ in range(count):
        m, b, k = rng.uniform(0.8, 1.2, 3) * [1.0, 0.5, 2.0]
        kp, ki, kd = rng.uniform(0.5, 1.5, 3) * [15.0, 8.0, 3.0]
        loops.append(loop_of({"kind": "library", "model": "mass_spring_damper",
                              "params": {"m": m, "b": b, "k": k}}, pid(kp, ki, kd)))
    return loops


def other_loops() -> list:
    lag = {"kind": "transfer_function", "num": [2.0], "den": [0.5, 1.0], "delay": 0.0004}
    resonant = {"kind": "transfer_function", "num": [100.0], "den": [1.0, 0.4, 100.0]}
    return [loop_of(lag, {"kind": "pid", "kp": kp, "ki": 3.0, "sample_time": 0.001})
            for kp in (0.5, 2.0, 8.0)] + [
        loop_of(resonant, pid(kp, 5.0, 0.05)) for kp in (0.2, 1.0)]


def assert_as_margins(got: dict, loop) -> None:
    expected = margins(loop)
    for name in REPORTED:
        value = getattr(expected, name)
        if value is None or math.isinf(value):
            assert got[name] == value, name
        else:  # the same root refined another way: rounding only
            assert got[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name


def test_reported_margins_equal_margins_per_loop() -> None:
    loops = [(loop, stable) for loop, stable in msd_loops(12) + other_loops() if stable]
    assert len(loops) >= 14
    got = reported_margins([loop for loop, _ in loops])
    assert all(values is not None for values in got)
    for values, (loop, _) in zip(got, loops, strict=True):
        assert_as_margins(values, loop)
    # Covered: a resonant loop crossing |L| = 1 three times (PM and delay margin chosen
    # among them) and two phase crossovers per loop (GM chosen among them).
    assert max(len(margins(loop).all_gain_crossings) for loop, _ in loops) == 3
    assert min(len(margins(loop).all_phase_crossings) for loop, _ in loops) == 2


def test_reported_margins_leave_whole_sample_delay_to_margins() -> None:
    """Dead time of whole samples (z^-N, exact phase) is not batched: None."""
    delayed, _ = loop_of({"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0],
                          "delay": 0.005}, {"kind": "pid", "kp": 1.0, "ki": 1.0,
                                            "sample_time": 0.001})
    plain, _ = msd_loops(1)[0]
    got = reported_margins([delayed, plain])
    assert got[0] is None
    assert_as_margins(got[1], plain)
