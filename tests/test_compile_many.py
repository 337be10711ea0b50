"""compile_experiments: many variants at once, each what compile_experiment builds.

Reference: ``compile_experiment`` of the same experiment, variant by variant — every
Pipeline field, arrays and floats bitwise, or the same CtrlrunError (type and message).
Independently: the sampled mass-spring-damper against SciPy's ``cont2discrete`` (ZOH) and
the signals against their closed form (unit step from 0 s, 5 N load from 0.2 s).
"""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete

from ctrlrun.compile import Pipeline, compile_experiment, compile_experiments, simulate_pipeline
from ctrlrun.errors import CtrlrunError, NumericalRangeError, UncontrollableError
from ctrlrun.spec import load
from ctrlrun.spec.loader import loads
from ctrlrun.sweep import plan_variants
from tests.conftest import make_experiment

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def msd(m: float = 1.0, b: float = 0.5, k: float = 2.0, *, controller: dict | None = None,
        amplitude: float = 1.0, noise: list[dict] | None = None, plant: dict | None = None):
    """The seed PID (or ``controller``) on m x'' + b x' + k x = u, 0.5 s at 1 kHz."""
    pid = {"kind": "pid", "kp": 15.0, "ki": 8.0, "kd": 3.0, "anti_windup": "clamping",
           "derivative": {"on": "measurement", "filter_time_constant": 0.01},
           "output_limits": [-100.0, 100.0], "sample_time": 0.001}
    return make_experiment(
        plant=plant or {"kind": "library", "model": "mass_spring_damper",
                        "params": {"m": m, "b": b, "k": k}},
        controller=controller or pid,
        reference=[{"kind": "step", "amplitude": amplitude, "at": 0.0}],
        disturbances=[{"kind": "step", "amplitude": 5.0, "at": 0.2, "enters": "input"}],
        noise=noise or [], simulation={"duration": 0.5, "dt": 0.001})


def monte_carlo(count: int) -> list:
    """m, b, k each uniform within ±20 % of (1, 0.5, 2), seed 0: separate experiments."""
    rng = np.random.default_rng(0)
    return [msd(*row) for row in np.array([1.0, 0.5, 2.0]) * rng.uniform(0.8, 1.2, (count, 3))]


def assert_bitwise(got: object, expected: object, where: str) -> None:
    """Equal values: arrays and floats bit for bit, dataclasses field by field."""
    if isinstance(expected, np.ndarray):
        assert isinstance(got, np.ndarray), where
        assert (got.shape, got.dtype) == (expected.shape, expected.dtype), where
        assert got.tobytes() == expected.tobytes(), where
    elif isinstance(expected, float):
        assert isinstance(got, float), where
        assert struct.pack("d", got) == struct.pack("d", expected), where
    elif dataclasses.is_dataclass(expected) and not isinstance(expected, type):
        assert type(got) is type(expected), where
        for f in dataclasses.fields(expected):
            assert_bitwise(getattr(got, f.name), getattr(expected, f.name), f"{where}.{f.name}")
    elif isinstance(expected, tuple | list):
        assert type(got) is type(expected) and len(got) == len(expected), where
        for i, (a, b) in enumerate(zip(got, expected, strict=True)):
            assert_bitwise(a, b, f"{where}[{i}]")
    else:
        assert got == expected, where


def assert_as_compiled(got: list, experiments: list) -> None:
    """Each entry is compile_experiment's Pipeline of its experiment, or its error."""
    assert len(got) == len(experiments)
    for i, (entry, experiment) in enumerate(zip(got, experiments, strict=True)):
        try:
            expected = compile_experiment(experiment)
        except CtrlrunError as error:
            assert type(entry) is type(error) and str(entry) == str(error), i
            continue
        assert isinstance(entry, Pipeline), (i, entry)
        assert entry.experiment is experiment
        assert_bitwise(entry.plant, expected.plant, f"{i}.plant")
        assert_bitwise(entry.sampled_plant, expected.sampled_plant, f"{i}.sampled_plant")
        assert_bitwise(entry.controller, expected.controller, f"{i}.controller")
        assert_bitwise(entry.signals, expected.signals, f"{i}.signals")
        assert entry.nonlinear is None and expected.nonlinear is None


