"""Batched disk margins of many sampled loops against ``disk_margins`` of each.

Reference: ``ctrlrun.analysis.disk_margins.disk_margins`` one loop at a time (its own
per-loop grid clustered at light modes, bounded Brent on six peaks, the winner's
frequency polished on the slope of ln|S − T| by Brent's root finder), which the batch
must reproduce to 1e-12 another way (the stationary points of |S − T|² as polynomial
roots in u = 4·sin²(ωh/2), refined by secant steps on the same slope).
Loops: PIDs on mass-spring-dampers, PIs on a lag with a fractional dead time, PIDs on
a lightly damped, an integrating and a third-order plant, a P on an integrator (the
peak at π/h), three sample times; a loop with
whole samples of dead time is left to ``disk_margins`` (None).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctrlrun.analysis.batch_disk_margins import batched_disk_margins
from ctrlrun.analysis.disk_margins import DISK_MARGINS, disk_margins
from ctrlrun.analysis.frequency import (
    Loop,
    _balanced_abs,
    _num_den_slopes,
    balanced_log_slope,
    balanced_sensitivity_peak,
)
from tests.analysis.test_batch_margins import loop_of, msd_loops, other_loops, pid


def varied_loops() -> list:
    """About twenty stable sampled loops of several structures and sample times."""
    integrating = {"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0, 0.0]}
    third = {"kind": "transfer_function", "num": [6.0], "den": [1.0, 6.0, 11.0, 6.0]}
    resonant = {"kind": "transfer_function", "num": [1.0], "den": [1.0, 0.4, 1.0]}
    integrator = {"kind": "transfer_function", "num": [1.0], "den": [1.0, 0.0]}
    extra = ([loop_of(integrating, pid(kp, 0.0, 0.3, 0.05)) for kp in (0.4, 1.0)]
             + [loop_of(third, pid(kp, 1.0, 0.5, 0.01)) for kp in (0.5, 2.0, 4.0)]
             + [loop_of(resonant, pid(0.5, 0.3, kd, 0.01)) for kd in (0.2, 0.4)]
             # L = K·h/(z − 1), Re L = −K·h/2 everywhere: the peak is at π/h.
             + [loop_of(integrator, {"kind": "pid", "kp": kp, "sample_time": 0.001})
                for kp in (1000.0, 1500.0)])
    return [loop for loop, stable in msd_loops(10) + other_loops() + extra if stable]


def assert_as_disk_margins(got, loop) -> None:
    expected = disk_margins(loop)
    for name in DISK_MARGINS:
        value = getattr(expected, name)
        if math.isinf(value):
            assert getattr(got, name) == value, name
        else:  # the same peak, its frequency the same slope root: rounding only
            assert getattr(got, name) == pytest.approx(value, rel=1e-12, abs=1e-12), name


def test_batched_disk_margins_equal_disk_margins_per_loop() -> None:
    loops = varied_loops()
    assert len(loops) >= 20
    got = batched_disk_margins(loops)
    assert all(disk is not None for disk in got)
    for disk, loop in zip(got, loops, strict=True):
        assert_as_disk_margins(disk, loop)
    # Peaks inside the axis (polished) and, for the pure integrators, at π/h.
    inner = [loop for loop in loops if disk_margins(loop).disk_margin_rad_s < math.pi / loop.dt]
    assert 0 < len(inner) < len(loops)


@pytest.mark.parametrize("kind", ["shifted", "in_z", "continuous_delay"])
def test_balanced_log_slope_equals_central_differences(kind) -> None:
    """The analytic slope of ln|S − T| against central differences of ln|S − T|/2
    (step 1e-5·ω: truncation and rounding near 1e-9 relative), away from the peak."""
    sampled = msd_loops(1)[0][0]
    loop = {"shifted": sampled, "in_z": Loop(sampled.num, sampled.den, sampled.dt),
            "continuous_delay": Loop([2.0, 1.0], [1.0, 0.6, 1.0, 0.0], delay=0.3)}[kind]
    balanced = _balanced_abs(loop)
    for omega in (0.3, 2.0, 7.0):
        step = 1e-5 * omega
        difference = (math.log(balanced(np.array([omega + step]))[0])
                      - math.log(balanced(np.array([omega - step]))[0])) / (2 * step)
        slope = balanced_log_slope(*_num_den_slopes(loop, np.array([omega])))[0]
        assert slope == pytest.approx(difference, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize(("k", "a"), [(4.0, 1.5), (0.3, 0.2), (50.0, 3.0)])
def test_polished_peak_frequency_equals_closed_form(k, a) -> None:
    """L = k/(s(s + a)): |S − T|² = ((ω² + k)² + a²ω²)/((k − ω²)² + a²ω²) peaks at
    ω = √k with |S − T|/2 = ½·√(1 + 4k/a²) (d/dω² of ω²/den ∝ k² − ω⁴). Polished to
    1e-13; Brent on values alone is about 1e-9 off."""
    value, omega = balanced_sensitivity_peak(Loop([k], [1.0, a, 0.0]))
    assert omega == pytest.approx(math.sqrt(k), rel=1e-13)
    assert value == pytest.approx(0.5 * math.sqrt(1.0 + 4.0 * k / a**2), rel=1e-14)


def test_batched_disk_margins_leave_whole_sample_delay_to_disk_margins() -> None:
    """Dead time of whole samples (z^-N, exact phase) is not batched: None."""
    delayed, _ = loop_of({"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0],
                          "delay": 0.005}, {"kind": "pid", "kp": 1.0, "ki": 1.0,
                                            "sample_time": 0.001})
    plain, _ = msd_loops(1)[0]
    got = batched_disk_margins([delayed, plain])
    assert got[0] is None and delayed.delay > 0
    assert_as_disk_margins(got[1], plain)
