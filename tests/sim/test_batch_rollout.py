"""The NumPy batch-axis rollout against the engine's own rollout of each loop alone.

Reference: ``simulate`` of each variant by itself (the virtual machine, and the Python
loop for a fractional dead time) — the same period evaluated one loop at a time; the
batch must give every recorded signal to 1e-12 and the same divergence.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ctrlrun.compile import compile_experiment, simulate_pipeline
from ctrlrun.errors import SimulationDivergedError
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import from_transfer_function
from ctrlrun.sim import batch_rollout, engine, native, native_lanes
from ctrlrun.sim.batch_rollout import parameter_values, rollout_outputs, simulate_batch
from ctrlrun.sim.engine import simulate
from ctrlrun.sim.signals import SampledSignals
from ctrlrun.spec import Experiment
from tests.controllers.test_contract import FAMILIES
from tests.controllers.test_contract import _loop as contract_loop
from tests.controllers.test_contract import _signals as contract_signals
from tests.sim.test_structure_key import delayed, msd


@pytest.fixture
def batch_axis(monkeypatch) -> None:
    """The NumPy batch axis for any variant count (not each loop alone below the threshold)."""
    monkeypatch.setattr(batch_rollout, "_BATCH_AXIS_FROM", 0)


def _batch(pipelines):
    return simulate_batch([p.sampled_plant for p in pipelines], [p.x0 for p in pipelines],
                          [p.controller for p in pipelines], [p.signals for p in pipelines],
                          divergence_limit=1e6)


@pytest.mark.parametrize("build", [
    lambda i: msd(1.0 + 0.1 * i, 0.5, 2.0 - 0.2 * i),  # two plant steps a period, ±20 limits
    lambda i: delayed(1.0 + 0.5 * i, 2.0 - 0.4 * i),  # Γ1 and the input register
], ids=["substeps", "fractional_delay"])
def test_batch_rollout_equals_each_loop_alone(build, batch_axis) -> None:
    pipelines = [compile_experiment(build(i)) for i in range(4)]
    assert parameter_values([p.sampled_plant for p in pipelines],
                            [p.controller for p in pipelines]) is not None
    for batched, pipeline in zip(_batch(pipelines), pipelines, strict=True):
        alone = simulate_pipeline(pipeline)
        for name in ("y", "y_before_sample", "y_measured", "u", "x", "internals"):
            np.testing.assert_allclose(getattr(batched, name), getattr(alone, name),
                                       rtol=1e-12, atol=1e-12, err_msg=name)
        assert batched.backend == "numpy-batch"


def test_batch_rollout_divergence_as_alone(batch_axis) -> None:
    """A PI with a destabilising gain diverges alone and in the batch, with one message."""
    pipelines = [compile_experiment(delayed(1.0, 1.0)),
                 compile_experiment(delayed(400.0, 1.0))]
    batched = _batch(pipelines)
    loop = pipelines[1]
    with pytest.raises(SimulationDivergedError) as alone:
        simulate(loop.sampled_plant, loop.x0, loop.controller, loop.signals,
                 divergence_limit=1e6)
    assert isinstance(batched[1], SimulationDivergedError)
    assert str(batched[1]) == str(alone.value)
    np.testing.assert_allclose(batched[0].y, simulate_pipeline(pipelines[0]).y, rtol=1e-12)



# The lane-batched C rollout (``evaluator="c"``). Reference: ``simulate`` of each loop
# alone — the compiled C loop (bit for bit: the same operations on the same numbers) and
# the virtual machine (1e-12) — and, for the operations, CasADi's own evaluation.

_FIELDS = ("t", "y", "y_measured", "u", "x", "internals", "y_before_sample")
needs_cc = pytest.mark.skipif(native.find_compiler()[0] is None, reason="no C compiler here")


def _mc(i: int, amplitude: float = 1.0):
    """Variant i of a mass-spring-damper Monte Carlo (m, b, k within ±20 %) under the
    saturating PID, two plant steps a period (1001 samples: the last period padded)."""
    rng = np.random.default_rng(i)
    m, b, k = np.array([1.0, 0.5, 2.0]) * rng.uniform(0.8, 1.2, 3)
    experiment = msd(m, b, k).model_dump(mode="json", exclude_none=True)
    experiment["reference"][0]["amplitude"] = amplitude
    return Experiment.model_validate(experiment)


def _loops(pipelines):
    return ([p.sampled_plant for p in pipelines], [p.x0 for p in pipelines],
            [p.controller for p in pipelines], [p.signals for p in pipelines])


def _assert_as_alone(batched, loops, evaluator: str, limit: float) -> None:
    """Each result as ``simulate`` of its loop alone gives it: bitwise for C, 1e-12 else."""
    for result, *loop in zip(batched, *loops, strict=True):
        try:
            alone = simulate(*loop, divergence_limit=limit, backend="compiled",
                             evaluator="c" if evaluator == "c" else "vm")
        except SimulationDivergedError as error:
            assert isinstance(result, SimulationDivergedError)
            assert str(result) == str(error) and result.t == error.t
            continue
        for name in _FIELDS:
            if evaluator == "c":
                np.testing.assert_array_equal(getattr(result, name), getattr(alone, name),
                                              err_msg=name)
            else:
                np.testing.assert_allclose(getattr(result, name), getattr(alone, name),
                                           rtol=1e-12, atol=1e-12, err_msg=name)


@needs_cc
def test_lanes_equal_each_loop_alone(tmp_path, monkeypatch, batch_axis) -> None:
    """61 variants (not a whole number of blocks), some with another reference amplitude,
    one whose Φ is scaled by 1.05 (unstable: leaves 1e6 within the second): each as
    alone, in C and on the batch axis."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    pipelines = [compile_experiment(_mc(i, 1.0 + 0.5 * (i % 3 == 1))) for i in range(61)]
    loops = _loops(pipelines)
    loops[0][17] = dataclasses.replace(loops[0][17], Phi=1.05 * loops[0][17].Phi)
    assert parameter_values(loops[0], loops[2]) is not None
    monkeypatch.setattr(batch_rollout, "_compiled_each", None)  # the lanes, not each alone
    batched = simulate_batch(*loops, divergence_limit=1e6, evaluator="c")
    assert {r.backend for r in batched if not isinstance(r, Exception)} == {"c"}
    assert [i for i, r in enumerate(batched) if isinstance(r, SimulationDivergedError)] == [17]
    _assert_as_alone(batched, loops, "c", 1e6)
    _assert_as_alone(simulate_batch(*loops, divergence_limit=1e6), loops, "vm", 1e6)


