"""The ``ctrlrun`` command line: options in, stage calls, rich output, exit code.

Exit codes: 0 done and every check held; 1 a check failed; 2 invalid input;
3 the run failed (or an internal error); 130 interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

app = typer.Typer(
    name="ctrlrun",
    help="Declarative control experiments: simulate, analyse, tune and report.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
    rich_markup_mode=None,
)
out = Console(highlight=False)
err = Console(stderr=True, highlight=False)

EXIT_OK, EXIT_CHECK_FAILED, EXIT_INVALID, EXIT_RUN_FAILED = 0, 1, 2, 3
EXIT_INTERRUPTED = 130

ExperimentFiles = Annotated[
    list[Path],
    typer.Argument(exists=True, dir_okay=False, readable=True, help="Experiment YAML file(s)."),
]
Debug = Annotated[bool, typer.Option("--debug", help="Show tracebacks of internal errors.")]
# Where many runs execute (``batch``; ``executors.choose_executor`` checks them): at most
# one of the three; none means a local process pool of all cores.
WorkersOption = Annotated[
    int | None, typer.Option("--workers", min=1, metavar="N", show_default=False,
                             help="Local worker processes (default: all cores; 1 runs them "
                                  "one after another here).")
]
DaskOption = Annotated[
    str | None, typer.Option("--dask", metavar="SCHEDULER_ADDRESS",
                             help="Run on the Dask scheduler at this address (tcp://host:8786), "
                                  "whose workers have ctrlrun and see these files; needs "
                                  "ctrlrun[dask].")
]
DaskLocalOption = Annotated[
    int | None, typer.Option("--dask-local", min=1, metavar="N",
                             help="Run on a Dask LocalCluster of N single-threaded processes "
                                  "on this machine, started for the run; needs ctrlrun[dask].")
]


def main() -> None:
    """Console-script entry point; SIGTERM interrupts as Ctrl-C does (temp files removed)."""
    signal.signal(signal.SIGTERM, _interrupt)
    app()


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _guarded(action: Callable[[], int], debug: bool) -> int:
    """Run ``action``; map ctrlrun's errors to exit codes and one-line messages."""
    from ctrlrun.errors import OptionError, OutputError, RunError, SpecError

    try:
        return action()
    except SpecError as error:
        for issue in error.issues:
            err.print(escape(str(issue)), soft_wrap=True)
        return EXIT_INVALID
    except (OutputError, OptionError) as error:
        err.print(escape(str(error)), soft_wrap=True)
        return EXIT_INVALID
    except RunError as error:
        err.print(escape(f"error: {error}"), soft_wrap=True)
        return EXIT_RUN_FAILED
    except KeyboardInterrupt:
        err.print("interrupted")
        return EXIT_INTERRUPTED
    except Exception as error:
        err.print(escape(f"internal error: {type(error).__name__}: {error}"), soft_wrap=True)
        if debug:
            err.print(escape("".join(traceback.format_exception(error))))
        else:
            err.print("run again with --debug for the traceback")
        return EXIT_RUN_FAILED


@app.command()
def run(
    files: ExperimentFiles,
    out_dir: Annotated[
        Path | None,
        typer.Option("--out", file_okay=False,
                     help="Output folder (default reports/NAME); with several files, a parent."),
    ] = None,
    overrides: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a field, e.g. --set controller.kp=20 (repeatable)."),
    ] = None,
    formats: Annotated[
        str | None, typer.Option("--formats", help="Figure formats, e.g. png,svg.")
    ] = None,
    workers: WorkersOption = None,
    dask: DaskOption = None,
    dask_local: DaskLocalOption = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="With sweep: skip variants already done.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only problems.")] = False,
    debug: Debug = False,
) -> None:
    """Simulate, analyse and report each experiment (each variant of a sweep).

    --workers, --dask and --dask-local say where a sweep's variants run.
    """
    sets = list(overrides or [])
    if formats:
        sets.append(f"report.formats=[{formats}]")
    planned: list[tuple[Path, Any, Path]] = []
    several = len(files) > 1
    codes = [_guarded(lambda f=file: _plan(f, out_dir, several, sets, planned), debug)
             for file in files]
    clash = _same_folder(planned)
    if clash:
        err.print(escape(clash), soft_wrap=True)
        raise typer.Exit(EXIT_INVALID)
    sweep_options = ((workers, dask, dask_local), resume)
    codes += [_guarded(lambda p=plan: _run_one(*p, quiet, sweep_options), debug)
              for plan in planned]
    raise typer.Exit(max(codes))


