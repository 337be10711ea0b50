"""batched_output_metrics: output_metrics of each run, all variants at once.

The per-variant ``output_metrics`` is the reference (bitwise: the batched code does the
same floating-point operations); the closed-form second-order step is an independent one.
"""

import copy
import math

import numpy as np
import pytest
from pydantic import TypeAdapter

from ctrlrun.analysis.batch_response import _integrals_and_effort, batched_output_metrics
from ctrlrun.analysis.response import output_metrics
from ctrlrun.compile import compile_experiment
from ctrlrun.sim.batch_rollout import simulate_batch
from ctrlrun.spec import Experiment, load
from ctrlrun.spec.signals import Disturbance, Step
from ctrlrun.spec.trajectory import Trajectory

H = 0.001
T = np.arange(5001) * H
STEP = [Step(kind="step", amplitude=1.0, at=0.0)]
LOAD = [TypeAdapter(Disturbance).validate_python({"kind": "step", "amplitude": 5.0, "at": 4.0})]


def _second_order(zeta, wn, t=T, at=0.0):
    """Closed-form unit step response of wn²/(s² + 2ζ wn s + wn²) (ζ < 1) from ``at``."""
    s = np.clip(t - at, 0.0, None)
    wd = wn * math.sqrt(1.0 - zeta**2)
    return 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta * wn / wd * np.sin(wd * s))


def _assert_as_output_metrics(t, r, y, u, reference, disturbances, stable, y_before=None):
    """Every variant's batched metrics equal output_metrics of it alone, bitwise."""
    batched = batched_output_metrics(t, r, y, u, reference, disturbances,
                                     closed_loop_stable=stable, y_before_sample=y_before)
    rows = np.broadcast_to(r, y.shape)
    assert len(batched) == y.shape[0]
    for i, got in enumerate(batched):
        want = output_metrics(t, rows[i][None], y[i][None], u[i][None], reference,
                              disturbances, closed_loop_stable=stable[i],
                              y_before_sample=None if y_before is None else y_before[i][None])
        assert list(got.values) == list(want.values), i
        assert got.values == want.values, i
        assert all(type(got.values[k]) is type(want.values[k]) for k in want.values), i
        assert got.settling_band == want.settling_band, i
        assert got.notes == want.notes, i
    return batched


@pytest.fixture(scope="module")
def monte_carlo():
    """100 variants of the seed PID loop (m, b, k uniform ±20 %), rolled out at once."""
    base = load("experiments/pid_mass_spring_damper.yaml").model_dump(mode="json",
                                                                       exclude_none=True)
    base["simulation"].update(duration=5.0)
    pipelines = []
    for m, b, k in [1.0, 0.5, 2.0] * np.random.default_rng(0).uniform(0.8, 1.2, (100, 3)):
        data = copy.deepcopy(base)
        data["plant"]["params"] = {"m": m, "b": b, "k": k}
        pipelines.append(compile_experiment(Experiment.model_validate(data)))
    runs = simulate_batch([p.sampled_plant for p in pipelines], [p.x0 for p in pipelines],
                          [p.controller for p in pipelines], [p.signals for p in pipelines])
    return pipelines[0], runs


def test_batched_output_metrics_equals_output_metrics_on_the_monte_carlo(monte_carlo):
    pipeline, runs = monte_carlo
    y = np.stack([run.y[0] for run in runs])
    batched = _assert_as_output_metrics(
        runs[0].t, pipeline.signals.r[0], y, np.stack([run.u[0] for run in runs]),
        pipeline.experiment.reference, pipeline.experiment.disturbances, [True] * len(runs),
        np.stack([run.y_before_sample[0] for run in runs]))
    assert all(m.values["settling_time"] is not None for m in batched)  # the usual branch


