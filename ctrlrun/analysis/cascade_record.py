"""``analysis.cascade``: each loop of a cascade as it ran (rate, tracking, saturation)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ctrlrun.analysis.loops import analyze_loops
from ctrlrun.analysis.periodic import loop_plant
from ctrlrun.analysis.stability import closed_loop_stability
from ctrlrun.controllers.cascade import CascadeController
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import LinearPlant

if TYPE_CHECKING:
    from ctrlrun.sim.engine import Trajectory

__all__ = ["cascade_document"]

PERIODIC_NOTE = ("the loops run at several rates, so the law is periodic: there is no single "
                 "time-invariant loop to take margins of; closed_loop_stable and the poles are "
                 "those of the loop's map over one period (monodromy matrix), exact for the "
                 "linear(ised) loop with saturation ignored; a run's analysis.cascade gives "
                 "each loop's own margins")
ONE_RATE_NOTE = ("every loop runs at one rate: the law is time-invariant, and the margins at "
                 "the plant input (input_loop) are of the whole cascade")
LOOP_NOTE = ("margins: each loop broken at its own output, at its own period, with the inner "
             "loops closed and running and the outer ones open (the lifted plant from its "
             "held output to its measurement, exact and time-invariant when the inner "
             "periods divide its own), saturation ignored")
_LOOP_MARGINS = ("gain_margin_db", "phase_margin_deg", "gain_crossover_rad_s")


def cascade_document(controller: CascadeController, trajectory: Trajectory,
                     plant: LinearPlant) -> dict[str, Any]:
    """Per loop, outermost first: period (s), rate (Hz), ticks per sample, the RMS and
    largest |reference − measurement| over the run, the share of the loop's samples
    with its output at a limit (%), and its margins (``loop_margins``) on ``plant``."""
    sampled = discretize(plant, controller.sample_time)
    names = controller.internal_names
    loops: dict[str, Any] = {}
    for loop in controller.loops:
        ref, y, u = (trajectory.internals[names.index(f"{loop.name}_{part}")]
                     for part in ("ref", "y", "u"))
        error = ref - y
        pid = loop.pid
        at_limit = (u <= pid.output_min) | (u >= pid.output_max)
        loops[loop.name] = {
            "sample_time": pid.sample_time,
            "rate_hz": 1.0 / pid.sample_time,
            "ticks_per_sample": loop.every,
            "tracking_error_rms": float(np.sqrt(np.mean(error**2))),
            "tracking_error_max": float(np.max(np.abs(error))),
            "saturated_percent": float(100.0 * np.mean(at_limit))
            if math.isfinite(pid.output_min) or math.isfinite(pid.output_max) else 0.0,
            **loop_margins(sampled, controller, controller.loops.index(loop)),
        }
    note = PERIODIC_NOTE if controller.period_ticks > 1 else ONE_RATE_NOTE
    return {"loops": loops, "note": f"{note}; {LOOP_NOTE}"}


def loop_margins(sampled: Any, controller: CascadeController, index: int) -> dict[str, Any]:
    """``closed_loop_stable`` and the margins of loop ``index`` at its own period (inner
    loops closed, outer open); a note instead where its lifted plant is not time-invariant."""
    plant = loop_plant(sampled, controller, index)
    if plant is None:
        return {"margins_note": "an inner loop's period does not divide this loop's: its "
                                "lifted plant is periodic, no margins"}
    pid = controller.loops[index].pid
    stable = closed_loop_stability(plant, pid).stable
    margins = analyze_loops(plant, pid, stable).json()["margins"]
    return {"closed_loop_stable": stable, **{key: margins[key] for key in _LOOP_MARGINS}}
