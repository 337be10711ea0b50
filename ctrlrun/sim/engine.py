"""The sampled-data closed loop: a discrete controller, a ZOH plant between samples.

One period is: measure y (plant output + output disturbance + noise) at the sample
(and the plant state, for a controller that ``measures_state``), run the controller
once, hold u for ``substeps`` plant steps of ``dt`` while input disturbances add to it.
The controller measures y at t_k⁻ (a direct feedthrough D shows the previous input);
the recorded y is y at t_k⁺, with the new input applied. The same period function runs
two ways: traced into CasADi and rolled out in compiled code, or called from a Python
loop with NumPy — needed by controllers that call a solver every sample. The traced
period is evaluated by CasADi's virtual machine (``evaluator="vm"``: blocks of periods
unrolled in C++ by ``mapaccum``) or as C with a C loop over the periods, built by the
system compiler (``evaluator="c"``, ``ctrlrun.sim.native``; the virtual machine when no
compiler works).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np

from ctrlrun.controllers import Controller
from ctrlrun.errors import SimulationDivergedError
from ctrlrun.sim.ops import NUMPY, Ops, casadi_ops
from ctrlrun.sim.signals import SampledSignals

__all__ = ["Evaluator", "SampledPlant", "Trajectory", "checked_trajectory", "loop_layout",
           "rollout_structure", "simulate", "trajectory_of"]

Progress = Callable[[int, int], None]
Evaluator = Literal["vm", "c"]
# Plant steps per block of the virtual machine: its block is unrolled (grows with it).
_STEPS_PER_BLOCK = 100
# Periods per call of the compiled C loop (a call from Python per chunk, for progress).
_C_PERIODS_PER_CALL = 100_000


class SampledPlant(Protocol):
    """What the engine needs of a plant stepped every ``h`` (s) with its input held.

    ``DiscretePlant`` (exact ZOH of a linear plant) and ``SampledNonlinearPlant``
    (integrated nonlinear plant) keep it. The state ξ has ``n_augmented`` entries, the
    plant state first; ``traceable`` says ``step`` and the outputs can take CasADi
    symbols (else only the Python loop runs it). ``matrices`` (optional) names the
    array fields that enter the traced rollout as inputs, like a controller's gains:
    the rollout is cached on their nonzero pattern and on the other fields, which must
    be hashable by value.
    """

    h: float
    traceable: bool

    @property
    def n_states(self) -> int: ...

    @property
    def n_inputs(self) -> int: ...

    @property
    def n_outputs(self) -> int: ...

    @property
    def n_augmented(self) -> int: ...

    def initial_state(self, x0: np.ndarray, u0: np.ndarray | None = None) -> np.ndarray: ...

    def step(self, xi: Any, u: Any, ops: Ops) -> Any: ...

    def output(self, xi: Any, ops: Ops) -> Any: ...

    def output_after(self, xi: Any, u: Any, ops: Ops) -> Any: ...


@dataclass(frozen=True)
class Trajectory:
    """Recorded loop signals; columns are samples of the grid ``t`` (s).

    ``y`` is the output at t_k⁺ (the new input applied), ``y_before_sample`` at t_k⁻
    (what a controller sampling then measures, before noise); they differ only by a
    direct feedthrough. ``y_measured`` is ``y_before_sample`` plus the noise.
    ``backend`` is what ran the loop: ``vm`` (traced, CasADi's virtual machine), ``c``
    (traced, compiled C) or ``python`` (the Python loop); ``backend_note`` says why it is
    not the evaluator asked for, when it is not.
    """

    t: np.ndarray
    y: np.ndarray
    y_measured: np.ndarray
    u: np.ndarray
    x: np.ndarray
    internals: np.ndarray
    backend: str
    y_before_sample: np.ndarray
    backend_note: str | None = None


@dataclass(frozen=True)
class _Layout:
    """Sizes of one period's input and output vectors.

    ``n_references`` is the reference's channels: one per output, or one per input
    for an open loop (u = r).
    """

    substeps: int
    n_outputs: int
    n_inputs: int
    n_states: int
    n_internals: int
    n_references: int

    @property
    def period_inputs(self) -> int:
        return (self.n_references + self.n_outputs
                + self.substeps * (self.n_inputs + self.n_outputs))

    @property
    def step_outputs(self) -> int:
        return 2 * self.n_outputs + self.n_states

    @property
    def period_outputs(self) -> int:
        return self.n_inputs + self.n_internals


def simulate(
    plant: SampledPlant,
    x0: np.ndarray,
    controller: Controller,
    signals: SampledSignals,
    *,
    divergence_limit: float = 1e9,
    backend: Literal["auto", "compiled", "python"] = "auto",
    evaluator: Evaluator = "vm",
    progress: Progress | None = None,
) -> Trajectory:
    """Run the closed loop over ``signals.t``; return every recorded signal.

    ``backend`` chooses the path: the traced loop (``compiled``), the Python loop
    (``python``) or the traced loop where plant and controller allow (``auto``).
    ``evaluator`` chooses what evaluates the traced loop (``vm`` or ``c``); it does not
    apply to the Python loop.

    Raises
    ------
    SimulationDivergedError
        A state, output or input became non-finite or exceeded ``divergence_limit``.
    """
    if getattr(controller, "reads_reference_derivatives", False):
        signals = signals.with_derivatives()
    layout, n_periods = loop_layout(plant, controller, signals)
    inputs = _period_inputs(signals, layout, n_periods)
    state0 = _initial_state(plant, x0, controller, signals)
    # A plant that cannot be traced (CVODES) runs in the Python loop, whatever is asked.
    use_compiled = plant.traceable and (
        backend == "compiled" or (backend == "auto" and controller.traceable))
    if use_compiled:
        steps, periods, ran, note = _rollout_compiled(
            plant, controller, layout, state0, inputs, divergence_limit, progress, evaluator)
    else:
        steps, periods = _rollout_python(plant, controller, layout, state0, inputs,
                                         divergence_limit, progress)
        ran, note = "python", _python_note(plant, controller, backend, evaluator)
    return checked_trajectory(signals, layout, steps, periods, divergence_limit, ran, note)


def loop_layout(plant: SampledPlant, controller: Controller, signals: SampledSignals
                ) -> tuple[_Layout, int]:
    """The period layout of a loop and its number of controller periods."""
    substeps = max(1, round(controller.sample_time / plant.h))
    layout = _Layout(substeps, plant.n_outputs, plant.n_inputs, plant.n_states,
                     len(controller.internal_names), signals.r.shape[0])
    return layout, math.ceil(signals.t.size / substeps)


def _initial_state(plant: SampledPlant, x0: np.ndarray, controller: Controller,
                   signals: SampledSignals) -> np.ndarray:
    """[ξ; z] at k = 0: the plant from ``x0``, the controller at rest before the first sample."""
    xi0 = plant.initial_state(x0)
    y0 = plant.output(xi0, NUMPY) + signals.d_out[:, 0] + signals.noise[:, 0]
    if controller.measures_state:
        y0 = np.concatenate([y0, xi0[: plant.n_states]])
    return np.concatenate([xi0, controller.initial_state(signals.r_before, y0)])


def checked_trajectory(signals: SampledSignals, layout: _Layout, steps: np.ndarray,
                       periods: np.ndarray, divergence_limit: float, ran: str,
                       note: str | None = None) -> Trajectory:
    """The Trajectory of a rollout's per-step and per-period columns (raises
    SimulationDivergedError where it left ``divergence_limit``)."""
    trajectory = trajectory_of(signals, layout, steps, periods, ran, note)
    _check_divergence(trajectory, divergence_limit, steps[:, : signals.t.size])
    return trajectory


def trajectory_of(signals: SampledSignals, layout: _Layout, steps: np.ndarray,
                  periods: np.ndarray, ran: str, note: str | None = None) -> Trajectory:
    """The Trajectory of a rollout's per-step and per-period columns, unchecked; its
    signals are views of them but u and internals held over several steps and
    y_measured."""
    n_samples = signals.t.size
    substeps = layout.substeps
    steps = steps[:, :n_samples]
    held = periods if substeps == 1 else np.repeat(periods, substeps, axis=1)
    u, internals = held[: layout.n_inputs, :n_samples], held[layout.n_inputs:, :n_samples]
    ny = layout.n_outputs
    before = steps[ny: 2 * ny]
    return Trajectory(
        t=signals.t,
        y=steps[:ny],
        y_measured=before + signals.noise,
        u=u,
        x=steps[2 * ny:],
        internals=internals,
        backend=ran,
        y_before_sample=before,
        backend_note=note,
    )


def _python_note(plant: SampledPlant, controller: Controller, backend: str,
                 evaluator: Evaluator) -> str | None:
    """Why the C evaluator asked for did not run: the loop took the Python path."""
    if evaluator != "c":
        return None
    why = ("the Python path was asked for" if backend == "python"
           else "the plant cannot be traced (cvodes)" if not plant.traceable
           else f"the {type(controller).__name__} runs in Python every sample")
    return f"backend c applies to the traced loop; this loop ran in Python: {why}"


def _period(plant: SampledPlant, controller: Controller, layout: _Layout,
            state: Any, inputs: Any, ops: Ops) -> tuple[Any, Any, Any]:
    """One controller period: (next state, per-step [y(t⁺); y(t⁻); x] stacked, [u; internals])."""
    ny, nu, S = layout.n_outputs, layout.n_inputs, layout.substeps
    n_xi = plant.n_augmented
    xi, z = state[:n_xi], state[n_xi:]
    nr = layout.n_references
    r0, noise0 = inputs[:nr], inputs[nr: nr + ny]
    d_in = inputs[nr + ny: nr + ny + nu * S]
    d_out = inputs[nr + ny + nu * S:]
    measured = plant.output(xi, ops) + d_out[:ny] + noise0
    if controller.measures_state:
        measured = ops.vertcat(measured, xi[: plant.n_states])
    z_next, u, internals = controller.step(z, r0, measured, ops)
    recorded = []
    for j in range(S):
        applied = u + d_in[j * nu: (j + 1) * nu]
        disturbance = d_out[j * ny: (j + 1) * ny]
        recorded.append(plant.output_after(xi, applied, ops) + disturbance)
        recorded.append(plant.output(xi, ops) + disturbance)
        recorded.append(xi[: plant.n_states])
        xi = plant.step(xi, applied, ops)
    return ops.vertcat(xi, z_next), ops.vertcat(*recorded), ops.vertcat(u, internals)


def _period_inputs(signals: SampledSignals, layout: _Layout, n_periods: int) -> np.ndarray:
    """Per-period input columns: [r, noise at the sample; d_in, d_out at every step]."""
    S = layout.substeps
    total = n_periods * S

    def padded(rows: np.ndarray) -> np.ndarray:
        extra = total - rows.shape[1]
        return np.pad(rows, ((0, 0), (0, extra)), mode="edge") if extra else rows

    r, noise = padded(signals.r), padded(signals.noise)
    d_in, d_out = padded(signals.d_in), padded(signals.d_out)
    return np.vstack([
        r[:, ::S],
        noise[:, ::S],
        d_in.reshape(layout.n_inputs * S, n_periods, order="F"),
        d_out.reshape(layout.n_outputs * S, n_periods, order="F"),
    ])


def _rollout_python(plant: SampledPlant, controller: Controller, layout: _Layout,
                    state0: np.ndarray, inputs: np.ndarray, limit: float,
                    progress: Progress | None) -> tuple[np.ndarray, np.ndarray]:
    n_periods = inputs.shape[1]
    S = layout.substeps
    steps = np.empty((layout.step_outputs, n_periods * S))
    periods = np.empty((layout.period_outputs, n_periods))
    state = state0
    report_every = max(1, n_periods // 100)
    for k in range(n_periods):
        state, recorded, held = _period(plant, controller, layout, state, inputs[:, k], NUMPY)
        steps[:, k * S: (k + 1) * S] = recorded.reshape(layout.step_outputs, S, order="F")
        periods[:, k] = held
        if not np.all(np.isfinite(state)) or np.max(np.abs(state), initial=0.0) > limit:
            steps[:, (k + 1) * S:] = np.nan
            periods[:, k + 1:] = np.nan
            break
        if progress is not None and k % report_every == 0:
            progress(k, n_periods)
    if progress is not None:
        progress(n_periods, n_periods)
    return steps, periods


def _rollout_compiled(plant: SampledPlant, controller: Controller, layout: _Layout,
                      state0: np.ndarray, inputs: np.ndarray, limit: float,
                      progress: Progress | None, evaluator: Evaluator,
                      ) -> tuple[np.ndarray, np.ndarray, str, str | None]:
    """Roll the traced period out over every period; also return what evaluated it
    (``vm`` or ``c``) and why not C where C was asked for."""
    template, key, values = rollout_structure(plant, controller)
    note = None
    if evaluator == "c":
        scan, note = _c_scan(key, template, layout, state0.size)
        if scan is not None:
            return (*_rollout_c(scan, values, layout, state0, inputs, progress), "c", None)
        note = f"backend c fell back to the virtual machine: {note}"
    block = functools.partial(_vm_block, key, template, layout, state0.size)
    return (*_rollout_vm(block, values, layout, state0, inputs, progress), "vm", note)


def rollout_structure(plant: SampledPlant, controller: Controller
                      ) -> tuple[Controller, _Keyed, np.ndarray]:
    """(controller template, plant structure key, parameter values) of a traced loop.

    The template and the key are what the compiled rollout is cached on: the loop's
    structure, not its values (gains zeroed; the plant's ``matrices`` replaced by their
    nonzero patterns). ``values`` are the gains, then the matrices' nonzeros (column by
    column): the inputs that make the cached rollout this loop.
    """
    template = dataclasses.replace(controller, **dict.fromkeys(controller.parameters, 0.0))
    gains = [float(getattr(controller, name)) for name in controller.parameters]
    patterns, entries = {}, []
    for name in getattr(plant, "matrices", ()):
        value = getattr(plant, name)
        if value is not None:
            patterns[name] = np.asarray(value) != 0
            entries.append(_nonzeros(value))
    values = np.concatenate([np.array(gains, dtype=float), *entries])
    structure = dataclasses.replace(plant, **patterns) if patterns else plant
    return template, _Keyed(structure), values


def _nonzeros(value: np.ndarray) -> np.ndarray:
    """Nonzero entries of a vector or matrix in CasADi's order (column by column)."""
    columns = _as_matrix(np.asarray(value, dtype=float)).T
    return columns[columns != 0]


