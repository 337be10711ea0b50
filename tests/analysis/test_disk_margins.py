"""Symmetric disk margins (skew 0) of the loop as it runs.

References: python-control 0.10.2's ``disk_margins`` (SISO: 1/|S − T|/2 on a given
frequency grid, no slycot needed) on the same sampled loop, written as a rational
L(z) with its whole-sample dead time as z^N in the denominator, independent of
ctrlrun's peak search; and closed forms (Seiler, Packard & Gahinet, "An Introduction
to Disk Margins", IEEE CSM 2020: α = 1/sup|S − T|/2, gain (2 ± α)/(2 ∓ α), phase
2·atan(α/2)).
"""

import math

import control
import numpy as np
import pytest

import ctrlrun
from ctrlrun.analysis.disk_margins import disk_margins
from ctrlrun.analysis.frequency import Loop
from ctrlrun.analysis.input_loop import input_loop, input_loop_json
from ctrlrun.analysis.sampled_loop import sampled_loop_model
from ctrlrun.analyze import analyze_inputs
from ctrlrun.compile import compile_experiment
from ctrlrun.controllers.state_feedback import state_feedback_controller
from ctrlrun.plants.linear import from_transfer_function
from ctrlrun.spec.controllers import Lqr

# (plant num, plant den, delay s, kp, ki, kd, sample time s): one with whole-sample
# dead time, one with a fractional one, a lightly damped one, an integrating one.
LOOPS = [
    ([1.0], [5.0, 1.0], 0.5, 1.2, 0.2, 0.0, 0.1),
    ([1.0], [5.0, 1.0], 0.5, 1.2, 0.2, 0.0, 0.3),
    ([1.0], [1.0, 0.4, 1.0], 0.0, 0.5, 0.3, 0.4, 0.01),
    ([1.0], [1.0, 1.0, 0.0], 0.0, 0.4, 0.0, 0.3, 0.05),
]


def _experiment(tmp_path, num, den, delay, kp, ki, kd, h):
    path = tmp_path / "exp.yaml"
    path.write_text(f"""
version: 1
name: disk
plant: {{kind: transfer_function, num: {num}, den: {den}, delay: {delay}}}
controller:
  kind: pid
  kp: {kp}
  ki: {ki}
  kd: {kd}
  derivative: {{on: measurement, filter_time_constant: 0.05}}
  sample_time: {h}
reference: [{{kind: step, amplitude: 1.0, at: 0.0}}]
simulation: {{duration: 2.0, dt: {h}}}
checks: [{{metric: disk_margin, min: 0.1}}]
""", encoding="utf-8")
    return ctrlrun.load(path)


@pytest.mark.parametrize("case", LOOPS, ids=["whole_delay", "fractional_delay", "resonant",
                                             "integrating"])
def test_sampled_disk_margin_equals_python_control(tmp_path, case):
    *_, h = case
    experiment = _experiment(tmp_path, *case)
    pipeline = compile_experiment(experiment)
    loop = sampled_loop_model(pipeline.plant, pipeline.controller).loop
    ours = disk_margins(loop)
    steps = round(loop.delay / loop.dt)
    reference = control.tf(loop.num, np.polymul(loop.den, np.eye(1, steps + 1)[0]), h)
    nyquist = math.pi / h
    grid = np.unique(np.concatenate([np.geomspace(1e-5 * nyquist, nyquist, 4000),
                                     np.linspace(0.0, nyquist, 4000)[1:]]))
    dm, dgm, dpm = control.disk_margins(reference, grid)
    # Ours is the refined supremum: at least as bad as any grid point, and within the
    # grid's resolution of the worst one.
    assert ours.disk_margin <= dm * (1 + 1e-9)
    assert ours.disk_margin == pytest.approx(dm, rel=1e-4)
    assert ours.disk_gain_margin_db == pytest.approx(dgm, rel=1e-3)
    assert ours.disk_phase_margin_deg == pytest.approx(dpm, rel=1e-3)
    # At the frequency we report, python-control gives our α (to 1e-6: its coefficients
    # in z lose digits to the poles crowding z = 1, ours are in z − 1).
    at = min(ours.disk_margin_rad_s, nyquist)
    assert control.disk_margins(reference, np.array([at]))[0] == pytest.approx(
        ours.disk_margin, rel=1e-6)
    # The run reports the same numbers, and checks them.
    result = ctrlrun.run(experiment)
    assert result.metrics["disk_margin"] == pytest.approx(ours.disk_margin, rel=1e-12)
    assert result.metrics["disk_margin_rad_s"] == pytest.approx(ours.disk_margin_rad_s)
    assert [c.passed for c in result.checks if c.metric == "disk_margin"] == [
        ours.disk_margin >= 0.1]


