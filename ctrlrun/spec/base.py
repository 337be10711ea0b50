"""Shared building blocks of the experiment language."""

from __future__ import annotations

import difflib
import math
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

__all__ = [
    "LARGEST_COEFFICIENT",
    "Coefficient",
    "Finite",
    "NonNegative",
    "Positive",
    "StrictModel",
    "field_error",
]


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value!r}")
    return value


Finite = Annotated[float, AfterValidator(_finite)]

LARGEST_COEFFICIENT = 1e100
"""Largest magnitude of a model number: plant coefficients, roots, matrices, PID gains."""


def _bounded(value: float) -> float:
    if abs(value) > LARGEST_COEFFICIENT:
        raise ValueError(f"expected a magnitude <= {LARGEST_COEFFICIENT:g}, got {value:g}")
    return value


# Beyond ±1e100 products of coefficients leave the float range (1.8e308) in analysis.
Coefficient = Annotated[Finite, AfterValidator(_bounded)]
Positive = Annotated[float, Field(gt=0), AfterValidator(_finite)]
NonNegative = Annotated[float, Field(ge=0), AfterValidator(_finite)]


def field_error(path: str, message: str, offset: int | None = None,
                key: str | None = None) -> PydanticCustomError:
    """An error raised by a cross-field validator, located at dotted ``path``.

    The loader reads ``path`` (relative to the model that raised it) to point at the
    right line; the message says what was expected and what was given. ``offset``
    (0-based, into the text value at ``path``, such as an expression) points the
    column at that character of the YAML scalar instead of at the key. ``key`` is one
    more mapping key after ``path``, taken whole (a swept path such as ``plant.params.m``).
    """
    context: dict[str, object] = {"path": path, "text": message}
    if offset is not None:
        context["offset"] = offset
    if key is not None:
        context["key"] = key
    return PydanticCustomError("field_error", "{text}", context)


class StrictModel(BaseModel):
    """Base of every language model: unknown keys fail with a close-match hint."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _reject_unknown_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        known = {field.alias or name for name, field in cls.model_fields.items()}
        for key in data:
            if key not in known:
                close = difflib.get_close_matches(str(key), sorted(known), n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                allowed = ", ".join(sorted(known))
                text = f"unknown field {key!r}{hint}; expected one of: {allowed}"
                raise PydanticCustomError("unknown_key", "{text}", {"key": key, "text": text})
        return data
