"""report.md: the human report, written to read well on GitHub."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from ctrlrun.report.markdown_parts import (
    code_text,
    one_line,
    section_lines,
    table_cell,
    table_lines,
)
from ctrlrun.result import CheckResult, Result

__all__ = [
    "METRIC_DEFINITIONS",
    "checks_table",
    "figure_lines",
    "format_number",
    "format_roots",
    "format_value",
    "limit_text",
    "margins_table",
    "matrix_table",
    "pairs_table",
    "render_markdown",
    "unit_circle_decimals",
    "unit_of",
]

# Which loop a margin is of: the sampled one, as simulated.
_AS_RUN = ", L = L(e^(jωh)) of the loop as it runs (sampled at the controller period)"
#: Definition of each contract metric, as stated in the report.
METRIC_DEFINITIONS: dict[str, str] = {
    "rise_time": "time from 10 % to 90 % of the step y_final − y_initial, linearly interpolated",
    "settling_time": "time from the step to the last exit from the ±2 % band of the step "
    "|y_final − y_initial| around y_final",
    "overshoot_percent": "(peak − y_final) relative to the step |y_final − y_initial|, in %",
    "undershoot_percent": "largest excursion against the step direction, in % of the step",
    "peak": "extreme of y in the step direction (MATLAB's Peak for a positive step from 0)",
    "peak_time": "time from the step to the peak",
    "steady_state_value": "final value y_final of the step window (the one overshoot and "
    "settling use); y at the end of the run without a step",
    "steady_state_error": "r − y_final, at the same instant",
    "iae": "∫ |e| dt, integral of the absolute error e = r − y",
    "ise": "∫ e² dt, integral of the squared error",
    "itae": "∫ t·|e| dt, integral of time-weighted absolute error",
    "tracking_error_rms": "√(mean of e²) over every sample of the run, e = r − y",
    "tracking_error_max": "largest |e| = |r − y| over the run",
    "max_abs_control": "largest |u| over the run",
    "control_energy": "∫ u² dt",
    "gain_margin": "factor the loop gain may grow by before instability, at the phase "
                   "crossover" + _AS_RUN,
    "gain_margin_db": "gain margin in dB, 20·log10(gain_margin)",
    "phase_margin_deg": "phase lag that may be added at the gain crossover before "
                        "instability" + _AS_RUN,
    "gain_crossover_rad_s": "frequency where |L| = 1" + _AS_RUN,
    "phase_crossover_rad_s": "frequency where ∠L = −180°" + _AS_RUN,
    "delay_margin_s": "dead time the loop tolerates: phase margin / gain crossover frequency",
    "sensitivity_peak": "Ms = max over ω of |S| = |1 / (1 + L)|" + _AS_RUN,
    "disk_margin": "symmetric disk margin α = 1 / max over ω of |S − T|/2 = 2 / max "
                   "|1 − L|/|1 + L|: the loop stays stable under every simultaneous gain and "
                   "phase change f = (1 + δ·α/2)/(1 − δ·α/2), |δ| < 1 (Seiler, Packard & "
                   "Gahinet 2020, skew 0)" + _AS_RUN,
    "disk_margin_rad_s": "frequency of the worst |S − T|/2, where the disk margin is set"
                         + _AS_RUN,
    "disk_gain_margin_db": "disk-based gain margin, 20·log10((2 + α)/(2 − α)): gain factors "
                           "down to (2 − α)/(2 + α) and up to its inverse, with any phase "
                           "change inside the disk",
    "disk_phase_margin_deg": "disk-based phase margin, 2·atan(α/2), held together with the "
                             "disk's gain changes",
    "solve_time_median_ms": "median over the samples of the solver call's wall time",
    "solve_time_p95_ms": "95th percentile of the solver call's wall time per sample",
    "solve_time_max_ms": "longest solver call of the run",
    "infeasible_steps": "samples whose problem as stated had no solution (held or softened)",
    "model_error_max": "largest |e| = |y − y_m| over the run (MRAC: plant against reference "
                       "model)",
    "model_error_final": "largest |y − y_m| over the last 10 % of the run",
    "parameter_error_final": "max(|θ̂ − θ*|, |k̂ − k*|) at the end of the run, θ*, k* the "
                             "matching gains of the first-order plant",
    "reaching_time": "first time after which |s| ≤ φ (the boundary layer) to the end of the run",
    "control_total_variation": "Σ |u[k+1] − u[k]| over the samples (chattering)",
}

# Magnitudes of discrete poles: near 1 they get the digits that tell 0.99995 from 0.99999.
_UNIT_CIRCLE_KEYS = frozenset({"spectral_radius"})
_UNDEFINED = "—"
_INFINITE = "∞"
_ROOT_KEY_WORDS = ("pole", "zero", "eig", "root")
_MAX_HEADING = 6


def render_markdown(result: Result, figure_paths: Mapping[str, Sequence[str | PurePath]]) -> str:
    """Render the report.md text of a run.

    Parameters
    ----------
    result : Result
        The run to report.
    figure_paths : mapping of str to sequence of path
        Figure name -> its files, relative to the folder holding report.md
        (``{"response": ["figures/response.png", "figures/response.svg"]}``). A PNG
        is embedded where present, otherwise the first file; the rest are linked.

    Returns
    -------
    str
        GitHub-flavoured markdown ending in a newline.

    Notes
    -----
    Numbers in tables have 4 significant digits. An infinite value (``math.inf``,
    e.g. a gain margin without phase crossover) shows as "∞", an undefined one (None
    or NaN) as "—" (DESIGN.md's contract, also that of metrics.json).
    """
    lines: list[str] = [f"# {result.name}", "", *_description(result), _summary(result), "",
                        *_overrides(result)]
    lines += section_lines("Plant", pairs_table(("Parameter", "Value"), result.plant_table))
    lines += section_lines("Controller",
                           pairs_table(("Parameter", "Value"), result.controller_table))
    lines += section_lines("Metrics", _metrics_table(result.metrics))
    lines += section_lines("Checks", checks_table(result.checks))
    from ctrlrun.report.loop_markdown import loop_sections
    from ctrlrun.report.structure_markdown import STRUCTURE_KEYS, structure_sections

    if any(key in result.analysis for key in STRUCTURE_KEYS):
        lines += section_lines("Structure", structure_sections(result.analysis, level=3))
    if "mpc" in result.analysis:
        from ctrlrun.report.mpc_markdown import mpc_section

        lines += section_lines("Predictive control", mpc_section(result.analysis["mpc"]))
    others = {k: v for k, v in result.analysis.items()
              if k not in ("loop", "mpc", *STRUCTURE_KEYS)}
    analysis = _render_mapping(others, level=3)
    if "loop" in result.analysis:
        loop = result.analysis["loop"]
        title = (f"### Loop L(z) = C(z)·G(z), sampled every {format_number(loop['sample_time'])} s"
                 if loop.get("sample_time") else "### Loop L = C·G")
        analysis += [*([""] if analysis else []), title, "", *loop_sections(loop, level=4)]
        analysis += [f"- {note}" for note in loop.get("notes", [])] + [""]
    lines += section_lines("Analysis", analysis)
    captions = {}
    if result.loop_analysis is not None:
        from ctrlrun.report.loop_markdown import closed_loop_step_label

        captions["closed_loop_step"] = closed_loop_step_label(result.loop_analysis)
    lines += section_lines("Figures", figure_lines(figure_paths, captions))
    if result.notes:
        lines += section_lines("Notes", [f"- {one_line(note)}" for note in result.notes])
    lines += section_lines("Reproducibility", _reproducibility(result))
    while lines and not lines[-1]:
        lines.pop()
    return "\n".join(lines) + "\n"


def unit_of(key: str) -> str:
    """Unit implied by a metric name (SI unless suffixed).

    Parameters
    ----------
    key : str
        Metric or analysis key, e.g. ``settling_time``, ``phase_margin_deg``.

    Returns
    -------
    str
        ``"s"``, ``"%"``, ``"°"``, ``"dB"``, ``"rad/s"``, ``"Hz"`` or ``""``.
    """
    if key.endswith("_rad_s"):
        return "rad/s"
    if key.endswith(("_time", "_s")) or key in {"time", "delay"}:
        return "s"
    suffixes = {"_percent": "%", "_deg": "°", "_db": "dB", "_hz": "Hz"}
    for suffix, unit in suffixes.items():
        if key.endswith(suffix):
            return unit
    return ""


def format_number(value: float | None, digits: int = 4) -> str:
    """Format a number with ``digits`` significant digits for a table cell.

    Parameters
    ----------
    value : float or None
        The number; None (undefined) reads "—".
    digits : int, default=4
        Significant digits.

    Returns
    -------
    str
        ``f"{value:.4g}"``; "∞" or "−∞" when infinite, "—" when None or NaN.
    """
    if value is None or math.isnan(value):
        return _UNDEFINED
    number = float(value) + 0.0  # −0.0 (a Jacobian's −b·v at b = 0, say) reads 0
    if math.isinf(number):
        return _INFINITE if number > 0 else f"−{_INFINITE}"
    return f"{number:.{digits}g}"


def format_value(value: Any, key: str = "", *, with_unit: bool = False) -> str:
    """Format any JSON-ready value for a table cell.

    Parameters
    ----------
    value : Any
        None, bool, number, complex, string or a list of those.
    key : str, default=""
        Its key: decides the unit (and whether a list is read as roots).
    with_unit : bool, default=False
        Append the unit implied by ``key`` to a finite number.

    Returns
    -------
    str
        Markdown-safe cell text.
    """
    if value is None:
        return _UNDEFINED
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return _with_unit(str(int(value)), key, with_unit)
    if isinstance(value, float | np.floating):
        decimals = unit_circle_decimals(abs(value)) if key in _UNIT_CIRCLE_KEYS else None
        text = format_number(float(value)) if decimals is None else f"{value:.{decimals}f}"
        return _with_unit(text, key, with_unit) if math.isfinite(value) else text
    if _as_complex(value) is not None:
        return format_roots([_as_complex(value)])
    if isinstance(value, str):
        return table_cell(value)
    if isinstance(value, list | tuple | np.ndarray):
        items = list(value)
        roots = _as_roots(items, key)
        if roots is not None:
            return format_roots(roots, unit_circle=key.endswith("_z"))
        return ", ".join(format_value(item, key) for item in items) or _UNDEFINED
    return table_cell(str(value))


def format_roots(values: Sequence[complex], *, unit_circle: bool = False) -> str:
    """Format poles or zeros, conjugate pairs as ``-1.00 ± 2.00j``.

    Parameters
    ----------
    values : sequence of complex
        The roots, in any order.
    unit_circle : bool, default=False
        Discrete roots (z): near |z| = 1 print enough decimals that 1 − |z| shows with
        two significant digits (0.99995 and 0.99999 differ).

    Returns
    -------
    str
        Comma-separated roots; each conjugate pair appears once with ±.
    """
    roots = [complex(value) for value in values]
    used = [False] * len(roots)
    parts: list[str] = []
    for index, root in enumerate(roots):
        if used[index]:
            continue
        used[index] = True
        if not (math.isfinite(root.real) and math.isfinite(root.imag)):
            parts.append(_UNDEFINED)
            continue
        tolerance = 1e-9 * max(1.0, abs(root))
        decimals = unit_circle_decimals(abs(root)) if unit_circle else None
        if abs(root.imag) <= tolerance:
            parts.append(_root_part(root.real, decimals))
            continue
        partner = next(
            (
                other
                for other in range(index + 1, len(roots))
                if not used[other] and abs(roots[other] - root.conjugate()) <= tolerance
            ),
            None,
        )
        if partner is not None:
            used[partner] = True
            sign = "±"
        else:
            sign = "+" if root.imag > 0 else "-"
        parts.append(f"{_root_part(root.real, decimals)} {sign} "
                     f"{_root_part(abs(root.imag), decimals)}j")
    return ", ".join(parts) if parts else _UNDEFINED


def _description(result: Result) -> list[str]:
    """The experiment's ``description``, as written, as the report's first paragraph."""
    text = str(result.resolved.get("description", "")).strip()
    return [text, ""] if text else []


def margins_table(columns: Sequence[tuple[str, Mapping[str, Any]]],
                  keys: Sequence[str] | None = None, *, with_unit: bool = False) -> list[str]:
    """Margins side by side: a row per quantity, a column per loop.

    Parameters
    ----------
    columns : sequence of (str, mapping)
        Each loop's column title and its ``margins`` mapping.
    keys : sequence of str, optional
        The quantities, in order; by default the first loop's keys except ``all``.
    with_unit : bool, default=False
        Append each quantity's unit to its value.
    """
    keys = [k for k in columns[0][1] if k != "all"] if keys is None else keys
    rows = [[f"`{key}`", *(format_value(margins.get(key), key, with_unit=with_unit)
                           for _, margins in columns)] for key in keys]
    return table_lines(["quantity", *(table_cell(title) for title, _ in columns)], rows)


def _summary(result: Result) -> str:
    """The opening paragraph: verdict, check counts, source."""
    total = len(result.checks)
    failed = sum(1 for check in result.checks if not check.passed)
    source = f"`{code_text(result.source)}`" if result.source else "an unnamed source"
    if total == 0:
        verdict = "No checks were declared."
    elif failed == 0:
        verdict = f"✅ **Passed**: all {total} check{'s' if total != 1 else ''} held."
    else:
        verdict = f"❌ **Failed**: {failed} of {total} check{'s' if total != 1 else ''} failed"
        verdict += f", {total - failed} passed."
    return f"Experiment **{one_line(result.name)}** from {source}. {verdict}"


def _overrides(result: Result) -> list[str]:
    """The ``--set`` overrides the run was made with, in the order given."""
    if not result.overrides:
        return []
    given = ", ".join(f"`{code_text(f'{path}={_override_text(value)}')}`"
                      for path, value in result.overrides.items())
    return [f"Overrides (`--set`): {given}.", ""]


def _override_text(value: Any) -> str:
    """An override's value as it would be typed (YAML flow style)."""
    return json.dumps(value, ensure_ascii=False) if not isinstance(value, str) else value






def pairs_table(header: Sequence[str], rows: Sequence[tuple[str, str]]) -> list[str]:
    """A two-column table of (name, value) rows."""
    if not rows:
        return []
    return table_lines(header, [(table_cell(name), table_cell(value)) for name, value in rows])


def _metrics_table(metrics: Mapping[str, float | None]) -> list[str]:
    """Metric, value with unit, definition."""
    if not metrics:
        return []
    rows = [
        (
            f"`{key}`",
            format_value(value, key, with_unit=True),
            table_cell(_definition(key)),
        )
        for key, value in metrics.items()
    ]
    return [
        *table_lines(("Metric", "Value", "Definition"), rows),
        "",
        "Step metrics follow MATLAB's `stepinfo` (settling threshold 2 %, rise-time limits "
        "10–90 %), measured on the step window: from the reference step to the next "
        "reference change or disturbance. The response has *converged* when every sample "
        "in the last 10 % of that window lies within the ±2 % band of its final value; "
        "otherwise, or when the closed loop is unstable, the metrics that need a final "
        "value are — and a note says why. Error integrals and control effort cover the "
        "whole run. — marks a value that is undefined, ∞ one that is infinite (JSON "
        "null and \"inf\" in metrics.json).",
    ]


def _definition(key: str) -> str:
    """The definition of a metric; a per-channel one (``y2.rise_time``) names its channel."""
    channel, _, name = key.partition(".")
    if not name:
        return METRIC_DEFINITIONS.get(key, "")
    signal = "output" if channel.startswith("y") else "input"
    return f"{signal} {channel}: {METRIC_DEFINITIONS.get(name, '')}"


def checks_table(checks: Sequence[CheckResult]) -> list[str]:
    """Pass mark, metric, measured value, limit (and note when any)."""
    if not checks:
        return []
    with_notes = any(check.note for check in checks)
    header = ["", "Metric", "Value", "Limit"] + (["Note"] if with_notes else [])
    rows = []
    for check in checks:
        row = [
            "✅" if check.passed else "❌",
            f"`{check.metric}`",
            format_value(check.value, check.metric, with_unit=True),
            limit_text(check),
        ]
        if with_notes:
            row.append(table_cell(check.note))
        rows.append(row)
    return table_lines(header, rows)


def limit_text(check: CheckResult) -> str:
    """``≥ min``, ``≤ max``, both, or ``stable``/``true``."""
    parts = []
    if check.min is not None:
        parts.append(f"≥ {format_number(check.min)}")
    if check.max is not None:
        parts.append(f"≤ {format_number(check.max)}")
    if parts:
        return ", ".join(parts)
    return "stable" if check.metric.endswith("stable") else "true"


def _render_mapping(mapping: Mapping[str, Any], level: int) -> list[str]:
    """Scalars as a table; dicts, records, matrices as sub-sections."""
    scalar_rows: list[tuple[str, str]] = []
    subsections: list[str] = []
    heading = "#" * min(level, _MAX_HEADING)
    for key, value in mapping.items():
        key = str(key)
        if isinstance(value, Mapping) and _as_complex(value) is None:
            body = _render_mapping(value, level + 1)
        elif _is_records(value):
            body = _records_table(value)
        elif _is_matrix(value) and _as_roots(list(value), key) is None:
            body = matrix_table(value, key)
        elif key == "notes" and isinstance(value, list) and value and all(
                isinstance(item, str) for item in value):
            body = [f"- {one_line(item)}" for item in value]
        else:
            scalar_rows.append((f"`{key}`", format_value(value, key, with_unit=True)))
            continue
        subsections += [f"{heading} {one_line(key)}", "", *(body or ["_None._"]), ""]
    lines = [*table_lines(("Quantity", "Value"), scalar_rows), ""] if scalar_rows else []
    lines += subsections
    while lines and not lines[-1]:
        lines.pop()
    return lines


def _is_records(value: Any) -> bool:
    """A non-empty list of plain dicts (rendered as one table)."""
    return (
        isinstance(value, list | tuple)
        and bool(value)
        and all(isinstance(item, Mapping) and _as_complex(item) is None for item in value)
    )


def _is_matrix(value: Any) -> bool:
    """A non-empty list of lists (rendered as a grid)."""
    if isinstance(value, np.ndarray):
        return value.ndim == 2
    return (
        isinstance(value, list | tuple)
        and bool(value)
        and all(isinstance(row, list | tuple | np.ndarray) for row in value)
    )


def _records_table(records: Sequence[Mapping[str, Any]]) -> list[str]:
    """A table whose columns are the union of the records' keys."""
    columns: list[str] = []
    for record in records:
        columns += [str(key) for key in record if str(key) not in columns]
    rows = [[format_value(record.get(column), column) for column in columns] for record in records]
    return table_lines([table_cell(column) for column in columns], rows)


def matrix_table(matrix: Sequence[Sequence[Any]], key: str = "") -> list[str]:
    """A grid with a row-index column and numbered columns."""
    rows = [list(row) for row in matrix]
    width = max(len(row) for row in rows)
    header = ["", *(str(index) for index in range(1, width + 1))]
    body = [
        [str(index), *(format_value(item, key) for item in row), *([""] * (width - len(row)))]
        for index, row in enumerate(rows, start=1)
    ]
    return table_lines(header, body)


def figure_lines(figure_paths: Mapping[str, Sequence[str | PurePath]],
                  captions: Mapping[str, str]) -> list[str]:
    """An embedded image per figure, its caption, other formats linked below it."""
    lines: list[str] = []
    for name, paths in figure_paths.items():
        links = [PurePath(path).as_posix() for path in paths]
        if not links:
            continue
        shown = next((link for link in links if link.endswith(".png")), links[0])
        lines += [f"### {one_line(name)}", "", f"![{one_line(name)}]({shown})", ""]
        if name in captions:
            lines += [f"_{one_line(captions[name])}._", ""]
        others = [link for link in links if link != shown]
        if others:
            lines += [
                "Also as " + ", ".join(f"[{Path(link).suffix[1:]}]({link})" for link in others),
                "",
            ]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def _reproducibility(result: Result) -> list[str]:
    """Versions, source, hash and the sibling artifacts."""
    lines: list[str] = []
    if result.versions:
        rows = [(table_cell(name), table_cell(version))
                for name, version in result.versions.items()]
        lines += [*table_lines(("Package", "Version"), rows), ""]
    lines += [
        f"- Source: `{code_text(result.source)}`",
        *([f"- Overrides: {len(result.overrides)} (listed at the top)"] if result.overrides
          else []),
        f"- Experiment SHA-256: `{code_text(result.experiment_sha256)}` (of the validated "
        "experiment: overrides applied, defaults filled)",
        "- Resolved experiment: [experiment.resolved.yaml](experiment.resolved.yaml)",
        "- Data: [metrics.json](metrics.json), [timeseries.csv](timeseries.csv)",
    ]
    return lines


def _with_unit(text: str, key: str, with_unit: bool) -> str:
    """Append the unit of ``key`` when asked and known."""
    unit = unit_of(key) if with_unit else ""
    if not unit:
        return text
    return f"{text}{unit}" if unit == "°" else f"{text} {unit}"


def _as_complex(value: Any) -> complex | None:
    """A complex, or a re/im (real/imag) dict, as complex; else None."""
    if isinstance(value, complex | np.complexfloating):
        return complex(value)
    if isinstance(value, Mapping) and len(value) == 2:
        for real, imag in (("re", "im"), ("real", "imag")):
            if set(value) == {real, imag} and all(
                isinstance(value[part], int | float) and not isinstance(value[part], bool)
                for part in (real, imag)
            ):
                return complex(value[real], value[imag])
    return None


def _as_roots(items: list[Any], key: str) -> list[complex] | None:
    """Items as complex roots, or None when they are not roots.

    Complex numbers and re/im dicts always qualify; ``[re, im]`` pairs (or plain
    reals) qualify only under a key naming poles, zeros, eigenvalues or roots.
    """
    if not items:
        return None
    converted = [_as_complex(item) for item in items]
    if any(value is not None for value in converted) and all(
        value is not None or _is_real(item) for value, item in zip(converted, items, strict=True)
    ):
        return [
            value if value is not None else complex(float(item))
            for value, item in zip(converted, items, strict=True)
        ]
    if any(word in key.lower() for word in _ROOT_KEY_WORDS):
        if all(_is_real(item) for item in items):
            return [complex(float(item)) for item in items]
        if all(
            isinstance(item, list | tuple) and len(item) == 2 and all(map(_is_real, item))
            for item in items
        ):
            return [complex(float(item[0]), float(item[1])) for item in items]
    return None


def _is_real(value: Any) -> bool:
    """A finite-or-not real number that is not a bool."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def unit_circle_decimals(magnitude: float) -> int | None:
    """Decimals that show 1 − |z| with two significant digits, for 0 < |1 − |z|| < 0.01."""
    distance = abs(1.0 - magnitude)
    if not 0.0 < distance < 1e-2:
        return None
    return 1 - math.floor(math.log10(distance) + 1e-9)  # 1e-9: 1 − 0.99999 is 9.99999e-6


def _root_part(value: float, decimals: int | None = None) -> str:
    """Two decimals for ordinary magnitudes (``decimals`` if given), else 3 digits."""
    if decimals is not None:
        return f"{value:.{decimals}f}"
    if value == 0 or 0.1 <= abs(value) < 1e4:
        text = f"{value:.2f}"
        return "0.00" if text == "-0.00" else text
    return f"{value:.3g}"





