"""Run a sweep: plan its variants, run them in chunks here or in a pool, keep every chunk.

``plan_variants`` makes each variant's values (grid points, then draws from
SeedSequence([seed, index]), never depending on workers or chunking) and validates it as
a file would be; ``run_sweep`` runs the valid ones through ``executors.run_tasks`` in
chunks, writes each chunk's outcomes atomically into the work folder ``<target>.work``
keyed by the variant's content hash (``--resume`` skips those found there), then writes
the sweep folder (variants.csv, sweep.json, the variant report folders asked for).
"""

from __future__ import annotations

import contextlib
import gc
import hashlib
import itertools
import json
import math
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ctrlrun.batched import batched_outcomes, batches
from ctrlrun.errors import OutputError, RunError, SpecError
from ctrlrun.executors import SERIAL, Executor, run_tasks
from ctrlrun.report.files import MANIFEST_NAME, check_output_folder, write_folder_atomic
from ctrlrun.report.index import STATUSES
from ctrlrun.report.sweep_csv import variants_csv
from ctrlrun.result import CheckResult, SweepResult, VariantOutcome
from ctrlrun.spec.experiment import Experiment
from ctrlrun.spec.loader import experiment_sha256
from ctrlrun.spec.sweep import (
    Linspace,
    Normal,
    Relative,
    Uniform,
    nominal_value,
    variant_experiment,
)

__all__ = ["SWEEP_JSON", "Variant", "build_sweep_folder", "plan_variants", "run_chunk",
           "run_sweep", "run_variant", "sweep_checks", "sweep_exit_code", "sweep_values",
           "sweep_verdict", "work_folder"]

#: The sweep folder's summary: name, hash, counts by status, exit code, check fractions.
SWEEP_JSON = "sweep.json"
#: Most variants per chunk: a chunk is one task (process overhead) and one resume unit.
MAX_CHUNK = 32
#: Most variants per chunk on the batched fast path, whose cost is per chunk more than per
#: variant (about 100 MB of rollout for 128 variants of 12 000 samples).
BATCHED_CHUNK = 128
_OUTCOMES = "outcomes.json"
_RESPONSES = "responses.npz"
_CHUNK_PREFIX = "chunk-"


@dataclass(frozen=True)
class Variant:
    """Variant ``index``: its swept values, experiment (None when invalid) and hash.

    ``sha256`` is the ``experiment_sha256`` of the resolved variant (its result's key in
    the work folder); ``error`` the located message of an invalid one.
    """

    index: int
    values: tuple[float, ...]
    experiment: Experiment | None
    sha256: str
    error: str = ""


def sweep_values(experiment: Experiment) -> list[tuple[float, ...]]:
    """Each variant's value of every swept path, in variant order.

    Grid lists (``linspace`` as numpy.linspace) are combined by ``mode`` (product: the
    first path slowest); each grid point then gets ``samples`` variants, variant ``i``
    drawing one value per distribution, in the order written, from
    ``default_rng(SeedSequence([seed, i]))``.
    """
    sweep = experiment.sweep
    if sweep is None:
        raise ValueError("the experiment has no sweep")
    grids = {path: _grid(values) for path, values in sweep.parameters.items()
             if isinstance(values, list | Linspace)}
    drawn = {path: values for path, values in sweep.parameters.items() if path not in grids}
    if not grids:
        points: list[tuple[Any, ...]] = [()]
    elif sweep.mode == "zip":
        points = list(zip(*grids.values(), strict=True))
    else:
        points = list(itertools.product(*grids.values()))
    nominals = {path: nominal_value(experiment, path) for path, values in drawn.items()
                if isinstance(values, Relative)}
    samples = sweep.samples or 1
    rows = []
    for number, point in enumerate(points):
        at = dict(zip(grids, point, strict=True))
        for sample in range(samples):
            index = number * samples + sample
            rng = np.random.default_rng(np.random.SeedSequence([sweep.seed, index]))
            draws = {path: _draw(rng, values, nominals.get(path)) for path, values in drawn.items()}
            rows.append(tuple(at[path] if path in at else draws[path]
                              for path in sweep.parameters))
    return rows


