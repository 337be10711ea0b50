"""batched_sampled_loops: each variant's sampled loop as the per-variant functions give it.

References: ``closed_loop_stability`` and ``sampled_loop_model`` (+ ``check_well_posed``)
of each variant alone (to 1e-12, same order); for one Monte Carlo variant, python-control
0.10's ZOH (``sample_system``) closed with the PID's C(z) written by hand as implemented
(forward-Euler integral, backward-difference filtered derivative), its feedback poles.
"""

import copy
import dataclasses
from pathlib import Path

import control
import numpy as np
import pytest

from ctrlrun.analysis.batch_loops import (
    batched_sampled_loops,
    convolve_many,
    poly_many,
    roots_many,
)
from ctrlrun.analysis.sampled_loop import sampled_loop_model
from ctrlrun.analysis.stability import closed_loop_stability
from ctrlrun.compile import compile_experiment
from ctrlrun.errors import NumericalRangeError
from ctrlrun.plants.linear import from_transfer_function
from ctrlrun.spec import Experiment, load

SEED = Path(__file__).resolve().parents[2] / "experiments" / "pid_mass_spring_damper.yaml"
BASE = load(SEED).model_dump(mode="json", exclude_none=True)
BASE["simulation"].update(duration=0.01)
BASE.pop("disturbances", None)
BASE["checks"] = []
BASE.pop("report", None)


def _loop(plant: dict | None = None, **controller: object):
    """(plant, controller) of the seed MSD experiment with ``plant`` and gains replaced."""
    data = copy.deepcopy(BASE)
    if plant is not None:
        data["plant"] = plant
    data["controller"].update(controller)
    pipeline = compile_experiment(Experiment.model_validate(data))
    return pipeline.plant, pipeline.controller


def _msd(m: float, b: float, k: float) -> dict:
    return {"kind": "library", "model": "mass_spring_damper", "params": {"m": m, "b": b, "k": k}}


def _monte_carlo(count: int) -> list[tuple]:
    """benchmarks/bench_batch.py's variants: m, b, k each uniform ±20 % (seed 0)."""
    rng = np.random.default_rng(0)
    rows = np.array([[1.0, 0.5, 2.0]]) * rng.uniform(0.8, 1.2, (count, 3))
    return [_loop(_msd(*row)) for row in rows]


def _close(got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape and got.dtype == want.dtype
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0)


def _assert_as_per_variant(loops: list[tuple], expect_covered: bool | None = True) -> list:
    """Each batched result equals the per-variant functions' (None only where allowed)."""
    results = batched_sampled_loops([p for p, _ in loops], [c for _, c in loops])
    assert len(results) == len(loops)
    for (plant, controller), result in zip(loops, results, strict=True):
        stability = closed_loop_stability(plant, controller)
        model = sampled_loop_model(plant, controller)
        model.check_well_posed()
        if expect_covered is not None:
            assert (result is not None) == expect_covered
        if result is None:
            continue
        got, got_model = result
        _close(got.poles, stability.poles)
        _close(got.continuous_equivalent, stability.continuous_equivalent)
        assert (got.spectral_radius, got.stable, got.model, got.method, got.note) == (
            stability.spectral_radius, stability.stable, stability.model, stability.method,
            stability.note)
        pairs = [(got_model.plant, model.plant), (got_model.controller, model.controller),
                 *zip(got_model.shifted, model.shifted, strict=True)]
        for got_pair, want_pair in pairs:
            for got_poly, want_poly in zip(got_pair, want_pair, strict=True):
                _close(got_poly, want_poly)
        assert (got_model.delay, got_model.dt) == (model.delay, model.dt)
        _assert_same_loop(got_model, model)
    return results


def _assert_same_loop(got_model, model) -> None:
    """The batch formed the loop (its slot is filled) and it is LoopModel.loop's, to the bit."""
    assert "loop" in vars(got_model)
    got, want = got_model.loop, model.loop
    for got_poly, want_poly in [(got.num, want.num), (got.den, want.den),
                                *zip(got.shifted, want.shifted, strict=True)]:
        assert got_poly.dtype == want_poly.dtype and not got_poly.flags.writeable
        np.testing.assert_array_equal(got_poly, want_poly)
    assert (got.dt, got.delay) == (want.dt, want.delay)


def test_monte_carlo_variants_equal_the_per_variant_functions():
    _assert_as_per_variant(_monte_carlo(100))


