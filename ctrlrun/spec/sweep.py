"""The ``sweep:`` section: a grid (product or zip) or a Monte Carlo study of one experiment.

Each entry of ``parameters`` maps a path into the experiment as ``--set`` writes it
(``controller.kp``, ``plant.params.m``, ``plant.den[1]``) to its values: a list, or
``{linspace: [start, stop, count]}`` (grid), or a distribution drawn ``samples`` times:
``{uniform: [low, high]}``, ``{normal: [mean, std]}``, ``{relative: r}`` (uniform within
±r of the nominal value in the file). Grids and distributions together: every grid point
gets ``samples`` draws. Pure data and arithmetic: the values are made in ctrlrun.sweep.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, model_validator

from ctrlrun.spec.base import Finite, NonNegative, StrictModel, field_error
from ctrlrun.spec.budget import MAX_VARIANTS, format_bytes, memory_limit_bytes, sweep_bytes

if TYPE_CHECKING:
    from ctrlrun.spec.experiment import Experiment

__all__ = ["GRID_KINDS", "Linspace", "Normal", "Relative", "Sweep", "Uniform",
           "check_sweep", "nominal_value", "split_path", "variant_experiment"]

#: Parameter kinds that are grids; the others are distributions, drawn ``samples`` times.
GRID_KINDS = ("values", "linspace")
_KINDS = ("linspace", "uniform", "normal", "relative")
_SWEEP_NULL = "sweep=null"


class Linspace(StrictModel):
    """``count`` evenly spaced values from ``start`` to ``stop`` (both included)."""

    linspace: Annotated[list[Finite], Field(min_length=3, max_length=3)]

    @model_validator(mode="after")
    def _count(self) -> Linspace:
        count = self.linspace[2]
        if count < 1 or not float(count).is_integer():
            raise field_error("linspace", f"expected [start, stop, count] with a whole count "
                              f">= 1, got count {count:g}")
        return self

    @property
    def count(self) -> int:
        return int(self.linspace[2])


class Uniform(StrictModel):
    """Uniform on [low, high]."""

    uniform: Annotated[list[Finite], Field(min_length=2, max_length=2)]

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        low, high = self.uniform
        if low > high:
            raise field_error("uniform", f"expected [low, high] with low <= high, got "
                              f"[{low:g}, {high:g}]")
        return self


class Normal(StrictModel):
    """Gaussian of mean ``normal[0]`` and standard deviation ``normal[1]`` (>= 0)."""

    normal: Annotated[list[Finite], Field(min_length=2, max_length=2)]

    @model_validator(mode="after")
    def _spread(self) -> Normal:
        if self.normal[1] < 0:
            raise field_error("normal", f"expected [mean, std] with std >= 0, got std "
                              f"{self.normal[1]:g}")
        return self


class Relative(StrictModel):
    """Uniform within ±``relative`` (a fraction: 0.2 is ±20 %) of the nominal value."""

    relative: NonNegative


def _kind(value: Any) -> str | None:
    """The tag of a parameter's values: from the YAML data, or a model when serialising."""
    if isinstance(value, list):
        return "values"
    if isinstance(value, Linspace | Uniform | Normal | Relative):
        return next(iter(type(value).model_fields))
    if isinstance(value, dict) and len(value) == 1 and next(iter(value)) in _KINDS:
        return str(next(iter(value)))
    return None


_Number = Annotated[int, Field(strict=True)] | Finite
SweepValues = Annotated[
    Annotated[Annotated[list[_Number], Field(min_length=1)], Tag("values")]
    | Annotated[Linspace, Tag("linspace")]
    | Annotated[Uniform, Tag("uniform")]
    | Annotated[Normal, Tag("normal")]
    | Annotated[Relative, Tag("relative")],
    Discriminator(_kind, custom_error_type="sweep_values",
                  custom_error_message="expected a list of values or one of {linspace: "
                  "[start, stop, count]}, {uniform: [low, high]}, {normal: [mean, std]}, "
                  "{relative: fraction}"),
]


