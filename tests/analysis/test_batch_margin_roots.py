"""Batched margins from polynomial roots in u = 4·sin²(ωh/2), against references.

References: ``margins`` and ``disk_margins`` one loop at a time (grid and Brent: another
way to the same crossings and peaks, to 1e-12) on the Monte Carlo of the sweep
benchmark and on constructed loops; python-control's ``stability_margins`` of the same
discrete transfer functions (its own root finder, good to ~1e-7 here); closed forms for
a Tustin integrator; the forms themselves against complex arithmetic on e^{jωh}.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from ctrlrun.analysis import batch_margins
from ctrlrun.analysis.batch_disk_margins import batched_disk_margins
from ctrlrun.analysis.batch_margins import loop_groups, reported_margins, unit_circle_forms
from ctrlrun.analysis.frequency import Loop, margins
from ctrlrun.analysis.sampled_loop import sampled_loop_model
from ctrlrun.compile import compile_experiment
from tests.analysis.test_batch_disk_margins import assert_as_disk_margins
from tests.analysis.test_batch_margins import assert_as_margins, loop_of, pid
from tests.conftest import make_experiment

H = 0.01


def monte_carlo_loops(count: int) -> list[Loop]:
    """The sweep benchmark's loops: the PID (15, 8, 3, Tf 0.01 s) at 1 kHz on
    mass-spring-dampers with m, b, k uniform ±20 % around (1, 0.5, 2); all stable."""
    rng = np.random.default_rng(0)
    loops = []
    for m, b, k in np.array([1.0, 0.5, 2.0]) * rng.uniform(0.8, 1.2, (count, 3)):
        pipeline = compile_experiment(make_experiment(
            plant={"kind": "library", "model": "mass_spring_damper",
                   "params": {"m": m, "b": b, "k": k}},
            controller={"kind": "pid", "kp": 15.0, "ki": 8.0, "kd": 3.0, "sample_time": 0.001,
                        "derivative": {"on": "measurement", "filter_time_constant": 0.01}},
            simulation={"duration": 0.1, "dt": 0.001}))
        loops.append(sampled_loop_model(pipeline.plant, pipeline.controller).loop)
    return loops


def discrete_loop(num: list[float], den: list[float], h: float = H) -> Loop:
    """A loop in z and again in x = z − 1 (coefficients of p(x + 1))."""
    shift = np.poly1d([1.0, 1.0])
    return Loop(num, den, h, shifted=(np.polyval(np.poly1d(num), shift).coeffs,
                                      np.polyval(np.poly1d(den), shift).coeffs))


def zoh_loop(system: control.TransferFunction) -> tuple[Loop, control.TransferFunction]:
    """The ZOH-sampled loop (h = 0.01 s) and python-control's discrete model of it."""
    sampled = control.c2d(system, H, "zoh")
    return discrete_loop(sampled.num[0][0], sampled.den[0][0]), sampled


def stable(loop: Loop) -> bool:
    """Closed-loop poles den + num inside the unit circle."""
    return bool(np.max(np.abs(np.roots(np.polyadd(loop.den, loop.num)))) < 1.0)


def test_monte_carlo_loops_equal_margins_and_disk_margins() -> None:
    """80 variants (``margins`` takes ~40 ms a loop; benchmarks/ runs the 1000)."""
    loops = monte_carlo_loops(80)
    got, disks = reported_margins(loops), batched_disk_margins(loops)
    assert all(values is not None for values in got) and all(d is not None for d in disks)
    for values, disk, loop in zip(got, disks, loops, strict=True):
        assert_as_margins(values, loop)
        assert_as_disk_margins(disk, loop)


