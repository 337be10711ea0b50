"""The report of a sweep: report.md with its verdict, tables and figures.

``build_sweep_report`` writes report.md and figures/ into a folder the caller stages
(variants.csv, written beside them, is the caller's). The verdict on the first line
answers the robustness question: how many variants held each check, and which variant
is the worst (``rank_variants`` gives the rule).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ctrlrun.report.index import KEY_METRICS, STATUSES
from ctrlrun.report.markdown import (
    checks_table,
    figure_lines,
    format_number,
    format_value,
    limit_text,
    pairs_table,
    unit_of,
)
from ctrlrun.report.markdown_parts import (
    code_text,
    one_line,
    section_lines,
    table_cell,
    table_lines,
)
from ctrlrun.report.sweep_figures import histogram_figure, parameter_figure, responses_figure
from ctrlrun.report.writer import save_figure
from ctrlrun.result import CheckResult, SweepResult, VariantOutcome

__all__ = ["MAX_FAILURE_ROWS", "WORST_RULE", "build_sweep_report", "drawn_metrics",
           "rank_variants", "render_sweep_markdown"]

#: Most rows of the failures table (the worst first); the rest are counted.
MAX_FAILURE_ROWS = 20

#: How the worst variant is chosen, as the report states it.
WORST_RULE = (
    "The worst variant is chosen by, in order: the severity of its status (invalid, "
    "then run failed, then a failed check, then passed: exit code 2 > 3 > 1 > 0); then "
    "the check it violates by the largest relative amount, (value − limit) / |limit| beyond "
    "the limit (|limit| read as 1 for a limit of 0; a check failed without a value, "
    "undefined or a false stability verdict, counts as violated without bound); then, "
    "among variants whose checks all held, the smallest relative margin to a limit. Ties "
    "go to the lowest variant index."
)

# Severity of an exit code for the worst variant: invalid > run failed > check > passed.
_SEVERITY = {2: 3, 3: 2, 1: 1, 0: 0}
_RAN = (0, 1)


def build_sweep_report(sweep: SweepResult, folder: Path) -> None:
    """Write report.md and figures/ (PNG) of ``sweep`` into ``folder``.

    Parameters
    ----------
    sweep : SweepResult
        The sweep's variants and outcomes, in variant order.
    folder : Path
        An existing (staging) folder; figures/ is created in it when missing.

    Notes
    -----
    Figures: responses.png (overlay and envelope), and for each checked or key metric
    (``drawn_metrics``) finite in some variant histogram_<metric>.png and
    parameters_<metric>.png (against each path); every metric is in the statistics
    table and variants.csv (a figure costs about half a second: 25 metrics drawn twice
    would cost more than the variants of a small sweep).
    """
    keys, values = _metric_values(sweep.outcomes)
    limits = _limits(sweep.outcomes)
    (folder / "figures").mkdir(exist_ok=True)
    paths: dict[str, dict[str, list[str]]] = {"responses": {}, "histograms": {},
                                              "parameters": {}}
    figure = responses_figure(sweep, _worst(sweep.outcomes, rank_variants(sweep.outcomes)))
    if figure is not None:
        paths["responses"]["overlay and min–max envelope"] = [
            _save(figure, folder, "responses")]
    ran = np.array([o.exit_code in _RAN for o in sweep.outcomes], dtype=bool)
    drawn = drawn_metrics(sweep.outcomes)
    for column, key in enumerate(keys):
        column_values = values[:, column]
        if key not in drawn or not np.isfinite(column_values).any():
            continue
        limit = limits.get(key, (None, None))
        name = re.sub(r"[^A-Za-z0-9_.-]", "_", key)
        paths["histograms"][key] = [_save(
            histogram_figure(sweep.name, key, column_values[ran], limit), folder,
            f"histogram_{name}")]
        if sweep.paths:
            paths["parameters"][key] = [_save(
                parameter_figure(sweep, key, column_values, limit), folder,
                f"parameters_{name}")]
    text = render_sweep_markdown(sweep, paths)
    (folder / "report.md").write_text(text, encoding="utf-8", newline="\n")


def render_sweep_markdown(sweep: SweepResult,
                          figure_paths: Mapping[str, Mapping[str, Sequence[str]]]) -> str:
    """Render the report.md text of a sweep.

    Parameters
    ----------
    sweep : SweepResult
        The sweep to report.
    figure_paths : mapping
        Section (``responses``, ``histograms``, ``parameters``) -> figure title (the
        metric) -> its files relative to report.md; a missing section has no figures.

    Returns
    -------
    str
        GitHub-flavoured markdown ending in a newline: the verdict first, then the
        checks, the worst variant, metric statistics, failures, figures, versions.
    """
    keys, values = _metric_values(sweep.outcomes)
    ranking = rank_variants(sweep.outcomes)
    worst = _worst(sweep.outcomes, ranking)
    lines = [f"# {sweep.name}", "", _verdict(sweep, worst), "", _summary(sweep), ""]
    lines += section_lines("Checks", _checks_section(sweep))
    lines += section_lines("Worst variant", _worst_section(sweep, worst))
    lines += section_lines("Metrics", _statistics(sweep, keys, values))
    lines += section_lines("Failures", _failures(sweep, ranking))
    lines += section_lines("Responses", figure_lines(figure_paths.get("responses", {}), {}) or [
        "_No variant recorded a response._"])
    histograms = figure_paths.get("histograms", {})
    skipped = [key for i, key in enumerate(keys) if not np.isfinite(values[:, i]).any()]
    note = ["Drawn for the checked metrics and the key metrics of the index; the others "
            "are in the statistics table above and in `variants.csv`.", ""]
    note += ([f"Not drawn (no finite value in any variant): "
              f"{', '.join(f'`{code_text(key)}`' for key in skipped)}.", ""] if skipped else [])
    lines += section_lines("Distributions", [*note, *figure_lines(histograms, {})])
    if sweep.paths:
        lines += section_lines("Metrics against parameters",
                          figure_lines(figure_paths.get("parameters", {}), {}))
    lines += section_lines("Reproducibility", _reproducibility(sweep))
    while lines and not lines[-1]:
        lines.pop()
    return "\n".join(lines) + "\n"


def drawn_metrics(outcomes: Sequence[VariantOutcome]) -> set[str]:
    """The metrics that get figures: those the checks name, and the index's key metrics
    (with the gain margin beside the phase margin)."""
    checked = {check.metric for outcome in outcomes for check in outcome.checks}
    return checked | set(KEY_METRICS) | {"gain_margin_db"}


def rank_variants(outcomes: Sequence[VariantOutcome]) -> list[int]:
    """Positions of ``outcomes``, the worst first, by ``WORST_RULE``."""
    keys = [(_SEVERITY[o.exit_code], _excess(_deciding_check(o)), -i)
            for i, o in enumerate(outcomes)]
    return sorted(range(len(outcomes)), key=keys.__getitem__, reverse=True)


def _worst(outcomes: Sequence[VariantOutcome], ranking: Sequence[int]) -> int | None:
    """Position of the worst variant; None when no check was declared and all passed."""
    return ranking[0] if any(o.checks or o.exit_code for o in outcomes) else None


def _excess(check: CheckResult | None) -> float:
    """Relative amount ``check``'s value lies beyond its limit (negative: its margin)."""
    if check is None:
        return -math.inf
    value = check.value
    if value is None or isinstance(value, bool) or math.isnan(value):
        return -math.inf if check.passed else math.inf
    excess = [(check.min - value) / (abs(check.min) or 1.0)] if check.min is not None else []
    if check.max is not None:
        excess.append((value - check.max) / (abs(check.max) or 1.0))
    return max(excess, default=-math.inf if check.passed else math.inf)