def test_compile_experiments_monte_carlo_equals_each_compile_and_scipy_zoh():
    experiments = monte_carlo(100)
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    # Shared: one signal set and one PID for the 100 plants.
    assert len({id(p.signals) for p in got}) == len({id(p.controller) for p in got}) == 1
    assert not got[0].signals.r.flags.writeable
    # Independent: SciPy's ZOH of the first plant, the step and load in closed form.
    m, b, k = (experiments[0].plant.params.m, experiments[0].plant.params.b,
               experiments[0].plant.params.k)
    Phi, Gamma, *_ = cont2discrete((np.array([[0, 1], [-k / m, -b / m]]), np.array([[0], [1 / m]]),
                                    np.eye(2), np.zeros((2, 1))), 0.001, method="zoh")
    np.testing.assert_allclose(got[0].sampled_plant.Phi, Phi, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(got[0].sampled_plant.Gamma0, Gamma, rtol=1e-12, atol=1e-18)
    t = got[0].signals.t
    assert t.size == 501
    np.testing.assert_array_equal(got[0].signals.r[0], np.ones(501))
    np.testing.assert_array_equal(got[0].signals.d_in[0], np.where(t >= 0.2 - 1e-9, 5.0, 0.0))


def test_compile_experiments_gain_sweep_builds_each_controller_on_one_plant():
    experiments = [msd(controller={"kind": "pid", "kp": kp, "ki": 2.0, "sample_time": 0.001})
                   for kp in (1.0, 4.0, 9.0, 4.0)]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert [p.controller.kp for p in got] == [1.0, 4.0, 9.0, 4.0]
    assert got[1].controller is got[3].controller
    assert len({id(p.plant) for p in got}) == len({id(p.sampled_plant) for p in got}) == 1


def test_compile_experiments_one_plant_at_two_steps_is_sampled_at_each():
    """The plant is built once; its ZOH is per simulation step (e^(A·h) of each h)."""
    experiments = [make_experiment(
        plant={"kind": "library", "model": "mass_spring_damper",
               "params": {"m": 1.0, "b": 0.5, "k": 2.0}},
        controller={"kind": "pid", "kp": 2.0, "sample_time": 0.002},
        simulation={"duration": 0.1, "dt": dt}) for dt in (0.001, 0.002)]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert got[0].plant is got[1].plant
    assert [p.sampled_plant.h for p in got] == [0.001, 0.002]


def test_compile_experiments_keeps_the_sign_of_a_zero_gain_apart():
    """0.0 == -0.0 in Python, yet b = -0.0 gives another PidController (bitwise)."""
    experiments = [msd(controller={"kind": "pid", "kp": 3.0, "setpoint_weight": {"b": b}})
                   for b in (0.0, -0.0)]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert struct.pack("d", got[1].controller.b) == struct.pack("d", -0.0)


def test_compile_experiments_reference_amplitude_sweep_samples_each_signal_set():
    experiments = [msd(amplitude=a) for a in (1.0, 2.5, 1.0)]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert [p.signals.r[0, -1] for p in got] == [1.0, 2.5, 1.0]
    assert got[0].signals is got[2].signals and got[0].signals is not got[1].signals


def test_compile_experiments_seeded_noise_is_shared_and_other_seeds_differ():
    def noisy(k: float, seed: int):
        return msd(k=k, noise=[{"kind": "gaussian", "std": 0.01, "seed": seed}])

    experiments = [noisy(2.0, 7), noisy(2.2, 7), noisy(2.4, 8)]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert got[0].signals is got[1].signals
    assert not np.array_equal(got[0].signals.noise, got[2].signals.noise)
    # The noise is the seeded generator's own draw (independent of ctrlrun's code).
    np.testing.assert_array_equal(got[2].signals.noise[0],
                                  0.01 * np.random.default_rng(8).standard_normal(501))


def test_compile_experiments_lqr_on_a_swept_plant_designs_per_plant():
    """The LQR reads the plant: a stiffer spring gives another K (not shared)."""
    lqr = {"kind": "lqr", "Q": [10.0, 1.0], "R": [0.1], "sample_time": 0.001}
    experiments = [msd(k=k, controller=lqr) for k in (1.0, 2.0, 4.0)]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    gains = [p.controller.feedback_state_space()[3] for p in got]
    assert not np.array_equal(gains[0], gains[1]) and not np.array_equal(gains[1], gains[2])


def test_compile_experiments_returns_each_invalid_variants_error_in_its_place():
    """e^(A·h) = e^1000 overflows (NumericalRangeError); an unstable mode the input does
    not reach makes the LQR design refuse the plant (UncontrollableError)."""
    overflowing = msd(plant={"kind": "state_space", "A": [[1e6]], "B": [[1.0]],
                             "C": [[1.0]], "D": [[0.0]]})
    unreachable = msd(plant={"kind": "state_space", "A": [[-1.0, 0.0], [0.0, 1.0]],
                             "B": [[1.0], [0.0]], "C": [[1.0, 1.0]], "D": [[0.0]]},
                      controller={"kind": "lqr", "Q": [1.0, 1.0], "R": [1.0],
                                  "sample_time": 0.001})
    experiments = [msd(), overflowing, msd(k=3.0), unreachable, overflowing]
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert [type(entry) for entry in got] == [Pipeline, NumericalRangeError, Pipeline,
                                              UncontrollableError, NumericalRangeError]
    assert got[1] is not got[4]  # each variant gets its own exception


def test_compile_experiments_shared_read_only_signals_simulate_as_compiled():
    experiments = monte_carlo(2)
    got = compile_experiments(experiments)
    for pipeline, experiment in zip(got, experiments, strict=True):
        expected = simulate_pipeline(compile_experiment(experiment), backend="python")
        trajectory = simulate_pipeline(pipeline, backend="python")
        np.testing.assert_array_equal(trajectory.y, expected.y)
        np.testing.assert_array_equal(trajectory.u, expected.u)


@pytest.mark.parametrize("name", ["nonlinear_pendulum_pid.yaml"])
def test_compile_experiments_nonlinear_plant_matches_compile(name):
    experiment = load(EXPERIMENTS / name)
    (got,) = compile_experiments([experiment])
    expected = compile_experiment(experiment)
    assert_bitwise(got.plant, expected.plant, "plant")
    assert_bitwise(got.controller, expected.controller, "controller")
    assert_bitwise(got.signals, expected.signals, "signals")
    assert type(got.sampled_plant) is type(expected.sampled_plant)
    assert got.sampled_plant.h == expected.sampled_plant.h
    assert got.nonlinear is not None


def test_compile_experiments_noisy_sweep_variants_share_all_but_their_noise():
    """A sweep seeds each variant's noise apart (plan_variants): the step and load arrays
    are sampled once, the noise per variant, each as compile_experiment gives it."""
    base = msd(noise=[{"kind": "gaussian", "std": 0.01, "seed": 3}])
    data = base.model_dump(mode="json", exclude_none=True)
    data["sweep"] = {"samples": 4, "seed": 0, "parameters": {"plant.params.k": {"relative": 0.2}}}
    experiments = [v.experiment for v in plan_variants(loads(json.dumps(data)))]  # JSON is YAML
    got = compile_experiments(experiments)
    assert_as_compiled(got, experiments)
    assert len({id(p.signals.r) for p in got}) == len({id(p.signals.d_in) for p in got}) == 1
    assert len({p.signals.noise.tobytes() for p in got}) == 4
