"""computed_torque on the two-link arm and kind: trajectory references.

References: the closed-form error of a critically damped second-order system, the textbook
quintic (Spong et al. 2006, §5.5.2) and the 6×6 boundary-condition system solved by NumPy,
central differences of the law and of the path, and the static-offset fixed point of the
mismatched model solved by SciPy from the arm's equations in floats.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

from ctrlrun.compile import compile_experiment, simulate_pipeline
from ctrlrun.errors import SpecError
from ctrlrun.pipeline import run
from ctrlrun.plants.nonlinear_library import arm_terms
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.trajectory import quintic_coefficients, trajectory_values
from ctrlrun.spec.expressions import evaluate, parse_expression
from ctrlrun.spec.loader import load, loads
from ctrlrun.spec.trajectory import Trajectory

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"
OMEGA = 10.0


def _arm(controller: str, reference: str, *, duration: float = 2.0, dt: float = 0.001,
         x0: str = "", params: str = "") -> str:
    return (f"version: 1\nname: arm\nplant: {{kind: library, model: two_link_arm{x0}{params}}}\n"
            f"controller: {controller}\nreference:\n{reference}"
            f"simulation: {{duration: {duration}, dt: {dt}}}\n")


def _ct(h: float) -> str:
    """Computed torque with Kp = ω², Kd = 2ω on both joints, every ``h`` (s)."""
    return (f"{{kind: computed_torque, kp: [{OMEGA**2}, {OMEGA**2}], kd: [{2 * OMEGA}, "
            f"{2 * OMEGA}], sample_time: {h}}}")
_PATH = ("  - {kind: trajectory, channel: 1, waypoints: [[0, 0.2], [1.0, 1.0], [2.0, 0.5]]}\n"
         "  - {kind: trajectory, channel: 2, waypoints: [[0, -0.3], [1.0, 0.6], [2.0, 0.0]]}\n")


def _errors(text: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, e = r − y per joint) of a run of ``text``."""
    pipeline = compile_experiment(loads(text))
    run = simulate_pipeline(pipeline)
    return run.t, pipeline.signals.r - run.y


def test_computed_torque_exact_model_tracks_quintic_below_1e3_rad():
    # Acceptance of issue 11: the exact model on the quintic path, 1 kHz.
    result = load(EXPERIMENTS / "computed_torque_arm.yaml")
    pipeline = compile_experiment(result)
    run = simulate_pipeline(pipeline)
    error = np.abs(pipeline.signals.r - run.y)
    assert run.backend == "vm"
    assert 1e-6 < error.max() < 1e-3


def _transient_deviation(h: float) -> np.ndarray:
    """Per joint, max |e − e_path − e_closed|: the run started off the path by e0, minus the
    run started on it (the path's own hold error), against the closed form."""
    e0 = np.array([0.05, -0.04])
    t, on_path = _errors(_arm(_ct(h), _PATH, dt=h, x0=", x0: [0.2, -0.3, 0, 0]"))
    _, off_path = _errors(_arm(_ct(h), _PATH, dt=h,
                               x0=f", x0: [{0.2 - e0[0]}, {-0.3 - e0[1]}, 0, 0]"))
    closed = e0[:, None] * (1 + OMEGA * t) * np.exp(-OMEGA * t)
    return np.max(np.abs(off_path - on_path - closed), axis=1) / np.abs(e0)


@pytest.mark.parametrize("h", [0.002, 0.001])
def test_computed_torque_error_follows_critically_damped_closed_form(h):
    # With the exact model, ë + 2ω ė + ω² e = 0 whatever the path: linear in e, so the run
    # started off the path by e0 (ė0 = 0) minus the run started on it is
    # e0 (1 + ω t) e^{−ωt} (e = (e0 + (ė0 + ω e0) t) e^{−ωt}), up to the hold of τ over h:
    # a deviation of order ω·h·|e0| (0.19 of it, for both joints alike).
    relative = _transient_deviation(h)
    assert np.all(relative < 0.25 * OMEGA * h)
    assert np.all(relative > 0.1 * OMEGA * h)  # the hold is seen, not hidden


def test_computed_torque_hold_deviation_is_first_order_in_h():
    ratio = _transient_deviation(0.002) / _transient_deviation(0.001)
    np.testing.assert_allclose(ratio, 2.0, rtol=0.1)