def _deciding_check(outcome: VariantOutcome) -> CheckResult | None:
    """The check of ``outcome`` furthest beyond (or nearest to) its limit."""
    return max(outcome.checks, key=_excess, default=None)


def _metric_values(outcomes: Sequence[VariantOutcome]) -> tuple[list[str], np.ndarray]:
    """Metric names (first seen first) and their values, a row per variant.

    NaN where a metric is undefined or the variant did not run; ±inf kept.
    """
    keys = list(dict.fromkeys(k for o in outcomes if o.exit_code in _RAN for k in o.metrics))
    missing = [math.nan] * len(keys)
    rows = [[math.nan if o.metrics.get(k) is None else float(o.metrics[k]) for k in keys]
            if o.exit_code in _RAN else missing for o in outcomes]
    return keys, np.array(rows, dtype=float).reshape(len(outcomes), len(keys))


def _limits(outcomes: Sequence[VariantOutcome]) -> dict[str, tuple[float | None, float | None]]:
    """Each checked metric's (min, max), from its first check."""
    limits: dict[str, tuple[float | None, float | None]] = {}
    for outcome in outcomes:
        for check in outcome.checks:
            limits.setdefault(check.metric, (check.min, check.max))
    return limits


def _save(figure: Figure, folder: Path, stem: str) -> str:
    """Save ``figure`` as figures/<stem>.png; its path relative to ``folder``."""
    relative = f"figures/{stem}.png"
    save_figure(figure, folder / relative)
    return relative