def plan_variants(experiment: Experiment) -> list[Variant]:
    """Every variant of ``experiment``'s sweep, validated as an experiment file would be.

    A variant's noise seeds are derived from (sweep seed, index) too, so its noise never
    depends on where it runs. An invalid variant keeps its messages (file:line:col).
    """
    paths = list(experiment.sweep.parameters)
    variants = []
    for index, values in enumerate(sweep_values(experiment)):
        assignments = [*_noise_seeds(experiment, index), *zip(paths, values, strict=True)]
        try:
            variant = variant_experiment(experiment, assignments)
        except SpecError as error:
            key = f"{experiment._source.sha256}:{index}:{values!r}"
            variants.append(Variant(index, values, None,
                                    hashlib.sha256(key.encode()).hexdigest(), _issues(error)))
            continue
        variants.append(Variant(index, values, variant, experiment_sha256(variant)))
    return variants


def run_variant(experiment: Experiment, index: int) -> VariantOutcome:
    """Run one variant as ``ctrlrun run`` would: exit code, metrics, checks, t and y.

    Runs in a worker process, so every failure becomes the outcome (invalid: 2; the run
    failed: 3, internal errors included) and the sweep goes on.
    """
    from ctrlrun.pipeline import run

    try:
        result = run(experiment)
    except SpecError as error:
        return VariantOutcome(index, 2, error=_issues(error))
    except RunError as error:
        return VariantOutcome(index, 3, error=f"error: {error}")
    except Exception as error:  # a sweep records every failure as its variant's row
        return VariantOutcome(index, 3, error=f"internal error: {type(error).__name__}: {error}")
    signals = result.timeseries.signals
    y = signals["y"] if "y" in signals else signals["y1"]
    return _recorded(VariantOutcome(index, 0 if result.passed else 1, result.metrics,
                                    result.checks, "", result.timeseries.t, y))


def run_chunk(experiments: Sequence[Experiment],
              indices: Sequence[int] | None = None) -> list[VariantOutcome]:
    """Run variants, on the batched fast path those it takes (together where they share
    a linear loop structure), the others one after another; ``indices`` (default 0, 1,
    ...) label them.

    Either way each outcome is what ``run_variant`` records (the fast path equals
    ``ctrlrun run`` of the variant to 1e-12: ``ctrlrun.batched``), and which way a
    variant goes depends on it alone, not on the chunk it came in.
    """
    labels = list(range(len(experiments)) if indices is None else indices)
    batched = batched_outcomes(experiments, indices=labels)
    return [run_variant(experiment, index) if outcome is None else _recorded(
                replace(outcome, error=f"error: {outcome.error}") if outcome.exit_code == 3
                else outcome)
            for experiment, index, outcome in zip(experiments, labels, batched, strict=True)]


def _recorded(outcome: VariantOutcome) -> VariantOutcome:
    """``outcome`` with plain Python values and arrays: what a chunk file stores."""
    checks = tuple(replace(check, value=_plain(check.value)) for check in outcome.checks)
    return replace(outcome, metrics={k: _plain(v) for k, v in outcome.metrics.items()},
                   checks=checks, t=None if outcome.t is None else np.asarray(outcome.t),
                   y=None if outcome.y is None else np.asarray(outcome.y))


