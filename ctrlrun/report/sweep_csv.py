"""variants.csv of a sweep: one row per variant, in variant order (DESIGN.md, Batch).

Columns: ``variant``, each swept path as written, each metric by its name (in the order
the variants report them), ``check.<metric>`` verdicts (pass/fail; a metric checked
twice passes when both hold), ``status`` and ``error``. Numbers are written as Python's
``repr`` (the shortest text that reads back exactly), so the file is the same byte for
byte wherever the variants ran; an undefined value or one a variant lacks is empty.
"""

from __future__ import annotations

import csv
import io
from typing import Any

from ctrlrun.report.index import STATUSES
from ctrlrun.result import SweepResult, VariantOutcome

__all__ = ["variants_csv"]


def variants_csv(sweep: SweepResult) -> str:
    """The text of variants.csv for ``sweep`` (``\\n`` line ends)."""
    metrics = list(dict.fromkeys(name for outcome in sweep.outcomes for name in outcome.metrics))
    checked = list(dict.fromkeys(check.metric for outcome in sweep.outcomes
                                 for check in outcome.checks))
    stream = io.StringIO()
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(["variant", *sweep.paths, *metrics, *(f"check.{m}" for m in checked),
                     "status", "error"])
    for values, outcome in zip(sweep.values, sweep.outcomes, strict=True):
        writer.writerow([outcome.index, *(_number(v) for v in values),
                         *(_number(outcome.metrics.get(name)) for name in metrics),
                         *(_verdict(outcome, metric) for metric in checked),
                         STATUSES[outcome.exit_code], "; ".join(outcome.error.splitlines())])
    return stream.getvalue()


def _number(value: Any) -> str:
    """repr of a float or int, true/false, empty for None."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    return repr(int(value)) if isinstance(value, int) else repr(float(value))


def _verdict(outcome: VariantOutcome, metric: str) -> str:
    held = [check.passed for check in outcome.checks if check.metric == metric]
    if not held:
        return ""
    return "pass" if all(held) else "fail"