def test_quintic_rest_to_rest_is_the_textbook_polynomial():
    # Spong et al. 2006 §5.5.2: q = q0 + (q1 − q0)(10τ³ − 15τ⁴ + 6τ⁵), τ = (t − ta)/T.
    signal = Trajectory(kind="trajectory", waypoints=[[0.5, 0.2], [2.5, 1.4]])
    t = np.linspace(0.5, 2.5, 41)
    tau = (t - 0.5) / 2.0
    values = trajectory_values(signal, t)
    np.testing.assert_allclose(values[0], 0.2 + 1.2 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(values[1], 1.2 / 2.0 * (30 * tau**2 - 60 * tau**3 + 30 * tau**4),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(values[2], 1.2 / 4.0 * (60 * tau - 180 * tau**2 + 120 * tau**3),
                               rtol=0, atol=1e-11)


def test_quintic_coefficients_meet_the_six_boundary_conditions():
    # Reference: the 6×6 system q, q̇, q̈ at s = 0 and s = T, solved by NumPy.
    T, start, end = 1.7, (0.3, -0.8, 2.0), (-1.1, 0.4, -3.0)
    rows = []
    for s in (0.0, T):
        rows += [[s**i for i in range(6)],
                 [i * s ** (i - 1) if i >= 1 else 0.0 for i in range(6)],
                 [i * (i - 1) * s ** (i - 2) if i >= 2 else 0.0 for i in range(6)]]
    expected = np.linalg.solve(np.array(rows), np.array([*start, *end]))
    np.testing.assert_allclose(quintic_coefficients(T, start, end), expected, rtol=1e-12,
                               atol=1e-12)


@pytest.mark.parametrize("grammar", ["waypoints", "table"])
def test_trajectory_derivatives_are_the_paths_own(grammar):
    # Reference: central differences of the sampled position (step 1e-5 s).
    points = [[0.0, 0.0, 0.5], [1.0, 1.0, 0.0, -2.0], [2.5, -0.5]]
    if grammar == "table":
        points = [[0.0, 0.0], [0.7, 0.4], [1.6, 1.0], [2.5, -0.5]]
    signal = Trajectory(kind="trajectory", **{grammar: points})
    t = np.linspace(0.05, 2.45, 97)
    step = 1e-5
    values = trajectory_values(signal, t)
    position = [trajectory_values(signal, t + k * step)[0] for k in (-1, 0, 1)]
    np.testing.assert_allclose(values[1], (position[2] - position[0]) / (2 * step), atol=1e-6)
    np.testing.assert_allclose(values[2], (position[2] - 2 * position[1] + position[0])
                               / step**2, atol=2e-3)
    ends = trajectory_values(signal, np.array([-1.0, 0.0, 2.5, 9.0]))
    np.testing.assert_allclose(ends[0], [0.0, 0.0, -0.5, -0.5], atol=1e-12)
    assert ends[1, [0, 3]].tolist() == [0.0, 0.0]  # held at rest outside the path


def test_computed_torque_linear_law_matches_central_differences():
    # D = ∂τ/∂[y; x] at the operating point, against central differences of step().
    pipeline = compile_experiment(load(EXPERIMENTS / "computed_torque_arm.yaml"))
    controller = pipeline.controller
    _, _, _, D = controller.feedback_state_space()
    x_eq = np.array(controller.x_eq)
    r = np.concatenate([x_eq[:2], np.zeros(4)])
    measured = np.concatenate([x_eq[:2], x_eq])
    step = 1e-6
    columns = []
    for j in range(measured.size):
        shift = np.zeros(measured.size)
        shift[j] = step
        up = controller.step(np.zeros(0), r, measured + shift, NUMPY)[1]
        down = controller.step(np.zeros(0), r, measured - shift, NUMPY)[1]
        columns.append((up - down) / (2 * step))
    np.testing.assert_allclose(D, np.column_stack(columns), rtol=1e-6, atol=1e-6)


def _float_terms(values: dict[str, float], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) and g(q) of the arm in floats, from its expressions."""
    env = {**values, "q1": q[0], "q2": q[1], "q1_dot": 0.0, "q2_dot": 0.0}
    terms = arm_terms()

    def value(text: str) -> float:
        return float(evaluate(parse_expression(text, env), env))

    return (np.array([[value(c) for c in row] for row in terms.M]),
            np.array([value(c) for c in terms.g]))


def test_computed_torque_payload_gives_the_predicted_static_offset():
    # At rest on the final pose q_d the loop settles where M̂(q)·Kp·e = g(q) − ĝ(q),
    # q = q_d − e: the fixed point is solved by SciPy from the arm's equations in floats.
    experiment = load(EXPERIMENTS / "computed_torque_arm_payload.yaml")
    pipeline = compile_experiment(experiment.model_copy(
        update={"simulation": experiment.simulation.model_copy(update={"duration": 6.0})}))
    run = simulate_pipeline(pipeline)
    plant = dict(pipeline.nonlinear.model.params)
    model = dict(pipeline.controller.model_params)
    q_d = np.array([0.3, 0.8])

    def residual(e: np.ndarray) -> np.ndarray:
        M_hat, g_hat = _float_terms(model, q_d - e)
        _, g = _float_terms(plant, q_d - e)
        return M_hat @ (OMEGA**2 * e) - (g - g_hat)

    expected = fsolve(residual, np.zeros(2), xtol=1e-13)
    np.testing.assert_allclose(q_d - run.y[:, -1], expected, rtol=1e-4, atol=1e-7)
    exact = compile_experiment(load(EXPERIMENTS / "computed_torque_arm.yaml"))
    exact_error = np.max(np.abs(exact.signals.r - simulate_pipeline(exact).y))
    error = np.max(np.abs(pipeline.signals.r - run.y))
    assert 100 * exact_error < error < 0.3  # larger, and bounded


def test_computed_torque_and_python_paths_agree_on_the_arm():
    pipeline = compile_experiment(loads(_arm(_ct(0.002), _PATH, duration=0.5,
                                             dt=0.002)))
    compiled = simulate_pipeline(pipeline, backend="compiled")
    python = simulate_pipeline(pipeline, backend="python")
    assert python.backend == "python"
    np.testing.assert_allclose(compiled.u, python.u, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(compiled.y, python.y, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(("plant", "controller", "expected"), [
    ("{kind: library, model: cart_pendulum}", _ct(0.001),
     "controller.kind: expected plant {kind: library, model: two_link_arm} for "
     "computed_torque (it inverts that arm's M, C, g), got cart_pendulum"),
    ("{kind: library, model: two_link_arm}",
     "{kind: computed_torque, kp: [1, 1], kd: [1, 1], model_params: {m3: 1}}",
     "controller.model_params.m3: unknown field 'm3'; expected one of: I1, I2, g, l1, l2, "
     "lc1, lc2, m1, m2"),
    ("{kind: library, model: two_link_arm}",
     "{kind: computed_torque, kp: [1, 1], kd: [1, 1], model_params: {m2: -1}}",
     "4:76: controller.model_params.m2: expected a value greater than 0, got -1"),
    ("{kind: library, model: two_link_arm}", "{kind: computed_torque, kp: [1], kd: [1, 1]}",
     "4:37: controller.kp: expected at least 2 items, got a list of 1"),
])
def test_computed_torque_spec_errors_name_the_field(plant, controller, expected):
    text = (f"version: 1\nname: arm\nplant: {plant}\ncontroller: {controller}\n"
            "simulation: {duration: 1.0}\n")
    with pytest.raises(SpecError) as raised:
        loads(text)
    assert expected in str(raised.value)


def test_trajectory_spec_refuses_both_grammars_and_unordered_times():
    with pytest.raises(ValueError, match="expected waypoints or table"):
        Trajectory(kind="trajectory", waypoints=[[0, 0], [1, 1]], table=[[0, 0], [1, 1]])
    with pytest.raises(ValueError, match=r"times strictly increasing \(after 1 s\), got 1"):
        Trajectory(kind="trajectory", waypoints=[[0, 0], [1, 1], [1, 2]])


_TABLE = ("  - {kind: trajectory, channel: 1, table: [[0, 0], [0.2, 0.1], [0.5, 0.3]]}\n"
          "  - {kind: trajectory, channel: 2, table: [[0, 0], [0.3, -0.2], [0.5, 0.0]]}\n")


@pytest.mark.parametrize("path", [_PATH, _TABLE], ids=["waypoints", "table"])
def test_tracking_metrics_are_per_joint_with_a_trajectory(path):
    # Reference: RMS and max of r − y computed here from the run's own rows.
    experiment = loads(_arm(_ct(0.002), path, duration=0.5, dt=0.002))
    result = run(experiment)
    pipeline = compile_experiment(experiment)
    error = pipeline.signals.r - simulate_pipeline(pipeline).y
    for k in range(2):
        assert result.metrics[f"y{k + 1}.tracking_error_rms"] == pytest.approx(
            math.sqrt(np.mean(error[k] ** 2)), rel=1e-9)
        assert result.metrics[f"y{k + 1}.tracking_error_max"] == pytest.approx(
            np.max(np.abs(error[k])), rel=1e-9)
