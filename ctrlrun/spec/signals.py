"""Reference, disturbance and noise signals of the experiment language."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, create_model, model_validator

from ctrlrun.spec.base import Finite, NonNegative, Positive, StrictModel, field_error
from ctrlrun.spec.trajectory import Trajectory

__all__ = [
    "Disturbance",
    "GaussianNoise",
    "Noise",
    "Pulse",
    "Ramp",
    "Reference",
    "Signal",
    "Sine",
    "Square",
    "Step",
    "Table",
    "Trajectory",
]


class _Channelled(StrictModel):
    """A signal on one channel: 1-based output (reference, output disturbance, noise) or
    input (input disturbance; the reference of ``open_loop``) of the plant."""

    channel: Annotated[int, Field(ge=1)] = 1


class Step(_Channelled):
    """``amplitude`` from time ``at`` (s) on."""

    kind: Literal["step"]
    amplitude: Finite = 1.0
    at: NonNegative = 0.0


class Ramp(_Channelled):
    """``slope`` per second from time ``at`` (s) on: slope·(t − at)."""

    kind: Literal["ramp"]
    slope: Finite = 1.0
    at: NonNegative = 0.0


class Sine(_Channelled):
    """offset + amplitude·sin(2π·frequency_hz·(t − at) + phase_deg) from ``at`` on."""

    kind: Literal["sine"]
    amplitude: Finite = 1.0
    frequency_hz: Positive = 1.0
    phase_deg: Finite = 0.0
    offset: Finite = 0.0
    at: NonNegative = 0.0


class Square(_Channelled):
    """offset ± amplitude, high for ``duty_percent`` of each ``period`` (s), from ``at``."""

    kind: Literal["square"]
    amplitude: Finite = 1.0
    period: Positive = 1.0
    duty_percent: Annotated[float, Field(gt=0, lt=100)] = 50.0
    offset: Finite = 0.0
    at: NonNegative = 0.0


class Pulse(_Channelled):
    """``amplitude`` for ``width`` (s) from ``at``; repeated every ``period`` (s) if given."""

    kind: Literal["pulse"]
    amplitude: Finite = 1.0
    at: NonNegative = 0.0
    width: Positive = 1.0
    period: Positive | None = None

    @model_validator(mode="after")
    def _width_fits_period(self) -> Pulse:
        if self.period is not None and self.width >= self.period:
            raise field_error(
                "width", f"expected width < period ({self.period}), got {self.width}"
            )
        return self


class Table(_Channelled):
    """Values at ``times`` (s), ``linear`` interpolation or ``hold`` (zero-order)."""

    kind: Literal["table"]
    times: list[NonNegative] = Field(min_length=1)
    values: list[Finite] = Field(min_length=1)
    interpolation: Literal["linear", "hold"] = "linear"

    @model_validator(mode="after")
    def _consistent(self) -> Table:
        if len(self.times) != len(self.values):
            raise field_error(
                "values",
                f"expected as many values as times ({len(self.times)}), got {len(self.values)}",
            )
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise field_error("times", f"expected strictly increasing times, got {self.times}")
        return self


_SIGNAL_KINDS = (Step, Ramp, Sine, Square, Pulse, Table)

Signal = Annotated[
    Step | Ramp | Sine | Square | Pulse | Table,
    Field(discriminator="kind"),
]


#: What a reference channel may follow: any signal, or a trajectory (with its derivatives).
Reference = Annotated[
    Step | Ramp | Sine | Square | Pulse | Table | Trajectory,
    Field(discriminator="kind"),
]


def _with_entry_point(model: type[StrictModel]) -> type[StrictModel]:
    return create_model(
        f"{model.__name__}Disturbance",
        __base__=model,
        __doc__=f"{model.__doc__} Enters at the plant ``input`` or ``output``.",
        enters=(Literal["input", "output"], "input"),
    )


_DISTURBANCE_KINDS = tuple(_with_entry_point(model) for model in _SIGNAL_KINDS)

Disturbance = Annotated[
    _DISTURBANCE_KINDS[0]
    | _DISTURBANCE_KINDS[1]
    | _DISTURBANCE_KINDS[2]
    | _DISTURBANCE_KINDS[3]
    | _DISTURBANCE_KINDS[4]
    | _DISTURBANCE_KINDS[5],
    Field(discriminator="kind"),
]


class GaussianNoise(_Channelled):
    """White Gaussian measurement noise of standard deviation ``std``, seeded."""

    kind: Literal["gaussian"]
    std: NonNegative
    seed: Annotated[int, Field(ge=0)] = 0
    enters: Literal["measurement"] = "measurement"


Noise = Annotated[GaussianNoise, Field(discriminator="kind")]
