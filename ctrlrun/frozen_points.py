"""A gain schedule's frozen-point table: the sampled loop at every tabulated point.

At each point σ = at the plant is linearised where the variable holds that value (the
scheduling state set to ``at`` in the operating point, or the parameter set to ``at``),
and the loop is closed with the gains the table gives there (scheduled) and with
the gains at ``compare_at`` (fixed: what one PID designed there, unscheduled, keeps).
A frozen-point analysis is the classical check of a schedule; it says nothing about how
fast σ may move (Shamma & Athans, IEEE Control Systems 11(1), 1991).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from ctrlrun.analysis.loops import analyze_loops
from ctrlrun.analysis.stability import closed_loop_stability
from ctrlrun.compile import Pipeline
from ctrlrun.controllers import GainScheduleController, PidController
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.nonlinear import equilibrium_note, linearize
from ctrlrun.spec.gain_schedule import PARAMETER_PREFIX

__all__ = ["schedule_record"]

_SAME_PLANT_NOTE = ("the plant model does not depend on the scheduling variable here: every "
                    "point is the loop at the experiment's operating point with that point's "
                    "gains")


def schedule_record(pipeline: Pipeline) -> dict[str, Any]:
    """``analysis.schedule``: per point its gains and the sampled loop's GM and PM, scheduled
    and fixed, with the worst scheduled margins over the table. ``nominal_value`` is σ at
    the operating point the loop section analyses."""
    controller = pipeline.controller
    assert isinstance(controller, GainScheduleController)
    spec = pipeline.experiment.controller
    compare_at = spec.points[0].at if spec.compare_at is None else spec.compare_at
    fixed = controller.frozen(compare_at)
    notes: list[str] = []
    rows = []
    for at, pid in zip(controller.at, controller.pids, strict=True):
        plant, note = _plant_at(pipeline, at)
        if note and note not in notes:
            notes.append(note)
        scheduled, held = _margins(plant, pid), _margins(plant, fixed)
        rows.append({"at": at, "kp": pid.kp, "ki": pid.ki, "kd": pid.kd, **scheduled,
                     **{f"fixed_{key}": value for key, value in held.items()}})
    notes.append(f"fixed: the gains at {spec.variable} = {compare_at:g} (kp = {fixed.kp:.4g}, "
                 f"ki = {fixed.ki:.4g}, kd = {fixed.kd:.4g}) at every point; margins of "
                 f"the loop as it runs (sampled every {controller.sample_time:g} s)")
    return {"variable": spec.variable, "nominal_value": controller.nominal_value,
            "compare_at": compare_at,
            "points": rows,
            "schedule_min_gain_margin_db": _worst(rows, "gain_margin_db"),
            "schedule_min_phase_margin_deg": _worst(rows, "phase_margin_deg"),
            "notes": notes}


def _plant_at(pipeline: Pipeline, at: float) -> tuple[LinearPlant, str | None]:
    """The linear plant where the scheduling variable equals ``at``, and a caveat."""
    variable = pipeline.experiment.controller.variable
    point = pipeline.plant.operating_point
    if pipeline.nonlinear is None or point is None:
        return pipeline.plant, _SAME_PLANT_NOTE
    model = pipeline.nonlinear.model
    x, u = point.x.copy(), point.u
    if variable.startswith(PARAMETER_PREFIX):
        name = variable.removeprefix(PARAMETER_PREFIX)
        model = replace(model, params=tuple((k, at if k == name else v) for k, v in model.params))
    else:
        state = dict(model.outputs).get(variable, "").strip()
        if state not in model.states:
            return pipeline.plant, _SAME_PLANT_NOTE
        x[model.states.index(state)] = at
    return linearize(model, x, u), equilibrium_note(model, x, u)


def _margins(plant: LinearPlant, pid: PidController) -> dict[str, Any]:
    """The sampled loop's stability verdict, GM (dB) and PM (°); None where unstable."""
    stable = closed_loop_stability(plant, pid).stable
    margins = analyze_loops(plant, pid, stable).json()["margins"]
    return {"stable": stable, "gain_margin_db": margins["gain_margin_db"],
            "phase_margin_deg": margins["phase_margin_deg"]}


def _worst(rows: list[dict[str, Any]], key: str) -> float | None:
    """The smallest scheduled margin over the table; None when a point is unstable."""
    values = [row[key] for row in rows]
    if any(value is None for value in values):
        return None
    return min(values, default=math.inf)