def run_sweep(experiment: Experiment, target: Path, *, executor: Executor = SERIAL,
              resume: bool = False, progress: Callable[..., None] | None = None) -> SweepResult:
    """Run every variant of ``experiment``'s sweep and write the sweep folder ``target``.

    Chunks of variants run with ``executor`` (serial: here); each finished chunk is
    kept in ``work_folder(target)``. With ``resume`` the variants found there (by hash)
    are not run again; without, earlier chunks are removed first.
    """
    check_output_folder(target)
    variants = plan_variants(experiment)
    with _long_lived():
        work = work_folder(target)
        found = _open_work(work, resume)
        outcomes: list[VariantOutcome | None] = [None] * len(variants)
        todo = []
        for variant in variants:
            if variant.experiment is None:
                outcomes[variant.index] = VariantOutcome(variant.index, 2, error=variant.error)
            elif variant.sha256 in found:
                outcomes[variant.index] = replace(found[variant.sha256], index=variant.index)
            else:
                todo.append(variant)
        total = len(variants)
        done = total - len(todo)
        if progress is not None:
            progress(done, total, f"{done}/{total} variants")
        most = BATCHED_CHUNK if todo and batches(todo[0].experiment) else MAX_CHUNK
        size = max(1, min(most, math.ceil(len(todo) / (4 * executor.parallelism))))
        chunks = [todo[start:start + size] for start in range(0, len(todo), size)]

        def finished(number: int, results: list[VariantOutcome]) -> None:
            nonlocal done
            _write_chunk(work, chunks[number], results)
            for outcome in results:
                outcomes[outcome.index] = outcome
            done += len(results)
            if progress is not None:
                progress(done, total, f"{done}/{total} variants")

        tasks = [tuple(_Shipped(v.index, v.experiment) for v in chunk) for chunk in chunks]
        run_tasks(_chunk_task, tasks, executor, finished, chunk_size=1)
        sweep = _sweep_result(experiment, variants, [o for o in outcomes if o is not None],
                              executor.label)
        write_folder_atomic(target, lambda folder: build_sweep_folder(sweep, variants, folder,
                                                                      experiment.report.variants))
        return sweep


