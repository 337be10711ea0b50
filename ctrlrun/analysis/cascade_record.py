"""``analysis.cascade``: each loop of a cascade as it ran (rate, tracking, saturation)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ctrlrun.controllers.cascade import CascadeController

if TYPE_CHECKING:
    from ctrlrun.sim.engine import Trajectory

__all__ = ["cascade_document"]

PERIODIC_NOTE = ("the loops run at several rates, so the law is periodic: there is no single "
                 "time-invariant loop to take margins of; closed_loop_stable and the poles are "
                 "those of the loop's map over one period (monodromy matrix), exact for the "
                 "linear(ised) loop with saturation ignored")
ONE_RATE_NOTE = ("every loop runs at one rate: the law is time-invariant, and the margins at "
                 "the plant input (input_loop) are of the whole cascade, inner loops closed")


def cascade_document(controller: CascadeController, trajectory: Trajectory) -> dict[str, Any]:
    """Per loop, outermost first: period (s), rate (Hz), ticks per sample, the RMS and
    largest |reference − measurement| over the run and the share of the loop's samples
    with its output at a limit (%)."""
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
        }
    note = PERIODIC_NOTE if controller.period_ticks > 1 else ONE_RATE_NOTE
    return {"loops": loops, "note": note}
