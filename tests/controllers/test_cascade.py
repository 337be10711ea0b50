"""Cascaded multi-rate PID: against PidControllers composed by hand, closed forms, the CLI."""

import math

import numpy as np
import pytest
from scipy.linalg import expm
from typer.testing import CliRunner

from ctrlrun.analysis.periodic import monodromy
from ctrlrun.analysis.stability import closed_loop_stability
from ctrlrun.cli import app
from ctrlrun.compile import compile_experiment, simulate_pipeline
from ctrlrun.controllers import build_controller
from ctrlrun.controllers.cascade import CascadeController, CascadeLoop
from ctrlrun.controllers.pid import PidController
from ctrlrun.pipeline import run
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.sim.engine import simulate
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.signals import SampledSignals
from tests.conftest import make_experiment

runner = CliRunner()

# The 3-state DC motor (library dc_motor with L): x = [angle, speed, current], u = volts.
J, B_FRICTION, KT, KE, R, L = 0.01, 0.001, 0.1, 0.1, 1.0, 0.002
MOTOR = {"kind": "library", "model": "dc_motor",
         "params": {"J": J, "b": B_FRICTION, "Kt": KT, "Ke": KE, "R": R, "L": L,
                    "output": "angle"}}


def _loops(position_h: float = 0.004, velocity_h: float = 0.002, current_h: float = 0.001,
           limits: bool = True) -> list[dict]:
    """The KUKA-joint loops of experiments/kuka_joint_cascade.yaml at the given periods."""
    def bounded(low_high: list[float]) -> dict:
        return {"output_limits": low_high} if limits else {}
    return [
        {"name": "position", "measure": "angle", "kind": "pid", "kp": 20, "kd": 0.2,
         "derivative": {"filter_time_constant": 0.004}, "sample_time": position_h,
         **bounded([-10, 10])},
        {"name": "velocity", "measure": "speed", "kind": "pid", "kp": 10, "ki": 200,
         "sample_time": velocity_h, **bounded([-5, 5])},
        {"name": "current", "measure": "current", "kind": "pid", "kp": 1.2, "ki": 600,
         "sample_time": current_h, **bounded([-24, 24])},
    ]


def _experiment(loops: list[dict], duration: float = 0.3, **sections):
    return make_experiment(plant=MOTOR, controller={"kind": "cascade", "loops": loops},
                           simulation={"duration": duration, "dt": 0.001}, **sections)


def _motor_matrices() -> tuple[np.ndarray, np.ndarray]:
    A = np.array([[0, 1, 0], [0, -B_FRICTION / J, KT / J], [0, -KE / L, -R / L]])
    return A, np.array([[0.0], [0.0], [1 / L]])


