"""Declared checks against measured values: each gives a pass/fail record."""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

from ctrlrun.result import CheckResult
from ctrlrun.spec.experiment import STABILITY_CHECKS, Check

__all__ = ["evaluate_checks"]

_UNDEFINED_NOTE = "undefined for this response"


def evaluate_checks(
    checks: Sequence[Check],
    metrics: Mapping[str, float | None],
    flags: Mapping[str, bool],
    reasons: Mapping[str, str] | None = None,
) -> tuple[CheckResult, ...]:
    """Compare each check with ``metrics`` (numbers) or ``flags`` (stability verdicts).

    A metric named in ``reasons`` is not defined for this run (a margin of an unstable
    loop, a Routh array not computed): its check fails with that reason. An undefined
    metric (None) fails its check, with a note saying so; an infinite one (``math.inf``,
    e.g. a gain margin without phase crossover) is compared as a number, so it passes a
    ``min``.
    """
    reasons = reasons or {}
    results = []
    for check in checks:
        metric, low, high = check.metric, check.min, check.max
        if metric in reasons:
            results.append(_fixed(metric, None, low, high, reasons[metric]))
        elif metric in STABILITY_CHECKS:
            verdict = flags.get(metric)
            results.append(_fixed(metric, verdict, None, None, ""))
        elif (value := metrics.get(metric)) is None:
            results.append(_fixed(metric, None, low, high, _UNDEFINED_NOTE))
        else:
            passed = (low is None or value >= low) and (high is None or value <= high)
            results.append(CheckResult(metric, passed, value, low, high))
    return tuple(results)


@functools.lru_cache(maxsize=1024, typed=True)
def _fixed(metric: str, value: bool | None, low: float | None, high: float | None,
           note: str) -> CheckResult:
    """The record of a check that involves no measured number (a stability verdict, an
    undefined metric), built once and shared: the records are frozen, and a sweep of
    many variants would otherwise build the same one each time."""
    return CheckResult(metric, bool(value), value, low, high, note)