def _lqr_loops(count: int, family: str):
    """A state-feedback family of the contract on 1/(s² + a s + 1) with a 30 ms dead
    time, a varying; references of different amplitudes."""
    controller = FAMILIES[family]
    plants = [discretize(from_transfer_function([1.0], [1.0, 0.8 + 0.1 * i, 1.0], 0.03), 0.005)
              for i in range(count)]
    t = np.arange(400) * 0.005
    signals = [SampledSignals(t=t, r=np.full((1, t.size), 0.5 + 0.1 * i),
                              d_in=np.zeros((1, t.size)), d_out=np.zeros((1, t.size)),
                              noise=np.zeros((1, t.size)), r_before=np.zeros(1))
               for i in range(count)]
    return plants, [np.zeros(2)] * count, [controller] * count, signals


@needs_cc
@pytest.mark.parametrize("family", ["lqr", "lqr-kalman-limits"])
def test_lanes_state_feedback_loop(family, tmp_path, monkeypatch) -> None:
    """State feedback (measuring the plant state; or a Kalman filter and limits) batches
    like the PID; its rows alone too."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    loops = _lqr_loops(5, family)
    monkeypatch.setattr(batch_rollout, "_compiled_each", None)  # the lanes, not each alone
    batched = simulate_batch(*loops, evaluator="c")
    assert {r.backend for r in batched} == {"c"}
    _assert_as_alone(batched, loops, "c", 1e9)
    _assert_rows_as_batch(rollout_outputs(*loops, evaluator="c"), batched)


def test_lanes_without_compiler_fall_back_to_the_batch_axis(tmp_path, monkeypatch,
                                                            batch_axis) -> None:
    """CC naming no binary: the NumPy batch axis runs, the same numbers, the note says why."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    batch_rollout._lane_scan.cache_clear()
    engine._c_scan.cache_clear()
    try:
        pipelines = [compile_experiment(_mc(i)) for i in range(3)]
        loops = _loops(pipelines)
        batched = simulate_batch(*loops, divergence_limit=1e6, evaluator="c")
        for result in batched:
            assert result.backend == "numpy-batch"
            assert result.backend_note.startswith("backend c fell back to the NumPy batch axis")
            assert "no C compiler" in result.backend_note
        _assert_as_alone(batched, loops, "vm", 1e6)
    finally:
        batch_rollout._lane_scan.cache_clear()
        engine._c_scan.cache_clear()