def test_variants_sharing_controller_objects():
    # As compile_experiments shares a plant-free controller: one object for many plants,
    # beside another one of other gains (its law taken once per object).
    loops = _monte_carlo(6)
    other = _loop(kp=40.0, ki=20.0, kd=0.5)[1]
    shared = [(plant, loops[0][1] if k % 2 else other) for k, (plant, _) in enumerate(loops)]
    _assert_as_per_variant(shared)


def test_closed_loop_poles_are_python_controls():
    # Reference: python-control's ZOH of 1/(m s² + b s + k) at h, fed back through the
    # PID's C(z) = kp + ki·h/(z − 1) + kd·(z − 1)/((Tf + h)·z − Tf); our loop also has
    # the held input's and the derivative's one-sample registers, poles at z = 0. (In
    # state space: the poles of polynomials in z, clustered near 1, are only good to 1e-9.)
    (plant, controller), = _monte_carlo(1)
    (stability, _), = batched_sampled_loops([plant], [controller])
    h = 0.001
    z = control.tf([1.0, 0.0], [1.0], h)
    pid = 15.0 + 8.0 * h / (z - 1) + 3.0 * (z - 1) / ((0.01 + h) * z - 0.01)
    sampled = control.sample_system(control.ss(plant.A, plant.B, plant.C, plant.D), h, "zoh")
    reference = np.sort_complex(control.feedback(control.ss(pid) * sampled, 1).poles())
    ours = np.sort_complex(stability.poles[np.abs(stability.poles) > 1e-9])
    np.testing.assert_allclose(ours, reference, rtol=1e-10)
    assert stability.stable and stability.spectral_radius == pytest.approx(
        np.max(np.abs(reference)), rel=1e-10)


def test_transfer_function_and_integrator_plants():
    loops = [_loop({"kind": "transfer_function", "num": [1], "den": [1, 1]}, kp=1.0, ki=0.0,
                   kd=0.0),
             _loop({"kind": "transfer_function", "num": [2, 1], "den": [1, 3, 2, 0]}),
             _loop({"kind": "library", "model": "dc_motor",
                    "params": {"J": 0.01, "b": 0.1, "Kt": 0.01, "Ke": 0.01, "R": 1.0,
                               "L": 0.5, "output": "angle"}}, kp=5.0, ki=0.0, kd=1.0),
             _loop({"kind": "transfer_function", "num": [1, 0, 4], "den": [1, 2, 5]}),
             _loop({"kind": "zpk", "zeros": [-3], "poles": [-1, -2, 0, -5], "gain": 4.0})]
    _assert_as_per_variant(loops)


def test_near_cancellation_goes_to_the_per_variant_path():
    # A zero 1e-8 from the pole at −1 (cancelled per variant), one 1.5e-7 from it (kept
    # per variant, within the batch's margin), one 1e-3 from it (kept by both).
    near = [_loop({"kind": "transfer_function", "num": [1, 1 + gap], "den": [1, 3, 2]})
            for gap in (1e-8, 1.5e-7)]
    far = _loop({"kind": "transfer_function", "num": [1, 1.001], "den": [1, 3, 2]})
    assert batched_sampled_loops(*zip(*near, strict=True)) == [None, None]
    assert len(closed_loop_stability(*near[0]).poles) == len(closed_loop_stability(*far).poles) - 1
    _assert_as_per_variant([far])


def test_unstable_variants_and_gains_that_differ():
    loops = [_loop(_msd(1.0, 0.5, 2.0), kp=kp, ki=ki, kd=kd)
             for kp, ki, kd in [(15, 8, 3), (40, 20, 0.5), (2, 0, 1), (1, 1, 0.0), (-5, 8, 3)]]
    loops.append(_loop({"kind": "transfer_function", "num": [1], "den": [1, -1]}, kp=0.5,
                       ki=0.0, kd=0.0))
    results = _assert_as_per_variant(loops)
    assert [stability.stable for stability, _ in results] == [True, True, True, True, False,
                                                             False]


def test_discrete_and_biproper_plants():
    discrete = load(SEED.parent / "discrete_pid.yaml")
    pipeline = compile_experiment(discrete)
    biproper = {"kind": "transfer_function", "num": [-1, 0], "den": [1, 0.5], "dt": 0.001}
    loops = [(pipeline.plant, pipeline.controller), _loop(biproper, kp=1.0, ki=0.0, kd=0.0),
             _loop({"kind": "transfer_function", "num": [2, 1], "den": [1, 3]})]
    results = _assert_as_per_variant(loops)
    assert results[0][0].model.startswith("discrete loop")