@contextlib.contextmanager
def _long_lived() -> Iterator[None]:
    """The objects alive now — the planned variants, thousands of validated experiments
    that live as long as the sweep — kept out of the cyclic collector's full passes,
    which would walk them again every few batches (about 100 ms a pass for 1000
    variants), and handed back to it afterwards."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def build_sweep_folder(sweep: SweepResult, variants: Sequence[Variant], folder: Path,
                       which: str | None = None) -> None:
    """Write the sweep folder's files into (temporary) ``folder``.

    variants.csv, sweep.json, report.md with its figures, and ``variants/<index>/``, a
    full report of each variant ``which`` asks for (``failed`` by default: exit code 1;
    ``all``: every variant that ran; ``none``). A variant's report re-runs it here
    (results are deterministic).
    """
    from ctrlrun.pipeline import run
    from ctrlrun.report import write_report
    from ctrlrun.report.sweep_report import build_sweep_report

    (folder / "variants.csv").write_text(variants_csv(sweep), encoding="utf-8", newline="")
    document = json.dumps(_summary(sweep), indent=2, ensure_ascii=False) + "\n"
    (folder / SWEEP_JSON).write_text(document, encoding="utf-8")
    which = which or "failed"
    for variant, outcome in zip(variants, sweep.outcomes, strict=True):
        wanted = outcome.exit_code == 1 if which == "failed" else outcome.exit_code in (0, 1)
        if which != "none" and wanted and variant.experiment is not None:
            write_report(run(variant.experiment), folder / "variants" / str(variant.index))
    build_sweep_report(sweep, folder)


def work_folder(target: Path) -> Path:
    """Where a sweep writing ``target`` keeps its finished chunks: ``<target>.work``."""
    folder = Path(os.path.abspath(target))
    return folder.with_name(f"{folder.name}.work")


def sweep_exit_code(sweep: SweepResult) -> int:
    """The worst exit code of the variants (2 beats 3 beats 1 beats 0)."""
    from ctrlrun.batch import worst_exit_code

    return worst_exit_code(outcome.exit_code for outcome in sweep.outcomes)


def sweep_checks(sweep: SweepResult) -> list[dict[str, Any]]:
    """Per check metric: held in every variant, and in how many of them."""
    counts: dict[str, int] = {}
    for outcome in sweep.outcomes:
        for metric in dict.fromkeys(check.metric for check in outcome.checks):
            counts.setdefault(metric, 0)
            held = all(c.passed for c in outcome.checks if c.metric == metric)
            counts[metric] += held
    n = len(sweep.outcomes)
    return [{"metric": metric, "passed": held == n, "passed_variants": held, "variants": n}
            for metric, held in counts.items()]


def sweep_verdict(sweep: SweepResult) -> str:
    """One line: how many variants passed, failed a check, were invalid, failed to run."""
    codes = [outcome.exit_code for outcome in sweep.outcomes]
    words = {0: "passed", 1: "failed a check", 2: "invalid", 3: "failed to run"}
    parts = [f"{codes.count(code)} {words[code]}" for code in (0, 1, 2, 3)
             if code == 0 or code in codes]
    checks = [f"{c['metric']} held in {c['passed_variants']}/{c['variants']}"
              for c in sweep_checks(sweep) if not c["passed"]]
    text = f"{len(codes)} variant{'s' if len(codes) != 1 else ''}: {', '.join(parts)}"
    return text + (f" ({'; '.join(checks)})" if checks else "")


@dataclass(frozen=True)
class _Shipped:
    """Variant ``index`` of a chunk task: its experiment here; in a worker process the
    experiment validated again from its source's data (the models of some kinds do not
    pickle, their data does)."""

    index: int
    experiment: Experiment

    def __reduce__(self) -> tuple[Callable[..., _Shipped], tuple[int, Any]]:
        return _arrived, (self.index, self.experiment._source)


def _arrived(index: int, source: Any) -> _Shipped:
    """A shipped variant rebuilt in the worker from its Source."""
    experiment = Experiment.model_validate(source.data)
    experiment._source = source
    return _Shipped(index, experiment)


def _chunk_task(task: Sequence[_Shipped]) -> list[VariantOutcome]:
    """Run one chunk of variants."""
    return run_chunk([shipped.experiment for shipped in task], [shipped.index for shipped in task])


def _grid(values: list[Any] | Linspace) -> list[Any]:
    if isinstance(values, Linspace):
        start, stop, _ = values.linspace
        return [float(x) for x in np.linspace(start, stop, values.count)]
    return list(values)


def _draw(rng: np.random.Generator, values: Any, nominal: float | None) -> float:
    if isinstance(values, Uniform):
        return float(rng.uniform(*values.uniform))
    if isinstance(values, Normal):
        return float(rng.normal(*values.normal))
    if isinstance(values, Relative):
        spread = values.relative
        return float(rng.uniform(nominal * (1 - spread), nominal * (1 + spread)))
    raise TypeError(f"not a distribution: {values!r}")


def _noise_seeds(experiment: Experiment, index: int) -> list[tuple[str, int]]:
    """Each noise source's seed for variant ``index``, from (sweep seed, index, its seed)."""
    seed = experiment.sweep.seed
    return [(f"noise[{j}].seed",
             int(np.random.SeedSequence([seed, index], spawn_key=(j, noise.seed))
                 .generate_state(1)[0]))
            for j, noise in enumerate(experiment.noise)]


def _plain(value: Any) -> Any:
    """A metric or check value as a plain Python bool, int, float or None."""
    if value is None or isinstance(value, bool | np.bool_):
        return None if value is None else bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    return float(value)


def _issues(error: SpecError) -> str:
    return "\n".join(str(issue) for issue in error.issues)


