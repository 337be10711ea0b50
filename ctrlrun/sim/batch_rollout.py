"""Many loops of one structure rolled out at once, the variants along a batch axis.

With ``evaluator="c"`` the traced period runs as lane-batched C (``native_lanes``): one
call rolls out every variant, bit for bit as the compiled loop of each alone, and flags
those whose values left the divergence limit, so that only they go through the
engine's checks. Otherwise (or where C does not build) the period is the engine's own
(``engine._period``), evaluated with NumPy on arrays whose last axis is the variant: a
state is (entries, variants), a gain is (variants,), a plant matrix (rows, columns,
variants); one Python loop over the periods serves every variant. Both write each
variant's columns into one contiguous block, and its Trajectory is made of views of it.
The loops must share their structure (``engine.rollout_structure``: the same controller
settings but the gains, the same plant nonzero pattern, sample times and grid; checked
by :func:`parameter_values` on the stacked matrices, without a key per loop); their
values, initial states and signals may all differ. Below ``_BATCH_AXIS_FROM`` variants
the batch axis costs more than each loop alone on CasADi's virtual machine, which then
runs. :func:`rollout_outputs` records only what a sweep's metrics read (y, y before the
sample and u, one row of samples per variant and signal) and flags the variants the
engine's checks could reject.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Sequence
from typing import Any

import numpy as np

from ctrlrun.controllers import Controller
from ctrlrun.errors import SimulationDivergedError
from ctrlrun.plants.discretize import DiscretePlant
from ctrlrun.sim.engine import (
    Evaluator,
    SampledPlant,
    Trajectory,
    _c_scan,
    _initial_state,
    _Layout,
    _period,
    _period_function,
    _period_inputs,
    checked_trajectory,
    loop_layout,
    rollout_structure,
    simulate,
    trajectory_of,
)
from ctrlrun.sim.native_lanes import LaneRows, LaneScan, compile_lane_rows, compile_lanes
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.signals import SampledSignals

__all__ = ["BATCH", "BatchOutputs", "parameter_values", "rollout_outputs",
           "simulate_batch"]

# The NumPy batch axis pays from about 200 variants: measured on the MSD PID loop
# (5000 periods, OPENBLAS_NUM_THREADS=1) it takes 0.73 s whatever the count (~145 us a
# period of NumPy calls) plus 1.5 ms a variant, where CasADi's virtual machine runs one
# loop alone in 4.9 ms (~1 us a period): even at 210 variants.
_BATCH_AXIS_FROM = 200


@dataclasses.dataclass(frozen=True)
class BatchOutputs:
    """What a sweep's metrics read of each loop: ``y``, ``y_before_sample`` and ``u``
    (variants, samples), each C-contiguous (a variant's row contiguous), of the first
    output and input; ``flagged`` (variants,) where a rollout value the engine's
    divergence check watches left ±limit or was not finite (a superset of the loops
    ``simulate`` rejects: only those need it again; their rows are not to be used).
    Without a feedthrough y before and after the sample are equal bit for bit and
    ``y_before_sample`` is ``y`` itself (one array: write both or neither)."""

    y: np.ndarray
    y_before_sample: np.ndarray
    u: np.ndarray
    flagged: np.ndarray


def _mv(matrix: Any, x: np.ndarray) -> np.ndarray:
    """M·x per variant: M (rows, columns, variants) or shared (rows, columns)."""
    matrix = np.asarray(matrix)
    if matrix.ndim == 2:
        return matrix @ x
    return np.einsum("rcn,cn->rn", matrix, x)


def _vertcat(*parts: Any) -> np.ndarray:
    """Rows stacked; a (variants,) vector is one row."""
    return np.concatenate([part if part.ndim == 2 else part[None] for part in parts])


BATCH = dataclasses.replace(NUMPY, name="numpy-batch", mv=_mv, vertcat=_vertcat)


def parameter_values(plants: Sequence[SampledPlant], controllers: Sequence[Controller]
                     ) -> np.ndarray | None:
    """(variants, parameters): each loop's ``rollout_structure`` values, or None where a
    loop's structure is not the first one's.

    The structure is compared as ``rollout_structure`` keys it, field by field and with
    the plants' matrices stacked (their nonzero patterns compared in one pass), so that
    no per-loop template or key is built.
    """
    gains = _gains(controllers)
    entries = None if gains is None else _matrix_nonzeros(plants)
    return None if entries is None else np.concatenate([gains, *entries], axis=1)


def _gains(controllers: Sequence[Controller]) -> np.ndarray | None:
    """(variants, gains) of ``parameters``, or None where a controller's type or other
    compared fields differ from the first's; each distinct object read once (a sweep's
    variants mostly share one)."""
    first = controllers[0]
    names = first.parameters
    compared = [f.name for f in dataclasses.fields(first) if f.compare and f.name not in names]
    settings = [getattr(first, name) for name in compared]
    rows: dict[int, int] = {}  # id -> row of ``distinct``; the objects outlive this call
    distinct: list[list[float]] = []
    for c in controllers:
        if id(c) in rows:
            continue
        if type(c) is not type(first) or [getattr(c, name) for name in compared] != settings:
            return None
        rows[id(c)] = len(distinct)
        distinct.append([float(getattr(c, name)) for name in names])
    table = np.array(distinct, dtype=float).reshape(len(distinct), len(names))
    return table[[rows[id(c)] for c in controllers]]


def _matrix_nonzeros(plants: Sequence[SampledPlant]) -> list[np.ndarray] | None:
    """Per ``matrices`` field, the (variants, nonzeros) entries column by column, or None
    where a plant's other fields or a matrix's nonzero pattern differ from the first's."""
    first = plants[0]
    matrices = getattr(first, "matrices", ())
    others = {name: value for name, value in vars(first).items() if name not in matrices}
    keys = vars(first).keys()
    # Plain fields (sizes, delays, sample times) compared as one tuple: a third of the time.
    plain = [name for name, value in others.items() if not isinstance(value, np.ndarray)]
    arrays = [name for name in others if name not in plain]
    plain_of = operator.itemgetter(*plain) if plain else (lambda fields: ())
    plain_values = plain_of(others)
    kind = type(first)
    for plant in plants:
        fields = vars(plant)
        if type(plant) is not kind or fields.keys() != keys or plain_of(fields) != plain_values:
            return None
        if arrays and not all(_same_value(fields[name], others[name]) for name in arrays):
            return None
    entries = []
    for name in matrices:
        values = [getattr(p, name) for p in plants]
        if values[0] is None:
            if any(value is not None for value in values):
                return None
            continue
        if any(value is None for value in values):
            return None
        try:  # shapes compared by the stacking (a ragged list does not stack)
            stacked = np.asarray(values, dtype=float)
        except ValueError:
            return None
        if stacked.shape != (len(plants), *np.shape(values[0])):
            return None
        columns = (stacked.reshape(len(plants), -1, 1) if stacked.ndim == 2
                   else stacked).transpose(0, 2, 1)
        pattern = columns[0] != 0
        if not np.array_equal(columns != 0, np.broadcast_to(pattern, columns.shape)):
            return None
        entries.append(columns[:, pattern])
    return entries