def test_dead_time_of_whole_periods_is_covered_a_fraction_is_not():
    lag = {"kind": "transfer_function", "num": [1], "den": [1, 1]}
    whole = [_loop({**lag, "delay": delay}, kp=kp, ki=1.0, kd=0.0)
             for delay, kp in [(0.005, 1.0), (0.012, 2.0), (0.012, 300.0)]]
    discrete = {"kind": "transfer_function", "num": [0.1], "den": [1, -0.9], "dt": 0.001,
                "delay": 0.003}
    results = _assert_as_per_variant([*whole, _loop(discrete, kp=0.5, ki=0.0, kd=0.0)])
    assert [model.delay for _, model in results] == pytest.approx([0.005, 0.012, 0.012, 0.003])
    assert [stability.stable for stability, _ in results] == [True, True, False, True]
    fraction = _loop({**lag, "delay": 0.0105})
    assert batched_sampled_loops([fraction[0]], [fraction[1]]) == [None]


def test_sampled_loops_are_never_ill_posed():
    # y[k] = C x[k] + D u[k−1]: the sampled plant is strictly proper, so L(∞) = 0 even
    # for G = −s/(s + 1), whose continuous unity loop is ill posed (1 + L(∞) = 0).
    loop = _loop({"kind": "transfer_function", "num": [-1, 0], "den": [1, 1]}, kp=1.0,
                 ki=0.0, kd=0.0)
    (_, model), = _assert_as_per_variant([loop])
    assert model.at_infinity() == 0.0


def test_poly_and_roots_many_are_numpys_row_by_row():
    # Reference: np.poly and np.roots of each row, to the bit.
    rng = np.random.default_rng(2)
    matrices = rng.standard_normal((300, 4, 4))
    roots = np.linalg.eigvals(matrices)
    coefficients, real = poly_many(roots)
    for matrix, got, is_real in zip(matrices, coefficients, real, strict=True):
        want = np.poly(matrix)
        assert is_real == np.isrealobj(want)
        np.testing.assert_array_equal(got.real if is_real else got, want)
    polynomials = np.concatenate([rng.standard_normal((50, 4)), np.zeros((50, 2))], axis=1)
    roots, finite = roots_many(polynomials, 2)
    assert np.all(finite)
    for row, got in zip(polynomials, roots, strict=True):
        np.testing.assert_array_equal(got, np.roots(row))


def test_convolve_many_is_numpys_row_by_row():
    # Reference: np.convolve of each row pair, to the bit, for factors shorter than
    # BLAS's blocks (coefficients spread over 16 decades, so the order of the sums shows).
    rng = np.random.default_rng(3)
    for n, m in [(1, 1), (3, 2), (2, 3), (3, 3), (5, 15), (15, 15), (20, 4)]:
        a, v = (rng.standard_normal((40, size)) * 10.0 ** rng.uniform(-8, 8, (40, size))
                for size in (n, m))
        want = np.array([np.convolve(x, y) for x, y in zip(a, v, strict=True)])
        np.testing.assert_array_equal(convolve_many(a, v), want)


def test_variants_the_per_variant_functions_reject_are_none():
    # e^(10^6 · 0.001) overflows: discretize raises NumericalRangeError for the plant.
    fast = (from_transfer_function([1.0], [1.0, -1e6]), _loop()[1])
    with pytest.raises(NumericalRangeError):
        closed_loop_stability(*fast)
    sliding = compile_experiment(load(SEED.parent / "smc_seed_sat.yaml"))
    plant, controller = _loop()
    undefined = dataclasses.replace(plant, A=np.array([[0.0, 1.0], [np.nan, 0.0]]))
    results = batched_sampled_loops([fast[0], sliding.plant, undefined, plant],
                                    [fast[1], sliding.controller, controller, controller])
    assert results[:3] == [None, None, None]
    _assert_as_per_variant([(plant, controller)])  # its neighbours do not spoil it
    assert results[3][0].poles.tolist() == closed_loop_stability(plant, controller).poles.tolist()


def test_a_law_of_zero_gains_is_covered():
    # C(z) = 0: L = 0, well posed; the loop's poles are the plant's and the law's.
    results = _assert_as_per_variant([_loop(_msd(1.0, 0.5, 2.0), kp=0.0, ki=0.0, kd=0.0)])
    (stability, model), = results
    assert not np.any(model.controller[0]) and stability.stable