def _plan(file: Path, out_dir: Path | None, several: bool, sets: list[str],
          planned: list[tuple[Path, Any, Path]]) -> int:
    """Load ``file`` and check its output folder may be written; add it to ``planned``."""
    from ctrlrun.report.files import check_output_folder
    from ctrlrun.spec import load

    experiment = load(file, sets)
    if out_dir is not None and not several:
        target, label = out_dir, f"--out {out_dir}"
    else:
        target = (out_dir if out_dir is not None else Path("reports")) / experiment.name
        label = str(target)
    check_output_folder(target, label)
    planned.append((file, experiment, target))
    return EXIT_OK


def _same_folder(planned: list[tuple[Path, Any, Path]]) -> str | None:
    """The message when two experiments of one call would write the same folder."""
    seen: dict[str, Path] = {}
    for file, experiment, target in planned:
        key = os.path.abspath(target)
        if key in seen:
            return (f"{seen[key]} and {file} both have name {experiment.name!r} and would write "
                    f"the same folder {target}; give them different names")
        seen[key] = file
    return None


def _run_one(file: Path, experiment: Any, target: Path, quiet: bool,
             sweep_options: tuple[tuple[int | None, str | None, int | None], bool]) -> int:
    from ctrlrun.pipeline import run as run_experiment

    if experiment.sweep is not None:
        return _run_sweep(file, experiment, target, quiet, *sweep_options)
    with _ProgressBar(f"simulating {experiment.name}", quiet) as progress:
        result = run_experiment(experiment, progress=progress)
    report = result.write_report(target)
    if not quiet:
        _print_summary(result, report)
    failed = [c for c in result.checks if not c.passed]
    for check in failed:
        err.print(escape(f"{file}: check failed: {_check_text(check)}"), soft_wrap=True)
    return EXIT_CHECK_FAILED if failed else EXIT_OK


# Failed variants whose message is printed; variants.csv holds them all.
_SHOWN_FAILURES = 5


def _run_sweep(file: Path, experiment: Any, target: Path, quiet: bool,
               where: tuple[int | None, str | None, int | None], resume: bool) -> int:
    """Run every variant of a sweep where ``where`` (--workers, --dask, --dask-local)
    says; print the failures, the verdict and the folder."""
    from ctrlrun.executors import choose_executor
    from ctrlrun.sweep import run_sweep, sweep_exit_code, sweep_verdict

    executor = choose_executor(*where)
    with _ProgressBar(f"sweep {experiment.name}", quiet, plain_lines=True) as progress:
        sweep = run_sweep(experiment, target, executor=executor, resume=resume,
                          progress=progress)
    failures = [(values, o) for values, o in zip(sweep.values, sweep.outcomes, strict=True)
                if o.exit_code in (EXIT_INVALID, EXIT_RUN_FAILED)]
    for values, outcome in failures[:_SHOWN_FAILURES]:
        assigned = ", ".join(f"{p}={v!r}" for p, v in zip(sweep.paths, values, strict=True))
        err.print(escape(f"{file}: variant {outcome.index} ({assigned}): {outcome.error}"),
                  soft_wrap=True)
    if len(failures) > _SHOWN_FAILURES:
        err.print(escape(f"{file}: {len(failures) - _SHOWN_FAILURES} more failed variants: "
                         f"see {target / 'variants.csv'}"), soft_wrap=True)
    if not quiet:
        out.print(escape(sweep_verdict(sweep)))
        out.print(f"variants: {escape(str(target / 'variants.csv'))}")
    return sweep_exit_code(sweep)


