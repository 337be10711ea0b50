"""Gain-scheduled PID: interpolation, bumpless gain changes, the frozen-point table."""

import math
from pathlib import Path

import numpy as np
import pytest

from ctrlrun.controllers.gain_schedule import gain_schedule_controller, interpolate
from ctrlrun.controllers.pid import pid_controller
from ctrlrun.errors import SpecError
from ctrlrun.pipeline import run
from ctrlrun.sim.ops import NUMPY
from ctrlrun.spec import load, loads
from ctrlrun.spec.controllers import Pid
from ctrlrun.spec.gain_schedule import GainSchedule

EXAMPLE = (Path(__file__).resolve().parents[2]
           / "experiments/drone_altitude_gain_schedule.yaml")

_POINTS = [{"at": 0.0, "kp": 2.0, "ki": 1.0, "kd": 0.0},
           {"at": 1.0, "kp": 4.0, "ki": 3.0, "kd": 0.0}]


def _schedule(source: str, **settings) -> object:
    spec = GainSchedule(kind="gain_schedule", variable="reference", points=_POINTS, **settings)
    return gain_schedule_controller(spec, 0.01, source, 0.0)


def test_gain_schedule_interpolation_is_numpy_interp_with_held_ends():
    # Reference: numpy.interp, which holds the end values outside the table.
    at, values = (0.0, 1.0, 3.0), [2.0, 4.0, 1.0]
    for x in (-1.0, 0.0, 0.25, 1.0, 2.2, 3.0, 7.0):
        assert interpolate(at, values, x, NUMPY) == pytest.approx(np.interp(x, at, values),
                                                                  abs=1e-15)


def test_gain_schedule_frozen_law_is_the_pid_resolved_at_each_point():
    # Reference: the PID family resolved from a spec holding a point's gains. At a table
    # point every setting equals it; between points each setting (gains and the implied
    # tracking time Tt = Ti = kp/ki of a PI) is interpolated, as the docstring says.
    schedule = _schedule("reference")
    for at, (kp, ki) in ((0.0, (2.0, 1.0)), (1.0, (4.0, 3.0))):
        direct = pid_controller(Pid(kind="pid", kp=kp, ki=ki), 0.01)
        assert schedule.frozen(at) == direct
    middle = schedule.frozen(0.5)
    assert (middle.kp, middle.ki) == (3.0, 2.0)
    assert middle.tracking_time_constant == pytest.approx((2.0 + 4.0 / 3.0) / 2, rel=1e-15)


def test_gain_schedule_gain_change_does_not_move_the_output():
    # Bumpless transfer (Åström & Hägglund 2006, sec. 3.5): with the error held at e = 1
    # the reference (the scheduling variable) moves from 0 to 1, so kp goes 2 -> 4; u must
    # change by the integral increments only (ki·h·e per sample), never by Δkp·e = 2.
    controller = _schedule("reference")
    z = controller.initial_state(np.array([0.0]), np.array([-1.0]))
    outputs, integral = [], []
    for r in (0.0, 0.0, 1.0, 1.0):
        y = np.array([r - 1.0])                      # e = r − y = 1 throughout
        z_before = z
        z, u, terms = controller.step(z, np.array([r]), y, NUMPY)
        outputs.append(float(u[0]))
        integral.append(float(z_before[0]))
    steps = np.diff(outputs)
    ki_h = [1.0 * 0.01, 1.0 * 0.01, 3.0 * 0.01]      # ki·h of the sample before each step
    np.testing.assert_allclose(steps, ki_h, rtol=0, atol=1e-12)
    assert float(terms[3]) == 4.0                    # the new kp is in force