@needs_cc
def test_lanes_without_lane_form_run_each_loop_in_c(tmp_path, monkeypatch) -> None:
    """An operation the lanes cannot write (multiplication, removed here): each loop runs
    the compiled C loop alone, backend c, the same numbers."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    monkeypatch.delitem(native_lanes._BINARY, "MUL")
    batch_rollout._lane_scan.cache_clear()
    try:
        loops = _loops([compile_experiment(_mc(i)) for i in range(3)])
        batched = simulate_batch(*loops, divergence_limit=1e6, evaluator="c")
        assert {(r.backend, r.backend_note) for r in batched} == {("c", None)}
        _assert_as_alone(batched, loops, "c", 1e6)
    finally:
        batch_rollout._lane_scan.cache_clear()


@pytest.mark.parametrize("family", [name for name, c in FAMILIES.items() if c.traceable])
def test_every_traceable_family_has_a_lane_form(family) -> None:
    """The period of each traceable family of the contract uses only operations the lanes
    write (no C is compiled here: the instruction list is read)."""
    controller = FAMILIES[family]
    plant, x0, n_inputs, n_outputs, _ = contract_loop(controller)
    signals = contract_signals(20, plant.h, n_inputs, n_outputs)
    if getattr(controller, "reads_reference_derivatives", False):
        signals = signals.with_derivatives()
    template, key, _ = engine.rollout_structure(plant, controller)
    layout, _ = engine.loop_layout(plant, controller, signals)
    n_state = engine._initial_state(plant, x0, controller, signals).size
    period = engine._period_function(key, template, layout, n_state)
    body, why = native_lanes._body(period, batch_rollout._input_sources(layout),
                                   layout.n_inputs, 2)
    assert body is not None, why


@needs_cc
def test_lane_operations_equal_casadi(tmp_path, monkeypatch) -> None:
    """Every operation with a lane form on ordinary and special operands (±0, ±inf, NaN)
    equals CasADi's virtual machine, lane by lane (NaN where it gives NaN)."""
    import casadi as ca

    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    x, w, p = ca.SX.sym("x", 1), ca.SX.sym("w", 1), ca.SX.sym("p", 2)
    u, v = p[0], p[1]
    binary = [*native_lanes._BINARY, *native_lanes._BINARY_LIBM]
    unary = [*native_lanes._UNARY, *native_lanes._UNARY_LIBM]
    values = ([ca.SX.binary(getattr(ca, f"OP_{name}"), u, v) for name in binary]
              + [ca.SX.unary(getattr(ca, f"OP_{name}"), u) for name in unary]
              + [u**2.5, u * 0 + 0.25, w * (-np.inf), w + np.nan])  # CONSTPOW and constants
    step = ca.Function("ops", [x, w, p], [x + w, ca.vertcat(*values), x])
    used = {step.instruction_id(k) for k in range(step.n_instructions())}
    assert {getattr(ca, f"OP_{name}") for name in binary + unary} - used <= {ca.OP_ASSIGN}
    scan, why = native_lanes.compile_lanes(step, [(0, 0, 0)], 1, 0)
    assert scan is not None, why
    special = [0.0, -0.0, 1.5, -2.25, 0.5, np.inf, -np.inf, np.nan, 3.0, -0.75]
    params = np.array([(a, b) for a in special for b in special[::3]])
    n = len(params)
    signal = np.ones((1, 1))
    a, b, _ = scan(np.zeros((n, 1)), [[signal]] * n, params, 1e9, 1)
    with np.errstate(all="ignore"):
        expected = np.hstack([np.asarray(step(0.0, 1.0, row)[1]) for row in params]).T
    np.testing.assert_array_equal(a[:, 0, :], expected)
    np.testing.assert_array_equal(b[:, 0, 0], np.zeros(n))


