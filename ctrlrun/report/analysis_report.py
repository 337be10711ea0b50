"""The output folder of ``ctrlrun analyze``: report.md, analysis.json, figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ctrlrun.analysis.loop_analysis import LoopAnalysis
from ctrlrun.records import matrix_text
from ctrlrun.report.artifacts import to_jsonable
from ctrlrun.report.loop_figures import LOOP_FIGURES
from ctrlrun.report.loop_markdown import closed_loop_step_label, loop_sections
from ctrlrun.report.markdown import format_roots, format_value
from ctrlrun.report.structure_markdown import STRUCTURE_KEYS, structure_sections
from ctrlrun.report.writer import save_figure, write_folder_atomic

__all__ = ["write_analysis_report"]


def write_analysis_report(
    name: str, document: dict[str, Any], analysis: LoopAnalysis | None, out_dir: Path
) -> Path:
    """Write the analysis folder (figures only when a loop was analysed); return report.md."""

    def build(folder: Path) -> None:
        (folder / "analysis.json").write_text(
            json.dumps(to_jsonable(document), indent=2, allow_nan=False) + "\n", encoding="utf-8")
        figures = []
        if analysis is not None:
            (folder / "figures").mkdir()
            for figure_name, draw in LOOP_FIGURES.items():
                save_figure(draw(analysis, name), folder / "figures" / f"{figure_name}.png")
                figures.append(figure_name)
        caption = closed_loop_step_label(analysis) if analysis is not None else ""
        (folder / "report.md").write_text(_markdown(name, document, figures, caption),
                                          encoding="utf-8")

    write_folder_atomic(out_dir, build)
    return out_dir / "report.md"


def _markdown(name: str, document: dict[str, Any], figures: list[str], caption: str) -> str:
    lines = [f"# {name}: analysis", ""]
    stable = document.get("stable")
    if stable is not None:
        lines += [f"Closed loop: **{'stable' if stable else 'unstable'}**.", ""]
    lines += loop_sections(document, level=2)
    lines += _state_feedback_sections(document)
    lines += _argument_section(document)
    if any(key in document for key in STRUCTURE_KEYS):
        lines += ["## Structure", "", *structure_sections(document, level=3), ""]
    if figures:
        lines += ["## Figures", ""]
        for figure in figures:
            lines.append(f"![{figure}](figures/{figure}.png)\n")
            if figure == "closed_loop_step":
                lines.append(f"_{caption}._\n")
    if document.get("notes"):
        lines += ["## Notes", ""] + [f"- {note}" for note in document["notes"]] + [""]
    return "\n".join(lines) + "\n"


def _argument_section(document: dict[str, Any]) -> list[str]:
    """A law without a linear form (MRAC, sliding mode): its stability argument."""
    argument = document.get("stability_argument")
    if argument is None:
        return []
    rows = [f"| {key} | {format_value(value, key, with_unit=True)} |"
            for key, value in argument.items() if key != "argument"]
    return ["## Stability argument", "", argument["argument"], "", "| quantity | value |",
            "|---|---|", *rows, ""]


def _state_feedback_sections(document: dict[str, Any]) -> list[str]:
    """A state-reading loop's sampled closed-loop poles and its design (K, P, L, poles)."""
    lines: list[str] = []
    closed = document.get("closed_loop")
    if closed is not None:
        poles = [complex(re, im) for re, im in closed["poles_z"]]
        lines += ["## Closed loop", "", f"Model: {closed['model']}.", "",
                  f"- poles (z): {format_roots(poles, unit_circle=True)}",
                  f"- s-equivalent ln(z)/h: "
                  f"{format_roots([complex(re, im) for re, im in closed['poles_s_equivalent']])}",
                  ""]
    design = document.get("design")
    if design is not None:
        rows = [("method", design["method"]), ("K", matrix_text(np.array(design["K"])))]
        rows += [(name, matrix_text(np.array(design[key]))) for name, key in
                 (("P (Riccati solution)", "P"), ("L", "L")) if design[key] is not None]
        rows += [(name, format_roots([complex(re, im) for re, im in design[key]]))
                 for name, key in (("closed-loop poles", "closed_loop_poles"),
                                   ("observer poles", "observer_poles"))
                 if design[key] is not None]
        lines += ["## Design", "", "| quantity | value |", "|---|---|",
                  *(f"| {name} | {value} |" for name, value in rows), "",
                  *(f"- {note}" for note in design["notes"]), ""]
    return lines
