"""Run many experiment files as ``ctrlrun run`` would, one row of the index each.

``expand_paths`` turns files, folders and globs into the files to run; ``plan_batch``
loads each (an invalid one becomes its row, never a stop) and, with ``resume``, takes
the row of an experiment whose report folder already holds its current hash;
``run_planned`` runs the rest with an ``Executor`` (here, a local process pool or Dask),
rows in input order whichever. Each report folder is written by ``write_report`` (atomic,
with its manifest), in the worker that ran it.
"""

from __future__ import annotations

import functools
import glob
import json
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ctrlrun.errors import Issue, OutputError, RunError, SpecError
from ctrlrun.executors import Executor, run_tasks
from ctrlrun.report.files import MANIFEST_NAME, check_output_folder
from ctrlrun.report.index import IndexRow

__all__ = ["Planned", "expand_paths", "plan_batch", "run_entry", "run_planned",
           "worst_exit_code"]

# Exit codes from least to most severe: invalid input (2) beats a failed run (3),
# which beats a failed check (1).
_SEVERITY = (0, 1, 3, 2)
_GLOB_CHARS = frozenset("*?[")


@dataclass(frozen=True)
class Planned:
    """An experiment to run: its file, name and report folder (``DIR/<name>``).

    ``resume`` lets a sweep skip the variants it finished before.
    """

    file: str
    name: str
    target: Path
    resume: bool = False


def expand_paths(paths: Iterable[str]) -> list[str | IndexRow]:
    """The experiment files ``paths`` name, in order, each once; a row for each bad path.

    A folder gives its ``*.yaml`` files sorted by name, a glob its matches sorted; a
    path that is none of these (or a folder or glob holding no file) is an invalid row
    in its place.
    """
    entries: list[str | IndexRow] = []
    seen: set[str] = set()
    for raw in paths:
        path = Path(raw)
        pattern = bool(_GLOB_CHARS & set(raw)) and not path.exists()
        if path.is_dir():
            found = [str(p) for p in sorted(path.glob("*.yaml")) if p.is_file()]
        elif pattern:
            found = sorted(p for p in glob.glob(raw) if Path(p).is_file())
        else:
            found = [raw] if path.is_file() else []
        if not found:
            what = ("no experiment file matches" if path.is_dir() or pattern
                    else "no such file or folder")
            entries.append(IndexRow(raw, None, 2, message=str(Issue(raw, 1, 1, "(file)", what))))
        for file in found:
            if os.path.abspath(file) not in seen:
                seen.add(os.path.abspath(file))
                entries.append(file)
    return entries


def plan_batch(files: Sequence[str | IndexRow], out_dir: Path, resume: bool
               ) -> tuple[list[Planned | IndexRow], list[tuple[Path, Any, Path]]]:
    """Load every file: a ``Planned`` to run, or its row (invalid; resumed, unchanged).

    ``files`` are ``expand_paths``'s entries; its rows pass through in place.

    Returns the entries in input order and the (file, experiment, folder) of every
    loaded experiment, for the same-name check ``ctrlrun run`` makes.
    """
    from ctrlrun.spec import load

    entries: list[Planned | IndexRow] = []
    loaded: list[tuple[Path, Any, Path]] = []
    for file in files:
        if isinstance(file, IndexRow):
            entries.append(file)
            continue
        try:
            experiment = load(file)
        except SpecError as error:
            entries.append(IndexRow(file, None, 2, message=_issues_text(error)))
            continue
        target = out_dir / experiment.name
        loaded.append((Path(file), experiment, target))
        try:
            check_output_folder(target)
        except OutputError as error:
            entries.append(IndexRow(file, experiment.name, 2, message=str(error)))
            continue
        done = _recorded_row(file, experiment.name, target, out_dir,
                             experiment._source.sha256) if resume else None
        entries.append(done or Planned(file, experiment.name, target, resume))
    return entries, loaded


