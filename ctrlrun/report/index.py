"""The index report of a batch: index.md (for people, on GitHub) and index.json.

One ``IndexRow`` per experiment, in input order. index.json is exactly
``{"experiments": [{file, name, status, exit_code, metrics, checks, report}]}``
(DESIGN.md, Batch); metrics and checks are those of the experiment's metrics.json
(JSON-ready: "inf", null), ``report`` the path of its report.md relative to the
batch folder. index.md adds each failure's message below the table.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ctrlrun.report.files import check_owned_files, write_owned_files
from ctrlrun.report.markdown import format_number

__all__ = ["INDEX_FILES", "KEY_METRICS", "STATUSES", "IndexRow", "check_index",
           "index_document", "render_index", "write_index"]

#: Files the index report writes into the batch folder.
INDEX_FILES: tuple[str, ...] = ("index.md", "index.json")

#: Status of a run by its exit code.
STATUSES: dict[int, str] = {0: "passed", 1: "failed check", 2: "invalid", 3: "run failed"}

#: Metrics shown in index.md, where an experiment has them (index.json has all).
KEY_METRICS: tuple[str, ...] = ("rise_time", "settling_time", "overshoot_percent",
                                "steady_state_error", "iae", "phase_margin_deg", "disk_margin")

_MARKS = {0: "✅", 1: "❌", 2: "⛔", 3: "💥"}


@dataclass(frozen=True)
class IndexRow:
    """One experiment of a batch.

    ``name`` is None when the file could not be read as an experiment, ``report`` None
    when no report folder was written; ``message`` is the error (file:line:col for an
    invalid file), empty for a run that finished.
    """

    file: str
    name: str | None
    exit_code: int
    metrics: dict[str, Any] = field(default_factory=dict)
    checks: list[dict[str, Any]] = field(default_factory=list)
    report: str | None = None
    message: str = ""

    @property
    def status(self) -> str:
        return STATUSES[self.exit_code]

    def record(self) -> dict[str, Any]:
        """The row's index.json record."""
        return {"file": self.file, "name": self.name, "status": self.status,
                "exit_code": self.exit_code, "metrics": self.metrics, "checks": self.checks,
                "report": self.report}


def index_document(rows: Sequence[IndexRow]) -> dict[str, Any]:
    """The index.json document."""
    return {"experiments": [row.record() for row in rows]}


def render_index(rows: Sequence[IndexRow]) -> str:
    """index.md: one table row per experiment, then the message of each failure."""
    shown = [key for key in KEY_METRICS if any(key in row.metrics for row in rows)]
    header = ["experiment", "status", *shown, "checks", "report"]
    lines = [f"# Batch of {len(rows)} experiment{'s' if len(rows) != 1 else ''}", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [_cell(row.name or row.file), f"{_MARKS[row.exit_code]} {row.status}",
                 *(_metric(row.metrics.get(key, None)) if key in row.metrics else ""
                   for key in shown),
                 " ".join(f"{'✅' if c['passed'] else '❌'} {_cell(c['metric'])}"
                          for c in row.checks),
                 f"[{_cell(row.report)}]({row.report})" if row.report else "—"]
        lines.append("| " + " | ".join(cells) + " |")
    problems = [row for row in rows if row.message]
    if problems:
        lines += ["", "## Problems", ""]
        for row in problems:
            lines.append(f"- `{row.file}` ({row.status}):")
            lines += ["", "  ```text", *(f"  {line}" for line in row.message.splitlines()),
                      "  ```"]
    return "\n".join(lines) + "\n"


def check_index(out_dir: str | Path) -> None:
    """OutputError unless index.md and index.json in ``out_dir`` may be (re)written."""
    check_owned_files(out_dir, INDEX_FILES)


def write_index(rows: Sequence[IndexRow], out_dir: str | Path) -> Path:
    """Write index.md and index.json into ``out_dir``; return index.md's path."""
    text = json.dumps(index_document(rows), indent=2, ensure_ascii=False, allow_nan=False)
    write_owned_files(out_dir, {"index.md": render_index(rows), "index.json": text + "\n"})
    return Path(out_dir) / "index.md"


def _metric(value: Any) -> str:
    """A metrics.json value as a cell: "inf" → ∞, null → —."""
    if isinstance(value, str):
        return format_number(float(value))
    if isinstance(value, bool):
        return str(value).lower()
    return format_number(value)


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")
