"""The fast path of a sweep: variants of one loop structure run as one batch.

Where every experiment is a linear SISO plant under one traceable feedback law (a PID,
say) and the variants differ only in values (plant parameters, gains, initial state,
signals), every stage runs on all of them at once: the compile
(``compile.compile_experiments``: shared signals and laws, one stacked ZOH), the rollout
(``sim.batch_rollout.rollout_outputs``: with ``simulation.backend: c`` one compiled C
loop over blocks of variants, recording only y, y before the sample and u; a variant it
flags runs again alone for run's exact divergence), the sampled loops' stability and
loop models (``analysis.batch_loops``), their margins (``analysis.batch_margins``,
``batch_disk_margins``) and the step metrics (``analysis.batch_response``). Each variant
gets exactly the metrics and checks ``pipeline.run`` reports for it, with only the
analysis those need: the sampled loop's stability and margins, not the continuous loop,
the Routh array, the figures' data or the report. A variant a batched stage does not
cover takes that stage's per-variant function; an experiment the fast path does not
take at all gets None from ``batched_outcomes``: the caller runs it itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ctrlrun.analysis.batch_disk_margins import batched_disk_margins
from ctrlrun.analysis.batch_loops import batched_sampled_loops
from ctrlrun.analysis.batch_margins import REPORTED, loop_groups, reported_margins
from ctrlrun.analysis.batch_response import batched_output_metrics
from ctrlrun.analysis.disk_margins import DISK_MARGINS, disk_margins
from ctrlrun.analysis.frequency import Loop, margins
from ctrlrun.analysis.response import ResponseMetrics
from ctrlrun.analysis.sampled_loop import sampled_loop_model
from ctrlrun.analysis.stability import ClosedLoopStability, closed_loop_stability
from ctrlrun.checks import evaluate_checks
from ctrlrun.compile import Pipeline, compile_experiment, compile_experiments, simulate_pipeline
from ctrlrun.errors import CtrlrunError, RunError, SimulationDivergedError
from ctrlrun.pipeline import (
    REPORTED_MARGINS,
    UNSTABLE_REASON,
    diverged_error,
)
from ctrlrun.plants.discretize import DiscretePlant
from ctrlrun.result import VariantOutcome
from ctrlrun.sim.batch_rollout import BatchOutputs, parameter_values, rollout_outputs
from ctrlrun.sim.engine import rollout_structure
from ctrlrun.spec import Experiment
from ctrlrun.spec.experiment import MPC_METRICS, STABILITY_CHECKS

__all__ = ["batched_outcomes", "batches"]

# Checks whose analysis the fast path leaves to pipeline.run (Routh, structure, Lyapunov).
_PER_VARIANT_CHECKS = frozenset((*STABILITY_CHECKS, *MPC_METRICS)) - {"closed_loop_stable"}


def batched_outcomes(experiments: Sequence[Experiment], *,
                     indices: Sequence[int] | None = None) -> list[VariantOutcome | None]:
    """Each experiment's outcome from the fast path, or None for one it does not take.

    Parameters
    ----------
    experiments : sequence of Experiment
        Validated variants. One is taken when it is a linear SISO plant under a
        traceable output-feedback law without tuning and asks for no check only
        ``pipeline.run`` computes; those of one loop structure (controller settings but
        the gains, plant nonzero pattern, sample times, grid) are batched together.
    indices : sequence of int or None, default=None
        ``VariantOutcome.index`` of each (their positions when None).

    Returns
    -------
    list of VariantOutcome or None
        In the order given: metrics and checks equal to ``pipeline.run`` of the same
        experiment (a diverged variant: exit 3 with run's message), ``t`` and ``y`` for
        the overlay; None where the caller runs the variant itself. Whether a variant is
        taken, and what it gets, depends on that variant alone, never on the others in
        the call: a sweep's records do not depend on how it was cut into chunks.
    """
    labels = list(range(len(experiments)) if indices is None else indices)
    outcomes: list[VariantOutcome | None] = [None] * len(experiments)
    taken = [i for i, experiment in enumerate(experiments) if _spec_batchable(experiment)]
    pipelines = {i: pipeline for i, pipeline in zip(
        taken, compile_experiments([experiments[i] for i in taken]), strict=True)
        if isinstance(pipeline, Pipeline) and _pipeline_batchable(pipeline)}
    for group in _structure_groups(pipelines):
        for i, outcome in zip(group, _group_outcomes([pipelines[i] for i in group],
                                                     [labels[i] for i in group]), strict=True):
            outcomes[i] = outcome
    return outcomes


def _structure_groups(pipelines: dict[int, Pipeline]) -> list[list[int]]:
    """The keys of ``pipelines`` in groups of one grid, divergence limit and backend (in
    the usual sweep, one group of all); ``_group_outcomes`` parts one by loop structure
    where its loops do not share one."""
    times: dict[int, tuple[int, float]] = {}  # per grid object (a sweep's variants share one)
    groups: dict[tuple, list[int]] = {}
    for i, pipeline in pipelines.items():
        simulation, t = pipeline.experiment.simulation, pipeline.signals.t
        grid = times.get(id(t))
        if grid is None:  # the grids outlive this call: their ids are not reused
            grid = times[id(t)] = (t.size, float(t[-1]))
        groups.setdefault((simulation.divergence_limit, simulation.backend, *grid),
                          []).append(i)
    return list(groups.values())


def _group_outcomes(pipelines: Sequence[Pipeline], labels: Sequence[int]
                    ) -> list[VariantOutcome]:
    """The outcomes of variants of one grid and settings, those of one loop structure
    (controller settings but the gains, plant nonzero pattern) run together."""
    plants = [p.sampled_plant for p in pipelines]
    controllers = [p.controller for p in pipelines]
    values = parameter_values(plants, controllers)  # None: more than one structure
    if values is None and len(pipelines) > 1:
        return _structure_outcomes(pipelines, labels)
    simulation = pipelines[0].experiment.simulation
    outputs = rollout_outputs(plants, [p.x0 for p in pipelines], controllers,
                              [p.signals for p in pipelines],
                              divergence_limit=simulation.divergence_limit,
                              evaluator=simulation.backend, values=values)
    diverged = _rerun_flagged(pipelines, outputs)
    stabilities, margin_values = _loop_analyses(pipelines)
    responses = _response_metrics(pipelines, outputs, diverged, stabilities, margin_values)
    grid = pipelines[0].signals.t
    return [_outcome(*variant, grid, outputs.y[i])
            for i, variant in enumerate(zip(labels, pipelines, diverged, stabilities,
                                            margin_values, responses, strict=True))]


def _structure_outcomes(pipelines: Sequence[Pipeline], labels: Sequence[int]
                        ) -> list[VariantOutcome]:
    """``_group_outcomes`` of each loop structure (``rollout_structure``'s template and
    key) among ``pipelines``, in their order."""
    parts: dict[tuple, list[int]] = {}
    for i, pipeline in enumerate(pipelines):
        structure = rollout_structure(pipeline.sampled_plant, pipeline.controller)[:2]
        parts.setdefault(structure, []).append(i)
    if len(parts) == 1:  # one key yet values that do not stack: each variant alone
        parts = {(i,): [i] for i in range(len(pipelines))}
    outcomes: list[VariantOutcome | None] = [None] * len(pipelines)
    for members in parts.values():
        for i, outcome in zip(members, _group_outcomes([pipelines[i] for i in members],
                                                       [labels[i] for i in members]),
                              strict=True):
            outcomes[i] = outcome
    return outcomes  # type: ignore[return-value]  # every index filled


def _rerun_flagged(pipelines: Sequence[Pipeline], outputs: BatchOutputs
                   ) -> list[SimulationDivergedError | None]:
    """Each variant's divergence (None where it ran through): a variant the rollout
    flagged runs again as run runs it, and where it did not diverge after all its rows
    of ``outputs`` are overwritten with its trajectory's."""
    diverged: list[SimulationDivergedError | None] = [None] * len(pipelines)
    for i in np.flatnonzero(outputs.flagged).tolist():
        try:
            trajectory = simulate_pipeline(pipelines[i])
        except SimulationDivergedError as error:
            diverged[i] = error
            continue
        outputs.y[i], outputs.u[i] = trajectory.y[0], trajectory.u[0]
        outputs.y_before_sample[i] = trajectory.y_before_sample[0]
    return diverged


def batches(experiment: Experiment) -> bool:
    """True when ``experiment`` alone would take the fast path (its sweep's variants
    likely do too: they share its structure unless a value changes it)."""
    if not _spec_batchable(experiment):
        return False
    try:
        return _pipeline_batchable(compile_experiment(experiment))
    except CtrlrunError:
        return False


def _spec_batchable(experiment: Experiment) -> bool:
    """False when the experiment asks for what only ``pipeline.run`` computes (tuning, the
    Routh array, structure or Lyapunov checks)."""
    return (getattr(experiment.controller, "tuning", None) is None
            and not any(check.metric in _PER_VARIANT_CHECKS for check in experiment.checks))


def _pipeline_batchable(pipeline: Pipeline) -> bool:
    """True for a linear SISO plant under a traceable output-feedback law."""
    plant, controller = pipeline.plant, pipeline.controller
    linear_siso = (pipeline.nonlinear is None and isinstance(pipeline.sampled_plant, DiscretePlant)
                   and plant.n_inputs == 1 and plant.n_outputs == 1)
    feedback = (controller.traceable and not controller.measures_state
                and not pipeline.open_loop and not hasattr(controller, "solve_log"))
    return linear_siso and feedback


def _outcome(index: int, pipeline: Pipeline, diverged: SimulationDivergedError | None,
             stability: ClosedLoopStability | None,
             margin_values: tuple[dict[str, float | None], dict[str, str]] | RunError,
             response: ResponseMetrics | None, t: np.ndarray, y: np.ndarray
             ) -> VariantOutcome:
    """One variant's record: run's metrics and checks of its output ``y`` (s grid ``t``),
    or its error (in run's order: the stability analysis, the simulation, the loop
    analysis)."""
    if stability is None:
        return VariantOutcome(index, 3, error=str(margin_values))
    if diverged is not None:
        return VariantOutcome(index, 3, error=str(diverged_error(diverged, pipeline, stability)))
    if isinstance(margin_values, RunError) or response is None:
        return VariantOutcome(index, 3, error=str(margin_values))
    values, reasons = margin_values
    check_values = {**response.values, **values}
    checks = evaluate_checks(pipeline.experiment.checks, check_values,
                             {"closed_loop_stable": stability.stable}, reasons)
    return VariantOutcome(index, 0 if all([c.passed for c in checks]) else 1,
                          metrics=check_values, checks=checks, t=t, y=y)


def _loop_analyses(pipelines: Sequence[Pipeline]) -> tuple[
        list[ClosedLoopStability | None],
        list[tuple[dict[str, float | None], dict[str, str]] | RunError]]:
    """Each sampled loop's stability, and its reported margins with the reasons of those
    undefined (all, for an unstable loop) or the RunError run's analysis raises (the
    stability None when that analysis raised it).

    The loops are analysed together (``batched_sampled_loops``) and so are the stable
    loops' margins (``reported_margins``, ``batched_disk_margins``); the per-variant
    functions run only for a loop a batch does not cover.
    """
    stabilities: list[ClosedLoopStability | None] = []
    results: list[tuple[dict[str, float | None], dict[str, str]] | RunError] = []
    stable_loops: dict[int, Loop] = {}
    together = batched_sampled_loops([p.plant for p in pipelines],
                                     [p.controller for p in pipelines])
    for i, (pipeline, analysed) in enumerate(zip(pipelines, together, strict=True)):
        if analysed is None:  # one by one, as run: stability first, then the loop model
            try:
                stability = closed_loop_stability(pipeline.plant, pipeline.controller)
            except RunError as error:
                stabilities.append(None)
                results.append(error)
                continue
            stabilities.append(stability)
            try:
                model = sampled_loop_model(pipeline.plant, pipeline.controller)
                model.check_well_posed()
            except RunError as error:
                results.append(error)
                continue
        else:
            stability, model = analysed
            stabilities.append(stability)
        results.append((dict.fromkeys(REPORTED_MARGINS),
                        dict.fromkeys(REPORTED_MARGINS, UNSTABLE_REASON)))
        if stability.stable:
            stable_loops[i] = model.loop
    loops = list(stable_loops.values())
    groups = loop_groups(loops)
    batched, disks = reported_margins(loops, groups), batched_disk_margins(loops, groups)
    for (i, loop), values, disk in zip(stable_loops.items(), batched, disks, strict=True):
        if values is None:
            found = margins(loop)
            values = {name: getattr(found, name) for name in REPORTED}
        if disk is None:
            disk = disk_margins(loop)
        values = {**values, **{name: getattr(disk, name) for name in DISK_MARGINS}}
        results[i] = ({name: values[name] for name in REPORTED_MARGINS}, {})
    return stabilities, results


def _response_metrics(pipelines: Sequence[Pipeline], outputs: BatchOutputs,
                      diverged: Sequence[SimulationDivergedError | None],
                      stabilities: Sequence[ClosedLoopStability | None],
                      margin_values: Sequence[object]) -> list[ResponseMetrics | None]:
    """``trajectory_metrics`` of every variant that ran and was analysed (None for the
    others), computed together for variants of one reference row and signal specs
    (the rows of ``outputs`` passed as they are where a group is a run of variants)."""
    groups: list[tuple[Pipeline, list[int]]] = []
    for i, (pipeline, error, stability, values) in enumerate(
            zip(pipelines, diverged, stabilities, margin_values, strict=True)):
        if stability is None or error is not None or isinstance(values, RunError):
            continue
        experiment = pipeline.experiment
        for head, members in groups:
            if (head.signals.r is pipeline.signals.r
                    and head.experiment.reference == experiment.reference
                    and head.experiment.disturbances == experiment.disturbances):
                members.append(i)
                break
        else:
            groups.append((pipeline, [i]))
    results: list[ResponseMetrics | None] = [None] * len(pipelines)
    for head, members in groups:
        rows = _rows(members)
        found = batched_output_metrics(
            head.signals.t, head.signals.r[0], outputs.y[rows], outputs.u[rows],
            head.experiment.reference, head.experiment.disturbances,
            closed_loop_stable=[stabilities[i].stable for i in members],
            y_before_sample=outputs.y_before_sample[rows])
        for i, metrics in zip(members, found, strict=True):
            results[i] = metrics
    return results


def _rows(members: list[int]) -> slice | np.ndarray:
    """The variants ``members`` as a slice where they are consecutive (rows taken as a
    view, not copied), else as an index array."""
    if members[-1] - members[0] + 1 == len(members):
        return slice(members[0], members[-1] + 1)
    return np.array(members)
