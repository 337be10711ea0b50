"""The sweep fast path: one batched rollout, each variant's metrics and checks as run's.

Reference: ``pipeline.run`` of the same experiment, variant by variant (the per-variant
path the fast path replaces): metrics keys and values to 1e-12, check verdicts and
values, a diverged variant's exit code 3 and message. The margins also against
python-control's ``stability_margins`` of the sampled loop built independently.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from ctrlrun import batched
from ctrlrun.batched import batched_outcomes
from ctrlrun.pipeline import run
from ctrlrun.result import VariantOutcome
from ctrlrun.sim import native
from ctrlrun.sim.batch_rollout import BatchOutputs
from tests.conftest import make_experiment

CHECKS = [{"metric": "overshoot_percent", "max": 25}, {"metric": "settling_time", "max": 1.5},
          {"metric": "closed_loop_stable"}, {"metric": "phase_margin_deg", "min": 40},
          {"metric": "gain_margin_db", "min": 6}]


def variant(m: float, b: float, k: float, kp: float, ki: float, kd: float,
            limits: list[float] | None = None, **extra):
    """The seed PID on the mass-spring-damper, 2 s at 1 kHz, a load step at 1 s."""
    controller = {"kind": "pid", "kp": kp, "ki": ki, "kd": kd, "anti_windup": "clamping",
                  "derivative": {"on": "measurement", "filter_time_constant": 0.01},
                  "sample_time": 0.001, **({"output_limits": limits} if limits else {})}
    return make_experiment(
        plant={"kind": "library", "model": "mass_spring_damper",
               "params": {"m": m, "b": b, "k": k}},
        controller=controller, reference=[{"kind": "step", "amplitude": 1.0, "at": 0.0}],
        disturbances=[{"kind": "step", "amplitude": 5.0, "at": 1.0, "enters": "input"}],
        **{"simulation": {"duration": 2.0, "dt": 0.001}, "checks": CHECKS, **extra})


def assert_as_run(outcome: VariantOutcome, experiment) -> None:
    """``outcome`` is what pipeline.run of ``experiment`` reports (1e-12: the same
    analysis, the rollout's arithmetic in another order)."""
    result = run(experiment)
    assert list(outcome.metrics) == list(result.metrics)
    for name, value in result.metrics.items():
        assert_same(outcome.metrics[name], value, name)
    assert [(c.metric, c.passed, c.note, c.min, c.max) for c in outcome.checks] == [
        (c.metric, c.passed, c.note, c.min, c.max) for c in result.checks]
    for got, expected in zip(outcome.checks, result.checks, strict=True):
        assert_same(got.value, expected.value, got.metric)
    assert outcome.exit_code == (0 if result.passed else 1)
    np.testing.assert_allclose(outcome.y, result.timeseries["y"], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(outcome.t, result.timeseries.t)


def assert_same(got: float | bool | None, expected: float | bool | None, name: str) -> None:
    """Equal to 1e-12; None, infinities and verdicts exactly."""
    if expected is None or isinstance(expected, bool) or math.isinf(expected):
        assert got == expected, name
    else:
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-12), name


def test_batched_saturating_pid_equals_run() -> None:
    """Plant and gain changes under a saturating PID with conditional integration."""
    rng = np.random.default_rng(7)
    experiments = [variant(*(rng.uniform(0.8, 1.2, 3) * [1.0, 0.5, 2.0]),
                           *(rng.uniform(0.7, 1.3, 3) * [15.0, 8.0, 3.0]), limits=[-12, 12])
                   for _ in range(10)]
    outcomes = batched_outcomes(experiments, indices=range(100, 110))
    assert outcomes is not None
    assert [o.index for o in outcomes] == list(range(100, 110))
    saturated = [o.metrics["max_abs_control"] == pytest.approx(12.0) for o in outcomes]
    assert 0 < sum(saturated) < 10  # the limit reached by some variants, not all
    for outcome, experiment in zip(outcomes, experiments, strict=True):
        assert_as_run(outcome, experiment)


def test_batched_diverging_variant_reported_others_unaffected() -> None:
    """A negative proportional gain destabilises one variant: exit 3, run's message."""
    gains = [(15.0, 8.0, 3.0), (30.0, 10.0, 4.0), (-40.0, 8.0, 3.0), (10.0, 2.0, 1.0),
             (5.0, 0.0, 2.0), (20.0, 20.0, 6.0), (12.0, 5.0, 0.0), (8.0, 8.0, 3.0),
             (25.0, 1.0, 5.0), (15.0, 8.0, 2.0)]
    experiments = [variant(1.0 + 0.05 * i, 0.5, 2.0 - 0.1 * i, *g,
                           simulation={"duration": 2.0, "dt": 0.001, "divergence_limit": 1e3})
                   for i, g in enumerate(gains)]
    outcomes = batched_outcomes(experiments)
    assert outcomes is not None
    diverged = outcomes[2]
    with pytest.raises(Exception) as raised:
        run(experiments[2])
    assert (diverged.exit_code, diverged.error) == (3, str(raised.value))
    assert "confirmed by analysis" in diverged.error
    assert diverged.metrics == {} and diverged.y is None
    for i in (0, 1, 3, 4, 5, 6, 7, 8, 9):
        assert_as_run(outcomes[i], experiments[i])


def test_batched_flagged_variant_that_ran_through_equals_run(monkeypatch) -> None:
    """A variant the rollout flags but whose run does not diverge (the flag is a superset)
    gets its own run's rows: here every variant flagged, its rows NaN, as run's."""
    def flag_all(*args, **kwargs) -> BatchOutputs:
        found = rollout_outputs(*args, **kwargs)
        nan = np.full_like(found.y, np.nan)
        return BatchOutputs(nan, nan.copy(), nan.copy(), np.ones_like(found.flagged))

    rollout_outputs = batched.rollout_outputs
    monkeypatch.setattr(batched, "rollout_outputs", flag_all)
    experiments = [variant(1.0 + 0.1 * i, 0.5, 2.0, 15.0, 8.0, 3.0, limits=[-12, 12])
                   for i in range(3)]
    for outcome, experiment in zip(batched_outcomes(experiments), experiments, strict=True):
        assert_as_run(outcome, experiment)


@pytest.mark.skipif(native.find_compiler()[0] is None, reason="no C compiler here")
def test_batched_compiled_c_equals_run(tmp_path, monkeypatch) -> None:
    """``simulation.backend: c``: every variant through one compiled loop, as run's."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    experiments = [variant(1.0 + 0.1 * i, 0.5, 2.0, 15.0 - i, 8.0, 3.0, limits=[-12, 12],
                           simulation={"duration": 2.0, "dt": 0.001, "backend": "c"})
                   for i in range(4)]
    outcomes = batched_outcomes(experiments)
    assert len(list((tmp_path / "c").glob("*.so"))) == 1
    for outcome, experiment in zip(outcomes, experiments, strict=True):
        assert_as_run(outcome, experiment)


@pytest.mark.filterwarnings("ignore:stability_margins")
def test_batched_margins_match_python_control() -> None:
    """Independent reference: python-control's margins of c2d(G, zoh)·C(z), written out."""
    m, b, k, kp, ki, kd, tf, h = 1.1, 0.45, 2.2, 15.0, 8.0, 3.0, 0.01, 0.001
    outcome = batched_outcomes([variant(m, b, k, kp, ki, kd, limits=[-20, 20])])[0]
    plant = control.sample_system(control.tf([1.0], [m, b, k]), h, method="zoh")
    z = control.tf([1.0, 0.0], [1.0], h)
    # Forward-Euler integral, backward-difference derivative filtered with Tf (as pid.py).
    controller = kp + ki * h / (z - 1) + kd * (z - 1) / ((tf + h) * z - tf)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(controller * plant)
    assert outcome.metrics["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)
    assert outcome.metrics["gain_margin"] == pytest.approx(gm, rel=1e-6)
    assert outcome.metrics["gain_crossover_rad_s"] == pytest.approx(wgc, rel=1e-6)
    assert outcome.metrics["phase_crossover_rad_s"] == pytest.approx(wpc, rel=1e-6)


@pytest.mark.parametrize("other", [
    {"plant": {"kind": "nonlinear", "states": {"x": 0.0, "v": 0.0}, "inputs": ["u"],
               "equations": {"x": "v", "v": "u - 0.5*v - 2*x - x^3"}, "outputs": {"y": "x"}}},
    {"controller": {"kind": "mpc", "Q": [1.0, 0.0], "R": [0.1], "horizon": 10,
                    "sample_time": 0.001}},
    {"controller": {"kind": "pid", "kp": 15, "ki": 8, "kd": 3, "sample_time": 0.001,
                    "output_limits": [-5, 5]}},
    {"checks": [{"metric": "routh_stable"}]},
], ids=["nonlinear_plant", "mpc", "other_structure", "routh_check"])
def test_batched_takes_each_variant_on_its_own(other) -> None:
    """None for what the per-variant path runs (a nonlinear plant, an MPC, a check the
    fast path does not compute), beside a variant it takes, which gets what it gets
    alone; a second loop structure in the same call is batched apart, each as run."""
    base = variant(1.0, 0.5, 2.0, 15.0, 8.0, 3.0)
    data = base.model_dump(mode="json", exclude_none=True)
    data.update(other)
    changed = make_experiment(**{k: v for k, v in data.items() if k != "version"})
    together, alone = batched_outcomes([base, changed]), batched_outcomes([base])[0]
    assert together[0].metrics == alone.metrics and np.array_equal(together[0].y, alone.y)
    assert_as_run(together[0], base)
    if "output_limits" in other.get("controller", {}):
        assert_as_run(together[1], changed)
    else:
        assert together[1] is None


def test_batched_record_does_not_depend_on_the_company() -> None:
    """A sweep cut into other chunks (serial against a pool) must record the same bytes:
    a variant with b = 0 changes the plant's nonzero pattern (another loop structure) and
    a variant beside it gets exactly what it gets alone (before, the whole call fell back
    to the per-variant path, whose margins differ in the last digits)."""
    experiments = [variant(1.0, b, 2.0, 15.0, 8.0, 3.0) for b in (0.0, 0.3, 0.6)]
    together = batched_outcomes(experiments)
    for i, outcome in enumerate(together):
        alone = batched_outcomes([experiments[i]])[0]
        assert outcome.metrics == alone.metrics and np.array_equal(outcome.y, alone.y)
        assert_as_run(outcome, experiments[i])
