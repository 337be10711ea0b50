"""The fast path of a sweep: variants of one loop structure run as one batch.

Where every experiment is a linear SISO plant under one traceable feedback law (a PID,
say) and the variants differ only in values (plant parameters, gains, initial state,
signals), every stage runs on all of them at once: the compile
(``compile.compile_experiments``: shared signals and laws, one stacked ZOH), the rollout
(``sim.batch_rollout``: with ``simulation.backend: c`` one compiled C loop over blocks of
variants), the sampled loops' stability and loop models (``analysis.batch_loops``), their
margins (``analysis.batch_margins``, ``batch_disk_margins``) and the step metrics
(``analysis.batch_response``). Each variant gets exactly the metrics and checks
``pipeline.run`` reports for it, with only the analysis those need: the sampled loop's
stability and margins, not the continuous loop, the Routh array, the figures' data or
the report. A variant a batched stage does not cover takes that stage's per-variant
function; an experiment the fast path does not take at all makes ``batched_outcomes``
return None.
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
from ctrlrun.compile import Pipeline, compile_experiment, compile_experiments
from ctrlrun.errors import CtrlrunError, RunError, SimulationDivergedError
from ctrlrun.pipeline import (
    REPORTED_MARGINS,
    UNSTABLE_REASON,
    diverged_error,
)
from ctrlrun.plants.discretize import DiscretePlant
from ctrlrun.result import VariantOutcome
from ctrlrun.sim.batch_rollout import same_structure, simulate_batch
from ctrlrun.sim.engine import Trajectory
from ctrlrun.spec import Experiment
from ctrlrun.spec.experiment import MPC_METRICS, STABILITY_CHECKS

__all__ = ["batched_outcomes", "batches"]

# Checks whose analysis the fast path leaves to pipeline.run (Routh, structure, Lyapunov).
_PER_VARIANT_CHECKS = frozenset((*STABILITY_CHECKS, *MPC_METRICS)) - {"closed_loop_stable"}


def batched_outcomes(experiments: Sequence[Experiment], *,
                     indices: Sequence[int] | None = None) -> list[VariantOutcome] | None:
    """Each experiment's outcome from one batched rollout, or None if they do not batch.

    Parameters
    ----------
    experiments : sequence of Experiment
        Validated variants; they batch when each is a linear SISO plant under a
        traceable output-feedback law without tuning and all share one loop structure
        (controller settings but the gains, plant nonzero pattern, sample times, grid).
    indices : sequence of int or None, default=None
        ``VariantOutcome.index`` of each (their positions when None).

    Returns
    -------
    list of VariantOutcome or None
        In the order given: metrics and checks equal to ``pipeline.run`` of the same
        experiment (a diverged variant: exit 3 with run's message), ``t`` and ``y`` for
        the overlay; None when any experiment needs the per-variant path.
    """
    if not experiments or not all(map(_spec_batchable, experiments)):
        return None
    pipelines = []
    for pipeline in compile_experiments(experiments):
        if not isinstance(pipeline, Pipeline) or not _pipeline_batchable(pipeline):
            return None  # the per-variant path reports a compile error as run does
        pipelines.append(pipeline)
    plants = [p.sampled_plant for p in pipelines]
    controllers = [p.controller for p in pipelines]
    grid = pipelines[0].signals.t
    if not (same_structure(plants, controllers)
            and all(np.array_equal(p.signals.t, grid) for p in pipelines)):
        return None
    settings = {(p.experiment.simulation.divergence_limit, p.experiment.simulation.backend)
                for p in pipelines}
    if len(settings) > 1:
        return None
    limit, evaluator = settings.pop()
    runs = simulate_batch(plants, [p.x0 for p in pipelines], controllers,
                          [p.signals for p in pipelines], divergence_limit=limit,
                          evaluator=evaluator)
    indices = range(len(pipelines)) if indices is None else indices
    stabilities, margin_values = _loop_analyses(pipelines)
    responses = _response_metrics(pipelines, runs, stabilities, margin_values)
    return [_outcome(*variant) for variant in zip(indices, pipelines, runs, stabilities,
                                                  margin_values, responses, strict=True)]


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


def _outcome(index: int, pipeline: Pipeline, run: Trajectory | SimulationDivergedError,
             stability: ClosedLoopStability | None,
             margin_values: tuple[dict[str, float | None], dict[str, str]] | RunError,
             response: ResponseMetrics | None) -> VariantOutcome:
    """One variant's record: run's metrics and checks of its trajectory, or its error
    (in run's order: the stability analysis, the simulation, the loop analysis)."""
    if stability is None:
        return VariantOutcome(index, 3, error=str(margin_values))
    if isinstance(run, SimulationDivergedError):
        return VariantOutcome(index, 3, error=str(diverged_error(run, pipeline, stability)))
    if isinstance(margin_values, RunError) or response is None:
        return VariantOutcome(index, 3, error=str(margin_values))
    values, reasons = margin_values
    check_values = dict(response.values)
    check_values.update(values)
    checks = evaluate_checks(pipeline.experiment.checks, check_values,
                             {"closed_loop_stable": stability.stable}, reasons)
    return VariantOutcome(index, 0 if all(c.passed for c in checks) else 1,
                          metrics=check_values, checks=checks, t=run.t, y=run.y[0])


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


def _response_metrics(pipelines: Sequence[Pipeline],
                      runs: Sequence[Trajectory | SimulationDivergedError],
                      stabilities: Sequence[ClosedLoopStability | None],
                      margin_values: Sequence[object]) -> list[ResponseMetrics | None]:
    """``trajectory_metrics`` of every variant that ran and was analysed (None for the
    others), computed together for variants of one reference row and signal specs."""
    groups: list[tuple[Pipeline, list[int]]] = []
    for i, (pipeline, run, stability, values) in enumerate(
            zip(pipelines, runs, stabilities, margin_values, strict=True)):
        if stability is None or isinstance(run, RunError) or isinstance(values, RunError):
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
        ran = [runs[i] for i in members]
        found = batched_output_metrics(
            head.signals.t, head.signals.r[0], np.stack([run.y[0] for run in ran]),
            np.stack([run.u[0] for run in ran]), head.experiment.reference,
            head.experiment.disturbances,
            closed_loop_stable=[stabilities[i].stable for i in members],
            y_before_sample=np.stack([run.y_before_sample[0] for run in ran]))
        for i, metrics in zip(members, found, strict=True):
            results[i] = metrics
    return results