def test_integrator_closed_form():
    """L = k/s: |1 − L|/|1 + L| = |jω − k|/|jω + k| = 1 at every ω, so α = 2, the gain
    margin is infinite and the phase margin 2·atan(1) = 90° (continuous, textbook)."""
    result = disk_margins(Loop([3.0], [1.0, 0.0]))
    assert result.disk_margin == pytest.approx(2.0, rel=1e-12)
    assert math.isinf(result.disk_gain_margin_db)
    assert result.disk_phase_margin_deg == pytest.approx(90.0, rel=1e-12)


@pytest.mark.parametrize("loop", [Loop([0.5], [1.0, 0.0], dt=1.0), Loop([0.5], [1.0], delay=1.0)],
                         ids=["discrete_a_over_z", "continuous_dead_time"])
def test_gain_with_delay_closed_form(loop):
    """L = a/z (discrete) or a·e^{−s} (continuous), a = 1/2: |1 − L|/|1 + L| is largest
    where L = −a, (1 + a)/(1 − a) = 3, so α = 2/3, the disk's gain margin is the
    classical one, 20·log10(1/a) = 6.02 dB, and its phase margin 2·atan(1/3) = 36.87°."""
    result = disk_margins(loop)
    assert result.disk_margin == pytest.approx(2.0 / 3.0, rel=1e-9)
    assert result.disk_gain_margin_db == pytest.approx(20 * math.log10(2.0), rel=1e-9)
    assert result.disk_phase_margin_deg == pytest.approx(math.degrees(2 * math.atan(1 / 3)),
                                                          rel=1e-9)
    # where L = −a: ω = π (the Nyquist frequency, or the first of the dead time's)
    assert result.disk_margin_rad_s == pytest.approx(math.pi, rel=1e-6)


def test_unstable_loop_reports_no_disk_margin():
    """G = 1/(s − 2) under unity feedback: closed-loop pole at s = 1, no margin."""
    _, document, _ = analyze_inputs(tf=("1", "1 -2"))
    assert document["stable"] is False
    assert all(document["margins"][key] is None for key in (
        "disk_margin", "disk_gain_margin_db", "disk_phase_margin_deg", "disk_margin_rad_s"))
    assert any("closed loop unstable" in note for note in document["notes"])


def test_input_loop_disk_margins_equal_python_control():
    """LQR on 1/(s² + s + 1), broken at the plant input: the continuous K(sI − A)⁻¹B and
    the sampled loop, each against python-control's disk_margins on a dense grid."""
    plant = from_transfer_function([1.0], [1.0, 1.0, 1.0])
    controller = state_feedback_controller(Lqr(kind="lqr", Q=[1.0, 1.0], R=[0.1]), plant, 0.05)
    document = input_loop_json(plant, controller, True)
    design = controller.design
    A, B = design.design_pair
    grid = np.geomspace(1e-4, 1e4, 20_000)
    continuous = control.disk_margins(control.ss(A, B, design.K, 0), grid)[0]
    assert document["continuous"]["margins"]["disk_margin"] == pytest.approx(continuous,
                                                                            rel=1e-4)
    loop = input_loop(plant, controller)
    sampled = control.tf(loop.num, loop.den, loop.dt)
    nyquist = math.pi / loop.dt
    dense = np.unique(np.concatenate([np.geomspace(1e-5 * nyquist, nyquist, 4000),
                                      np.linspace(0.0, nyquist, 4000)[1:]]))
    assert document["margins"]["disk_margin"] == pytest.approx(
        control.disk_margins(sampled, dense)[0], rel=1e-4)