class Sweep(StrictModel):
    """Run the experiment once per variant: a grid over paths, or ``samples`` draws.

    ``mode: product`` takes every combination of the grid lists (the first path varying
    slowest), ``zip`` their i-th values together (equal lengths). With distributions,
    each grid point gets ``samples`` variants, drawn from SeedSequence([seed, index]).
    """

    mode: Literal["product", "zip"] = "product"
    samples: Annotated[int, Field(ge=1)] | None = None
    seed: Annotated[int, Field(ge=0)] = 0
    parameters: Annotated[dict[str, SweepValues], Field(min_length=1)]

    @model_validator(mode="after")
    def _consistent(self) -> Sweep:
        grids = self.grid_lengths
        drawn = len(grids) < len(self.parameters)
        if drawn and self.samples is None:
            raise field_error("samples", "expected samples: N (how many draws) with a "
                              "distribution (uniform, normal, relative), got none")
        if not drawn and self.samples is not None:
            raise field_error("samples", "expected a distribution (uniform, normal, relative) "
                              "among the parameters to draw samples of, got only grids")
        if self.mode == "zip" and len(set(grids.values())) > 1:
            sizes = ", ".join(f"{path}: {n}" for path, n in grids.items())
            raise field_error("mode", f"expected grids of one length with mode: zip, got "
                              f"{sizes}")
        if self.count > MAX_VARIANTS:
            raise field_error("samples" if drawn else "parameters", f"expected at most "
                              f"{MAX_VARIANTS} variants, got {self.count}; use fewer values or "
                              f"samples")
        return self

    @property
    def grid_lengths(self) -> dict[str, int]:
        """Number of values of each grid path, in the order written."""
        return {path: value.count if isinstance(value, Linspace) else len(value)
                for path, value in self.parameters.items()
                if isinstance(value, list | Linspace)}

    @property
    def grid_points(self) -> int:
        """Points of the grid: the product (or the common length, zip) of its lists."""
        lengths = list(self.grid_lengths.values())
        if not lengths:
            return 1
        return lengths[0] if self.mode == "zip" else math.prod(lengths)

    @property
    def count(self) -> int:
        """Number of variants: grid points × samples."""
        return self.grid_points * (self.samples or 1)


def split_path(path: str) -> list[str | int]:
    """``plant.den[1]`` -> ["plant", "den", 1], as ``--set`` reads a path."""
    from ctrlrun.spec.loader import parse_override

    return parse_override(f"{path}=0")[0]


def check_sweep(experiment: Experiment) -> None:
    """Every swept path names a number of ``experiment``; the responses fit in memory.

    A relative distribution needs a number to vary around. Errors point at the path's key
    in ``sweep.parameters``.
    """
    sweep = experiment.sweep
    if sweep is None:
        return
    data = experiment.model_dump(exclude={"sweep"})
    for path, values in sweep.parameters.items():
        try:
            parts = split_path(path)
        except ValueError:
            raise field_error("sweep.parameters", f"expected a path such as controller.kp or "
                              f"plant.den[1], got {path!r}", key=path) from None
        problem, nominal = _follow(data, parts)
        if problem:
            raise field_error("sweep.parameters", f"expected a parameter path of this "
                              f"experiment, got {path!r}: {problem}", key=path)
        if isinstance(nominal, bool) or not isinstance(nominal, int | float | None):
            raise field_error("sweep.parameters", f"expected a path to a number, got {path!r} "
                              f"holding {type(nominal).__name__} {nominal!r}", key=path)
        if isinstance(values, Relative) and nominal is None:
            raise field_error("sweep.parameters", f"expected a nominal value to vary "
                              f"relative to, got {path!r} unset", key=path)
    simulation = experiment.simulation
    steps = math.ceil(simulation.duration / simulation.dt - 1e-9)
    size, limit = sweep_bytes(sweep.count, steps), memory_limit_bytes()
    if size > limit:
        raise field_error("sweep", f"expected the responses of all variants within half this "
                          f"machine's memory ({format_bytes(limit)}), got an estimated "
                          f"{format_bytes(size)} ({sweep.count} variants × {steps + 1} samples);"
                          f" use fewer variants or a larger simulation.dt")


def nominal_value(experiment: Experiment, path: str) -> Any:
    """The value at swept ``path`` of ``experiment`` (validated, defaults filled)."""
    return _follow(experiment.model_dump(exclude={"sweep"}), split_path(path))[1]


def variant_experiment(base: Experiment, assignments: Sequence[tuple[str, Any]]) -> Experiment:
    """``base`` without its sweep and with each (path, value) set, validated as a file is.

    Goes through the loader's ``--set`` machinery on the file's text, so an invalid variant
    raises SpecError with positions in the file.
    """
    from ctrlrun.spec.loader import Source, loads

    source = base._source
    if not isinstance(source, Source):
        raise TypeError("a sweep needs an experiment loaded from text (ctrlrun.spec.load)")
    overrides = [_SWEEP_NULL, *(f"{path}={_yaml_number(value)}" for path, value in assignments)]
    return loads(source.text, name=source.path, overrides=overrides,
                 overrides_from="the sweep")


def _yaml_number(value: float | int) -> str:
    """A number as YAML text that reads back to exactly ``value`` (repr round-trips)."""
    return repr(int(value)) if isinstance(value, int) else repr(float(value))


def _follow(data: Any, parts: list[str | int]) -> tuple[str, Any]:
    """(why ``parts`` leads nowhere in ``data`` or "", the value found)."""
    target = data
    for depth, part in enumerate(parts):
        here = ".".join(str(p) for p in parts[:depth]) or "the experiment"
        if isinstance(target, dict) and isinstance(part, str):
            if part not in target:
                close = difflib.get_close_matches(part, [str(k) for k in target], n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                return f"{here} has no {part!r}{hint}", None
            target = target[part]
        elif isinstance(target, list) and isinstance(part, int):
            if part >= len(target):
                return f"{here} has {len(target)} item(s), no index {part}", None
            target = target[part]
        else:
            return f"{here} is not a {'list' if isinstance(part, int) else 'mapping'}", None
    return "", target