def test_batched_output_metrics_second_order_overshoot_and_peak_time_match_closed_form():
    # Reference: closed form of the underdamped second-order step: overshoot
    # 100·exp(−πζ/√(1 − ζ²)) at t_p = π/ω_d, final value 1. Sampled at 1 kHz, the peak
    # sample lies within half a sample h of t_p, below the true peak by at most
    # |y''|·(h/2)²/2 with |y''| ≤ ω_n²/√(1 − ζ²).
    # ζ·ω_n ≥ 3 so that y(10 s), the final value the metrics use, is 1 to 1e-12.
    zetas, wns = np.array([0.3, 0.4, 0.6, 0.8]), np.array([10.0, 8.0, 5.0, 4.0])
    t = np.arange(10001) * H
    y = np.stack([_second_order(z, w, t) for z, w in zip(zetas, wns, strict=True)])
    batched = _assert_as_output_metrics(t, np.ones_like(t), y, y, STEP, [], [True] * 4)
    for metrics, zeta, wn in zip(batched, zetas, wns, strict=True):
        wd = wn * math.sqrt(1 - zeta**2)
        overshoot = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
        sampling = 100 * wn**2 / math.sqrt(1 - zeta**2) * (H / 2) ** 2 / 2
        assert overshoot - sampling <= metrics.values["overshoot_percent"] <= overshoot + 1e-9
        assert metrics.values["peak_time"] == pytest.approx(math.pi / wd, abs=H / 2)
        assert metrics.values["steady_state_value"] == pytest.approx(1.0, abs=1e-6)


def test_batched_output_metrics_mixed_branches_each_as_alone():
    # One batch holding every branch: settled, unstable verdict, no verdict, a window
    # that has not converged by the load step, undershoot (a non-minimum-phase dip), a
    # constant response and one drifting by 4e-12 (step_info's "no step", the second
    # with a settling band), non-finite samples (per variant), a response falling to its
    # final value (negative step direction), ramps whose samples hit the 10 % and 90 %
    # levels exactly and whose peak is a plateau (its first sample).
    rng = np.random.default_rng(1)
    rows = [_second_order(z, w) for z, w in rng.uniform([0.3, 3.0], [0.9, 8.0], (6, 2))]
    rows += [_second_order(0.05, 1.0),                               # not converged at 4 s
             _second_order(0.7, 4.0) - 0.8 * T * np.exp(-5.0 * T),  # undershoot
             np.full_like(T, 0.25),                                  # constant
             1.0 + 1e-12 * T,                                        # drifts: no step
             np.where(T > 2.0, np.inf, _second_order(0.5, 4.0)),     # diverged in the window
             1.0 - 2.0 * _second_order(0.6, 5.0),                    # falls from 1 to −1
             np.minimum(np.arange(T.size), 1000) / 1000,             # samples on the levels
             np.minimum(np.arange(T.size), 500) / -500]              # and flat at its peak
    y = np.stack(rows)
    u = rng.normal(size=y.shape)
    stable = [True, False, None, True, None, True, True, True, True, None, None, True, True,
              None]
    batched = _assert_as_output_metrics(T, np.ones_like(T), y, u, STEP, LOAD, stable)
    assert batched[1].values["peak"] is None and batched[1].values["iae"] is not None
    assert batched[6].values["settling_time"] is None and batched[6].values["peak"] is not None
    assert batched[7].values["undershoot_percent"] > 0
    assert batched[8].settling_band is None and batched[9].settling_band is not None
    assert batched[9].values["rise_time"] is None and batched[9].values["steady_state_value"]


def test_batched_output_metrics_biproper_jump_reads_y_before_sample():
    # A direct feedthrough D: y jumps by D at the step sample, y_before_sample is 0 there;
    # the step is measured from 0 (the undershoot/overshoot use y_initial = 0).
    d = np.array([0.3, -0.2, 0.0])
    y = np.stack([_second_order(0.5, 4.0) * (1 - k) + k for k in d])
    y_before = y.copy()
    y_before[:, 0] = 0.0
    batched = _assert_as_output_metrics(T, np.ones_like(T), y, y, STEP, LOAD, [True] * 3,
                                        y_before)
    # Reference: the jump to −0.2 against a step from 0 to ≈1 (y(4 s) within 4e-4 of 1).
    assert batched[1].values["undershoot_percent"] == pytest.approx(20.0, rel=1e-3)


