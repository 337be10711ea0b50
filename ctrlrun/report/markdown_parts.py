"""The markdown pieces every report is made of: sections, tables and safe cell text.

Shared by report.md, the tuning worksheet and the sweep report, so that every table
escapes its cells the same way (GitHub-flavoured markdown).
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["code_text", "one_line", "section_lines", "table_cell", "table_lines"]


def section_lines(title: str, body: list[str]) -> list[str]:
    """A level-2 heading followed by its body and a blank line."""
    return [f"## {title}", "", *(body or ["_None._"]), ""]


def table_lines(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A GitHub markdown table (cells must already be escaped)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def table_cell(text: str) -> str:
    """Text safe inside a table cell: one line, pipes escaped."""
    return one_line(text).replace("|", "\\|")


def one_line(text: str) -> str:
    """Text on one line (newlines become <br>)."""
    return str(text).replace("\r\n", "\n").replace("\n", "<br>")


def code_text(text: str) -> str:
    """Text safe inside single backticks."""
    return str(text).replace("`", "'")