def test_gain_schedule_drone_keeps_margin_where_fixed_gains_lose_it():
    # The seed's case study: GM about 12 dB at sea level shrinking to about 3 dB at 10 km
    # with the sea-level gains; the schedule keeps GM > 8 dB at every point. Reference:
    # each fixed-gain row equals a plain PID run of the same plant linearised at that
    # altitude (the experiment moved to hover there), margins of the sampled loop.
    result = run(load(EXAMPLE))
    table = result.analysis["schedule"]["points"]
    assert [row["at"] for row in table] == [0.0, 3000.0, 6000.0, 10000.0]
    assert all(row["gain_margin_db"] > 8 for row in table)
    assert table[0]["fixed_gain_margin_db"] == pytest.approx(12.0, abs=0.1)
    assert table[-1]["fixed_gain_margin_db"] == pytest.approx(3.06, abs=0.1)
    assert result.metrics["schedule_min_gain_margin_db"] == pytest.approx(
        min(row["gain_margin_db"] for row in table), abs=0)
    for row in (table[1], table[-1]):
        z = row["at"]
        fixed = run(load(EXAMPLE, overrides=[
            f"plant.states.z={z}", f"plant.equilibrium.x.z={z}", "checks=[]",
            "controller={kind: pid, kp: 683, ki: 683, kd: 54.6, sample_time: 0.01, "
            "derivative: {on: measurement, filter_coefficient: 10}}",
            f"reference=[{{kind: step, amplitude: {z + 1}, at: 0}}]"]))
        assert row["fixed_gain_margin_db"] == pytest.approx(fixed.metrics["gain_margin_db"],
                                                            rel=1e-9)
        assert row["fixed_phase_margin_deg"] == pytest.approx(
            fixed.metrics["phase_margin_deg"], rel=1e-9)
    # The run is of the loop at 10 km on the gains scheduled there.
    assert result.metrics["gain_margin_db"] == pytest.approx(table[-1]["gain_margin_db"],
                                                             rel=1e-12)
    assert not [c for c in result.checks if not c.passed]


def test_gain_schedule_on_the_reference_tracks_with_the_gains_of_each_level():
    # A first-order plant 1/(s + 1) scheduled on the reference: after the step to r = 1
    # the integral action drives the error to zero (final-value theorem) and the recorded
    # gains are those of the table at r = 1.
    text = """
version: 1
name: scheduled-first-order
plant: {kind: transfer_function, num: [1], den: [1, 1]}
controller:
  kind: gain_schedule
  variable: reference
  points: [{at: 0, kp: 1, ki: 1}, {at: 1, kp: 3, ki: 2}]
  sample_time: 0.01
reference: [{kind: step, amplitude: 1, at: 0.5}]
simulation: {duration: 30, dt: 0.01}
"""
    result = run(loads(text))
    assert result.timeseries["kp"][-1] == 3.0 and result.timeseries["ki"][-1] == 2.0
    assert result.timeseries["kp"][0] == 1.0
    assert result.metrics["steady_state_error"] == pytest.approx(0.0, abs=1e-4)
    assert math.isfinite(result.metrics["gain_margin_db"])


@pytest.mark.parametrize(("old", "new", "field", "expected"), [
    ("variable: z", "variable: zz", "controller.variable", "did you mean 'z'"),
    ("variable: z", "variable: params.rho", "controller.variable", "params.rho0"),
    ("{at: 6000,", "{at: 100,", "controller.points[2].at", "increasing order"),
    ("sample_time: 0.01", "sample_time: 0.01\n  output_limits: [5, 1]",
     "controller.output_limits", "min < max"),
])
def test_gain_schedule_invalid_input_names_the_field_and_its_line(old, new, field, expected):
    text = EXAMPLE.read_text().replace(old, new, 1)
    with pytest.raises(SpecError) as error:
        loads(text, name="drone.yaml")
    issue = error.value.issues[0]
    assert issue.field == field and expected in issue.message, issue
    changed = text.split("\n").index(next(line for line in text.split("\n")
                                          if new.split("\n")[-1].strip() in line)) + 1
    assert (issue.file, issue.line) == ("drone.yaml", changed)