def _as_matrix(array: np.ndarray) -> np.ndarray:
    """A matrix as it is, a vector as one column."""
    return array if array.ndim == 2 else array.reshape(-1, 1)


def _rollout_c(scan: Callable[..., None], values: np.ndarray, layout: _Layout,
               state0: np.ndarray, inputs: np.ndarray, progress: Progress | None
               ) -> tuple[np.ndarray, np.ndarray]:
    """The compiled C loop over the periods, in chunks of ``_C_PERIODS_PER_CALL``."""
    n_periods = inputs.shape[1]
    S = layout.substeps
    columns = np.asfortranarray(inputs)
    steps = np.empty((layout.step_outputs * S, n_periods), order="F")
    periods = np.empty((layout.period_outputs, n_periods), order="F")
    state = np.array(state0, dtype=float)
    for start in range(0, n_periods, _C_PERIODS_PER_CALL):
        window = slice(start, start + _C_PERIODS_PER_CALL)
        scan(state, columns[:, window], values, steps[:, window], periods[:, window])
        if progress is not None:
            progress(min(start + _C_PERIODS_PER_CALL, n_periods), n_periods)
    return steps.reshape(layout.step_outputs, n_periods * S, order="F"), periods


def _rollout_vm(block_of: Callable[[int], Any], values: np.ndarray, layout: _Layout,
                state0: np.ndarray, inputs: np.ndarray, progress: Progress | None
                ) -> tuple[np.ndarray, np.ndarray]:
    """The virtual machine's block (``block_of(periods)``) over consecutive blocks."""
    n_periods = inputs.shape[1]
    per_block = max(1, min(n_periods, _STEPS_PER_BLOCK // layout.substeps))
    n_blocks = math.ceil(n_periods / per_block)
    total = n_blocks * per_block
    S = layout.substeps
    columns = np.asfortranarray(np.pad(inputs, ((0, 0), (0, total - n_periods)), mode="edge"))
    steps = np.zeros((layout.step_outputs * S, total), order="F")
    periods = np.zeros((layout.period_outputs, total), order="F")
    state = np.array(state0, dtype=float)
    states = np.zeros((state0.size, per_block), order="F")
    buffer, evaluate = block_of(per_block).buffer()
    # mapaccum maps every non-accumulated input: the parameters come once per period.
    values = np.asfortranarray(np.tile(values[:, None], per_block)).ravel("F")
    buffer.set_arg(0, memoryview(state))
    buffer.set_arg(2, memoryview(values))
    buffer.set_res(0, memoryview(states.reshape(-1, order="F")))
    report_every = max(1, n_blocks // 50)
    for b in range(n_blocks):
        window = slice(b * per_block, (b + 1) * per_block)
        buffer.set_arg(1, memoryview(columns[:, window].reshape(-1, order="F")))
        buffer.set_res(1, memoryview(steps[:, window].reshape(-1, order="F")))
        buffer.set_res(2, memoryview(periods[:, window].reshape(-1, order="F")))
        evaluate()
        state[:] = states[:, -1]
        if progress is not None and b % report_every == 0:
            progress(b * per_block, n_periods)
    if progress is not None:
        progress(n_periods, n_periods)
    return steps.reshape(layout.step_outputs, total * S, order="F"), periods[:, :n_periods]


@functools.lru_cache(maxsize=32)
def _period_function(plant_key: _Keyed, template: Controller, layout: _Layout,
                     n_state: int) -> Any:
    """CasADi SX function of one period, traced once.

    The controller's ``parameters`` (its gains) and the nonzeros of the plant's
    ``matrices`` are symbolic inputs (``rollout_structure`` gives their values), so one
    traced period serves every gain set and every plant of the same loop structure — a
    tuning sweep or a Monte Carlo over plant parameters traces once.
    """
    import casadi as ca

    ops = casadi_ops()
    state = ca.SX.sym("state", n_state)
    period_inputs = ca.SX.sym("inputs", layout.period_inputs)
    n_gains = len(template.parameters)
    patterns = {name: getattr(plant_key.plant, name)
                for name in getattr(plant_key.plant, "matrices", ())
                if getattr(plant_key.plant, name) is not None}
    values = ca.SX.sym("parameters", n_gains + sum(int(p.sum()) for p in patterns.values()))
    controller = dataclasses.replace(
        template, **{name: values[i] for i, name in enumerate(template.parameters)})
    symbolic, start = {}, n_gains
    for name, pattern in patterns.items():
        columns = _as_matrix(pattern)
        cols, rows = np.nonzero(columns.T)
        sparsity = ca.Sparsity.triplet(*columns.shape, rows.tolist(), cols.tolist())
        symbolic[name] = ca.SX(sparsity, values[start: start + rows.size])
        start += rows.size
    plant = dataclasses.replace(plant_key.plant, **symbolic)
    # Common subexpressions merged (a model's sin(θ) written four times is computed once):
    # about a third fewer instructions for the nonlinear plants, the same values.
    # Dense outputs: both evaluators write them into full NumPy arrays.
    outputs = _period(plant, controller, layout, state, period_inputs, ops)
    return ca.Function("period", [state, period_inputs, values],
                       [ca.densify(output) for output in outputs], {"cse": True})


@functools.lru_cache(maxsize=32)
def _vm_block(plant_key: _Keyed, template: Controller, layout: _Layout, n_state: int,
              per_block: int) -> Any:
    """``per_block`` periods unrolled in C++ for CasADi's virtual machine."""
    period = _period_function(plant_key, template, layout, n_state)
    return period.mapaccum("block", per_block, [0], [0]).expand()


@functools.lru_cache(maxsize=32)
def _c_scan(plant_key: _Keyed, template: Controller, layout: _Layout, n_state: int
            ) -> tuple[Callable[..., None] | None, str | None]:
    """The period as C with a loop over periods, compiled; or (None, why it did not build)."""
    from ctrlrun.sim.native import compile_scan

    return compile_scan(_period_function(plant_key, template, layout, n_state))


@dataclass(frozen=True, eq=False)
class _Keyed:
    """Hashable by value wrapper of a sampled plant (its arrays compared by bytes)."""

    plant: SampledPlant

    def _key(self) -> tuple:
        return tuple(v.tobytes() + str(v.shape).encode() if isinstance(v, np.ndarray) else v
                     for v in vars(self.plant).values())

    def __hash__(self) -> int:
        return hash(self._key())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Keyed) and self._key() == other._key()


def _check_divergence(trajectory: Trajectory, limit: float, recorded: np.ndarray) -> None:
    """Raise where y, u or x first became non-finite or exceeded ``limit``.

    ``recorded`` is the per-step block y, x are rows of: one pass over it (contiguous, a
    fraction of the time of its strided rows) and over u settles a run that stayed bounded.
    """
    if np.all(np.abs(recorded) <= limit) and np.all(np.abs(trajectory.u) <= limit):
        return
    _check_undefined_law(trajectory, limit)
    for name, rows in (("y", trajectory.y), ("u", trajectory.u), ("x", trajectory.x)):
        if np.all(np.abs(rows) <= limit):  # finite and within the limit: nothing to locate
            continue
        bad = ~np.isfinite(rows) | (np.abs(np.nan_to_num(rows, nan=np.inf)) > limit)
        if bad.any():
            column = int(np.argmax(bad.any(axis=0)))
            row = int(np.argmax(bad[:, column]))
            value = rows[row, column]
            label = name if rows.shape[0] == 1 else f"{name}{row + 1}"
            what = "became non-finite" if not np.isfinite(value) else f"exceeded {limit:g}"
            t = float(trajectory.t[column])
            raise SimulationDivergedError(
                f"simulation diverged at t = {t:.6g} s: {label} {what} "
                f"(value {value:.4g}); the closed loop is unstable or the step is too large",
                stage="simulate",
                t=t,
            )


def _check_undefined_law(trajectory: Trajectory, limit: float) -> None:
    """Raise when u became non-finite while the plant was still finite and in range: the
    controller's law is undefined there (a division by zero, a function off its domain),
    which no instability explains."""
    u_bad = ~np.isfinite(trajectory.u).all(axis=0)
    if not u_bad.any():
        return
    column = int(np.argmax(u_bad))
    plant = np.vstack([trajectory.y, trajectory.x])[:, : column + 1]
    if not (np.isfinite(plant).all() and np.all(np.abs(plant) <= limit)):
        return
    row = int(np.argmax(~np.isfinite(trajectory.u[:, column])))
    label = "u" if trajectory.u.shape[0] == 1 else f"u{row + 1}"
    t = float(trajectory.t[column])
    raise SimulationDivergedError(
        f"simulation stopped at t = {t:.6g} s: the controller's output {label} became "
        f"non-finite (value {trajectory.u[row, column]:.4g}) while the plant was finite: the "
        f"control law is undefined there (a division by zero or a function outside its "
        f"domain, e.g. b(x) = 0 in a sliding-mode model)", stage="simulate", t=t)