def _verdict(sweep: SweepResult, worst: int | None) -> str:
    """The first line: how many variants held the checks, and the worst one."""
    outcomes = sweep.outcomes
    total = len(outcomes)
    metrics = list(_limits(outcomes))
    mark = "✅" if all(o.exit_code == 0 for o in outcomes) else "❌"
    if not metrics:
        ran = sum(o.exit_code in _RAN for o in outcomes)
        text = f"{mark} No checks were declared; {ran} of {total} variants ran"
    else:
        if len(metrics) == 1:
            check = next(c for o in outcomes for c in o.checks)
            limit = limit_text(check) if check.min is not None or check.max is not None else ""
            held = sum(c.passed for o in outcomes for c in o.checks)
            subject = f"`{code_text(check.metric)}`" + (f" {limit}" if limit else "") + ":"
        else:
            held = sum(o.exit_code == 0 for o in outcomes)
            subject = f"All {len(metrics)} checks"
        text = (f"{mark} **{subject} held in {held} of {total} variants "
                f"({_percent(held, total)})**")
    if worst is not None:
        text += f"; worst: {_variant_name(sweep, worst)}{_worst_reason(outcomes[worst])}"
    return text + "."


def _worst_reason(outcome: VariantOutcome) -> str:
    """What made ``outcome`` the worst (to follow its name): status and error, or the
    deciding check."""
    if outcome.exit_code not in _RAN:
        first_line = outcome.error.strip().splitlines()[0] if outcome.error.strip() else ""
        return f", {STATUSES[outcome.exit_code]}" + (f": {one_line(first_line)}"
                                                      if first_line else "")
    check = _deciding_check(outcome)
    if check is None:
        return f", {STATUSES[outcome.exit_code]}"
    return (f" with `{code_text(check.metric)}` = "
            f"{format_value(check.value, check.metric, with_unit=True)} "
            f"(limit {limit_text(check)})")


def _summary(sweep: SweepResult) -> str:
    """What was swept, how, and how the variants ended."""
    total = len(sweep.outcomes)
    how = {"product": "a grid (product of the values)", "zip": "a grid (values zipped)",
           "monte_carlo": "a Monte Carlo sample" + (f" (seed {sweep.seed})"
                                                    if sweep.seed is not None else "")}
    over = ", ".join(f"`{code_text(path)}`" for path in sweep.paths) or "no parameter"
    counts = {code: sum(o.exit_code == code for o in sweep.outcomes) for code in STATUSES}
    statuses = ", ".join(f"{count} {STATUSES[code]}" for code, count in counts.items() if count)
    source = f"`{code_text(sweep.source)}`" if sweep.source else "an unnamed source"
    return (f"Sweep **{one_line(sweep.name)}** from {source}: "
            f"{how.get(sweep.mode, one_line(sweep.mode))} over {over}, {total} variants "
            f"(executor: {one_line(sweep.executor)}); {statuses}.")


def _checks_section(sweep: SweepResult) -> list[str]:
    """Per check: its limit and how many variants held it, failed it, or did not run."""
    total = len(sweep.outcomes)
    tallies: dict[str, list[int]] = {}
    first: dict[str, CheckResult] = {}
    for outcome in sweep.outcomes:
        for check in outcome.checks:
            first.setdefault(check.metric, check)
            tallies.setdefault(check.metric, [0, 0])[0 if check.passed else 1] += 1
    if not tallies:
        return []
    rows = [[f"`{code_text(metric)}`", limit_text(first[metric]), str(held), str(failed),
             str(total - held - failed), _percent(held, total)]
            for metric, (held, failed) in tallies.items()]
    if len(tallies) > 1:
        held = sum(o.exit_code == 0 for o in sweep.outcomes)
        rows.append(["all checks", "", str(held),
                     str(sum(o.exit_code == 1 for o in sweep.outcomes)),
                     str(sum(o.exit_code not in _RAN for o in sweep.outcomes)),
                     _percent(held, total)])
    return [*table_lines(("Check", "Limit", "Held", "Failed", "Not run", "Held (share)"), rows), "",
            "A variant that did not run (invalid, or its run failed) held no check."]