def run_planned(entries: Sequence[Planned | IndexRow], out_dir: Path, executor: Executor,
                progress: Callable[..., None] | None = None) -> list[IndexRow]:
    """Run every ``Planned`` entry with ``executor``; rows in input order."""
    rows: list[IndexRow | None] = [e if isinstance(e, IndexRow) else None for e in entries]
    todo = [(i, entry) for i, entry in enumerate(entries) if isinstance(entry, Planned)]
    total, done = len(todo), 0

    def finished(index: int, row: IndexRow) -> None:
        nonlocal done
        rows[index], done = row, done + 1
        if progress is not None:
            progress(done, total, f"{done}/{total} experiments ({row.name}: {row.status})")

    if progress is not None:
        progress(0, total, f"0/{total} experiments")
    # One experiment per task: each takes long enough, and its row arrives as it is done.
    run_tasks(functools.partial(run_entry, out_dir=out_dir), [entry for _, entry in todo],
              executor, lambda k, row: finished(todo[k][0], row), chunk_size=1)
    return [row for row in rows if row is not None]


def run_entry(entry: Planned, out_dir: Path) -> IndexRow:
    """Run one experiment as ``ctrlrun run`` would and write its report folder.

    Runs in a worker process (pool or Dask), so every failure becomes the row
    (invalid: exit 2; run failed: exit 3, internal errors included).
    """
    from ctrlrun.pipeline import run
    from ctrlrun.report import write_report
    from ctrlrun.spec import load

    try:
        experiment = load(entry.file)
        if experiment.sweep is not None:
            return _sweep_row(entry, experiment, out_dir)
        write_report(run(experiment), entry.target)
    except SpecError as error:
        return IndexRow(entry.file, entry.name, 2, message=_issues_text(error))
    except OutputError as error:
        return IndexRow(entry.file, entry.name, 2, message=str(error))
    except RunError as error:
        return IndexRow(entry.file, entry.name, 3, message=f"error: {error}")
    except Exception as error:  # a batch reports every failure as a row
        return IndexRow(entry.file, entry.name, 3,
                        message=f"internal error: {type(error).__name__}: {error}")
    return _report_row(entry.file, entry.name, entry.target, out_dir, _read_metrics(entry.target))


def _sweep_row(entry: Planned, experiment: Any, out_dir: Path) -> IndexRow:
    """Run a sweep (its variants here, one after another) into its folder: one row.

    Its status is the worst of its variants; its checks say in how many they held.
    """
    from ctrlrun.sweep import run_sweep, sweep_checks, sweep_exit_code

    sweep = run_sweep(experiment, entry.target, resume=entry.resume)
    folder = Path(os.path.relpath(entry.target, out_dir)).as_posix() + "/"
    return IndexRow(entry.file, entry.name, sweep_exit_code(sweep), {}, sweep_checks(sweep),
                    folder)


def worst_exit_code(codes: Iterable[int]) -> int:
    """The worst exit code: 2 beats 3 beats 1 beats 0 (0 for no runs)."""
    return max(codes, key=_SEVERITY.index, default=0)


def _recorded_row(file: str, name: str, target: Path, out_dir: Path,
                  sha256: str) -> IndexRow | None:
    """The row of a report folder (with its manifest) written for hash ``sha256``, or None."""
    if not (target / MANIFEST_NAME).is_file():
        return None
    document = _read_metrics(target)
    if document is None or document.get("experiment_sha256") != sha256:
        return None
    return _report_row(file, name, target, out_dir, document)


def _report_row(file: str, name: str, target: Path, out_dir: Path,
                document: dict[str, Any] | None) -> IndexRow:
    """The row of a written report folder, from its metrics.json."""
    if document is None:
        return IndexRow(file, name, 3, message=f"{target / 'metrics.json'}: cannot be read")
    checks = list(document.get("checks", []))
    code = 1 if any(not check["passed"] for check in checks) else 0
    report = Path(os.path.relpath(target / "report.md", out_dir)).as_posix()
    return IndexRow(file, name, code, dict(document.get("metrics", {})), checks, report)


def _read_metrics(folder: Path) -> dict[str, Any] | None:
    try:
        document = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return document if isinstance(document, dict) else None


def _issues_text(error: SpecError) -> str:
    return "\n".join(str(issue) for issue in error.issues)
