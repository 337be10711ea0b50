"""What a run returns: plain frozen records the report layer turns into files."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ctrlrun.analysis.loop_analysis import LoopAnalysis
    from ctrlrun.controllers.solve_log import SolveLog

__all__ = ["CheckResult", "Result", "SweepResult", "Timeseries", "VariantOutcome"]


@dataclass(frozen=True)
class CheckResult:
    """One declared check: the measured value against its limit(s)."""

    metric: str
    passed: bool
    value: float | bool | None
    min: float | None = None
    max: float | None = None
    note: str = ""


@dataclass(frozen=True)
class Timeseries:
    """Recorded signals on the simulation grid ``t`` (s).

    ``signals`` maps a column name to its values, in timeseries.csv order after ``t``:
    ``r, y, u``, then the plant states, then extras (``d_in``, ``d_out``,
    ``y_measured``, ``pid_p``, ``pid_i``, ``pid_d``). With several outputs or inputs the
    names are ``r1, y1, y2, u1, u2``...
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.t if name == "t" else self.signals[name]


@dataclass(frozen=True)
class Result:
    """Everything one experiment run produced; ``write_report`` puts it on disk.

    ``resolved`` is the experiment with every default and derived setting filled in.
    ``metrics`` and ``analysis`` hold plain values: ``math.inf`` for an infinite value (a
    margin without crossover), None for an undefined one; metrics.json writes them as
    "inf" and null.
    ``plant_table`` and ``controller_table`` are (name, value) rows for the report.
    ``settling_band`` is (y_final, half_width) of the ±2 % band, or None.
    ``output_limits`` is the actuator range (min, max), None where unbounded;
    ``signal_limits`` maps a timeseries column (``u``, ``y2``, a state name) to the
    (min, max) a controller constrains it to (an MPC's constraints), None where unbounded.
    ``solve_log`` is the per-sample record of a controller that solves every sample.
    ``state_names`` are the plant's state columns of the timeseries (estimates, where an
    observer ran, are ``<state>_hat``); ``input_names`` the plant's own names of its
    inputs u (a nonlinear plant's, for axis labels), empty where it has none.
    ``loop_analysis`` is the ``LoopAnalysis`` of a SISO linear loop (for the Bode,
    Nyquist and root-locus figures), None otherwise.
    ``source`` is the file run, ``<derived from FILE>`` for a variant built in Python,
    or ``<in memory>``; ``experiment_sha256`` hashes the validated experiment itself;
    ``overrides`` maps each ``--set`` path to its value, in the order given.
    """

    name: str
    source: str
    experiment_sha256: str
    resolved: dict[str, Any]
    timeseries: Timeseries
    metrics: dict[str, float | None]
    analysis: dict[str, Any]
    checks: tuple[CheckResult, ...]
    plant_table: tuple[tuple[str, str], ...]
    controller_table: tuple[tuple[str, str], ...]
    figures: tuple[str, ...]
    formats: tuple[str, ...]
    versions: dict[str, str]
    settling_band: tuple[float, float] | None = None
    output_limits: tuple[float | None, float | None] = (None, None)
    notes: tuple[str, ...] = field(default_factory=tuple)
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    loop_analysis: LoopAnalysis | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    signal_limits: dict[str, tuple[float | None, float | None]] = field(default_factory=dict)
    solve_log: SolveLog | None = None

    @functools.cached_property
    def resolved_yaml(self) -> str:
        """experiment.resolved.yaml's text: ``resolved`` as block YAML."""
        from ctrlrun.spec import dump_yaml

        return dump_yaml(self.resolved)

    @property
    def passed(self) -> bool:
        """True when every declared check held."""
        return all(check.passed for check in self.checks)

    def write_report(self, out_dir: str | Path) -> Path:
        """Write report.md, metrics.json, timeseries.csv and figures into ``out_dir``."""
        from ctrlrun.report import write_report

        return write_report(self, Path(out_dir))


@dataclass(frozen=True)
class VariantOutcome:
    """What one variant of a sweep gives its row of variants.csv and the sweep figures.

    ``exit_code`` is the variant's own (0 passed, 1 a check failed, 2 invalid, 3 the run
    failed; ``error`` says why for 2 and 3). ``metrics`` and ``checks`` are those a
    ``ctrlrun run`` of the variant reports; ``t`` and ``y`` (s, output units) are its
    response for the overlay and envelope, None where the variant did not run.
    """

    index: int
    exit_code: int
    metrics: dict[str, float | None] = field(default_factory=dict)
    checks: tuple[CheckResult, ...] = ()
    error: str = ""
    t: np.ndarray | None = None
    y: np.ndarray | None = None


@dataclass(frozen=True)
class SweepResult:
    """A sweep's run: what varied, each variant's values and outcome, in variant order.

    ``paths`` are the swept parameter paths as written (``controller.kp``), the columns
    of variants.csv after ``variant``; ``values[i]`` holds variant i's value of each.
    ``mode`` is ``product``, ``zip`` or ``monte_carlo`` (then ``seed`` and ``samples``
    say how values were drawn). ``output_name`` and ``output_unit`` label the response
    of ``VariantOutcome.y``; ``executor`` says where the variants ran.
    """

    name: str
    source: str
    experiment_sha256: str
    mode: str
    paths: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    outcomes: tuple[VariantOutcome, ...]
    seed: int | None = None
    output_name: str = "y"
    output_unit: str = ""
    executor: str = "serial"
    versions: dict[str, str] = field(default_factory=dict)