def test_parameter_values_as_rollout_structure() -> None:
    """The stacked values equal ``rollout_structure``'s of each loop; a loop with another
    nonzero pattern, another controller setting, another delay or a matrix of another
    shape is another structure."""
    pipelines = [compile_experiment(_mc(i)) for i in range(4)]
    plants, _, controllers, _ = _loops(pipelines)
    values = batch_rollout.parameter_values(plants, controllers)
    for row, plant, controller in zip(values, plants, controllers, strict=True):
        np.testing.assert_array_equal(row, engine.rollout_structure(plant, controller)[2])
    Phi = plants[2].Phi.copy()
    Phi[0, 1] = 0.0
    sparser = [*plants[:2], dataclasses.replace(plants[2], Phi=Phi), plants[3]]
    assert parameter_values(sparser, controllers) is None
    other = [*controllers[:3], dataclasses.replace(controllers[3], anti_windup="back_calculation")]
    assert parameter_values(plants, other) is None
    delayed_plant = dataclasses.replace(plants[1], delay_steps=1)
    assert parameter_values([plants[0], delayed_plant], controllers[:2]) is None
    larger = dataclasses.replace(plants[1], Phi=np.eye(3))  # a matrix of another shape
    assert parameter_values([plants[0], larger], controllers[:2]) is None
    assert parameter_values([larger, plants[0]], controllers[:2]) is None
    doubled = [dataclasses.replace(c, kp=2 * c.kp) for c in controllers]
    assert parameter_values(plants, doubled) is not None
    # One controller object shared by several loops (as a sweep's), read once.
    first = controllers[0]
    shared = [first, first, dataclasses.replace(first, kp=2 * first.kp), first]
    values = batch_rollout.parameter_values(plants, shared)
    for row, plant, controller in zip(values, plants, shared, strict=True):
        np.testing.assert_array_equal(row, engine.rollout_structure(plant, controller)[2])
    assert parameter_values(plants, [*shared[:3], other[3]]) is None


@needs_cc
def test_lanes_fractional_delay(tmp_path, monkeypatch) -> None:
    """A fractional dead time (Γ1 and the input register) in the lanes as alone, and its
    rows alone as the whole record's."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(batch_rollout, "_compiled_each", None)  # the lanes, not each alone
    loops = _loops([compile_experiment(delayed(1.0 + 0.5 * i, 2.0 - 0.4 * i)) for i in range(3)])
    batched = simulate_batch(*loops, divergence_limit=1e6, evaluator="c")
    _assert_as_alone(batched, loops, "c", 1e6)
    _assert_rows_as_batch(rollout_outputs(*loops, divergence_limit=1e6, evaluator="c"), batched)


# ``rollout_outputs``: y, y before the sample and u only. Reference: ``simulate_batch``'s
# trajectories of the same loops (bit for bit in C: the same lane arithmetic, other
# stores), and ``simulate`` of each loop alone for its divergence.


def _assert_rows_as_batch(outputs, batched) -> None:
    """Each unflagged row equals the batch's trajectory's (bitwise); the flagged ones are
    exactly those the batch rejected."""
    assert outputs.flagged.tolist() == [isinstance(r, SimulationDivergedError) for r in batched]
    for name in ("y", "y_before_sample", "u"):
        rows = getattr(outputs, name)
        assert rows.flags.c_contiguous and rows.shape == (len(batched), batched[0].t.size)
        for i, result in enumerate(batched):
            if not outputs.flagged[i]:
                np.testing.assert_array_equal(rows[i], getattr(result, name)[0], err_msg=name)


def _mc_loops(count: int, unstable: int | None = None):
    """``count`` MC loops, every third with amplitude 1.5; Φ of ``unstable`` scaled by 1.05."""
    loops = _loops([compile_experiment(_mc(i, 1.0 + 0.5 * (i % 3 == 1))) for i in range(count)])
    if unstable is not None:
        loops[0][unstable] = dataclasses.replace(loops[0][unstable],
                                                 Phi=1.05 * loops[0][unstable].Phi)
    return loops


@needs_cc
def test_rollout_outputs_lanes_as_simulate_batch(tmp_path, monkeypatch) -> None:
    """61 variants (not a whole number of blocks; two steps a period, the last padded),
    two amplitudes, one diverging: the rows bit for bit, the diverging one flagged."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    loops = _mc_loops(61, unstable=17)
    monkeypatch.setattr(batch_rollout, "simulate_batch", None)  # the row lanes, no fallback
    outputs = rollout_outputs(*loops, divergence_limit=1e6, evaluator="c")
    monkeypatch.undo()
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    _assert_rows_as_batch(outputs, simulate_batch(*loops, divergence_limit=1e6, evaluator="c"))
    assert outputs.flagged.tolist() == [i == 17 for i in range(61)]


