"""Many loops of one structure rolled out at once, the variants along a NumPy batch axis.

The period is the engine's own (``engine._period``), evaluated with NumPy on arrays whose
last axis is the variant: a state is (entries, variants), a gain is (variants,), a plant
matrix (rows, columns, variants). One Python loop over the periods serves every variant,
so a 1000-variant Monte Carlo costs about what one Python-loop run costs. Where the
experiments ask for the compiled C rollout, each loop runs that (one library serves
them all) and the batch axis is not needed. The loops must
share their structure (``engine.rollout_structure``: the same controller settings but
the gains, the same plant nonzero pattern, sample times and grid); their values, initial
states and signals may all differ.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from ctrlrun.controllers import Controller
from ctrlrun.errors import SimulationDivergedError
from ctrlrun.sim.engine import (
    Evaluator,
    SampledPlant,
    Trajectory,
    _initial_state,
    _period,
    _period_inputs,
    checked_trajectory,
    loop_layout,
    rollout_structure,
    simulate,
)
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.signals import SampledSignals

__all__ = ["BATCH", "same_structure", "simulate_batch"]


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


def same_structure(plants: Sequence[SampledPlant], controllers: Sequence[Controller]) -> bool:
    """True when every loop shares the first one's traced structure (one compiled rollout)."""
    first = rollout_structure(plants[0], controllers[0])[:2]
    return all(rollout_structure(p, c)[:2] == first
               for p, c in zip(plants[1:], controllers[1:], strict=True))


def simulate_batch(
    plants: Sequence[SampledPlant],
    x0s: Sequence[np.ndarray],
    controllers: Sequence[Controller],
    signals: Sequence[SampledSignals],
    *,
    divergence_limit: float = 1e9,
    evaluator: Evaluator = "vm",
) -> list[Trajectory | SimulationDivergedError]:
    """Every loop's Trajectory, or the divergence it raised.

    Each result equals ``simulate`` of that loop alone (to rounding: the same period,
    evaluated in another order); a diverging loop does not disturb the others. With
    ``evaluator="c"`` each loop runs the one compiled C loop of their shared structure
    (backend ``c``: about a microsecond a period, no batch axis needed); otherwise, or
    where C does not build, all run on the NumPy batch axis (backend ``numpy-batch``).
    """
    if evaluator == "c":
        compiled = _compiled_each(plants, x0s, controllers, signals, divergence_limit)
        if compiled is not None:
            return compiled
    layout, n_periods = loop_layout(plants[0], controllers[0], signals[0])
    inputs = np.stack([_period_inputs(s, layout, n_periods) for s in signals], axis=-1)
    state = np.stack([_initial_state(p, x0, c, s)
                      for p, x0, c, s in zip(plants, x0s, controllers, signals, strict=True)],
                     axis=-1)
    plant = _stacked_plant(plants)
    controller = dataclasses.replace(controllers[0], **{
        name: np.array([float(getattr(c, name)) for c in controllers])
        for name in controllers[0].parameters})
    n = len(plants)
    steps = np.empty((layout.step_outputs * layout.substeps, n_periods, n))
    periods = np.empty((layout.period_outputs, n_periods, n))
    with np.errstate(all="ignore"):  # a diverging variant runs on to inf; it is reported
        for k in range(n_periods):
            state, steps[:, k], periods[:, k] = _period(plant, controller, layout, state,
                                                        inputs[:, k], BATCH)
    # One pass puts each variant's columns together (slicing the batch axis per variant
    # would gather strided memory once per variant and per use).
    steps = np.ascontiguousarray(steps.transpose(2, 0, 1))
    periods = np.ascontiguousarray(periods.transpose(2, 0, 1))
    results: list[Trajectory | SimulationDivergedError] = []
    for i, s in enumerate(signals):
        columns = steps[i].reshape(layout.step_outputs, n_periods * layout.substeps, order="F")
        try:
            results.append(checked_trajectory(s, layout, columns, periods[i],
                                              divergence_limit, BATCH.name))
        except SimulationDivergedError as error:
            results.append(error)
    return results


def _compiled_each(plants: Sequence[SampledPlant], x0s: Sequence[np.ndarray],
                   controllers: Sequence[Controller], signals: Sequence[SampledSignals],
                   limit: float) -> list[Trajectory | SimulationDivergedError] | None:
    """Each loop through the compiled C rollout, or None when C did not build."""
    results: list[Trajectory | SimulationDivergedError] = []
    for plant, x0, controller, s in zip(plants, x0s, controllers, signals, strict=True):
        try:
            trajectory = simulate(plant, x0, controller, s, divergence_limit=limit,
                                  backend="compiled", evaluator="c")
        except SimulationDivergedError as error:
            results.append(error)
            continue
        if trajectory.backend != "c":
            return None
        results.append(trajectory)
    return results


def _stacked_plant(plants: Sequence[SampledPlant]) -> SampledPlant:
    """The first plant with each of its ``matrices`` stacked over the variants (last axis)."""
    stacked = {}
    for name in getattr(plants[0], "matrices", ()):
        if getattr(plants[0], name) is not None:
            stacked[name] = np.stack([np.asarray(getattr(p, name), dtype=float) for p in plants],
                                     axis=-1)
    return dataclasses.replace(plants[0], **stacked)
