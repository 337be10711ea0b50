"""Exact ZOH discretisation with dead time."""

import numpy as np
import pytest
from scipy import signal

from ctrlrun.errors import NumericalRangeError
from ctrlrun.plants.discretize import _feedthrough, discretize, discretize_many
from ctrlrun.plants.linear import LinearPlant, from_transfer_function
from ctrlrun.sim.ops import NUMPY


def _step_response(plant: LinearPlant, h: float, n: int) -> np.ndarray:
    sampled = discretize(plant, h)
    xi = sampled.initial_state(plant.x0)
    out = []
    for _ in range(n):
        out.append(sampled.output(xi, NUMPY)[0])
        xi = sampled.step(xi, np.ones(1), NUMPY)
    return np.array(out)


def test_discretize_matches_scipy_zoh_without_delay():
    # Reference: scipy.signal.cont2discrete(method="zoh") on the same (A, B).
    plant = from_transfer_function([1.0, 2.0], [1.0, 0.4, 3.0])
    sampled = discretize(plant, 0.05)
    Ad, Bd, *_ = signal.cont2discrete((plant.A, plant.B, plant.C, plant.D), 0.05, method="zoh")
    np.testing.assert_allclose(sampled.Phi, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sampled.Gamma0, Bd, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("delay", [0.3, 0.37, 0.0])
def test_discretize_fopdt_step_is_exact(delay):
    # Closed form: y(t) = K (1 - exp(-(t - L)/T)) for t >= L, 0 before; exact at the
    # samples for integer and fractional delays alike (Åström & Wittenmark, sec. 2.3).
    K, T, h = 2.0, 1.5, 0.01
    plant = from_transfer_function([K], [T, 1.0], delay)
    y = _step_response(plant, h, 400)
    t = np.arange(400) * h
    expected = np.where(t >= delay, K * (1 - np.exp(-(t - delay) / T)), 0.0)
    np.testing.assert_allclose(y, expected, atol=1e-12)


def test_discretize_augmented_matrices_equal_the_step_function():
    # Reference: the structured step itself, written independently of the matrices.
    plant = from_transfer_function([1.0], [1.0, 1.0, 1.0], 0.234)
    sampled = discretize(plant, 0.1)
    A, B, C = sampled.augmented()
    rng = np.random.default_rng(3)
    xi = rng.standard_normal(sampled.n_augmented)
    u = rng.standard_normal(1)
    np.testing.assert_allclose(sampled.step(xi, u, NUMPY), A @ xi + B @ u, atol=1e-14)
    np.testing.assert_allclose(sampled.output(xi, NUMPY), C @ xi, atol=1e-14)


def test_discretize_affine_offset_settles_at_the_equilibrium():
    # Closed form: dT/dt = -a (T - T0) + b u with u = 0 stays at T0 = 25.
    plant = LinearPlant(np.array([[-0.05]]), np.array([[0.8]]), np.eye(1), np.zeros((1, 1)),
                        np.array([25.0]), offset=np.array([0.05 * 25.0]))
    sampled = discretize(plant, 0.5)
    xi = sampled.initial_state(plant.x0)
    for _ in range(100):
        xi = sampled.step(xi, np.zeros(1), NUMPY)
    assert xi[0] == pytest.approx(25.0, abs=1e-12)


def _assert_same_sampled(many, one):
    """Every field of two DiscretePlants equal, value for value."""
    for name in ("Phi", "Gamma0", "Gamma1", "gamma", "C", "D"):
        a, b = getattr(many, name), getattr(one, name)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=name)
    assert (many.delay_steps, many.h, many.n_states, many.n_inputs) == (
        one.delay_steps, one.h, one.n_states, one.n_inputs)


def test_discretize_many_equals_discretize_per_plant():
    # Reference: discretize of each plant alone, and scipy's ZOH for one of them.
    rng = np.random.default_rng(5)
    plants = [from_transfer_function([1.0], [m, b, k])
              for m, b, k in rng.uniform(0.8, 1.2, (20, 3)) * [1.0, 0.5, 2.0]]
    plants += [from_transfer_function([1.0, 2.0], [1.0, 0.4, 3.0], 0.3),   # whole samples
               from_transfer_function([1.0], [1.5, 1.0], 0.037),          # fractional
               from_transfer_function([0.5], [1.0, -0.9], dt=0.01),        # discrete
               from_transfer_function([2.0, 1.0], [1.0, 3.0]),             # biproper
               LinearPlant(np.array([[-0.05]]), np.array([[0.8]]), np.eye(1),
                           np.zeros((1, 1)), np.array([25.0]), offset=np.array([1.25])),
               from_transfer_function([1.0], [1.0, -1e6])]                 # out of range
    many = discretize_many(plants, 0.01)
    for plant, sampled in zip(plants[:-1], many, strict=False):
        _assert_same_sampled(sampled, discretize(plant, 0.01))
    assert many[-1] is None
    with pytest.raises(NumericalRangeError):
        discretize(plants[-1], 0.01)
    Ad, Bd, *_ = signal.cont2discrete((plants[0].A, plants[0].B, plants[0].C, plants[0].D),
                                      0.01, method="zoh")
    np.testing.assert_allclose(many[0].Phi, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(many[0].Gamma0, Bd, rtol=1e-12, atol=1e-14)


def test_discretize_many_takes_one_sample_time_per_plant():
    # Reference: discretize at each plant's own sample time.
    plants = [from_transfer_function([1.0], [1.0, 1.0, 1.0])] * 3
    steps = [0.01, 0.1, 0.5]
    for plant, h, sampled in zip(plants, steps, discretize_many(plants, steps), strict=True):
        _assert_same_sampled(sampled, discretize(plant, h))


@pytest.mark.parametrize("D", [[[0.0]], [[-0.0]], [[0.0, 0.0]], [[0.0, 2.5]], [[np.nan]],
                               [[-np.inf]]])
def test_feedthrough_kept_where_ndarray_any_keeps_it(D) -> None:
    """The sampled plant's D is None exactly where ``ndarray.any`` (the reference) finds no
    nonzero entry: -0.0 is zero, NaN and infinities are not."""
    D = np.array(D)
    plant = LinearPlant(A=np.array([[-1.0]]), B=np.array([[1.0]]),
                        C=np.ones((1, 1)), D=D[:, :1], x0=np.zeros(1))
    for sampled in (discretize(plant, 0.1), *discretize_many([plant], 0.1)):
        assert (sampled.D is not None) == bool(D[:, :1].any())
    assert (_feedthrough(D) is D) == bool(D.any())