@pytest.mark.parametrize("before", [False, True], ids=["y-initial-from-y", "y-before-sample"])
@pytest.mark.parametrize("at", [0.0005, 1.0 + 1e-13, 2.0 - 1e-13, 1.2345],
                         ids=["between-samples", "just-after-a-sample", "just-before-a-sample",
                              "off-grid"])
def test_batched_output_metrics_step_off_the_grid(at, before):
    # step_info starts at the step instant: samples from it on, led by y interpolated
    # there when a window sample lies (to 1e-9) before it; y_initial interpolated too.
    y = np.stack([0.2 + _second_order(z, 5.0, at=at) for z in (0.3, 0.6, 0.9)])
    r = (at <= T).astype(float)
    _assert_as_output_metrics(T, r, y, y, [Step(kind="step", amplitude=1.0, at=at)], LOAD,
                              [True, None, True], np.roll(y, 1, axis=1) if before else None)


@pytest.mark.parametrize("reference", [[], [Step(kind="step", amplitude=0.0, at=1.0)],
                                       [Step(kind="step", amplitude=1.0, at=5.0)]],
                         ids=["no-reference", "zero-step", "step-at-the-end"])
def test_batched_output_metrics_without_a_step_window(reference):
    y = np.stack([_second_order(0.5, 4.0), _second_order(0.7, 3.0)])
    _assert_as_output_metrics(T, np.zeros_like(T), y, y, reference, LOAD, [True, False])


def test_batched_output_metrics_per_variant_reference_and_tracking_errors():
    # A trajectory reference: tracking_error_rms and _max per variant, each row its own r.
    trajectory = Trajectory(kind="trajectory", table=[[0.0, 0.0], [5.0, 1.0]])
    r = np.stack([T / 5.0, 0.9 * T / 5.0])
    y = r - 0.01 * np.sin(np.stack([T, 2 * T]))
    _assert_as_output_metrics(T, r, y, y, [trajectory], [], [True, None])


def test_batched_output_metrics_window_to_the_end_without_y_before_sample():
    # No disturbance: the window runs to the last sample (included); y_initial is y[0].
    y = np.stack([_second_order(z, 6.0) for z in (0.2, 0.5, 0.95)])
    _assert_as_output_metrics(T, np.ones_like(T), y, -y, STEP, [], [True, True, None])


def test_batched_output_metrics_refuses_mismatched_shapes():
    y = np.stack([_second_order(0.5, 4.0)] * 2)
    with pytest.raises(ValueError, match=r"expected \(variants, samples\) = \(3, 5001\)"):
        batched_output_metrics(T, np.ones_like(T), y, y, STEP, [], closed_loop_stable=[True] * 3)
    assert batched_output_metrics(T, np.ones_like(T), y[:0], y[:0], STEP, LOAD,
                                  closed_loop_stable=[]) == []


def test_integrals_and_effort_of_a_row_do_not_depend_on_the_other_rows():
    # A sweep's chunks differ by executor, so a row must get the same bits alone as among
    # 1000 (a BLAS gemv or a buffered einsum does not: their per-row sums change with the
    # number of rows, or past 8192 samples). 8193 samples, odd: rows at every alignment.
    # Reference for the values: np.trapezoid of each integrand, to rounding.
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 8193))
    r, y, u = np.ones(t.size), *rng.standard_normal((2, 1000, t.size))
    rows = np.broadcast_to(r, y.shape)
    start = float(t[100])
    together = _integrals_and_effort(t, rows, y, u, start)
    for i in (0, 1, 2, 3, 499, 998, 999):
        alone = _integrals_and_effort(t, rows[i][None], y[i][None], u[i][None], start)
        assert (together[0][i], together[1][i]) == (alone[0][0], alone[1][0]), i
    tw, e = t[100:], r[100:] - y[:, 100:]
    np.testing.assert_allclose(
        together[0], np.stack([np.trapezoid(np.abs(e), tw), np.trapezoid(e**2, tw),
                               np.trapezoid((tw - start) * np.abs(e), tw)], axis=1), rtol=1e-12)
    np.testing.assert_allclose(
        together[1], np.stack([np.abs(u).max(axis=1), np.trapezoid(u**2, t)], axis=1),
        rtol=1e-12)