def test_forms_equal_complex_arithmetic_on_the_unit_circle() -> None:
    """|n|², |d|², Re and Im(n·conj d)/sin(ωh) from the u-polynomials against n, d
    evaluated at x = e^{jωh} − 1 directly (numpy complex arithmetic)."""
    rng = np.random.default_rng(1)
    num, den = rng.normal(size=(3, 4)), rng.normal(size=(3, 6))
    forms = unit_circle_forms(num, den)
    theta = np.array([1e-3, 0.3, 1.7, 3.1])
    u = 4.0 * np.sin(theta / 2.0) ** 2
    for row in range(3):
        n = np.polyval(num[row], np.expm1(1j * theta))
        d = np.polyval(den[row], np.expm1(1j * theta))
        expected = {"nn": np.abs(n) ** 2, "dd": np.abs(d) ** 2, "re": (n * np.conj(d)).real,
                    "im": (n * np.conj(d)).imag / np.sin(theta)}
        for name, value in expected.items():
            got = np.polynomial.polynomial.polyval(u, forms[name][row])
            np.testing.assert_allclose(got, value, rtol=1e-11, atol=1e-13, err_msg=name)


def python_control_margins(system: control.TransferFunction) -> tuple[float, float]:
    """python-control's (GM, PM) choice: MATLAB's, closest to the boundary (its 'poly'
    method, falling back to a refined frequency response where it warns)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, *_ = control.stability_margins(system)
    return gm, pm


@pytest.mark.parametrize(("gain", "crossover"), [(5.0, "lower"), (20.0, "upper")])
def test_conditionally_stable_loop_two_phase_crossovers(gain: float, crossover: str) -> None:
    """L = K(s + 1)²/(s³(0.05s + 1)) sampled: two interior phase crossovers (stable
    between them); the gain margin is that nearest 0 dB, below 1 for K = 5 (gain
    reduction) and above 1 for K = 20."""
    s = control.tf("s")
    loop, sampled = zoh_loop(gain * (s + 1) ** 2 / (s**3 * (0.05 * s + 1)))
    assert stable(loop)
    reference = margins(loop)
    interior = [c for c in reference.all_phase_crossings if 0 < c.omega < math.pi / H]
    assert len(interior) == 2
    values = reported_margins([loop])[0]
    assert_as_margins(values, loop)
    assert_as_disk_margins(batched_disk_margins([loop])[0], loop)
    assert (values["gain_margin"] < 1.0) == (crossover == "lower")
    gm, pm = python_control_margins(sampled)
    assert values["gain_margin"] == pytest.approx(gm, rel=1e-6)
    assert values["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)


def test_lightly_damped_loop_three_gain_crossovers() -> None:
    """5/(s(s + 1)) times an antiresonance at 8 rad/s and a resonance at 10 rad/s (ζ =
    0.01): |L| rises above 1 again near the resonance (three gain crossovers); the
    phase margin is the one nearest 0°, the delay margin the least over all three."""
    s = control.tf("s")
    flexible = (s**2 / 64 + 0.0025 * s + 1) / (s**2 / 100 + 0.002 * s + 1)
    loop, sampled = zoh_loop(5.0 / (s * (s + 1)) * flexible)
    assert stable(loop)
    assert len(margins(loop).all_gain_crossings) == 3
    values = reported_margins([loop])[0]
    assert_as_margins(values, loop)
    assert_as_disk_margins(batched_disk_margins([loop])[0], loop)
    gm, pm = python_control_margins(sampled)
    assert values["gain_margin"] == pytest.approx(gm, rel=1e-6)
    assert values["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)


@pytest.mark.parametrize("gain", [2.0, 30.0])
def test_tustin_integrator_closed_form(gain: float) -> None:
    """L = K·h·(z + 1)/(2(z − 1)) = −j·K·h/(2·tan(ωh/2)): the phase is −90° everywhere,
    L(π/h) = 0, so no phase crossover (GM infinite); |L| = 1 at tan(ω_c·h/2) = K·h/2
    with PM = 90°, delay margin (π/2)/ω_c; |S| = 1/√(1 + |L|²) rises to 1 at π/h.
    |S − T|/2 = ½ at every ω (no isolated peak): the disk margin is left to
    ``disk_margins`` (None)."""
    loop = discrete_loop([gain * H / 2, gain * H / 2], [1.0, -1.0])
    assert stable(loop)
    values = reported_margins([loop])[0]
    assert_as_margins(values, loop)
    crossover = 2.0 * math.atan(gain * H / 2.0) / H
    assert values["gain_margin"] == math.inf and values["phase_crossover_rad_s"] is None
    assert values["phase_margin_deg"] == pytest.approx(90.0, rel=1e-13)
    assert values["gain_crossover_rad_s"] == pytest.approx(crossover, rel=1e-13)
    assert values["delay_margin_s"] == pytest.approx(math.pi / 2.0 / crossover, rel=1e-13)
    assert values["sensitivity_peak"] == pytest.approx(1.0, rel=1e-14)
    assert batched_disk_margins([loop])[0] is None


def test_loop_real_everywhere_is_left_to_margins() -> None:
    """L = 0.5 (a static gain): real at every frequency, no isolated crossing: None."""
    loop = discrete_loop([0.5], [1.0])
    assert loop_groups([loop]) and reported_margins([loop]) == [None]


def mixed_structure_loops() -> list[Loop]:
    """Stable loops of one polynomial size but of different structure batched together:
    PIDs on lags with a zero (no integrator), on integrating plants with a fractional
    dead time (a double integrator in the loop: u-polynomials with a factor u, and
    poles at z = 0 from the dead time: lower degree), h = 0.01 s and 0.05 s."""
    rng = np.random.default_rng(7)
    loops = []
    for h in (0.01, 0.05):
        for _ in range(12):
            lag = {"kind": "transfer_function", "num": [1.0, rng.uniform(0.5, 5)],
                   "den": [1.0, rng.uniform(1, 8), rng.uniform(1, 12), rng.uniform(0, 5)]}
            integrating = {"kind": "transfer_function", "num": [1.0],
                           "den": [1.0, rng.uniform(0.1, 3), 0.0],
                           "delay": float(rng.uniform(0.0, 0.9 * h))}
            for plant in (lag, integrating):
                loop, stable = loop_of(plant, pid(*(rng.uniform(0.1, 3, 3) * [3, 2, 0.5]), h))
                if stable:
                    loops.append(loop)
    return loops


def test_mixed_structures_in_one_group_equal_margins() -> None:
    loops = mixed_structure_loops()
    assert len(loops) >= 30 and len(loop_groups(loops)) == 2
    got, disks = reported_margins(loops), batched_disk_margins(loops)
    assert all(d is not None for d in disks)
    for values, disk, loop in zip(got, disks, loops, strict=True):
        assert_as_disk_margins(disk, loop)
        if values is None:  # left to margins: only the all but unstable (a sharp |S| peak)
            assert margins(loop).sensitivity_peak > 20.0
        else:
            assert_as_margins(values, loop)
    assert sum(values is None for values in got) <= 2


def test_sharp_sensitivity_peak_is_left_to_margins() -> None:
    """A lightly damped loop (ζ = 1e-4) whose |S| peak margins' bounded Brent pins to
    only 1.5e-12 (its √ε·ω stopping width against the curvature; the batch's root of
    the slope is 1.5e-12 higher) and an all but unstable one (Ms = 2/(2 − K·h) = 200
    at π/h, L = K·h/(z − 1)): both left to margins (None)."""
    s = control.tf("s")
    flexible = (s**2 / 64 + 2e-4 * s / 8 + 1) / (s**2 / 100 + 2e-4 * s / 10 + 1)
    light, _ = zoh_loop(5.0 / (s * (s + 1)) * flexible)
    near_unstable = discrete_loop([1.99], [1.0, -1.0])
    assert stable(light) and stable(near_unstable)
    assert margins(near_unstable).sensitivity_peak == pytest.approx(200.0, rel=1e-12)
    assert reported_margins([light, near_unstable]) == [None, None]


@pytest.mark.parametrize(("name", "value"), [("_SNUG", 0.0), ("_BRACKETS", (1e-17, 1e-6))])
def test_fallback_refinements_give_the_same_margins(monkeypatch, name, value) -> None:
    """The paths the Monte Carlo never takes, forced: Illinois steps on every bracket
    (no ±_SNUG check passes) and the wide bracket for every root (the narrow one is
    below rounding): still ``margins``' and ``disk_margins``' values."""
    monkeypatch.setattr(batch_margins, name, value)
    loops = monte_carlo_loops(6)
    got, disks = reported_margins(loops), batched_disk_margins(loops)
    for values, disk, loop in zip(got, disks, loops, strict=True):
        assert_as_margins(values, loop)
        assert_as_disk_margins(disk, loop)