@pytest.mark.parametrize("threshold", [0, 1000], ids=["batch_axis", "each_alone"])
def test_rollout_outputs_vm_both_sides_of_the_threshold(threshold, monkeypatch) -> None:
    """The virtual machine: on the batch axis (threshold 0) or each loop alone (below the
    threshold), the rows equal each loop alone to 1e-12; the diverging one flagged."""
    monkeypatch.setattr(batch_rollout, "_BATCH_AXIS_FROM", threshold)
    loops = _mc_loops(5, unstable=3)
    batched = simulate_batch(*loops, divergence_limit=1e6)
    ran = {r.backend for r in batched if not isinstance(r, SimulationDivergedError)}
    assert ran == {"numpy-batch" if threshold == 0 else "vm"}
    outputs = rollout_outputs(*loops, divergence_limit=1e6)
    assert outputs.flagged.tolist() == [False, False, False, True, False]
    for i, loop in enumerate(zip(*loops, strict=True)):
        if i == 3:
            continue
        alone = simulate(*loop, divergence_limit=1e6, backend="compiled", evaluator="vm")
        for name in ("y", "y_before_sample", "u"):
            np.testing.assert_allclose(getattr(outputs, name)[i], getattr(alone, name)[0],
                                       rtol=1e-12, atol=1e-12, err_msg=name)


def test_rollout_outputs_without_compiler(tmp_path, monkeypatch) -> None:
    """CC naming no binary: the rows of the virtual machine's loops, the divergence flagged."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    monkeypatch.setenv("CC", "/nonexistent")
    caches = (batch_rollout._lane_rows, batch_rollout._lane_scan, engine._c_scan)
    for cache in caches:
        cache.cache_clear()
    try:
        loops = _mc_loops(4, unstable=2)
        outputs = rollout_outputs(*loops, divergence_limit=1e6, evaluator="c")
        _assert_rows_as_batch(outputs, simulate_batch(*loops, divergence_limit=1e6))
        assert not list(tmp_path.glob("c/*.so"))
        # The row lanes failed: the full lanes (the same period) are not tried again.
        assert batch_rollout._lane_scan.cache_info().currsize == 0
    finally:
        for cache in caches:
            cache.cache_clear()


@needs_cc
def test_each_loop_in_c_reads_the_reference_derivatives_once(tmp_path, monkeypatch) -> None:
    """Computed torque reads r, ṙ, r̈: without the lanes each loop runs ``simulate`` on the
    signals as given (it adds the derivatives itself): as alone, and one library only
    (derivatives added twice would trace and build a second period)."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(batch_rollout, "_lane_scan", lambda *args: (None, "no lanes here"))
    controller = FAMILIES["computed_torque"]
    plant, x0, n_inputs, n_outputs, _ = contract_loop(controller)
    signals = contract_signals(50, plant.h, n_inputs, n_outputs)
    loops = ([plant] * 3, [x0] * 3, [controller] * 3, [signals] * 3)
    _assert_as_alone(simulate_batch(*loops, evaluator="c"), loops, "c", 1e9)
    assert len(list(tmp_path.glob("c/*.so"))) == 1


