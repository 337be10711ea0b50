"""The ``hinf`` controller: mixed-sensitivity H∞ synthesis from weights W1, W2, W3."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from ctrlrun.spec.base import Coefficient, Finite, Positive, StrictModel, field_error

__all__ = ["Hinf", "HinfWeights", "Weight"]


class Weight(StrictModel):
    """A proper weight num(s)/den(s), coefficients highest power first."""

    num: list[Coefficient] = Field(min_length=1)
    den: list[Coefficient] = Field(min_length=1)

    @model_validator(mode="after")
    def _proper(self) -> Weight:
        num = [c for i, c in enumerate(self.num) if any(self.num[: i + 1])]
        den = [c for i, c in enumerate(self.den) if any(self.den[: i + 1])]
        if not den:
            raise field_error("den", f"expected a non-zero denominator, got {self.den}")
        if not num:
            raise field_error("num", f"expected a non-zero numerator, got {self.num}")
        if len(num) > len(den):
            raise field_error("num", f"expected a proper weight (numerator degree <= "
                              f"{len(den) - 1}), got degree {len(num) - 1}")
        return self


class HinfWeights(StrictModel):
    """W1 on the sensitivity S (performance), W2 on KS (control effort), W3 on T
    (robustness, noise); W2 and W3 are optional."""

    W1: Weight
    W2: Weight | None = None
    W3: Weight | None = None


class Hinf(StrictModel):
    """Mixed-sensitivity H∞ controller, min over K of ‖[W1·S; W2·K·S; W3·T]‖∞ = γ.

    Synthesised with python-control's ``mixsyn`` (slycot's SB10AD) on the continuous
    linear SISO plant, without its dead time; plant poles on the imaginary axis
    (integrators) are first moved ``pole_shift`` (rad/s) into the left half-plane, the
    documented workaround. Modes of K faster than ten times the Nyquist frequency π/h
    are residualised (DC gain kept), then K is discretised by Tustin's bilinear map
    at ``sample_time`` and run as u = sat(K(z)·(r − y)) (no anti-windup).
    """

    kind: Literal["hinf"]
    weights: HinfWeights
    pole_shift: Positive = 1e-3
    output_limits: Annotated[list[Finite], Field(min_length=2, max_length=2)] | None = None
    sample_time: Positive | None = None

    @model_validator(mode="after")
    def _limits(self) -> Hinf:
        limits = self.output_limits
        if limits is not None and not limits[0] < limits[1]:
            raise field_error("output_limits", f"expected [min, max] with min < max, got {limits}")
        return self