@app.command()
def batch(
    paths: Annotated[
        list[str], typer.Argument(help="Experiment files, folders (their *.yaml) or globs.")
    ],
    out_dir: Annotated[
        Path, typer.Option("--out", file_okay=False,
                           help="Batch folder: DIR/<name>/ per experiment, index.md, index.json.")
    ] = Path("reports"),
    workers: WorkersOption = None,
    dask: DaskOption = None,
    dask_local: DaskLocalOption = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Skip experiments whose report holds their hash.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only problems.")] = False,
    debug: Debug = False,
) -> None:
    """Run many experiments and write the index report (index.md, index.json)."""

    def action() -> int:
        from ctrlrun.batch import expand_paths, plan_batch, run_planned, worst_exit_code
        from ctrlrun.executors import choose_executor
        from ctrlrun.report.index import check_index, write_index

        executor = choose_executor(workers, dask, dask_local)
        check_index(out_dir)
        entries, loaded = plan_batch(expand_paths(paths), out_dir, resume)
        clash = _same_folder(loaded)
        if clash:
            err.print(escape(clash), soft_wrap=True)
            return EXIT_INVALID
        with _ProgressBar("batch", quiet, plain_lines=True) as progress:
            rows = run_planned(entries, out_dir, executor, progress)
        for row in rows:
            if row.message:
                err.print(escape(row.message if row.exit_code == EXIT_INVALID
                                 else f"{row.file}: {row.message}"), soft_wrap=True)
        index = write_index(rows, out_dir)
        if not quiet:
            counts = {status: sum(row.status == status for row in rows)
                      for status in dict.fromkeys(row.status for row in rows)}
            out.print(escape((", ".join(f"{n} {status}" for status, n in counts.items())
                              or "no experiments") + f" ({executor.label})"))
            out.print(f"index: {escape(str(index))}")
        return worst_exit_code(row.exit_code for row in rows)

    raise typer.Exit(_guarded(action, debug))


class _ProgressBar:
    """A rich progress bar fed by a progress callback ``(done, total[, label])``.

    With ``plain_lines`` (long work: a batch, a sweep) and stderr not a terminal (a log,
    CI), a plain line at every tenth of the work instead, with the elapsed time and ETA.
    """

    def __init__(self, label: str, quiet: bool, plain_lines: bool = False) -> None:
        self.label, self.quiet, self.plain_lines = label, quiet, plain_lines

    def __enter__(self) -> Callable[..., None] | None:
        if self.quiet:
            return None
        if self.plain_lines and not err.is_terminal:
            self.bar = None
            return _plain_progress(self.label)
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        # The ETA matters for loops that solve every sample (MPC: the Python path).
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(), console=err,
                            transient=True)
        self.bar.start()
        task = self.bar.add_task(escape(self.label), total=None)

        def update(done: int, total: int, label: str | None = None) -> None:
            description = escape(label) if label else None
            self.bar.update(task, completed=done, total=total, description=description)

        return update

    def __exit__(self, *exc: object) -> None:
        if not self.quiet and self.bar is not None:
            self.bar.stop()


def _plain_progress(label: str) -> Callable[..., None]:
    """A progress callback printing ``label: 300/1000 variants, 12 s, ETA 28 s`` to
    stderr when the work passes each tenth (and at its end)."""
    import time

    start, shown = time.monotonic(), [-1]

    def update(done: int, total: int, text: str | None = None) -> None:
        tenth = 10 * done // total if total else 10
        if tenth == shown[0] or (done < total and tenth == 0):
            return
        shown[0] = tenth
        elapsed = time.monotonic() - start
        eta = f", ETA {elapsed / done * (total - done):.0f} s" if 0 < done < total else ""
        err.print(escape(f"{label}: {text or f'{done}/{total}'}, {elapsed:.0f} s{eta}"),
                  soft_wrap=True, highlight=False)

    return update


