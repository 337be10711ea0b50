"""Cascaded multi-rate PID: loops from the outermost in, each a PID on one measurement."""

from __future__ import annotations

import difflib
import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from ctrlrun.spec.base import Positive, StrictModel, field_error
from ctrlrun.spec.controllers import Pid
from ctrlrun.spec.plants import (
    DcMotor,
    MassSpringDamper,
    NonlinearLibraryPlant,
    NonlinearPlant,
    Oven,
    StateSpacePlant,
)

__all__ = ["Cascade", "CascadeLoop", "check_cascade_measures", "measurable_names"]

# A loop's period counts as a whole multiple of the fastest within this relative error.
_MULTIPLE_TOL = 1e-9


class CascadeLoop(Pid):
    """One loop of a cascade: a PID (every ``pid`` key) on the plant signal ``measure``.

    ``name`` labels its internal signals (``<name>_ref``, ``<name>_y``, ``<name>_u``);
    ``measure`` names a plant output or state; ``sample_time`` (s) is the loop's own
    period, at which its PID is discretised.
    """

    name: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=40)]
    measure: str
    sample_time: Positive

    @model_validator(mode="after")
    def _no_tuning(self) -> CascadeLoop:
        if self.tuning is not None:
            raise field_error("tuning", "expected gains in a cascade loop (tuning rules "
                              "apply to a single loop on the plant), got tuning")
        return self


class Cascade(StrictModel):
    """Loops from the outermost in: each loop's output is the next loop's reference, the
    innermost drives the plant.

    The controller runs at the fastest loop's period; every other loop's period must be
    a whole multiple of it, and the loop holds its output between its own samples.
    ``sample_time`` is that fastest period (filled in; if written it must equal it).
    """

    kind: Literal["cascade"]
    loops: list[CascadeLoop] = Field(min_length=1, max_length=8)
    sample_time: Positive | None = None

    @model_validator(mode="after")
    def _rates(self) -> Cascade:
        names = [loop.name for loop in self.loops]
        for index, name in enumerate(names):
            if name in names[:index]:
                raise field_error(f"loops.{index}.name", f"expected a name not used by "
                                  f"another loop, got {name!r} twice")
        fastest = min(loop.sample_time for loop in self.loops)
        for index, loop in enumerate(self.loops):
            ratio = loop.sample_time / fastest
            if not math.isclose(ratio, round(ratio), rel_tol=_MULTIPLE_TOL):
                raise field_error(f"loops.{index}.sample_time", f"expected a whole multiple "
                                  f"of the fastest loop's sample time ({fastest:g} s), got "
                                  f"{loop.sample_time:g} s ({ratio:.6g} times it)")
        if self.sample_time is not None and not math.isclose(self.sample_time, fastest,
                                                             rel_tol=_MULTIPLE_TOL):
            raise field_error("sample_time", f"expected the fastest loop's sample time "
                              f"({fastest:g} s) or none, got {self.sample_time:g}")
        object.__setattr__(self, "sample_time", fastest)
        return self


def check_cascade_measures(controller: Cascade, names: tuple[str, ...]) -> None:
    """Every loop's ``measure`` is one of the plant's output or state ``names``
    (paths from the experiment's root)."""
    for index, loop in enumerate(controller.loops):
        if loop.measure not in names:
            close = difflib.get_close_matches(loop.measure, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise field_error(f"controller.loops.{index}.measure", f"expected a plant output "
                              f"or state ({', '.join(names)}), got {loop.measure!r}{hint}")


def measurable_names(plant: object, order: int | None) -> tuple[str, ...]:
    """Names a cascade loop may measure: the plant's outputs, then its states.

    A linear plant's output is ``y`` (``y1``, ``y2``, … for several); unnamed states
    are ``x1``, ``x2``, … as the realisation names them; ``order`` is the state count.
    """
    if isinstance(plant, NonlinearPlant):
        return (*(plant.outputs or plant.states), *plant.states)
    if isinstance(plant, NonlinearLibraryPlant):
        return (*plant.outputs, *plant.states)
    outputs = len(plant.C) if isinstance(plant, StateSpacePlant) else 1
    output_names = ("y",) if outputs == 1 else tuple(f"y{i + 1}" for i in range(outputs))
    states: tuple[str, ...] = tuple(f"x{i + 1}" for i in range(order or 0))
    if isinstance(plant, StateSpacePlant) and plant.state_names:
        states = tuple(plant.state_names)
    elif isinstance(plant, DcMotor):
        states = ("angle", "speed") + (() if plant.params.L is None else ("current",))
    elif isinstance(plant, MassSpringDamper):
        states = ("position", "velocity")
    elif isinstance(plant, Oven):
        states = ("temperature",)
    return (*output_names, *states)
