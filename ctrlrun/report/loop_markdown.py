"""Markdown of a loop analysis document: margins, poles, Routh array, stable ranges.

Shared by the ``analyze`` report and the analysis section of every run's report.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ctrlrun.report.markdown import format_number, format_roots, format_value, margins_table

if TYPE_CHECKING:
    from ctrlrun.analysis.loop_analysis import LoopAnalysis

__all__ = ["closed_loop_step_label", "loop_sections", "routh_markdown"]


def closed_loop_step_label(analysis: LoopAnalysis) -> str:
    """What the ``closed_loop_step`` figure draws, for its legend and the report caption.

    It is T = L/(1 + L) of the analysed loop: the PID with P and D on the error (no
    setpoint weights, whatever ``derivative.on`` says), dead time by Padé (continuous
    loops) or exact (sampled ones), saturation ignored: not the simulated response.
    """
    model = analysis.model
    if model.dt is None:
        kind, transfer = "continuous loop", "L/(1+L)"
    else:
        kind, transfer = f"sampled loop (h = {model.dt:g} s)", "L(z)/(1+L(z))"
    parts = [f"{kind} {transfer}"]
    if any(np.size(part) > 1 for part in model.controller):  # a PID, not the unity C = 1
        parts.append("P and derivative on error (no setpoint weights)")
    if analysis.pade_order:
        parts.append(f"[{analysis.pade_order}/{analysis.pade_order}] Padé delay")
    elif model.delay > 0:
        parts.append("dead time exact (whole samples z^−N)")
    return ", ".join(parts) + " — not the simulated response"

# A long dead time gives thousands of phase crossovers: the report lists the lowest.
_CROSSINGS_LISTED = 20
_COMPARED = ("gain_margin_db", "phase_crossover_rad_s", "phase_margin_deg",
             "gain_crossover_rad_s", "delay_margin_s", "sensitivity_peak", "disk_margin",
             "disk_gain_margin_db", "disk_phase_margin_deg")


def routh_markdown(routh: dict[str, Any]) -> list[str]:
    """The Routh array as a markdown table, rows s^n … s^0, plus its verdict."""
    width = max(len(row) for row in routh["table"])
    lines = ["| row | " + " | ".join(f"c{i + 1}" for i in range(width)) + " |",
             "|---|" + "---|" * width]
    for label, row in zip(routh["row_labels"], routh["table"], strict=True):
        lines.append(f"| {label} | " + " | ".join(_cell(v) for v in row) + " |")
    lines += ["", f"- sign changes in the first column: **{routh['sign_changes']}** → "
              f"{routh['rhp_roots']} right-half-plane root(s), {routh['jw_roots']} on the "
              f"imaginary axis, {routh['lhp_roots']} in the left half-plane",
              f"- special case: {routh['special_case']}"]
    if routh["auxiliary_polynomial"] is not None:
        aux = ", ".join(_cell(c) for c in routh["auxiliary_polynomial"])
        lines.append(f"- auxiliary polynomial (highest power first): {aux}")
    lines += [f"- {note}" for note in routh["notes"]]
    return lines


def loop_sections(document: dict[str, Any], level: int) -> list[str]:
    """Margins, closed-loop poles, Routh array and stable ranges as markdown sections."""
    head = "#" * level
    lines: list[str] = [f"Model: {document['model']}.", ""] if "model" in document else []
    if "margins" in document:
        lines += [f"{head} Margins", "", *margins_table([("value", document["margins"])])]
        crossings = sorted(document["margins"]["all"], key=lambda c: c["omega_rad_s"])
        lines += ["", f"{head}# All crossings", "", "| kind | ω (rad/s) | margin |",
                  "|---|---|---|"]
        for crossing in crossings[:_CROSSINGS_LISTED]:
            value = crossing.get("gain_margin", crossing.get("phase_margin_deg"))
            unit = "" if "gain_margin" in crossing else "°"
            lines.append(f"| {crossing['kind']} | {format_number(crossing['omega_rad_s'])} | "
                         f"{format_number(value)}{unit} |")
        if len(crossings) > _CROSSINGS_LISTED:
            lines += ["", f"The {_CROSSINGS_LISTED} lowest of {len(crossings)} crossings (a long "
                      "dead time winds the phase many times); every one is in the JSON "
                      "document, `margins.all`."]
        lines.append("")
    if "continuous" in document:
        lines += [f"{head} Sampled against continuous", "", *_comparison(document), ""]
    if "damping" in document:
        lines += [f"{head} Closed-loop poles", "", *_damping_table(document), ""]
        lines += [f"Plant DC gain: {format_value(document['dc_gain'])}; loop type "
                  f"{document['type']} (integrators).", ""]
    if document.get("routh") is not None:
        lines += [f"{head} Routh array", "", *routh_markdown(document["routh"]), ""]
    for key, title in (("parameter_range", "Stable parameter range"),
                       ("loop_gain_range", "Stable loop-gain multipliers k (L → k·L); finite "
                        "ends are the root locus's imaginary-axis crossings")):
        if document.get(key) is not None:
            lines += [f"{head} {title}", "", *_range_lines(document[key]), ""]
    return lines


def _comparison(document: dict[str, Any]) -> list[str]:
    """The headline margins of the loop as sampled beside the continuous loop's."""
    lines = [*margins_table([("sampled, as run", document["margins"]),
                             ("continuous (textbook)", document["continuous"]["margins"])],
                            _COMPARED),
             "", f"Continuous model: {document['continuous']['model']}."]
    return lines + [f"- continuous: {note}" for note in document["continuous"]["notes"]]


def _damping_table(document: dict[str, Any]) -> list[str]:
    """MATLAB ``damp``-style rows; discrete poles (z) also give 1 − |z|."""
    discrete = document.get("dt") is not None
    header = "| pole z | 1 − \\|z\\| |" if discrete else "| pole |"
    lines = [f"{header} ωn (rad/s) | ζ | time constant (s) |",
             "|---|" + ("---|" if discrete else "") + "---|---|---|"]
    for mode in document["damping"]:
        pole = complex(*mode["pole"])
        cells = [format_roots([pole], unit_circle=discrete)]
        if discrete:
            cells.append(format_number(1.0 - abs(pole), 3))
        cells += [format_number(mode["natural_frequency_rad_s"]),
                  format_number(mode["damping_ratio"]), format_value(mode["time_constant_s"])]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _range_lines(ranges: dict[str, Any]) -> list[str]:
    lines = [f"- {format_value(low)} < {ranges['parameter']} < {format_value(high)}"
             for low, high in ranges["intervals"]] or ["- no value makes the polynomial Hurwitz"]
    return lines + [f"- {note}" for note in ranges["notes"]]


def _cell(value: Any) -> str:
    return format_number(value) if isinstance(value, float) else str(value).replace("|", "\\|")