def _print_summary(result: Any, report: Path) -> None:
    table = Table(title=escape(result.name), show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for name, value in result.metrics.items():
        table.add_row(name, _shown(value))
    out.print(table)
    for check in result.checks:
        mark = "✅" if check.passed else "❌"
        out.print(f"{mark} {escape(_check_text(check))}")
    out.print(f"report: {escape(str(report))}")


def _shown(value: float | None, digits: int = 4) -> str:
    """A number for the terminal: ∞ (−∞) for infinite, — for undefined (None)."""
    if value is None or value != value:
        return "—"
    if value in (float("inf"), float("-inf")):
        return "∞" if value > 0 else "−∞"
    return f"{value:.{digits}g}"


def _check_text(check: Any) -> str:
    value = check.value
    shown = str(value).lower() if isinstance(value, bool) else _shown(value)
    limits = []
    if check.min is not None:
        limits.append(f">= {check.min:g}")
    if check.max is not None:
        limits.append(f"<= {check.max:g}")
    limit = " and ".join(limits) or "true"
    note = f" ({check.note})" if check.note else ""
    return f"{check.metric} = {shown} (required {limit}){note}"


@app.command()
def analyze(
    file: Annotated[
        Path | None,
        typer.Argument(exists=True, dir_okay=False, readable=True,
                       help="Experiment YAML; its loop L = C·G is analysed."),
    ] = None,
    tf: Annotated[
        tuple[str, str] | None,
        typer.Option("--tf", metavar="NUM DEN", help='Plant num/den, e.g. --tf "10" "1 2 10".'),
    ] = None,
    zpk: Annotated[
        tuple[str, str, float] | None,
        typer.Option("--zpk", metavar="ZEROS POLES K", help='e.g. --zpk "" "-1 -2+1j -2-1j" 5.'),
    ] = None,
    poly: Annotated[
        str | None, typer.Option("--poly", help='Routh of a polynomial, e.g. "1 6 11 6+K".')
    ] = None,
    param: Annotated[
        str | None, typer.Option("--param", help="Name of the parameter in --poly.")
    ] = None,
    delay: Annotated[float, typer.Option("--delay", help="Dead time of --tf/--zpk, s.")] = 0.0,
    dt: Annotated[
        float | None, typer.Option("--dt", help="Sample time of a discrete --tf/--zpk, s.")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", file_okay=False, help="Output folder.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    debug: Debug = False,
) -> None:
    """Routh, poles and zeros, margins, Bode, Nyquist and root locus of a loop."""
    given = [name for name, value in (("FILE", file), ("--tf", tf), ("--zpk", zpk),
                                      ("--poly", poly)) if value is not None]
    if len(given) != 1:
        raise typer.BadParameter(f"expected exactly one of FILE, --tf, --zpk, --poly, got "
                                 f"{', '.join(given) or 'none'}")

    def action() -> int:
        from ctrlrun.analyze import analyze_inputs
        from ctrlrun.report.files import check_output_folder

        if out_dir is not None and not as_json:
            check_output_folder(out_dir, f"--out {out_dir}")
        name, document, analysis = analyze_inputs(file=file, tf=tf, zpk=zpk, poly=poly,
                                                  param=param, delay=delay, dt=dt)
        if as_json:
            from ctrlrun.report.artifacts import to_jsonable

            sys.stdout.write(json.dumps(to_jsonable(document), indent=2, allow_nan=False) + "\n")
            return EXIT_OK
        from ctrlrun.report.analysis_report import write_analysis_report

        report = write_analysis_report(name, document, analysis,
                                       out_dir or Path("reports") / f"{name}-analysis")
        _print_analysis(document)
        out.print(f"report: {escape(str(report))}")
        return EXIT_OK

    raise typer.Exit(_guarded(action, debug))


def _print_analysis(document: dict[str, Any]) -> None:
    h = document.get("sample_time")
    table = Table(show_header=True, header_style="bold",
                  title=None if h is None else f"loop as sampled, h = {h:g} s")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    if "stable" in document:
        table.add_row("closed loop", "stable" if document["stable"] else "unstable")
    routh = document.get("routh")
    if routh is not None:
        table.add_row("Routh: RHP / jω roots", f"{routh['rhp_roots']} / {routh['jw_roots']}")
    for key, value in document.get("margins", {}).items():
        if key != "all":
            table.add_row(key, _shown(value))
    structure = document.get("structure")
    if structure is not None:
        n = structure["n_states"]
        for name, rank, modes in (("controllable", "controllability_rank", "uncontrollable_modes"),
                                  ("observable", "observability_rank", "unobservable_modes")):
            failing = ", ".join(_shown(re) if not im else f"{_shown(re)}{im:+.4g}j"
                                for re, im in structure[modes])
            table.add_row(name, f"{'yes' if structure[name] else 'no'} (rank "
                                f"{structure[rank]} of {n}){': ' + failing if failing else ''}")
    if "lyapunov" in document:
        table.add_row("Lyapunov P ≻ 0", "yes" if document["lyapunov"]["positive_definite"]
                      else "no")
    if "design" in document:
        table.add_row("K", "; ".join(", ".join(_shown(v) for v in row)
                                     for row in document["design"]["K"]))
    if "margins" not in document and "input_loop" in document:
        for key in ("gain_margin_upward", "gain_margin_downward", "phase_margin_deg",
                    "delay_margin_s"):
            table.add_row(f"{key} (loop at the plant input)",
                          _shown(document["input_loop"]["margins"][key]))
    for key, value in document.get("stability_argument", {}).items():
        shown = value if isinstance(value, str | bool) else _shown(value)
        table.add_row(key, escape(str(shown)))
    ranges = document.get("parameter_range")
    if ranges is not None:
        parts = [f"{_shown(lo, 6)} < {ranges['parameter']} < {_shown(hi, 6)}"
                 for lo, hi in ranges["intervals"]]
        table.add_row("stable for", escape("; ".join(parts) or "no value"))
    if "margins" not in document:  # no loop analysed (a MIMO plant): say why first
        for note in document.get("notes", []):
            out.print(escape(note))
    if table.row_count:
        out.print(table)
    for note in document.get("notes", []) if "margins" in document else ():
        if note.startswith(("sampling at the controller period", "closed loop unstable: no",
                            "analysis of the linearisation", "the linearisation point")):
            out.print(escape(note))


@app.command()
def tune(
    file: Annotated[
        Path, typer.Argument(exists=True, dir_okay=False, readable=True,
                             help="Experiment YAML with a pid controller.")
    ],
    method: Annotated[
        str | None, typer.Option("--method", help="A tuning method, or all (default: the "
                                 "experiment's tuning.method, else all).")
    ] = None,
    controller_type: Annotated[
        str | None, typer.Option("--type", help="P, PI, PD or PID (default: tuning.type).")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", file_okay=False, help="Worksheet folder.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    write_back: Annotated[
        bool, typer.Option("--write-back", help="Write EXP.tuned.yaml with the chosen gains.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only problems.")] = False,
    debug: Debug = False,
) -> None:
    """Identify the plant, tune the PID by each method, compare, write the worksheet."""
    from ctrlrun.spec.controllers import TUNING_ALIASES, TUNING_METHODS

    if method is not None and method != "all" and method not in (*TUNING_METHODS,
                                                                 *TUNING_ALIASES):
        raise typer.BadParameter(f"expected all or one of {', '.join(TUNING_METHODS)}, got "
                                 f"{method!r}", param_hint="--method")
    if controller_type is not None and controller_type not in ("P", "PI", "PD", "PID"):
        raise typer.BadParameter(f"expected P, PI, PD or PID, got {controller_type!r}",
                                 param_hint="--type")

    def action() -> int:
        from datetime import date

        from ctrlrun.report.worksheet import tuning_document, write_worksheet
        from ctrlrun.spec import load
        from ctrlrun.tuning.tuner import tune as tune_experiment

        experiment = load(file)
        target = out_dir or Path("reports") / f"{experiment.name}-tuning"
        _check_tune_outputs(file, target, out_dir is not None, as_json, write_back)
        tuning = getattr(experiment.controller, "tuning", None)
        chosen = method or (tuning.method if tuning is not None else "all")
        chosen = TUNING_ALIASES.get(chosen, chosen)
        methods = None if chosen == "all" else [chosen]
        with _ProgressBar("tuning", quiet or as_json) as progress:
            result = tune_experiment(experiment, methods, controller_type, progress=progress)
        today = date.today().isoformat()
        if as_json:
            document = tuning_document(result, today)
            sys.stdout.write(json.dumps(document, indent=2, allow_nan=False) + "\n")
        else:
            report = write_worksheet(result, target, today)
            if not quiet:
                _print_tuning(result)
                out.print(f"worksheet: {escape(str(report))}")
        best = next((m for m in result.methods if m.method == result.recommended), None)
        if best is None:
            err.print(escape(f"no stable tuning was found: {result.criterion}"))
            return EXIT_CHECK_FAILED
        if write_back:
            _write_back(file, experiment, best, today)
        return EXIT_OK

    raise typer.Exit(_guarded(action, debug))


def _check_tune_outputs(file: Path, folder: Path, given: bool, as_json: bool,
                        write_back: bool) -> None:
    """Refuse, before tuning, a worksheet folder or tuned file ctrlrun may not replace."""
    from ctrlrun.report.files import check_output_file, check_output_folder

    if not as_json:
        check_output_folder(folder, f"--out {folder}" if given else None)
    if write_back:
        check_output_file(_tuned_path(file))


def _tuned_path(file: Path) -> Path:
    return file.with_name(f"{file.stem}.tuned.yaml")


def _write_back(file: Path, experiment: Any, best: Any, today: str) -> None:
    from ctrlrun.report.files import write_owned_text
    from ctrlrun.spec.write_back import with_pid_gains

    gains = {"kp": best.gains.kp, "ki": best.gains.ki, "kd": best.gains.kd}
    header = (f"Tuned by `ctrlrun tune` on {today}: {best.method} ({best.controller_type}) "
              f"from {file.name}.\n{best.gains.formula}")
    target = _tuned_path(file)
    write_owned_text(target, "tune --write-back",
                     with_pid_gains(experiment._source.text, gains, header))
    out.print(f"tuned experiment: {escape(str(target))}")


def _print_tuning(result: Any) -> None:
    table = Table(title=escape(f"{result.name}: tuning"), header_style="bold")
    for column in ("method", "kp", "ki", "kd", "IAE", "overshoot %", "Ms"):
        table.add_column(column, justify="left" if column == "method" else "right")
    skipped = []
    for m in result.methods:
        if m.gains is None:
            table.add_row(escape(m.method), "—", "—", "—", "—", "—", "n/a")
            skipped.append(f"{m.method}: {m.note}")
            continue
        iae = m.metrics.get("iae")
        overshoot = m.metrics.get("overshoot_percent")
        ms = m.margins.get("sensitivity_peak")
        mark = " ⭐" if m.method == result.recommended else "" if m.stable else " ⚠ unstable"
        table.add_row(escape(m.method) + mark, f"{m.gains.kp:.4g}", f"{m.gains.ki:.4g}",
                      f"{m.gains.kd:.4g}", "—" if iae is None else f"{iae:.4g}",
                      "—" if overshoot is None else f"{overshoot:.3g}",
                      "—" if ms is None else f"{ms:.3g}")
    out.print(table)
    for line in skipped:
        out.print(escape(line))
    out.print(escape(f"recommended: {result.recommended} ({result.criterion})"))


@app.command()
def validate(files: ExperimentFiles, debug: Debug = False) -> None:
    """Check experiment files without running them."""
    from ctrlrun.spec import load

    def check(file: Path) -> int:
        load(file)
        out.print(f"{escape(str(file))}: valid")
        return EXIT_OK

    raise typer.Exit(max(_guarded(lambda f=file: check(f), debug) for file in files))


@app.command()
def schema(
    out_path: Annotated[
        Path | None, typer.Option("--out", dir_okay=False, help="Write here instead of stdout.")
    ] = None,
    debug: Debug = False,
) -> None:
    """Print or write the JSON Schema of the experiment language."""
    from ctrlrun.spec.schema import schema_text

    def write() -> int:
        text = schema_text()
        if out_path is None:
            sys.stdout.write(text)
        else:
            from ctrlrun.report.files import write_text_atomic

            write_text_atomic(out_path, text)
            out.print(f"schema: {escape(str(out_path))}")
        return EXIT_OK

    raise typer.Exit(_guarded(write, debug))


@app.command()
def new(
    name: Annotated[str, typer.Argument(help="Experiment name; writes NAME.yaml.")],
    template: Annotated[str, typer.Option(help="Starter: pid, open_loop or lqr.")] = "pid",
    out_path: Annotated[
        Path | None,
        typer.Option("--out", dir_okay=False, help="File to write (default NAME.yaml)."),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
    debug: Debug = False,
) -> None:
    """Scaffold a commented experiment file from a template."""
    from ctrlrun.spec.templates import TEMPLATES, template_text

    if template not in TEMPLATES:
        raise typer.BadParameter(f"expected one of {', '.join(TEMPLATES)}, got {template!r}",
                                 param_hint="--template")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise typer.BadParameter("expected letters, digits, '_', '-' or '.', starting with a "
                                 f"letter or digit, got {name!r}", param_hint="NAME")
    target = out_path or Path(f"{name}.yaml")
    if target.exists() and not force:
        err.print(escape(f"error: {target} exists; use --force to overwrite"))
        raise typer.Exit(EXIT_INVALID)

    def write() -> int:
        from ctrlrun.report.files import write_text_atomic

        schema_file = Path("schemas/experiment.schema.json")
        schema_path = (os.path.relpath(schema_file.resolve(), target.resolve().parent)
                       if schema_file.is_file() else None)
        write_text_atomic(target, template_text(template, name, schema_path))
        out.print(f"created {escape(str(target))}; run it with: ctrlrun run {escape(str(target))}")
        return EXIT_OK

    raise typer.Exit(_guarded(write, debug))
