"""Sliding mode (``kind: sliding_mode``) on the seed's x'' = −x³ + u + 1.5·sin(3t): the
reaching time against the closed-form reaching phase and the reaching-condition bound,
the boundary layer kept, and chattering (sign) against the boundary layer (sat)."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from typer.testing import CliRunner

from ctrlrun.cli import app
from ctrlrun.errors import SpecError
from ctrlrun.pipeline import run
from ctrlrun.spec import load, loads

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"
LAMBDA, PHI, D_SUP, X_D = 5.0, 0.1, 1.5, 2.0   # the seed's numbers
S0 = LAMBDA * (0.0 - X_D)                       # s(0) = ẋ(0) + λ·(x(0) − x_d) = −10


def reaching_phase_end(eta: float) -> float:
    """When s(t) = s0 + η·t + ∫ 1.5·sin(3τ) dτ reaches −φ: the exact reaching phase with
    the model exact (ṡ = −η·sign(s) + d while |s| > φ), solved by Brent's method."""
    return brentq(lambda t: S0 + eta * t + 0.5 * (1.0 - math.cos(3.0 * t)) + PHI, 0.0, 60.0)


@pytest.mark.parametrize(("name", "eta"), [("smc_seed_sat.yaml", 2.0),
                                           ("smc_seed_sign.yaml", 2.0),
                                           ("smc_large_eta.yaml", 5.0)])
def test_sliding_mode_reaches_the_layer_within_the_bound_and_stays(name, eta):
    result = run(load(EXPERIMENTS / name))
    ts = result.timeseries
    bound = (abs(S0) - PHI) / (eta - D_SUP)   # the reaching condition's bound
    reached = result.metrics["reaching_time"]
    assert reached <= bound
    assert reached == pytest.approx(reaching_phase_end(eta), abs=0.01)
    assert np.all(np.abs(ts["s"][ts.t >= reached]) <= PHI)
    argument = result.analysis["stability_argument"]
    assert argument["reaching_time_bound"] == pytest.approx(bound, rel=1e-6)
    assert argument["disturbance_bound"] == pytest.approx(D_SUP, rel=1e-6)
    assert argument["reaching_condition_holds"] is True
    np.testing.assert_allclose(ts["s"], ts["x_dot"] + LAMBDA * (ts["x"] - X_D), atol=1e-9)


def test_sliding_mode_sat_keeps_s_within_phi_times_sup_d_over_eta():
    # Inside the layer ṡ = −(η/φ)·s + d: |s| settles within φ·sup|d|/η (Slotine & Li 7.2).
    result = run(load(EXPERIMENTS / "smc_seed_sat.yaml"))
    ts = result.timeseries
    late = ts.t >= result.metrics["reaching_time"] + 0.5
    assert np.max(np.abs(ts["s"][late])) <= 1.02 * PHI * D_SUP / 2.0


def test_sliding_mode_sat_chatters_at_least_ten_times_less_than_sign():
    sat = run(load(EXPERIMENTS / "smc_seed_sat.yaml")).metrics["control_total_variation"]
    sign = run(load(EXPERIMENTS / "smc_seed_sign.yaml")).metrics["control_total_variation"]
    assert sign >= 10 * sat
    # Reference for sign: u jumps by 2η = 4 about every sample once on the surface
    # (5.3 s of 1 kHz samples): ~2·10⁴; the count here is that order.
    assert 5e3 < sign < 3e4


def test_sliding_mode_control_total_variation_is_the_sum_of_input_steps():
    result = run(load(EXPERIMENTS / "smc_seed_sat.yaml", overrides=["simulation.duration=1"]))
    u = result.timeseries["u"]
    assert result.metrics["control_total_variation"] == pytest.approx(
        sum(abs(b - a) for a, b in itertools.pairwise(u)), rel=1e-12)


def test_sliding_mode_run_and_analyze_state_the_reaching_condition_not_margins(tmp_path):
    result = run(load(EXPERIMENTS / "smc_seed_sat.yaml", overrides=["simulation.duration=1"]))
    assert "closed_loop" not in result.analysis and "linearization" not in result.analysis
    assert "η > sup|d̃|" in result.analysis["stability_argument"]["argument"]
    answer = CliRunner().invoke(app, ["analyze", str(EXPERIMENTS / "smc_seed_sat.yaml"),
                                      "--out", str(tmp_path / "a")])
    assert answer.exit_code == 0, answer.output
    assert "sliding_mode law is not linear" in answer.output
    assert "phase_margin" not in answer.output
    report = (tmp_path / "a" / "report.md").read_text(encoding="utf-8")
    assert "## Stability argument" in report and "reaching_time_bound" in report


_SMC = ("version: 1\nname: s\nplant: %s\n"
        "controller: {kind: sliding_mode, lambda: 5, eta: 2, model: {f: '%s'}}\n"
        "simulation: {duration: 1}\n")
_PLANT = ("{kind: nonlinear, states: {x: 0, x_dot: 0}, inputs: [u], "
          "equations: {x: x_dot, x_dot: '-x^3 + u'}, outputs: {y: x}}")


@pytest.mark.parametrize(("plant", "f", "field", "says"), [
    (_PLANT, "-x^3 + t", "controller.model.f", "a time-invariant model"),
    (_PLANT, "-y^3", "controller.model.f", "y"),
    ("{kind: transfer_function, num: [1], den: [1, 1, 1]}", "-x", "controller.kind",
     "named states x, x_dot first"),
    ("{kind: state_space, A: [[-1]], B: [[1]], C: [[1]]}", "-x", "controller.kind",
     "second order or more"),
])
def test_sliding_mode_spec_errors_name_the_field(plant, f, field, says):
    with pytest.raises(SpecError) as error:
        loads(_SMC % (plant, f))
    assert error.value.first.field == field
    assert says in str(error.value)


def test_sliding_mode_with_b_zero_at_the_start_says_the_law_is_undefined():
    # b(x) = x is 0 at x0 = 0, so u = (...)/b(x) is not defined at t = 0 (closed form):
    # the run stops there with that cause, not as an instability.
    from ctrlrun.errors import SimulationDivergedError
    from ctrlrun.pipeline import run
    from ctrlrun.spec import loads

    text = """
version: 1
name: smc-b-zero
plant:
  kind: nonlinear
  states: {x: 0, x_dot: 0}
  inputs: [u]
  equations: {x: x_dot, x_dot: "-x^3 + x*u"}
  outputs: {y: x}
controller: {kind: sliding_mode, lambda: 5, eta: 2, model: {f: "-x^3", b: "x"}, sample_time: 0.01}
reference: [{kind: step, amplitude: 2}]
simulation: {duration: 1, dt: 0.01}
"""
    with pytest.raises(SimulationDivergedError) as error:
        run(loads(text))
    assert error.value.t == 0.0
    assert "the controller's output u became non-finite" in str(error.value)
    assert "control law is undefined" in str(error.value)
