"""``kind: trajectory`` references: a joint path with its velocity and acceleration.

Two grammars, one per reference entry (one entry per channel):

* ``waypoints: [[t, q], [t, q, v], [t, q, v, a], …]``: a quintic polynomial between
  consecutive waypoints meeting position q, velocity v and acceleration a at each (v and a
  are 0 where left out: rest-to-rest, q(τ) = q_a + (q_b − q_a)(10τ³ − 15τ⁴ + 6τ⁵),
  τ = (t − t_a)/(t_b − t_a); Spong, Hutchinson & Vidyasagar, *Robot Modeling and
  Control*, 2006, §5.5.2);
* ``table: [[t, q], …]``: a cubic spline through the points, clamped (zero velocity at the
  first and last point), with the spline's own first and second derivatives.

Before the first time the value is the first point's, after the last the last one's,
both at rest. Velocity and acceleration are exact (the polynomial's derivatives) and
reach controllers that use them as feed-forward (``computed_torque``).
"""

from __future__ import annotations

from itertools import pairwise
from typing import Annotated, Literal

from pydantic import Field, model_validator

from ctrlrun.spec.base import Finite, StrictModel, field_error

__all__ = ["Trajectory"]

_Waypoint = Annotated[list[Finite], Field(
    min_length=2, max_length=4,
    description="[t, q] or [t, q, v] or [t, q, v, a]: time (s), position, velocity and "
                "acceleration (per s, per s²; 0 when left out)")]
_Point = Annotated[list[Finite], Field(min_length=2, max_length=2,
                                       description="[t, q]: time (s) and value")]
_MAX_POINTS = 10_000


class Trajectory(StrictModel):
    """A reference path on one channel from ``waypoints`` (quintic segments) or a
    ``table`` (clamped cubic spline); give exactly one."""

    kind: Literal["trajectory"]
    channel: Annotated[int, Field(ge=1)] = 1
    waypoints: Annotated[list[_Waypoint], Field(min_length=2, max_length=_MAX_POINTS)] | None = None
    table: Annotated[list[_Point], Field(min_length=2, max_length=_MAX_POINTS)] | None = None

    @model_validator(mode="after")
    def _one_grammar(self) -> Trajectory:
        given = [name for name in ("waypoints", "table") if getattr(self, name) is not None]
        if len(given) != 1:
            got = "both" if given else "neither"
            raise field_error("kind", f"expected waypoints or table (one of them), got {got}")
        name = given[0]
        times = [point[0] for point in getattr(self, name)]
        if times[0] < 0:
            raise field_error(f"{name}.0", f"expected a time >= 0, got {times[0]:g}")
        for index, (before, after) in enumerate(pairwise(times)):
            if after <= before:
                raise field_error(f"{name}.{index + 1}", f"expected times strictly increasing "
                                  f"(after {before:g} s), got {after:g}")
        return self