def _same_value(value: Any, first: Any) -> bool:
    """Equal as ``engine._Keyed`` compares a plant's fields (arrays by bytes and shape)."""
    if isinstance(first, np.ndarray) or isinstance(value, np.ndarray):
        return (isinstance(value, np.ndarray) and isinstance(first, np.ndarray)
                and value.shape == first.shape and value.tobytes() == first.tobytes())
    return value == first


def simulate_batch(
    plants: Sequence[SampledPlant],
    x0s: Sequence[np.ndarray],
    controllers: Sequence[Controller],
    signals: Sequence[SampledSignals],
    *,
    divergence_limit: float = 1e9,
    evaluator: Evaluator = "vm",
    lanes: bool = True,
) -> list[Trajectory | SimulationDivergedError]:
    """Every loop's Trajectory, or the divergence it raised.

    Each result equals ``simulate`` of that loop alone; a diverging loop does not
    disturb the others. With ``evaluator="c"`` all run in one call of the lane-batched C
    rollout of their shared structure (``native_lanes``; backend ``c``, bit for bit the
    compiled loop of each alone); where it cannot be written (or ``lanes`` is False:
    the caller found it does not build), each loop runs the compiled C loop alone; where
    C does not build, all run on the NumPy batch axis (backend ``numpy-batch``, equal to
    rounding: the same period evaluated in another order, and a note saying why) — or,
    below ``_BATCH_AXIS_FROM`` variants, each alone as ``simulate(..., backend="compiled")``
    runs it (the virtual machine, and its own note saying why).
    """
    given = signals
    if getattr(controllers[0], "reads_reference_derivatives", False):
        signals = [s.with_derivatives() for s in signals]
    note = None
    if evaluator == "c":
        compiled, why = _compiled(plants, x0s, controllers, signals, given, divergence_limit,
                                  lanes)
        if compiled is not None:
            return compiled
        note = f"backend c fell back to the NumPy batch axis: {why}"
    if len(plants) < _BATCH_AXIS_FROM:
        return _each(plants, x0s, controllers, given, divergence_limit, evaluator)
    layout, n_periods = loop_layout(plants[0], controllers[0], signals[0])
    inputs = np.stack([_period_inputs(s, layout, n_periods) for s in signals], axis=-1)
    state = np.ascontiguousarray(_initial_states(plants, x0s, controllers, signals).T)
    plant = _stacked_plant(plants)
    controller = dataclasses.replace(controllers[0], **{
        name: np.array([float(getattr(c, name)) for c in controllers])
        for name in controllers[0].parameters})
    n = len(plants)
    # Variant-major, as the lanes write them: each period's columns go to every
    # variant's block at once (a transpose of the whole afterwards takes several times as long).
    steps = np.empty((n, n_periods, layout.step_outputs * layout.substeps))
    periods = np.empty((n, n_periods, layout.period_outputs))
    with np.errstate(all="ignore"):  # a diverging variant runs on to inf; it is reported
        for k in range(n_periods):
            state, recorded, held = _period(plant, controller, layout, state, inputs[:, k],
                                            BATCH)
            steps[:, k], periods[:, k] = recorded.T, held.T
    flagged = _outside(steps, periods, layout.n_inputs, divergence_limit)
    return _trajectories(signals, layout, steps, periods, flagged, divergence_limit,
                         BATCH.name, note)