def _open_work(work: Path, resume: bool) -> dict[str, VariantOutcome]:
    """Check the work folder is ctrlrun's; with ``resume`` read its outcomes by hash.

    Without ``resume`` its chunks (each checked unchanged against its manifest) are
    removed. A temporary ``.chunk-*`` folder a killed run left is not touched.
    """
    if work.is_symlink() or (work.exists() and not work.is_dir()):
        raise OutputError(f"{work}: the path exists and is not a folder; choose another "
                          f"path or move it away")
    work.mkdir(parents=True, exist_ok=True)
    entries = sorted(work.iterdir())
    strangers = [entry.name for entry in entries if not entry.name.startswith(
        (_CHUNK_PREFIX, f".{_CHUNK_PREFIX}")) or entry.is_symlink() or not entry.is_dir()]
    if strangers:
        raise OutputError(f"{work}: the sweep's work folder holds {', '.join(strangers[:5])}, "
                          f"which ctrlrun did not write; choose another path or move it away")
    found: dict[str, VariantOutcome] = {}
    for chunk in entries:
        if not chunk.name.startswith(_CHUNK_PREFIX):
            continue
        check_output_folder(chunk)
        if resume:
            found.update(_read_chunk(chunk))
        else:
            shutil.rmtree(chunk)
    return found


def _write_chunk(work: Path, variants: Sequence[Variant],
                 outcomes: Sequence[VariantOutcome]) -> None:
    """Keep one finished chunk: outcomes.json and the responses, as one atomic folder."""
    key = hashlib.sha256("".join(v.sha256 for v in variants).encode()).hexdigest()[:16]

    def build(folder: Path) -> None:
        records = [{"sha256": variant.sha256, "exit_code": outcome.exit_code,
                    "metrics": outcome.metrics, "checks": [asdict(c) for c in outcome.checks],
                    "error": outcome.error}
                   for variant, outcome in zip(variants, outcomes, strict=True)]
        (folder / _OUTCOMES).write_text(json.dumps(records), encoding="utf-8")
        arrays = {f"{name}{k}": value for k, outcome in enumerate(outcomes)
                  for name, value in (("t", outcome.t), ("y", outcome.y)) if value is not None}
        np.savez(folder / _RESPONSES, **arrays)

    write_folder_atomic(work / f"{_CHUNK_PREFIX}{key}", build)


def _read_chunk(chunk: Path) -> dict[str, VariantOutcome]:
    """The outcomes a chunk folder holds, by variant hash (empty for an incomplete one)."""
    if not (chunk / MANIFEST_NAME).is_file():
        return {}
    try:
        records = json.loads((chunk / _OUTCOMES).read_text(encoding="utf-8"))
        with np.load(chunk / _RESPONSES) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError):
        return {}
    return {record["sha256"]: VariantOutcome(
        -1, record["exit_code"], record["metrics"],
        tuple(CheckResult(**check) for check in record["checks"]), record["error"],
        arrays.get(f"t{k}"), arrays.get(f"y{k}")) for k, record in enumerate(records)}


def _sweep_result(experiment: Experiment, variants: Sequence[Variant],
                  outcomes: Sequence[VariantOutcome], executor: str) -> SweepResult:
    from ctrlrun.pipeline import _versions

    sweep = experiment.sweep
    return SweepResult(
        name=experiment.name, source=experiment._source.path,
        experiment_sha256=experiment._source.sha256,
        mode="monte_carlo" if sweep.samples else sweep.mode, paths=tuple(sweep.parameters),
        values=tuple(variant.values for variant in variants), outcomes=tuple(outcomes),
        seed=sweep.seed if sweep.samples else None, executor=executor,
        versions=dict(_versions()))


def _summary(sweep: SweepResult) -> dict[str, Any]:
    """sweep.json: what ran and how the variants fared (for batch rows and people)."""
    codes = [outcome.exit_code for outcome in sweep.outcomes]
    return {"experiment": sweep.name, "experiment_sha256": sweep.experiment_sha256,
            "mode": sweep.mode, "seed": sweep.seed, "paths": list(sweep.paths),
            "variants": len(codes),
            "statuses": {STATUSES[code]: codes.count(code) for code in (0, 1, 2, 3)},
            "exit_code": sweep_exit_code(sweep), "checks": sweep_checks(sweep),
            "versions": sweep.versions}

