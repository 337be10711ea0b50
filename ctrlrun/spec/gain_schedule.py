"""Gain scheduling in the experiment language: PID gains tabulated over one variable."""

from __future__ import annotations

import difflib
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from ctrlrun.spec.base import Coefficient, Finite, Positive, StrictModel, field_error
from ctrlrun.spec.controllers import Derivative, Pid, SetpointWeight
from ctrlrun.spec.plants import NonlinearLibraryPlant, NonlinearPlant

__all__ = ["PARAMETER_PREFIX", "REFERENCE_VARIABLE", "GainSchedule", "SchedulePoint",
           "check_schedule_variable", "output_names"]

#: The scheduling variable that is the reference (channel 1) rather than a plant output.
REFERENCE_VARIABLE = "reference"
#: Prefix of a scheduling variable that is a plant parameter (``params.rho``).
PARAMETER_PREFIX = "params."


class SchedulePoint(StrictModel):
    """The parallel-form PID gains where the scheduling variable equals ``at``."""

    at: Finite
    kp: Coefficient = 0.0
    ki: Coefficient = 0.0
    kd: Coefficient = 0.0


class GainSchedule(StrictModel):
    """A PID whose gains are interpolated linearly in ``variable`` between ``points``.

    ``variable`` is a plant output's name, ``reference``, or ``params.NAME`` (a plant
    parameter, fixed for the run). Outside the table the end gains hold. Gain changes are
    bumpless: the integrator absorbs the step of kp·(b·r − y). ``compare_at`` (default: the
    first point) is where the unscheduled PID the report compares with takes its gains.
    The other keys are the PID's.
    """

    kind: Literal["gain_schedule"]
    variable: Annotated[str, Field(min_length=1)]
    points: Annotated[list[SchedulePoint], Field(min_length=2, max_length=1000)]
    derivative: Derivative = Derivative()
    setpoint_weight: SetpointWeight = SetpointWeight()
    output_limits: Annotated[list[Finite], Field(min_length=2, max_length=2)] | None = None
    anti_windup: Literal["clamping", "back_calculation", "none"] = "clamping"
    tracking_time_constant: Positive | None = None
    sample_time: Positive | None = None
    compare_at: Finite | None = None

    @model_validator(mode="after")
    def _increasing_points(self) -> GainSchedule:
        for index in range(1, len(self.points)):
            before, at = self.points[index - 1].at, self.points[index].at
            if not at > before:
                raise field_error(f"points.{index}.at", f"expected points in increasing "
                                  f"order of at (greater than {before:g}), got {at:g}")
        try:
            self.point_pid(0)  # the PID's own checks of the shared settings (limits, weights)
        except ValidationError as error:
            first = error.errors()[0]
            path = (first.get("ctx") or {}).get("path") or ".".join(map(str, first["loc"]))
            raise field_error(path, first["msg"]) from None
        return self

    def point_pid(self, index: int) -> Pid:
        """The PID spec of point ``index``: its gains with the schedule's shared settings."""
        point = self.points[index]
        return Pid(kind="pid", kp=point.kp, ki=point.ki, kd=point.kd,
                   derivative=self.derivative, setpoint_weight=self.setpoint_weight,
                   output_limits=self.output_limits, anti_windup=self.anti_windup,
                   tracking_time_constant=self.tracking_time_constant,
                   sample_time=self.sample_time)


def output_names(plant: Any) -> tuple[str, ...]:
    """The names of a plant spec's outputs: a nonlinear plant's own, ``y`` for a linear one."""
    if isinstance(plant, NonlinearPlant):
        return tuple(plant.outputs or plant.states)
    if isinstance(plant, NonlinearLibraryPlant):
        return tuple(plant.outputs)
    return ("y",)


def check_schedule_variable(variable: str, plant: Any) -> None:
    """``controller.variable`` names the plant's output, ``reference`` or one of its params."""
    if variable.startswith(PARAMETER_PREFIX):
        params = plant.params if isinstance(plant, NonlinearPlant) else {}
        known = tuple(PARAMETER_PREFIX + name for name in params)
        what = "a parameter of the nonlinear plant (kind: nonlinear)"
    else:
        known = (*output_names(plant), REFERENCE_VARIABLE)
        what = "the plant's output or reference"
    if variable not in known:
        close = difflib.get_close_matches(variable, known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise field_error("controller.variable", f"expected {what} ({', '.join(known) or 'none'}"
                          f"), got {variable!r}{hint}")