def rollout_outputs(
    plants: Sequence[SampledPlant],
    x0s: Sequence[np.ndarray],
    controllers: Sequence[Controller],
    signals: Sequence[SampledSignals],
    *,
    divergence_limit: float = 1e9,
    evaluator: Evaluator = "vm",
    values: np.ndarray | None = None,
) -> BatchOutputs:
    """Each loop's y, y before the sample and u (its first output and input), and which
    loops to run again with ``simulate`` (for its Trajectory or its exact divergence).

    The values are ``simulate_batch``'s: with ``evaluator="c"`` the lane-batched C
    writes only these rows (bit for bit; the other rows computed and watched, not
    stored); where the lanes do not build, ``simulate_batch``'s rows are copied out and
    a loop that diverged there is flagged. ``values`` are the loops'
    ``parameter_values`` where the caller has them (they are not stacked again), None
    to compute them here.
    """
    if not plants:
        empty = np.zeros((0, 0))
        return BatchOutputs(empty, empty, empty, np.zeros(0, dtype=bool))
    if evaluator == "c":
        found = _lane_outputs(plants, x0s, controllers, signals, divergence_limit, values)
        if found is not None:
            return found
    # The row lanes did not build: the full ones would not either (the same period).
    results = simulate_batch(plants, x0s, controllers, signals,
                             divergence_limit=divergence_limit, evaluator=evaluator,
                             lanes=False)
    shape = (len(results), signals[0].t.size)
    y, before, u = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    flagged = np.zeros(len(results), dtype=bool)
    for i, result in enumerate(results):
        if isinstance(result, SimulationDivergedError):
            flagged[i] = True
        else:
            y[i], before[i], u[i] = result.y[0], result.y_before_sample[0], result.u[0]
    return BatchOutputs(y, before, u, flagged)


def _lane_outputs(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
                  controllers: Sequence[Controller], signals: Sequence[SampledSignals],
                  limit: float, values: np.ndarray | None) -> BatchOutputs | None:
    """The rows of every loop through the lane-batched C writing only them, or None
    where it does not build (or the loops do not share a structure); ``values`` their
    ``parameter_values`` (None: computed here)."""
    if getattr(controllers[0], "reads_reference_derivatives", False):
        signals = [s.with_derivatives() for s in signals]
    if values is None:
        values = parameter_values(plants, controllers)
    if values is None:
        return None
    template, key, _ = rollout_structure(plants[0], controllers[0])
    layout, n_periods = loop_layout(plants[0], controllers[0], signals[0])
    n_state = _initial_state(plants[0], x0s[0], controllers[0], signals[0]).size
    jumps = _jumps(plants[0])  # one structure: D and Γ1 set in every plant or in none
    scan, _ = _lane_rows(key, template, layout, n_state, jumps)
    if scan is None:
        return None
    states, arrays = _lane_arguments(plants, x0s, controllers, signals)
    recorded, flagged = scan(states, arrays, values, limit, n_periods)
    y, before, u = recorded if jumps else (recorded[0],) * 2 + (recorded[1],)
    return BatchOutputs(y, before, u, flagged)


def _jumps(plant: SampledPlant) -> bool:
    """True when y after the sample may differ from y before it (``output_after``): a
    feedthrough D acting within the period. Otherwise both are one expression of the
    traced period, equal bit for bit, and one row serves both."""
    return getattr(plant, "D", None) is not None and getattr(plant, "Gamma1", None) is None