@needs_cc
@pytest.mark.parametrize("feedthrough", [0.0, 0.5])
def test_rollout_outputs_feedthrough_keeps_y_before_the_sample(feedthrough, tmp_path,
                                                              monkeypatch) -> None:
    """With D ≠ 0 y jumps at the sample (y⁺ ≠ y⁻) and both rows are stored; without, one
    row serves both (the same expression of the period). Either way the rows are
    simulate_batch's bit for bit."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    pipelines = [compile_experiment(_mc(i)) for i in range(9)]
    plants = [dataclasses.replace(discretize(from_transfer_function(
        [feedthrough, 1.0 + 0.1 * i, 2.0], [1.0, 0.5, 2.0]), pipelines[0].sampled_plant.h))
        for i in range(9)]
    loops = (plants, [np.zeros(2)] * 9, [p.controller for p in pipelines],
             [p.signals for p in pipelines])
    outputs = rollout_outputs(*loops, evaluator="c")
    batched = simulate_batch(*loops, evaluator="c")
    _assert_rows_as_batch(outputs, batched)
    assert np.shares_memory(outputs.y_before_sample, outputs.y) == (feedthrough == 0.0)
    if feedthrough:
        assert not np.array_equal(outputs.y_before_sample, outputs.y)


def _initial_state_loops():
    """Loops whose initial states differ in every input ``engine._initial_state`` reads:
    x0 zero, -0.0 and not, output disturbance and noise at t = 0, r_before, a biproper
    plant (D), a dead time, and state-feedback families (measuring the state, or an
    observer's x̂(0)); several share objects, as a sweep's variants do."""
    t = np.arange(20) * 0.005

    def signals(r_before: float, d_out: float, noise: float) -> SampledSignals:
        first = np.zeros((1, t.size))
        return SampledSignals(t=t, r=np.ones((1, t.size)), d_in=np.zeros((1, t.size)),
                              d_out=first + d_out, noise=first + noise,
                              r_before=np.array([r_before]))

    quiet, noisy = signals(0.0, 0.0, 0.0), signals(0.3, -0.2, 0.05)
    lag = discretize(from_transfer_function([1.0], [1.0, 0.9, 1.0], 0.03), 0.005)
    biproper = discretize(from_transfer_function([1.0, 1.0], [1.0, 2.0, 1.0]), 0.005)
    loops = []
    for family in ("pid", "lqr", "lqr-kalman-limits", "state_feedback-integral-luenberger"):
        for plant in (lag, biproper):
            for x0 in ([0.0, 0.0], [-0.0, 0.0], [0.4, -1.5], [0.4, -1.5]):
                for s in (quiet, noisy, signals(0.3, -0.2, 0.05)):
                    loops.append((plant, np.array(x0), FAMILIES[family], s))
    return loops


def test_initial_states_as_each_loop_alone(monkeypatch) -> None:
    """Bit for bit ``engine._initial_state`` of each loop alone (the reference), computed
    once per distinct input: one call for 40 MC variants of one compile_experiments."""
    from ctrlrun.compile import compile_experiments

    by_structure: dict[tuple, list] = {}  # loops of one state size, as a batch is
    for loop in _initial_state_loops():
        by_structure.setdefault((id(loop[0]), id(loop[2])), []).append(loop)
    mc = _loops(compile_experiments([_mc(i) for i in range(40)]))
    groups = [*[list(zip(*loops, strict=True)) for loops in by_structure.values()], mc]
    calls = []
    counted = batch_rollout._initial_state
    monkeypatch.setattr(batch_rollout, "_initial_state",
                        lambda *loop: calls.append(1) or counted(*loop))
    for plants, x0s, controllers, signals in groups:
        states = batch_rollout._initial_states(plants, x0s, controllers, signals)
        for state, *loop in zip(states, plants, x0s, controllers, signals, strict=True):
            assert state.tobytes() == engine._initial_state(*loop).tobytes()
    # Per family and plant: 3 x0 bit patterns (of 4) with each of the 2 shared signals,
    # plus the 4 loops of signals made anew (equal values, not shared) -> 10 calls.
    assert len(calls) == 4 * 2 * 10 + 1


def test_initial_state_of_a_pid_in_closed_form() -> None:
    """The PID's [I, D, e_d] at rest: e_d = c·r⁻ − (C x0 + d_out(0) + n(0)) (hand-written)."""
    plant, x0, controller, s = _initial_state_loops()[11]  # pid, lag, x0 [0.4, -1.5], noisy
    state = batch_rollout._initial_states([plant], [x0], [controller], [s])[0]
    y0 = plant.C[0] @ x0 - 0.2 + 0.05
    past_inputs = [0.0] * (plant.n_augmented - 2)  # the dead time's register, at rest
    np.testing.assert_allclose(state, [*x0, *past_inputs, 0.0, 0.0, controller.c * 0.3 - y0],
                               rtol=1e-15, atol=1e-15)


def test_rollout_outputs_of_no_loops_is_empty() -> None:
    """Zero variants: empty rows, nothing flagged (no first loop to read a layout from)."""
    outputs = rollout_outputs([], [], [], [], evaluator="c")
    assert outputs.y.shape[0] == outputs.u.shape[0] == outputs.flagged.size == 0