def _worst_section(sweep: SweepResult, worst: int | None) -> list[str]:
    """The worst variant's parameters, status and checks, and the rule that chose it."""
    if worst is None:
        return ["_No check was declared and every variant passed._"]
    outcome = sweep.outcomes[worst]
    rows = [*((f"`{code_text(path)}`", format_number(value))
              for path, value in zip(sweep.paths, sweep.values[worst], strict=True)),
            ("status", STATUSES[outcome.exit_code])]
    if outcome.error:
        rows.append(("error", outcome.error))
    lines = [f"Variant {outcome.index}:", "", *pairs_table(("Parameter", "Value"), rows), ""]
    if outcome.checks:
        lines += [*checks_table(outcome.checks), ""]
    return [*lines, WORST_RULE]


def _statistics(sweep: SweepResult, keys: Sequence[str], values: np.ndarray) -> list[str]:
    """Min, median, max (and for Monte Carlo mean and std) of each metric's finite values."""
    if not keys:
        return []
    ran = np.array([o.exit_code in _RAN for o in sweep.outcomes], dtype=bool)
    values = values[ran]
    sampled = sweep.mode == "monte_carlo"
    header = ["Metric", "Finite", "∞", "—", "Min", "Median", "Max"]
    header += ["Mean", "Std"] if sampled else []
    rows = []
    for column, key in enumerate(keys):
        column_values = values[:, column]
        finite = column_values[np.isfinite(column_values)]
        unit = unit_of(key.rpartition(".")[2])
        row = [f"`{code_text(key)}`" + (f" ({unit})" if unit else ""), str(finite.size),
               str(int(np.isinf(column_values).sum())), str(int(np.isnan(column_values).sum()))]
        stats = [np.min, np.median, np.max] if finite.size else []
        row += [format_number(float(f(finite))) for f in stats] or ["—"] * 3
        if sampled:
            row += [format_number(float(finite.mean())) if finite.size else "—",
                    format_number(float(finite.std(ddof=1))) if finite.size > 1 else "—"]
        rows.append(row)
    std = " Std is the sample standard deviation (n − 1)." if sampled else ""
    return [*table_lines(header, rows), "",
            f"Over the {int(ran.sum())} variants that ran. Statistics are of the finite values; "
            "∞ counts infinite ones (±, e.g. a gain margin without phase crossover), — the "
            f"undefined ones.{std}"]


def _failures(sweep: SweepResult, ranking: Sequence[int]) -> list[str]:
    """The variants that did not pass, the worst first, at most ``MAX_FAILURE_ROWS``."""
    failed = [i for i in ranking if sweep.outcomes[i].exit_code != 0]
    if not failed:
        return []
    shown = failed[:MAX_FAILURE_ROWS]
    header = ["Variant", *(f"`{code_text(path)}`" for path in sweep.paths), "Status", "Error"]
    rows = []
    for i in shown:
        outcome = sweep.outcomes[i]
        error = outcome.error or "; ".join(
            f"{check.metric} = {format_value(check.value, check.metric, with_unit=True)} "
            f"(limit {limit_text(check)})" for check in outcome.checks if not check.passed)
        rows.append([str(outcome.index), *(format_number(v) for v in sweep.values[i]),
                     STATUSES[outcome.exit_code], table_cell(error)])
    lines = [f"{len(failed)} of {len(sweep.outcomes)} variants did not pass; "
             f"{'the' if len(shown) == len(failed) else f'the {len(shown)}'} worst first "
             "(by the rule under Worst variant):", "", *table_lines(header, rows)]
    if len(failed) > len(shown):
        lines += ["", f"… and {len(failed) - len(shown)} more: every variant is a row of "
                  "[variants.csv](variants.csv)."]
    return lines


def _reproducibility(sweep: SweepResult) -> list[str]:
    """Versions, source, hash, and the variants' data file."""
    lines = []
    if sweep.versions:
        lines += [*pairs_table(("Package", "Version"), tuple(sweep.versions.items())), ""]
    return [*lines, f"- Source: `{code_text(sweep.source)}`",
            f"- Experiment SHA-256: `{code_text(sweep.experiment_sha256)}`",
            "- Data: [variants.csv](variants.csv) (one row per variant)"]


def _variant_name(sweep: SweepResult, position: int) -> str:
    """``variant 412 (`plant.params.m` = 1.19, …)``."""
    values = ", ".join(f"`{code_text(path)}` = {format_number(value)}"
                       for path, value in zip(sweep.paths, sweep.values[position], strict=True))
    index = sweep.outcomes[position].index
    return f"variant {index} ({values})" if values else f"variant {index}"


def _percent(count: int, total: int) -> str:
    """``count`` of ``total`` in %, 4 significant digits."""
    return f"{format_number(100.0 * count / total) if total else '—'} %"