def _outside(steps: np.ndarray, periods: np.ndarray, n_inputs: int, limit: float
             ) -> np.ndarray:
    """(variants,) True where a recorded step value or an input left ±limit or is not
    finite: each variant's largest and smallest value (NaN propagates, and fails the
    comparison), no temporary array."""
    def largest(values: np.ndarray) -> np.ndarray:
        return np.maximum(values.max(axis=(1, 2), initial=-np.inf),
                          -values.min(axis=(1, 2), initial=np.inf))

    return ~((largest(steps) <= limit) & (largest(periods[:, :, :n_inputs]) <= limit))


def _trajectories(signals: Sequence[SampledSignals], layout: _Layout, steps: np.ndarray,
                  periods: np.ndarray, flagged: np.ndarray, limit: float, ran: str,
                  note: str | None) -> list[Trajectory | SimulationDivergedError]:
    """Each variant's Trajectory from its (periods, rows) blocks of ``steps`` and
    ``periods`` as views; only a ``flagged`` variant goes through the engine's checks
    (for run's exact divergence message, or none if it stayed within the limit after all)."""
    n_periods = steps.shape[1]
    shape = (layout.step_outputs, n_periods * layout.substeps)
    results: list[Trajectory | SimulationDivergedError] = []
    for s, step, period, bad in zip(signals, steps, periods, flagged.tolist(), strict=True):
        columns = step.T.reshape(shape, order="F")  # a view: step.T is Fortran-ordered
        if not bad:
            results.append(trajectory_of(s, layout, columns, period.T, ran, note))
            continue
        try:
            results.append(checked_trajectory(s, layout, columns, period.T, limit, ran, note))
        except SimulationDivergedError as error:
            results.append(error)
    return results


def _compiled(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
              controllers: Sequence[Controller], signals: Sequence[SampledSignals],
              given: Sequence[SampledSignals], limit: float, lanes: bool
              ) -> tuple[list[Trajectory | SimulationDivergedError] | None, str]:
    """Every loop through the lane-batched C rollout of ``signals`` (with the reference's
    derivatives where the controller reads them), else each through the compiled C loop
    alone on the ``given`` signals (``simulate`` adds them); or (None, why C did not
    build)."""
    values = parameter_values(plants, controllers)
    template, key, _ = rollout_structure(plants[0], controllers[0])
    layout, n_periods = loop_layout(plants[0], controllers[0], signals[0])
    n_state = _initial_state(plants[0], x0s[0], controllers[0], signals[0]).size
    scan, why = _lane_scan(key, template, layout, n_state) if lanes else (None, None)
    if scan is None or values is None:
        alone, failure = _c_scan(key, template, layout, n_state)  # built once, cached
        if alone is None:
            return None, failure or ""
        return _compiled_each(plants, x0s, controllers, given, limit), why or ""
    steps, periods, flagged = scan(*_lane_arguments(plants, x0s, controllers, signals),
                                   values, limit, n_periods)
    return _trajectories(signals, layout, steps, periods, flagged, limit, "c", None), ""


def _lane_arguments(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
                    controllers: Sequence[Controller], signals: Sequence[SampledSignals]
                    ) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """The lanes' initial states (variants, state) and each loop's signal arrays."""
    known: dict[int, list[np.ndarray]] = {}  # a sweep's variants share most signals
    arrays = []
    for s in signals:
        found = known.get(id(s))
        if found is None:
            found = known[id(s)] = [_c_ordered(s.r), _c_ordered(s.noise), _c_ordered(s.d_in),
                                    _c_ordered(s.d_out)]
        arrays.append(found)
    return _initial_states(plants, x0s, controllers, signals), arrays


@functools.lru_cache(maxsize=32)
def _lane_scan(plant_key: Any, template: Controller, layout: _Layout, n_state: int
               ) -> tuple[LaneScan | None, str | None]:
    """The lane-batched C rollout of the period, or (None, why it did not build)."""
    return compile_lanes(_period_function(plant_key, template, layout, n_state),
                         _input_sources(layout), layout.substeps, layout.n_inputs)


@functools.lru_cache(maxsize=32)
def _lane_rows(plant_key: Any, template: Controller, layout: _Layout, n_state: int,
               before: bool) -> tuple[LaneRows | None, str | None]:
    """The lane-batched C rollout storing only y, y before the sample (if ``before``) and
    u of the first output and input (``_period``'s order: per step y⁺, y⁻ and x, then u
    and internals)."""
    S, per_step = layout.substeps, layout.step_outputs
    rows = [[(1, j * per_step, j) for j in range(S)],
            *([[(1, j * per_step + layout.n_outputs, j) for j in range(S)]] if before else []),
            [(2, 0, j) for j in range(S)]]  # u is held over the period
    return compile_lane_rows(_period_function(plant_key, template, layout, n_state),
                             _input_sources(layout), S, layout.n_inputs, rows)


