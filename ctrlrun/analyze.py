"""What ``ctrlrun analyze`` computes, from a file, a tf, a zpk or a polynomial.

Returns a (name, JSON document, LoopAnalysis or None) triple; the CLI prints or
reports it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ctrlrun.analysis.loop import plant_loop
from ctrlrun.analysis.loop_analysis import (
    LoopAnalysis,
    analyze_loop,
    loop_json,
    range_json,
    routh_json,
)
from ctrlrun.analysis.loops import without_margins
from ctrlrun.analysis.nonlinear_law import has_linear_law, no_linear_law_reason, stability_argument
from ctrlrun.analysis.routh import routh_array, stable_parameter_range
from ctrlrun.errors import SpecError
from ctrlrun.records import root_pairs
from ctrlrun.spec.inline import (
    check_sampled_delay,
    inline_transfer_function,
    inline_zpk,
    parse_numbers,
    split_coefficients,
)

if TYPE_CHECKING:
    from ctrlrun.compile import Pipeline

__all__ = ["analyze_inputs"]


def analyze_inputs(
    *,
    file: Path | None = None,
    tf: tuple[str, str] | None = None,
    zpk: tuple[str, str, float] | None = None,
    poly: str | None = None,
    param: str | None = None,
    delay: float = 0.0,
    dt: float | None = None,
) -> tuple[str, dict[str, Any], LoopAnalysis | None]:
    """Analyse exactly one of the given sources (the CLI checks there is one)."""
    if poly is not None:
        return "polynomial", _polynomial(poly, param), None
    if file is not None:
        from ctrlrun.analysis.cascade_record import PERIODIC_NOTE
        from ctrlrun.analysis.periodic import is_periodic
        from ctrlrun.analysis.stability import closed_loop_stability
        from ctrlrun.compile import compile_experiment
        from ctrlrun.pipeline import (
            STATE_READ_REASON,
            analyze_experiment,
            apply_tuning,
            closed_loop_record,
            design_records,
            linearization_notes,
            state_space_analysis,
        )
        from ctrlrun.spec import load

        experiment, _ = apply_tuning(load(file))
        pipeline = compile_experiment(experiment)
        if not has_linear_law(pipeline.controller):
            return experiment.name, _argument_document(pipeline), None
        linearized = list(linearization_notes(pipeline))
        loops = analyze_experiment(pipeline)
        stability = closed_loop_stability(pipeline.plant, pipeline.controller)
        records, _, _ = state_space_analysis(pipeline, stability.stable)
        records.update(design_records(pipeline))
        if loops is None:
            reason = (PERIODIC_NOTE if is_periodic(pipeline.controller)
                      else STATE_READ_REASON if pipeline.controller.measures_state
                      else "MIMO plant: no SISO loop to analyse")
            return experiment.name, {"notes": [*linearized, reason], "stable": stability.stable,
                                     "closed_loop": closed_loop_record(pipeline, stability),
                                     **records}, None
        document = loops.json(gain_range=True)
        document["notes"] = [*linearized, *document["notes"]]
        return experiment.name, {**document, **records}, loops.sampled
    if tf is not None:
        plant = inline_transfer_function(tf[0], tf[1], delay)
        check_sampled_delay(plant.delay, dt)
        model = plant_loop(plant.num, plant.den, plant.delay, dt)
        name = "tf"
    else:
        zeros, poles, gain = zpk
        plant = inline_zpk(zeros, poles, gain, delay)
        check_sampled_delay(plant.delay, dt)
        model = plant_loop(None, None, plant.delay, dt, zeros=plant.roots("zeros"),
                           poles=plant.roots("poles"), gain=plant.gain)
        name = "zpk"
    analysis = analyze_loop(model)
    document = loop_json(analysis)
    if not analysis.stable:
        document = without_margins(document, analysis.margins.notes)
    return name, document, analysis


def _argument_document(pipeline: Pipeline) -> dict[str, Any]:
    """A law without a linear form: no margins, its stability argument with the numbers of
    the simulated run (s(0), sup|b·d|, the final gains need the loop as it runs)."""
    from ctrlrun.compile import simulate_pipeline

    argument = stability_argument(pipeline.controller, pipeline.signals,
                                  simulate_pipeline(pipeline))
    reason = no_linear_law_reason(pipeline.experiment.controller.kind)
    return {"notes": [reason], "stability_argument": argument}


def _polynomial(text: str, parameter: str | None) -> dict[str, Any]:
    coefficients = split_coefficients(text, "--poly")
    if parameter is not None and not parameter.isidentifier():
        raise SpecError.from_message("--param", f"expected a parameter name, got {parameter!r}")
    numbers = parse_numbers(text, "--poly") if parameter is None else []
    # routh raises ValueError (ExpressionError among them) for coefficients it cannot
    # take (all zero, not finite): here that is the option's fault.
    try:
        if parameter is not None:
            ranges = stable_parameter_range(coefficients, parameter)
            return {"coefficients": coefficients,
                    "parameter_range": range_json(ranges, parameter)}
        routh = routh_array(coefficients)
    except ValueError as err:
        raise SpecError.from_message("--poly", str(err)) from err
    roots = np.roots(np.array(numbers, float))
    return {
        "coefficients": numbers,
        "stable": routh.stable,
        "poles": root_pairs(roots),
        "routh": routh_json(routh),
    }
