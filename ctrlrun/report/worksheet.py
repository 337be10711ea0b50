"""The PID tuning worksheet: the folder ``ctrlrun tune`` writes.

``write_worksheet`` turns a ``TuningResult`` into a folder holding ``report.md`` (the
worksheet, written to read well on GitHub), ``tuning.json`` (``tuning_document``, the
machine-readable contract) and ``figures/*.png``, drawn by ``WORKSHEET_FIGURES`` (see
``ctrlrun.report.worksheet_figures``). The folder is built beside the target and
renamed into place.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ctrlrun.checks import evaluate_checks
from ctrlrun.controllers.pid import DEFAULT_FILTER_COEFFICIENT
from ctrlrun.report.artifacts import to_jsonable
from ctrlrun.report.markdown import METRIC_DEFINITIONS, format_number, format_value
from ctrlrun.report.markdown_parts import (
    code_text,
    one_line,
    section_lines,
    table_cell,
    table_lines,
)
from ctrlrun.report.worksheet_figures import WORKSHEET_FIGURES
from ctrlrun.report.writer import save_figure, write_folder_atomic
from ctrlrun.tuning.identification import IntegratingFit
from ctrlrun.tuning.plant_tests import UltimateEstimate
from ctrlrun.tuning.tuner import ASSESSMENT_MODEL, MethodResult, TuningResult

__all__ = [
    "COMPARISON_COLUMNS",
    "TUNING_KEYS",
    "render_worksheet",
    "tuning_document",
    "write_worksheet",
]

#: Top-level keys of tuning.json, in file order (public contract).
TUNING_KEYS: tuple[str, ...] = (
    "experiment",
    "date",
    "identified",
    "fits",
    "ultimate",
    "methods",
    "recommended",
    "criterion",
    "optimal",
    "notes",
)

#: Header of the comparison table in report.md, one row per method.
COMPARISON_COLUMNS: tuple[str, ...] = (
    "Method",
    "Type",
    "Kp",
    "Ki (1/s)",
    "Kd (s)",
    "Ti (s)",
    "Td (s)",
    "Rise time (s)",
    "Overshoot (%)",
    "Settling time (s)",
    "IAE",
    "GM (dB)",
    "PM (°)",
    "Ms",
)

_UNDEFINED = "—"
_UNSTABLE = "— (unstable)"
_ULTIMATE_ORDER = ("frequency", "sampled", "search", "relay")
# tuning.json's key of each ultimate estimate (issue 7 names the sampled one `sampled`).
_ULTIMATE_KEYS = {"frequency": "by_frequency", "sampled": "sampled", "search": "by_search",
                  "relay": "by_relay"}
_METRIC_COLUMNS = ("rise_time", "overshoot_percent", "settling_time", "iae")
_MARGIN_COLUMNS = ("gain_margin_db", "phase_margin_deg", "sensitivity_peak")
_ASSESSED_CHECKS = (*_MARGIN_COLUMNS, "closed_loop_stable")


def tuning_document(result: TuningResult, date: str) -> dict[str, Any]:
    """Build the tuning.json document of a tuning run.

    Parameters
    ----------
    result : TuningResult
        The tuning run to describe.
    date : str
        Date (or timestamp) of the run, written as given.

    Returns
    -------
    dict
        Exactly the keys of ``TUNING_KEYS``: ``experiment`` (name), ``date``,
        ``identified`` ({K, L, T, method, fit_error} or None), ``fits`` (fit name ->
        {K, L, T, fit_error}), ``ultimate`` ({ku, tu, by_frequency, sampled,
        by_search, by_relay}), ``methods`` (one record per method: method, type, kp, ki, kd,
        ti, td, source, formula, note, metrics, margins), ``recommended`` (method
        name or None), ``criterion``, ``optimal`` ({objective, value,
        sensitivity_peak, max_sensitivity, start_method, iterations, converged,
        message, stable} or None) and ``notes``. JSON-ready: non-finite numbers are
        None. A method's ``margins`` hold ``closed_loop_stable`` and
        ``spectral_radius`` (largest |z| of the sampled loop); its gain and phase
        margins and Ms are None when that loop is unstable.

    Notes
    -----
    ``ultimate.ku``/``ultimate.tu`` are the sampled loop's exact point (the one the
    rules use) when there is one, else the first estimate found; None when none
    was. ``by_frequency`` is the continuous model's exact point (the textbook
    value). ``ti`` is None for a method without integral action. K is in plant
    output per input unit, L, T, ti, td, tu in s; ``fit_error`` is the RMS of model
    minus data relative to the step's |Δy| (a fraction, not %).
    """
    identified = result.identified
    fits = result.step.fits if result.step is not None else {}
    document = {
        "experiment": result.name,
        "date": date,
        "identified": None if identified is None else {
            "K": getattr(identified, "K", None),
            "k_prime": getattr(identified, "k_prime", None),
            "L": identified.L,
            "T": getattr(identified, "T", None),
            "method": identified.method,
            "fit_error": identified.fit_error,
        },
        "fits": {
            name: {"K": getattr(fit, "K", None), "k_prime": getattr(fit, "k_prime", None),
                   "L": fit.L, "T": getattr(fit, "T", None), "fit_error": fit.fit_error}
            for name, fit in fits.items()
        },
        "ultimate": _ultimate_document(result.ultimate),
        "methods": [_method_document(method) for method in result.methods],
        "recommended": result.recommended,
        "criterion": result.criterion,
        "optimal": None if result.optimal is None else dataclasses.asdict(result.optimal),
        "notes": list(result.notes),
    }
    return to_jsonable(document, where="tuning")


def write_worksheet(result: TuningResult, out_dir: str | Path, date: str) -> Path:
    """Write the tuning worksheet folder, replacing any previous one.

    Parameters
    ----------
    result : TuningResult
        The tuning run to report.
    out_dir : path
        Folder to create or replace.
    date : str
        Date of the run, shown in report.md and written to tuning.json.

    Returns
    -------
    Path
        Path of report.md inside ``out_dir``.

    Raises
    ------
    OutputError
        When ``out_dir`` exists and is not a folder ctrlrun wrote, unchanged (see
        ``write_folder_atomic``); it is left untouched.

    Notes
    -----
    Files: report.md, tuning.json and ``figures/<name>.png`` for each name of
    ``WORKSHEET_FIGURES`` that has something to draw (a figure without data, e.g.
    no identification step, is skipped and the skip listed under "Notes").
    """
    given = Path(out_dir)
    write_folder_atomic(given, lambda folder: _build(result, folder, date))
    return given / "report.md"


def render_worksheet(
    result: TuningResult,
    date: str,
    figure_paths: Mapping[str, str],
    notes: Sequence[str] = (),
) -> str:
    """Render the report.md text of the tuning worksheet.

    Parameters
    ----------
    result : TuningResult
        The tuning run to report.
    date : str
        Date of the run, shown under the title.
    figure_paths : mapping of str to str
        Figure name -> its PNG, relative to report.md (``"figures/bode.png"``);
        figures not in the mapping are not embedded.
    notes : sequence of str, default=()
        Notes added to ``result.notes`` (e.g. skipped figures).

    Returns
    -------
    str
        GitHub-flavoured markdown ending in a newline.

    Notes
    -----
    Numbers have 4 significant digits; an undefined value shows as "—" and an
    unbounded gain or phase margin (no phase or gain crossover) as "∞".
    """
    lines = [f"# Tuning worksheet: {one_line(result.name)}", "", f"Date: {one_line(date)}", "",
             _summary(result), ""]
    lines += section_lines("System configuration", _configuration(result))
    lines += section_lines("Identified model", _identified(result, figure_paths))
    lines += section_lines("Ultimate point", _ultimate(result, figure_paths))
    lines += section_lines("Comparison", _comparison(result))
    lines += section_lines("Recommended gains", _recommended(result))
    lines += section_lines("Optimal search", _optimal(result))
    lines += section_lines("Rules used", _rules(result))
    lines += section_lines("Figures", _figures(figure_paths, ("responses", "controls", "bode")))
    all_notes = [*result.notes, *notes]
    if all_notes:
        lines += section_lines("Notes", [f"- {one_line(note)}" for note in all_notes])
    while lines and not lines[-1]:
        lines.pop()
    return "\n".join(lines) + "\n"


def _build(result: TuningResult, folder: Path, date: str) -> None:
    """Write tuning.json, the figures and report.md into ``folder``."""
    text = json.dumps(tuning_document(result, date), indent=2, ensure_ascii=False,
                      allow_nan=False)
    (folder / "tuning.json").write_text(text + "\n", encoding="utf-8", newline="\n")
    figures = folder / "figures"
    figures.mkdir()
    paths: dict[str, str] = {}
    notes: list[str] = []
    for name, draw in WORKSHEET_FIGURES.items():
        figure = draw(result)
        if figure is None:
            notes.append(f"Figure '{name}' was skipped: there was nothing to draw.")
            continue
        file = figures / f"{name}.png"
        save_figure(figure, file)
        paths[name] = file.relative_to(folder).as_posix()
    markdown = render_worksheet(result, date, paths, notes)
    (folder / "report.md").write_text(markdown, encoding="utf-8", newline="\n")


def _ultimate_document(estimates: Sequence[UltimateEstimate]) -> dict[str, Any]:
    """ku, tu of the estimate the rules use (the sampled loop's), and each by method."""
    by_method = {e.method: e for e in estimates}
    reference = by_method.get("sampled") or (estimates[0] if estimates else None)
    document: dict[str, Any] = {
        "ku": None if reference is None else reference.ku,
        "tu": None if reference is None else reference.tu,
    }
    for method in _ULTIMATE_ORDER:
        estimate = by_method.get(method)
        document[_ULTIMATE_KEYS[method]] = None if estimate is None else {
            "ku": estimate.ku, "tu": estimate.tu, "note": estimate.note}
    return document


def _method_document(method: MethodResult) -> dict[str, Any]:
    """One method's gains, rule, metrics and margins."""
    gains = method.gains
    record: dict[str, Any] = {"method": method.method, "type": method.controller_type}
    if gains is None:
        record.update(dict.fromkeys(("kp", "ki", "kd", "ti", "td", "source", "formula")))
    else:
        record.update(kp=gains.kp, ki=gains.ki, kd=gains.kd, ti=gains.ti, td=gains.td,
                      source=gains.source, formula=gains.formula)
    record.update(note=method.note, metrics=dict(method.metrics), margins=dict(method.margins))
    return record


def _summary(result: TuningResult) -> str:
    """The opening paragraph: how many methods, which is recommended."""
    tuned = sum(1 for m in result.methods if m.gains is not None)
    text = (f"Experiment **{one_line(result.name)}**: {len(result.methods)} tuning "
            f"method{'s' if len(result.methods) != 1 else ''}, {tuned} with gains, each "
            "simulated on the experiment's own loop (limits, sample time, disturbances).")
    chosen = _method(result, result.recommended)
    if chosen is not None and chosen.gains is not None:
        g = chosen.gains
        text += (f" Recommended: **{one_line(chosen.method)}** (Kp = {format_number(g.kp)}, "
                 f"Ki = {format_number(g.ki)}, Kd = {format_number(g.kd)}).")
    else:
        text += f" No method is recommended: {one_line(result.criterion)}."
    return text


def _configuration(result: TuningResult) -> list[str]:
    """Plant, controller, signals and tuning settings."""
    experiment = result.experiment
    controller = experiment.controller
    rows = [(f"plant {table_cell(str(key))}", _code_cell(_plain(value)))
            for key, value in experiment.plant.model_dump(exclude_none=True).items()]
    limits = controller.output_limits
    derivative = controller.derivative
    rows += [
        ("controller sample time", f"{format_number(experiment.sample_time)} s"),
        ("actuator limits (output_limits)",
         _code_cell(_plain(limits)) if limits is not None else "none"),
        ("anti-windup", table_cell(controller.anti_windup)),
        ("derivative", table_cell(_derivative_text(derivative))),
        ("reference", table_cell(_signals_text(experiment.reference))),
        ("disturbances", table_cell(_signals_text(experiment.disturbances))),
        ("simulation", f"{format_number(experiment.simulation.duration)} s, "
                       f"dt = {format_number(experiment.simulation.dt)} s"),
    ]
    tuning = controller.tuning
    if tuning is not None:
        rows.append(("tuning settings", _code_cell(_plain(
            tuning.model_dump(exclude_none=True)))))
    return table_lines(("Setting", "Value"), rows)


def _identified(result: TuningResult, figure_paths: Mapping[str, str]) -> list[str]:
    """The chosen FOPDT fit, all fits, the identification figure."""
    fit = result.identified
    if fit is None or result.step is None:
        return ["_No FOPDT model: the plant could not be identified (see Notes)._"]
    if isinstance(fit, IntegratingFit):
        return [f"Integrating model k'·e^(−L·s)/s by the **{one_line(fit.method)}** fit: "
                f"k' = {format_number(fit.k_prime)} 1/s, L = {format_number(fit.L)} s (fit "
                f"error {format_number(100 * fit.fit_error)} % of the output range).", "",
                *_figures(figure_paths, ("identification",))]
    lines = [
        f"Model K·e^(−L·s)/(T·s + 1) by the **{one_line(fit.method)}** fit: "
        f"K = {format_number(fit.K)}, L = {format_number(fit.L)} s, "
        f"T = {format_number(fit.T)} s (fit error {format_number(100 * fit.fit_error)} % "
        "of the step, RMS of model − data).",
        "",
    ]
    rows = [
        (table_cell(name) + (" (used)" if name == fit.method else ""), format_number(f.K),
         format_number(f.L), format_number(f.T), format_number(100 * f.fit_error))
        for name, f in result.step.fits.items()
    ]
    lines += table_lines(("Fit", "K", "L (s)", "T (s)", "Fit error (%)"), rows)
    lines += ["", *_figures(figure_paths, ("identification",))]
    return lines


def _ultimate(result: TuningResult, figure_paths: Mapping[str, str]) -> list[str]:
    """Ku and Tu by each method, errors against the sampled loop's exact point."""
    if not result.ultimate:
        return ["_No ultimate point was found (see Notes)._"]
    by_method = {e.method: e for e in result.ultimate}
    exact = by_method.get("sampled")
    order = [m for m in _ULTIMATE_ORDER if m in by_method]
    order += [e.method for e in result.ultimate if e.method not in order]
    rows = []
    for name in order:
        estimate = by_method[name]
        rows.append((
            table_cell(name), format_number(estimate.ku), format_number(estimate.tu),
            _relative_error(estimate.ku, exact.ku if exact else None, name == "sampled"),
            _relative_error(estimate.tu, exact.tu if exact else None, name == "sampled"),
            table_cell(estimate.note),
        ))
    lines = ["Ku is the proportional gain at which the loop oscillates steadily, Tu the "
             "period of that oscillation. `sampled` is exact for the loop as it runs (the "
             "zero-order-hold plant at the experiment's sample time): the ultimate-point "
             "rules use it, and the errors are relative to it. `frequency` is the continuous "
             "model's point, the textbook value (sampling not modelled); `search` and "
             "`relay` are read from simulated tests of the digital loop.", ""]
    lines += table_lines(("Method", "Ku", "Tu (s)", "Ku error (%)", "Tu error (%)", "Note"), rows)
    lines += ["", *_figures(figure_paths, ("relay",))]
    return lines


def _comparison(result: TuningResult) -> list[str]:
    """One row per method; methods without results listed."""
    rows = [_comparison_row(result, method) for method in result.methods]
    lines = [
        f"Every method's gains simulated on the experiment's loop; {ASSESSMENT_MODEL}. "
        "An unstable method is never recommended. Rise time: "
        f"{METRIC_DEFINITIONS['rise_time']}. Settling time: "
        f"{METRIC_DEFINITIONS['settling_time']}. IAE: {METRIC_DEFINITIONS['iae']}, over "
        f"the whole run. {METRIC_DEFINITIONS['sensitivity_peak']}. An infinite gain "
        "margin (∞) means the phase never reaches −180°.",
        "",
        *table_lines(COMPARISON_COLUMNS, rows),
    ]
    noted = [m for m in result.methods if m.note]
    if noted:
        lines += ["", "Methods without a full or stable result:", ""]
        lines += [f"- `{code_text(m.method)}`: {one_line(m.note)}" for m in noted]
    return lines


def _comparison_row(result: TuningResult, method: MethodResult) -> list[str]:
    """The cells of one method's comparison row."""
    name = f"`{code_text(method.method)}`"
    if method.method == result.recommended:
        name = f"**{name}** (recommended)"
    if method.margins.get("closed_loop_stable") is False:
        name += " ⚠ unstable"
    gains = method.gains
    if gains is None:
        gain_cells = [_UNDEFINED] * 5
    else:
        gain_cells = [format_number(gains.kp), format_number(gains.ki),
                      format_number(gains.kd),
                      _UNDEFINED if gains.ti is None else format_number(gains.ti),
                      format_number(gains.td)]
    metric_cells = [format_value(method.metrics.get(key), key) for key in _METRIC_COLUMNS]
    if method.margins.get("closed_loop_stable") is False:
        margin_cells = [_UNSTABLE] * len(_MARGIN_COLUMNS)
    elif method.margins:
        margin_cells = [format_value(method.margins.get(key), key) for key in _MARGIN_COLUMNS]
    else:
        margin_cells = [_UNDEFINED] * len(_MARGIN_COLUMNS)
    return [name, table_cell(method.controller_type), *gain_cells, *metric_cells, *margin_cells]


def _recommended(result: TuningResult) -> list[str]:
    """Criterion, the chosen row and a YAML snippet to paste."""
    lines = [f"Criterion: {one_line(result.criterion)}.", ""]
    chosen = _method(result, result.recommended)
    if chosen is None or chosen.gains is None:
        return [*lines, "_No method met the criterion; no gains are recommended._"]
    gains = chosen.gains
    lines += table_lines(COMPARISON_COLUMNS, [_comparison_row(result, chosen)])
    lines += [
        "",
        "To use these gains, replace the `tuning:` entry of the controller (keep its "
        "limits, sample time and derivative settings: the gains were evaluated with them):",
        "",
        "```yaml",
        f"controller: {{kind: pid, kp: {_yaml_number(gains.kp)}, ki: {_yaml_number(gains.ki)}, "
        f"kd: {_yaml_number(gains.kd)}}}",
        "```",
        *_experiment_checks(result, chosen),
    ]
    return lines


def _experiment_checks(result: TuningResult, chosen: MethodResult) -> list[str]:
    """The experiment's own margin and stability checks on the recommended gains.

    These are of the same sampled loop ``ctrlrun run`` checks; step-metric checks are
    left to the run (the tuning simulations add a load step).
    """
    checks = [c for c in result.experiment.checks if c.metric in _ASSESSED_CHECKS]
    if not checks:
        return []
    values = {key: chosen.margins.get(key) for key in _MARGIN_COLUMNS}
    outcomes = evaluate_checks(checks, values, {"closed_loop_stable": chosen.stable})
    lines = ["", "The experiment's own margin and stability checks on these gains (the sampled "
             "loop `ctrlrun run` checks; step-metric checks are left to the run):", ""]
    for outcome in outcomes:
        limits = []
        if outcome.min is not None:
            limits.append(f"≥ {format_number(outcome.min)}")
        if outcome.max is not None:
            limits.append(f"≤ {format_number(outcome.max)}")
        required = f" (required {' and '.join(limits)})" if limits else ""
        lines.append(f"- {'✅' if outcome.passed else '❌'} `{outcome.metric}` = "
                     f"{format_value(outcome.value)}{required}")
    if not all(o.passed for o in outcomes):
        lines += ["", "**These gains fail the experiment's own checks**: the recommendation's "
                  "criterion does not read them; compare the other methods above."]
    return lines


def _optimal(result: TuningResult) -> list[str]:
    """How the constrained optimisation went."""
    run = result.optimal
    if run is None:
        method = _method(result, "optimal")
        if method is not None and method.note:
            return [f"_The search did not run: {one_line(method.note)}._"]
        return ["_The `optimal` method was not run._"]
    if not run.stable or run.sensitivity_peak is None:
        ms = f"{_UNSTABLE} vs {format_number(run.max_sensitivity)} (the end point is unstable)"
    else:
        within = "within" if run.sensitivity_peak <= run.max_sensitivity * 1.01 else "above"
        ms = (f"{format_number(run.sensitivity_peak)} vs {format_number(run.max_sensitivity)} "
              f"({within} the bound)")
    rows = [
        ("Objective", table_cell(run.objective.upper())),
        ("Objective value", format_number(run.value)),
        ("Ms vs bound", ms),
        ("Start method", f"`{code_text(run.start_method)}`"),
        ("Iterations", str(run.iterations)),
        ("Converged", "yes, at a stable point within the bound" if run.converged else "no"),
        ("Solver message", table_cell(run.message)),
    ]
    return table_lines(("Quantity", "Value"), rows)


def _rules(result: TuningResult) -> list[str]:
    """Each method's formula and source."""
    rows = [(f"`{code_text(m.method)}`", table_cell(m.gains.formula), table_cell(m.gains.source))
            for m in result.methods if m.gains is not None]
    return table_lines(("Method", "Formula", "Source"), rows) if rows else []


def _figures(figure_paths: Mapping[str, str], names: Sequence[str]) -> list[str]:
    """Embedded images of the named figures that were drawn."""
    lines: list[str] = []
    for name in names:
        path = figure_paths.get(name)
        if path is not None:
            lines += [f"![{name}]({path})", ""]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def _method(result: TuningResult, name: str | None) -> MethodResult | None:
    """The method called ``name``, if any."""
    return next((m for m in result.methods if m.method == name), None)


def _relative_error(value: float, reference: float | None, is_reference: bool) -> str:
    """100·(value − reference)/reference, signed, or a dash."""
    if is_reference:
        return "reference"
    if reference is None or not reference or not math.isfinite(value):
        return _UNDEFINED
    return f"{100 * (value - reference) / reference:+.3g}".replace("-", "−")


def _derivative_text(derivative: Any) -> str:
    """What the D term acts on and how it is filtered."""
    if derivative.filter_time_constant is not None:
        filtering = f"filter time constant {_plain(derivative.filter_time_constant)} s"
    else:
        coefficient = derivative.filter_coefficient or DEFAULT_FILTER_COEFFICIENT
        filtering = f"filter Tf = Td/N, N = {_plain(coefficient)}"
    return f"on {derivative.on}, {filtering}"


def _signals_text(signals: Sequence[Any]) -> str:
    """A short description of each reference or disturbance signal."""
    if not signals:
        return "none"
    parts = []
    for signal in signals:
        fields = signal.model_dump(exclude={"kind"}, exclude_none=True)
        parts.append(f"{signal.kind} (" + ", ".join(
            f"{key} = {_plain(value)}" for key, value in fields.items()) + ")")
    return "; ".join(parts)


def _plain(value: Any) -> str:
    """A value in compact YAML-like flow form, numbers with 4 digits."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return format_number(value)
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{key}: {_plain(item)}" for key, item in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_plain(item) for item in value) + "]"
    return str(value)


def _yaml_number(value: float) -> str:
    """A float with 6 digits that YAML 1.1 (PyYAML) reads as a float."""
    text = f"{value:.6g}"
    mantissa, _, exponent = text.partition("e")
    if exponent and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text








def _code_cell(text: str) -> str:
    """Text as inline code inside a table cell."""
    return f"`{table_cell(code_text(text))}`"