def _input_sources(layout: _Layout) -> list[tuple[int, int, int]]:
    """Where each entry of a period's inputs (``engine._period_inputs``) comes from:
    (signal: 0 r, 1 noise, 2 d_in, 3 d_out; its row; the step of the period)."""
    S, nu, ny = layout.substeps, layout.n_inputs, layout.n_outputs
    return ([(0, row, 0) for row in range(layout.n_references)]
            + [(1, row, 0) for row in range(ny)]
            + [(2, i % nu, i // nu) for i in range(nu * S)]
            + [(3, i % ny, i // ny) for i in range(ny * S)])


def _c_ordered(array: np.ndarray) -> np.ndarray:
    """``array`` as float64 C-ordered (itself when it is already: no copy)."""
    return np.ascontiguousarray(array, dtype=np.float64)


def _initial_states(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
                    controllers: Sequence[Controller], signals: Sequence[SampledSignals]
                    ) -> np.ndarray:
    """(variants, state): each loop's [ξ; z] at k = 0, ``engine._initial_state`` once per
    distinct input (a sweep's variants mostly share one) and copied to the others.

    Exact: the key holds all that function reads — the controller and signals objects,
    ``x0``'s bytes and, of a ``DiscretePlant``, the fields its ``initial_state`` and
    ``output`` read (another plant type is keyed by the object) — so each row is the one
    it would give that loop alone, bit for bit.
    """
    indices: dict[tuple, list[int]] = {}
    firsts: dict[tuple, int] = {}
    for i, (plant, x0, controller, s) in enumerate(zip(plants, x0s, controllers, signals,
                                                      strict=True)):
        x0 = np.asarray(x0)
        key = (id(controller), id(s), _output_key(plant), x0.dtype, x0.shape,
               x0.tobytes())
        members = indices.get(key)
        if members is None:
            indices[key], firsts[key] = [i], i
        else:
            members.append(i)
    states: np.ndarray | None = None
    for key, members in indices.items():
        i = firsts[key]
        state = _initial_state(plants[i], x0s[i], controllers[i], signals[i])
        if states is None:
            states = np.empty((len(plants), state.size))
        states[members] = state
    assert states is not None
    return states


def _output_key(plant: SampledPlant) -> tuple:
    """What ``initial_state`` and ``output`` of a DiscretePlant read (its C, D and sizes;
    not Φ and Γ), so that plants of one output share an initial state; another plant
    type by its object."""
    if type(plant) is not DiscretePlant:
        return (id(plant),)
    D = plant.D
    return (plant.C.dtype, plant.C.shape, plant.C.tobytes(),
            None if D is None else (D.dtype, D.shape, D.tobytes()),
            plant.n_states, plant.n_inputs, plant.delay_steps)


def _compiled_each(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
                   controllers: Sequence[Controller], signals: Sequence[SampledSignals],
                   limit: float) -> list[Trajectory | SimulationDivergedError] | None:
    """Each loop through the compiled C rollout, or None when C did not build."""
    results = _each(plants, x0s, controllers, signals, limit, "c")
    if any(not isinstance(r, SimulationDivergedError) and r.backend != "c" for r in results):
        return None
    return results


def _each(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
          controllers: Sequence[Controller], signals: Sequence[SampledSignals], limit: float,
          evaluator: Evaluator) -> list[Trajectory | SimulationDivergedError]:
    """Each loop's traced rollout alone (``simulate``), or the divergence it raised."""
    results: list[Trajectory | SimulationDivergedError] = []
    for plant, x0, controller, s in zip(plants, x0s, controllers, signals, strict=True):
        try:
            results.append(simulate(plant, x0, controller, s, divergence_limit=limit,
                                    backend="compiled", evaluator=evaluator))
        except SimulationDivergedError as error:
            results.append(error)
    return results


def _stacked_plant(plants: Sequence[SampledPlant]) -> SampledPlant:
    """The first plant with each of its ``matrices`` stacked over the variants (last axis)."""
    stacked = {}
    for name in getattr(plants[0], "matrices", ()):
        if getattr(plants[0], name) is not None:
            stacked[name] = np.stack([np.asarray(getattr(p, name), dtype=float) for p in plants],
                                     axis=-1)
    return dataclasses.replace(plants[0], **stacked)