def _zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH by the block exponential (Van Loan), independent of ctrlrun.discretize."""
    n, m = B.shape
    block = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * h)
    return block[:n, :n], block[:n, n:]


def _pid(kp: float, ki: float, kd: float, tf: float, h: float, low: float = -math.inf,
         high: float = math.inf) -> PidController:
    return PidController(kp, ki, kd, 1.0, 0.0, tf, low, high, "clamping",
                         math.sqrt(kp / ki * kd / kp) if ki and kd else (kp / ki if ki else 1.0),
                         h)


def test_cascade_at_one_rate_equals_pid_controllers_composed_by_hand():
    # Reference: three PidControllers stepped by hand, each output the next one's
    # reference, on the motor sampled exactly (Van Loan's block exponential), 1 kHz.
    h = 0.001
    result = run(_experiment(_loops(h, h, h), duration=0.2))
    pids = [_pid(20, 0, 0.2, 0.004, h, -10, 10), _pid(10, 200, 0, 0, h, -5, 5),
            _pid(1.2, 600, 0, 0, h, -24, 24)]
    Phi, Gamma = _zoh(*_motor_matrices(), h)
    x = np.zeros(3)
    states = [pid.initial_state(np.array([r0]), np.array([0.0]))
              for pid, r0 in zip(pids, (0.0, 0.0, 0.0), strict=True)]
    u_hand = []
    for _ in range(result.timeseries.t.size):
        reference = 1.0
        for i, (pid, measured) in enumerate(zip(pids, x, strict=True)):
            states[i], u, _ = pid.step(states[i], np.array([reference]),
                                       np.array([measured]), NUMPY)
            reference = float(u[0])
        u_hand.append(reference)
        x = Phi @ x + Gamma[:, 0] * reference
    np.testing.assert_allclose(result.timeseries.signals["u"], u_hand, rtol=1e-9, atol=1e-9)
    assert abs(result.timeseries.signals["current_u"] - result.timeseries.signals["u"]).max() == 0


def test_multi_rate_outer_loops_change_only_at_their_own_samples():
    # The position loop (4 ms) may change its output only at ticks 0, 4, 8, … of the 1 ms
    # controller, the velocity loop (2 ms) only at even ticks; both do change (no limits:
    # a saturated output would not change at all).
    signals = run(_experiment(_loops(limits=False))).timeseries.signals
    for name, every in (("position_u", 4), ("velocity_u", 2)):
        changes = np.flatnonzero(np.diff(signals[name]) != 0) + 1
        assert changes.size > 0.9 * signals[name].size / every
        assert np.all(changes % every == 0), (name, changes[changes % every != 0])


def test_multi_rate_outer_pid_is_discretised_at_its_own_period():
    # Reference: a lone PidController at h = 4 ms fed the angle at the position loop's
    # own samples (every 4th tick) gives the position loop's outputs.
    signals = run(_experiment(_loops())).timeseries.signals
    pid = _pid(20, 0, 0.2, 0.004, 0.004, -10, 10)
    z = pid.initial_state(np.zeros(1), np.zeros(1))
    angles, outputs = signals["position_y"][::4], signals["position_u"][::4]
    expected = []
    for angle in angles:
        z, u, _ = pid.step(z, np.ones(1), np.array([angle]), NUMPY)
        expected.append(float(u[0]))
    np.testing.assert_allclose(outputs, expected, rtol=1e-12, atol=1e-12)


def test_p_only_inner_current_loop_follows_its_closed_form_while_the_outer_output_is_held():
    # Current model L·di/dt = u − R·i (no back-emf), P loop kp: sampled at h its closed loop
    # is i[k+1] = p·i[k] + (1 − a)·kp/R·r, a = e^(−hR/L), p = a − (1 − a)·kp/R, so
    # i[k] = kp/(R + kp)·r·(1 − p^k) while the outer (velocity) output r is held, which
    # it is for the 10 ticks of its 10 ms period. The inner loop is faster: |p|^10 < 0.01.
    h, kp, outer_kp = 0.001, 2.0, 0.5
    plant = {"kind": "state_space", "A": [[-B_FRICTION / J, KT / J], [0.0, -R / L]],
             "B": [[0.0], [1 / L]], "C": [[1.0, 0.0]], "state_names": ["speed", "current"]}
    loops = [{"name": "velocity", "measure": "speed", "kind": "pid", "kp": outer_kp,
              "sample_time": 10 * h},
             {"name": "current", "measure": "current", "kind": "pid", "kp": kp,
              "sample_time": h}]
    experiment = make_experiment(plant=plant, controller={"kind": "cascade", "loops": loops},
                                 simulation={"duration": 0.05, "dt": h})
    signals = run(experiment).timeseries.signals
    a = math.exp(-h * R / L)
    p = a - (1 - a) * kp / R
    held = outer_kp * 1.0  # r − speed at t = 0 is 1
    k = np.arange(10)
    np.testing.assert_allclose(signals["current_ref"][:10], held)
    np.testing.assert_allclose(signals["current"][:10], kp / (R + kp) * held * (1 - p**k),
                               rtol=1e-9, atol=1e-12)
    assert abs(p) ** 10 < 0.01
    assert signals["current_ref"][10] != held


def test_monodromy_is_the_loop_map_over_one_period_as_the_engine_runs_it():
    # Reference: the engine's unsaturated multi-rate loop from a state x0 with r = 0, read
    # after 4 ticks (the 4 ms period), equals the monodromy matrix times [x0; ζ0].
    experiment = _experiment(_loops(limits=False))
    A, B = _motor_matrices()
    plant = LinearPlant(A=A, B=B, C=np.array([[1.0, 0.0, 0.0]]), D=np.zeros((1, 1)),
                        x0=np.array([0.3, -1.0, 2.0]), state_names=("angle", "speed", "current"))
    controller = build_controller(experiment.controller, 0.001, plant)
    assert isinstance(controller, CascadeController)
    n = 5
    signals = SampledSignals(t=np.arange(n) * 0.001, r=np.zeros((1, n)), d_in=np.zeros((1, n)),
                             d_out=np.zeros((1, n)), noise=np.zeros((1, n)), r_before=np.zeros(1))
    trajectory = simulate(discretize(plant, 0.001), plant.x0, controller, signals,
                          backend="python")
    M = monodromy(discretize(plant, 0.001), controller)
    # ζ0: the PIDs' e_d = −y0 of each measured signal (derivative on measurement), the
    # integrator of the P(D) position loop dropped, held outputs 0.
    z0 = controller.initial_state(np.zeros(1), np.concatenate([[0.3], plant.x0]))
    kept = list(range(1, 12))  # no position-loop integrator (ki = 0), no countdowns
    start = np.concatenate([plant.x0, [0.0], z0[kept]])  # ξ = [x; last input]
    np.testing.assert_allclose((M @ start)[:3], trajectory.x[:, 4], rtol=1e-9, atol=1e-12)
    verdict = closed_loop_stability(plant, controller)
    assert verdict.method == "periodic" and verdict.stable
    assert verdict.spectral_radius == pytest.approx(max(abs(np.linalg.eigvals(M))))


def test_one_loop_cascade_has_the_linear_law_of_its_pid():
    # Reference: PidController.feedback_state_space (pid.py's hand-derived law); the
    # cascade's law is read off its step and sees [y; x], of which the loop reads x2.
    pid = _pid(3.0, 2.0, 0.4, 0.05, 0.01)
    cascade = CascadeController((CascadeLoop("only", 2, 1, pid),), 0.01, 3)
    A, B, C, D = cascade.feedback_state_space()
    Ap, Bp, Cp, Dp = pid.feedback_state_space()
    np.testing.assert_allclose(A, Ap, atol=1e-12)
    np.testing.assert_allclose(B[:, 2:], Bp, atol=1e-12)
    np.testing.assert_allclose(C, Cp, atol=1e-12)
    np.testing.assert_allclose(D[:, 2:], Dp, atol=1e-12)
    assert not B[:, :2].any() and not D[:, :2].any()


def test_multi_rate_compiled_and_python_paths_agree():
    experiment = _experiment(_loops(), duration=0.6)
    pipeline = compile_experiment(experiment)
    compiled = simulate_pipeline(pipeline, backend="compiled")
    python = simulate_pipeline(pipeline, backend="python")
    assert compiled.backend == "vm"
    np.testing.assert_allclose(compiled.u, python.u, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(compiled.internals, python.internals, rtol=1e-10, atol=1e-12)


def _cli(tmp_path, loops: str):
    path = tmp_path / "exp.yaml"
    lines = ["version: 1", "name: cascade-cli",
             "plant: {kind: library, model: dc_motor, params: {L: 0.002, output: angle}}",
             "controller:", "  kind: cascade", "  loops:",
             *(f"    {line}" for line in loops.splitlines()),
             "simulation: {duration: 0.1, dt: 0.001}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])


@pytest.mark.parametrize(("loops", "first_line"), [
    ("- {name: velocity, measure: speed, kind: pid, kp: 1, sample_time: 0.003}\n"
     "- {name: current, measure: current, kind: pid, kp: 1, sample_time: 0.002}",
     "exp.yaml:7:58: controller.loops[0].sample_time: expected a whole multiple of the "
     "fastest loop's sample time (0.002 s), got 0.003 s (1.5 times it)"),
    ("- {name: velocity, measure: sped, kind: pid, kp: 1, sample_time: 0.002}",
     "exp.yaml:7:24: controller.loops[0].measure: expected a plant output or state (y, "
     "angle, speed, current), got 'sped' (did you mean 'speed'?)"),
], ids=["rate-not-a-multiple", "unknown-measure"])
def test_cli_cascade_input_errors_exit_2_with_their_position(tmp_path, loops, first_line):
    result = _cli(tmp_path, loops)
    assert result.exit_code == 2, result.output
    assert result.stderr.splitlines()[0].split("/")[-1] == first_line
    assert "Traceback" not in result.output


def test_cascade_record_per_loop_and_no_margins_for_a_periodic_law():
    # Reference: the record's tracking and saturation figures recomputed from
    # timeseries.csv's columns; margins: none for the periodic law (its reason says so),
    # the input loop's for the time-invariant one-rate law.
    result = run(_experiment(_loops(), checks=[{"metric": "phase_margin_deg", "min": 30}]))
    signals, loops = result.timeseries.signals, result.analysis["cascade"]["loops"]
    for name, every, limit in (("position", 4, 10), ("velocity", 2, 5), ("current", 1, 24)):
        error = signals[f"{name}_ref"] - signals[f"{name}_y"]
        assert loops[name]["ticks_per_sample"] == every
        assert loops[name]["tracking_error_rms"] == pytest.approx(np.sqrt(np.mean(error**2)))
        assert loops[name]["saturated_percent"] == pytest.approx(
            100 * np.mean(np.abs(signals[f"{name}_u"]) >= limit))
    assert loops["velocity"]["saturated_percent"] > 10
    margin, = result.checks
    assert not margin.passed and "law is periodic" in margin.note
    assert "input_loop" not in result.analysis
    assert "periodic" in result.analysis["closed_loop"]["note"]
    one_rate = run(_experiment(_loops(0.001, 0.001, 0.001)))
    assert one_rate.analysis["closed_loop"]["method"] == "eigenvalues"
    assert one_rate.analysis["input_loop"]["margins"]["phase_margin_deg"] > 0


def test_innermost_loop_margins_equal_python_control_on_the_zoh_current_plant():
    # Reference: python-control's margin of L = C(z)·P(z), P the ZOH (c2d) of the motor from
    # voltage to current at 1 ms, C(z) = kp + ki·h/(z − 1) (the PI, forward-Euler integral).
    # Its phase crosses −180° only at the Nyquist frequency π/h, where L is real: there
    # GM = 1/|L(−1)| (python-control's margin reports a spurious crossing at ω = 0 instead).
    import control

    result = run(_experiment(_loops()))
    current = result.analysis["cascade"]["loops"]["current"]
    A, B = _motor_matrices()
    plant = control.c2d(control.ss(A, B, [[0, 0, 1]], 0), 0.001, "zoh")
    pi = control.tf([1.2, -1.2 + 600 * 0.001], [1, -1], 0.001)  # kp + ki·h/(z − 1)
    loop = control.minreal(pi * control.tf(plant), verbose=False)
    _, pm, _, wc = control.margin(loop)
    assert current["phase_margin_deg"] == pytest.approx(pm, abs=0.01)
    assert current["gain_margin_db"] == pytest.approx(-20 * np.log10(abs(loop(-1.0))),
                                                      abs=0.01)
    assert current["gain_crossover_rad_s"] == pytest.approx(wc, rel=1e-3)


def test_velocity_loop_plant_is_the_current_loop_closed_as_the_engine_runs_it():
    # Reference: the engine running the current loop alone with a constant reference v
    # (what the velocity loop holds for its 2 ms), speed read every 2nd tick, against the
    # step response of the lifted plant loop_plant gives the velocity loop.
    from ctrlrun.analysis.periodic import loop_plant

    A, B = _motor_matrices()
    plant = LinearPlant(A=A, B=B, C=np.array([[1.0, 0.0, 0.0]]), D=np.zeros((1, 1)),
                        x0=np.zeros(3), state_names=("angle", "speed", "current"))
    cascade = build_controller(_experiment(_loops(limits=False)).controller, 0.001, plant)
    lifted = loop_plant(discretize(plant, 0.001), cascade, 1)
    assert lifted.dt == pytest.approx(0.002)
    n, v = 40, 0.7
    signals = SampledSignals(t=np.arange(n) * 0.001, r=np.full((1, n), v),
                             d_in=np.zeros((1, n)), d_out=np.zeros((1, n)),
                             noise=np.zeros((1, n)), r_before=np.zeros(1))
    inner = CascadeController(cascade.loops[2:], 0.001, cascade.n_measured)
    speed = simulate(discretize(plant, 0.001), plant.x0, inner, signals, backend="python").x[1]
    s, lifted_speed = np.zeros(lifted.n_states), []
    for _ in range(n // 2):
        lifted_speed.append(float((lifted.C @ s)[0]))
        s = lifted.A @ s + lifted.B[:, 0] * v
    np.testing.assert_allclose(lifted_speed, speed[::2], rtol=1e-9, atol=1e-12)
    assert abs(speed[-1]) > 0.1  # the current loop does drive the motor


def test_resolved_cascade_runs_again_to_the_same_loop():
    # Reference: the run of the experiment itself; experiment.resolved.yaml's cascade (every
    # loop's derived ki, kd, filter and tracking times written out) must give the same u.
    from ctrlrun.spec.experiment import Experiment

    first = run(_experiment(_loops(), duration=0.1))
    loops = first.resolved["controller"]["loops"]
    assert loops[0]["ki"] == 0.0 and loops[1]["tracking_time_constant"] == pytest.approx(0.05)
    again = run(Experiment.model_validate(first.resolved))
    np.testing.assert_array_equal(again.timeseries.signals["u"], first.timeseries.signals["u"])


@pytest.mark.parametrize(("change", "message"), [
    ({"name": "position"}, "expected a name not used by another loop, got 'position' twice"),
    ({"tuning": {"method": "simc"}, "kp": None, "ki": None},
     "expected gains in a cascade loop"),
], ids=["duplicate-name", "tuning"])
def test_cascade_spec_refuses_duplicate_names_and_tuning(change, message):
    loops = _loops()
    loops[1] = {key: value for key, value in {**loops[1], **change}.items() if value is not None}
    with pytest.raises(ValueError, match=message):
        _experiment(loops)


def test_cascade_sample_time_is_the_fastest_loops():
    assert _experiment(_loops()).controller.sample_time == 0.001
    with pytest.raises(ValueError, match="expected the fastest loop's sample time"):
        make_experiment(plant=MOTOR, simulation={"duration": 0.1, "dt": 0.001},
                        controller={"kind": "cascade", "loops": _loops(), "sample_time": 0.002})


def test_loop_crossovers_are_ordered_and_near_their_continuous_design_values():
    # Reference (continuous closed forms of the design, inner loops ideal): current loop
    # kp/L = 600 rad/s, velocity loop kp·Kt/J = 100 rad/s, position loop kp = 20 rad/s
    # (P on an integrator). Sampling and the real inner loops move them by < 25 %.
    loops = run(_experiment(_loops())).analysis["cascade"]["loops"]
    crossover = {name: loops[name]["gain_crossover_rad_s"] for name in loops}
    assert crossover["position"] < crossover["velocity"] < crossover["current"]
    for name, design in (("current", 1.2 / L), ("velocity", 10 * KT / J), ("position", 20.0)):
        assert crossover[name] == pytest.approx(design, rel=0.25)
        assert loops[name]["closed_loop_stable"] and loops[name]["phase_margin_deg"] > 45
