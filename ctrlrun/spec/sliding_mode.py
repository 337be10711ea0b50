"""Sliding-mode control of x'' = f(x, x') + b(x, x')·u + d: the spec."""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator

from ctrlrun.spec.base import Positive, StrictModel, field_error
from ctrlrun.spec.expressions import ExpressionError, parse_expression

__all__ = ["MODEL_VARIABLES", "SLIDING_MODE_METRICS", "SlidingMode", "SlidingModeModel"]

#: Metrics of a sliding-mode run: when |s| enters the boundary layer for good, chattering.
SLIDING_MODE_METRICS = ("reaching_time", "control_total_variation")
#: The names the model's expressions may use: the position and its rate.
MODEL_VARIABLES = ("x", "x_dot")


class SlidingModeModel(StrictModel):
    """The law's model of x'' = f + b·u, expressions in ``x`` and ``x_dot`` (b ≠ 0)."""

    f: str
    b: str = "1"

    @model_validator(mode="after")
    def _parses(self) -> SlidingModeModel:
        for name in ("f", "b"):
            text = getattr(self, name)
            try:
                expression = parse_expression(text, MODEL_VARIABLES)
            except ExpressionError as err:
                raise field_error(name, str(err), err.offset) from None
            if "t" in expression.names:
                raise field_error(name, f"expected an expression in {', '.join(MODEL_VARIABLES)}"
                                        f" (a time-invariant model), got t in {text!r}")
        return self


class SlidingMode(StrictModel):
    """Sliding-mode tracking of x_d = r: s = ė + λ·e with e = x − x_d, and

    u = (−f + ẍ_d − λ·ė − η·sw(s/φ)) / b, sw = sign or sat (the boundary layer |s| ≤ φ).
    The reference is taken piecewise constant (ẋ_d = ẍ_d = 0, exact for steps). x and
    ẋ are the plant's first two states (the law reads the state).
    """

    model_config = ConfigDict(serialize_by_alias=True)

    kind: Literal["sliding_mode"]
    lambda_: Positive = Field(alias="lambda")
    eta: Positive
    boundary_layer: Positive = 0.1
    switching: Literal["sign", "sat"] = "sat"
    model: SlidingModeModel
    sample_time: Positive | None = None
