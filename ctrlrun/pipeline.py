"""compile → simulate → analyse → check: an experiment becomes a Result.

Every stage is a plain function over plain objects, usable from a notebook:
``run(load("exp.yaml")).write_report("out/")``.
"""

from __future__ import annotations

import functools
import json
import math
import platform
from importlib import metadata
from typing import Any, Literal

import numpy as np

from ctrlrun import __version__
from ctrlrun.analysis.cascade_record import PERIODIC_NOTE, cascade_document
from ctrlrun.analysis.design import design_record, design_rows
from ctrlrun.analysis.input_loop import input_loop_json
from ctrlrun.analysis.loops import ExperimentLoops, analyze_loops
from ctrlrun.analysis.nonlinear_law import (
    has_linear_law,
    law_metrics,
    no_linear_law_reason,
    stability_argument,
)
from ctrlrun.analysis.periodic import is_periodic
from ctrlrun.analysis.response import ResponseMetrics, output_metrics
from ctrlrun.analysis.solve_stats import SOLVE_METRICS, solve_log_document
from ctrlrun.analysis.stability import ClosedLoopStability, closed_loop_stability
from ctrlrun.analysis.state_space import lyapunov_document, structure_document
from ctrlrun.checks import evaluate_checks
from ctrlrun.compile import Pipeline, compile_experiment, simulate_pipeline
from ctrlrun.controllers import (
    ComputedTorqueController,
    Controller,
    GainScheduleController,
    HinfController,
    MpcController,
    MracController,
    NmpcController,
    PidController,
    SlidingModeController,
    StateFeedbackController,
    proportional_controller,
)
from ctrlrun.controllers.cascade import CascadeController
from ctrlrun.errors import SimulationDivergedError
from ctrlrun.frozen_points import schedule_record
from ctrlrun.plants.nonlinear import (
    EQUILIBRIUM_TOLERANCE,
    equilibrium_note,
    operating_point_text,
)
from ctrlrun.records import root_pairs
from ctrlrun.result import Result, Timeseries
from ctrlrun.sim.engine import Progress, Trajectory
from ctrlrun.spec import Experiment
from ctrlrun.spec.experiment import MARGIN_METRICS, SCHEDULE_METRICS
from ctrlrun.spec.loader import experiment_sha256, overrides_of, source_label
from ctrlrun.spec.plants import sample_time_of

__all__ = ["REPORTED_MARGINS", "STATE_READ_REASON", "UNSTABLE_REASON", "analyze_experiment",
           "apply_tuning", "closed_loop_record", "design_point_notes", "design_records",
           "diverged_error", "linearization_notes", "linearization_record",
           "resolved_experiment", "run", "state_space_analysis", "trajectory_metrics"]

_VERSIONED = ("numpy", "scipy", "control", "casadi", "pydantic")
# DESIGN.md's margin names, reported beside the step metrics (inf = infinite, None = undefined).
REPORTED_MARGINS = (*MARGIN_METRICS, "gain_crossover_rad_s", "phase_crossover_rad_s",
                    "disk_margin_rad_s")
UNSTABLE_REASON = "the sampled closed loop is unstable: a margin is not defined"
# Plant kinds (and library models) given as a transfer function, realised by ctrlrun.
_REALISED_KINDS = frozenset({"transfer_function", "zpk", "first_order", "second_order", "fopdt"})
#: Why a controller reading the plant state has no output loop (its input loop is analysed).
STATE_READ_REASON = "the controller reads the plant state: no single loop from y to u to break"
_NO_ROUTH_REASON = ("no Routh array for this loop (a long dead time or a high degree; see the "
                    "loop notes): closed_loop_stable gives the verdict")


def run(
    experiment: Experiment,
    *,
    backend: Literal["auto", "compiled", "python"] = "auto",
    progress: Progress | None = None,
) -> Result:
    """Simulate, analyse and check ``experiment``.

    Raises
    ------
    SimulationDivergedError
        When the loop blows up (the message says when and which signal).
    """
    provenance = _provenance(experiment)
    experiment, tuning_notes = apply_tuning(experiment)
    pipeline = compile_experiment(experiment)
    linear = has_linear_law(pipeline.controller)
    stability = closed_loop_stability(pipeline.plant, pipeline.controller) if linear else None
    try:
        trajectory = simulate_pipeline(pipeline, backend=backend, progress=progress)
    except SimulationDivergedError as error:
        confirmed = diverged_error(error, pipeline, stability)
        if confirmed is error:
            raise
        raise confirmed from error
    metrics = trajectory_metrics(pipeline, trajectory,
                                 None if stability is None else stability.stable)
    analysis = {
        **({"stability_argument": stability_argument(pipeline.controller, pipeline.signals,
                                                     trajectory)} if stability is None
           else {"closed_loop": closed_loop_record(pipeline, stability)}),
        "simulation": _simulation_record(pipeline, trajectory),
        **(design_records(pipeline) if linear else {}),
    }
    if isinstance(pipeline.controller, CascadeController):
        analysis["cascade"] = cascade_document(pipeline.controller, trajectory, pipeline.plant)
    check_values = dict(metrics.values)
    if "schedule" in analysis:
        check_values.update({k: analysis["schedule"][k] for k in SCHEDULE_METRICS})
    check_values.update(law_metrics(pipeline.controller, trajectory))
    solve_log = getattr(pipeline.controller, "solve_log", None)
    if solve_log is not None:
        document = solve_log_document(solve_log, **_solver_context(pipeline.controller))
        analysis["mpc"] = document
        check_values.update({name: document[name] for name in SOLVE_METRICS})
    flags = {} if stability is None else {"closed_loop_stable": stability.stable}
    reasons: dict[str, str] = {}
    loops = (None if pipeline.open_loop or stability is None
             else analyze_experiment(pipeline, stability.stable))
    if loops is not None:
        document = loops.json()
        analysis["loop"] = document
        check_values.update({k: document["margins"][k] for k in REPORTED_MARGINS})
        if not stability.stable:
            reasons.update(dict.fromkeys(REPORTED_MARGINS, UNSTABLE_REASON))
        if loops.sampled.routh is not None:
            flags["routh_stable"] = loops.sampled.routh.stable
        else:
            reasons["routh_stable"] = _NO_ROUTH_REASON
    else:
        if pipeline.open_loop:
            reason = "no feedback loop (open-loop experiment)"
        elif is_periodic(pipeline.controller):
            reason = PERIODIC_NOTE
        elif stability is None:
            reason = no_linear_law_reason(experiment.controller.kind)
        elif pipeline.controller.measures_state:
            reason = STATE_READ_REASON
        else:
            reason = "no SISO loop (MIMO plant)"
        reasons.update(dict.fromkeys((*REPORTED_MARGINS, "routh_stable"), reason))
    if stability is None:
        reasons.update(dict.fromkeys(("closed_loop_stable", "lyapunov_stable"), reason))
    else:
        records, state_flags, state_reasons = state_space_analysis(pipeline, stability.stable)
        analysis.update(records)
        flags.update(state_flags)
        reasons.update(state_reasons)
    checks = evaluate_checks(experiment.checks, check_values, flags, reasons)
    resolved = resolved_experiment(experiment, pipeline.controller)
    return Result(
        name=experiment.name,
        **provenance,
        resolved=resolved,
        timeseries=_timeseries(pipeline, trajectory),
        metrics=check_values,
        analysis=analysis,
        checks=checks,
        plant_table=(("kind", experiment.plant.kind), *pipeline.plant.description),
        controller_table=_controller_rows(pipeline),
        figures=tuple(experiment.report.figures),
        formats=tuple(experiment.report.formats),
        versions=dict(_versions()),
        settling_band=metrics.settling_band,
        output_limits=_limits(pipeline.controller),
        notes=(tuning_notes + (linearization_notes(pipeline) if linear
                               else (no_linear_law_reason(experiment.controller.kind),))
               + metrics.notes),
        loop_analysis=None if loops is None else loops.sampled,
        state_names=pipeline.plant.state_names,
        input_names=() if pipeline.nonlinear is None else pipeline.nonlinear.model.inputs,
        signal_limits=_signal_limits(pipeline),
        solve_log=solve_log,
    )


def diverged_error(error: SimulationDivergedError, pipeline: Pipeline,
                   stability: ClosedLoopStability | None) -> SimulationDivergedError:
    """The divergence as ``run`` reports it: confirmed by the analysis when the sampled
    closed loop is unstable (``error`` itself otherwise, and for a law with no linear
    form, ``stability`` None)."""
    if stability is None or stability.stable:
        return error
    return SimulationDivergedError(
        f"{error}; confirmed by analysis: the sampled closed loop is unstable (largest |z| = "
        f"{stability.spectral_radius:.4g} at the controller period "
        f"{pipeline.controller.sample_time:g} s)", stage=error.stage, t=error.t)


def trajectory_metrics(pipeline: Pipeline, trajectory: Trajectory, stable: bool | None
                       ) -> ResponseMetrics:
    """The step, error and effort metrics of a run's trajectory (``stable``: the sampled
    closed loop's verdict, None for a law with no linear form)."""
    experiment = pipeline.experiment
    return output_metrics(trajectory.t, pipeline.signals.r, trajectory.y, trajectory.u,
                          experiment.reference, experiment.disturbances,
                          closed_loop_stable=stable, y_before_sample=trajectory.y_before_sample)


def apply_tuning(experiment: Experiment) -> tuple[Experiment, tuple[str, ...]]:
    """Replace ``controller.tuning`` by the gains it gives (the source record is kept)."""
    tuning = getattr(experiment.controller, "tuning", None)
    if tuning is None:
        return experiment, ()
    from ctrlrun.tuning.tuner import tuned_gains, with_gains

    gains, notes = tuned_gains(experiment)
    tuned = with_gains(experiment, gains.kp, gains.ki, gains.kd)
    tuned._source = experiment._source
    note = (f"gains tuned by {gains.method} ({gains.controller_type}): {gains.formula}; "
            f"source: {gains.source}")
    return tuned, (note, *notes)


def analyze_experiment(pipeline: Pipeline, stable: bool | None = None) -> ExperimentLoops | None:
    """The sampled and continuous loop analyses of a SISO experiment (None for MIMO).

    None too when the controller reads the plant state (no single loop from y to u).
    An open-loop experiment is analysed as its plant under unity feedback, sampled at
    its sample time. ``stable`` is the sampled loop's verdict, computed when not given.
    """
    plant = pipeline.plant
    controller = pipeline.controller
    if plant.n_inputs != 1 or plant.n_outputs != 1 or controller.measures_state:
        return None
    if pipeline.open_loop:
        controller = proportional_controller(1.0, controller.sample_time)
    if isinstance(controller, GainScheduleController):
        controller = controller.frozen(controller.nominal_value)
    if stable is None:
        stable = closed_loop_stability(plant, controller).stable
    return analyze_loops(plant, controller, stable)


def state_space_analysis(pipeline: Pipeline, stable: bool
                         ) -> tuple[dict[str, Any], dict[str, bool], dict[str, str]]:
    """``analysis.structure``, ``lyapunov`` and ``input_loop``, with their check verdicts.

    Structure and Lyapunov are computed for a plant given in state space (``state_space``,
    the library models with states, every kind to come with named states) or a
    controller measuring the state, and otherwise only when a check asks (then on the
    transfer function's realisation, and the record says so). The input loop is
    reported for a single-input plant under a feedback law whose output loop does not
    already give it (one measuring the state, or reading several outputs) and for every
    state-feedback law, observer or not, whose margins are known at the input.
    ``stable`` is the sampled closed loop's verdict. Returns (records, flags, reasons).
    """
    experiment, plant, controller = pipeline.experiment, pipeline.plant, pipeline.controller
    asked = {check.metric for check in experiment.checks}
    given = getattr(experiment.plant, "model", experiment.plant.kind) not in _REALISED_KINDS
    wanted = given or controller.measures_state
    records: dict[str, Any] = {}
    flags: dict[str, bool] = {}
    reasons: dict[str, str] = {}
    if wanted or asked & {"controllable", "observable"}:
        document = structure_document(plant, realised=not given)
        records["structure"] = document
        flags.update(controllable=document["controllable"], observable=document["observable"])
    if wanted or "lyapunov_stable" in asked:
        document, reason = lyapunov_document(plant, controller, pipeline.open_loop)
        if document is None:
            reasons["lyapunov_stable"] = reason
        else:
            records["lyapunov"] = document
            flags["lyapunov_stable"] = document["positive_definite"]
    # A multi-rate law is periodic: no single loop transfer function to take margins of.
    if (plant.n_inputs == 1 and not pipeline.open_loop and not is_periodic(controller)
            and (controller.measures_state or plant.n_outputs > 1
                 or isinstance(controller, StateFeedbackController))):
        records["input_loop"] = input_loop_json(plant, controller, stable)
        records["input_loop"]["notes"] += list(_predictive_notes(pipeline))
    return records, flags, reasons


def linearization_record(pipeline: Pipeline) -> dict[str, Any] | None:
    """``{x, u, A, B, C, D}`` (+ ``note`` off an equilibrium) of a nonlinear plant's
    linearisation, matrices as lists of rows; None for a linear plant."""
    point = pipeline.plant.operating_point
    if pipeline.nonlinear is None or point is None:
        return None
    plant = pipeline.plant
    record: dict[str, Any] = {"x": point.x.tolist(), "u": point.u.tolist(),
                              **{name: getattr(plant, name).tolist() for name in "ABCD"}}
    note = equilibrium_note(pipeline.nonlinear.model, point.x, point.u)
    if note is not None:
        record["note"] = note
    return record


def linearization_notes(pipeline: Pipeline) -> tuple[str, ...]:
    """What a nonlinear plant's analysis is of: its linearisation, and where."""
    point = pipeline.plant.operating_point
    if pipeline.nonlinear is None or point is None:
        return ()
    model = pipeline.nonlinear.model
    where = operating_point_text(model.states, model.inputs, point.x, point.u)
    notes = [f"analysis of the linearisation at {where}: closed-loop stability, poles and "
             "margins are those of the linearised loop (the nonlinear plant is simulated as "
             "written)"]
    if pipeline.nonlinear.uses_time:
        notes.append("the model depends on t: it is linearised at t = 0")
    note = equilibrium_note(model, point.x, point.u)
    if note is not None:
        notes.append(note)
    return tuple(notes)


def design_point_notes(pipeline: Pipeline) -> tuple[str, ...]:
    """Where a design on a nonlinear plant linearised it (``controller.linearize`` or the
    equilibrium) and whether that point is an equilibrium; () for a linear plant."""
    point = pipeline.plant.operating_point
    if pipeline.nonlinear is None or point is None:
        return ()
    model = pipeline.nonlinear.model
    given = getattr(pipeline.experiment.controller, "linearize", None) is not None
    source = "controller.linearize" if given else "the plant's equilibrium"
    where = operating_point_text(model.states, model.inputs, point.x, point.u)
    verdict = equilibrium_note(model, point.x, point.u) or (
        f"it is an equilibrium (|f(x, u)| <= {EQUILIBRIUM_TOLERANCE:g}·(1 + |x|) there)")
    return (f"designed on the linearisation at {where} ({source}); {verdict}",)


def closed_loop_record(pipeline: Pipeline, stability: ClosedLoopStability) -> dict[str, Any]:
    """``analysis.closed_loop``: the sampled closed loop's verdict and poles."""
    return {
        "model": stability.model,
        "stable": stability.stable,
        "spectral_radius": stability.spectral_radius,
        "poles_z": root_pairs(stability.poles),
        "poles_s_equivalent": root_pairs(stability.continuous_equivalent),
        "method": stability.method,
        **_closed_loop_note(pipeline, stability.note),
    }


def design_records(pipeline: Pipeline) -> dict[str, Any]:
    """``analysis.linearization`` (a nonlinear plant) and ``analysis.design`` (a state
    feedback), where they apply."""
    records: dict[str, Any] = {}
    linearization = linearization_record(pipeline)
    if linearization is not None:
        records["linearization"] = linearization
    if isinstance(pipeline.controller, StateFeedbackController):
        records["design"] = design_record(pipeline.controller, design_point_notes(pipeline))
    if isinstance(pipeline.controller, GainScheduleController):
        records["schedule"] = schedule_record(pipeline)
    if isinstance(pipeline.controller, HinfController):
        records["hinf"] = pipeline.controller.record()
    return records


_PREDICTIVE_LAW_NOTE = ("the predictive controller is analysed by its law without "
                        "constraints (the unconstrained optimum, linear near the operating "
                        "point): the verdict and margins hold while no constraint is active")


def _predictive_notes(pipeline: Pipeline) -> tuple[str, ...]:
    """What the linear analyses of an MPC or NMPC are of (it solves every sample)."""
    return (_PREDICTIVE_LAW_NOTE,) if hasattr(pipeline.controller, "solve_log") else ()


def _closed_loop_note(pipeline: Pipeline, note: str | None) -> dict[str, str]:
    """The closed-loop record's note: what model it is of (a linearisation, a predictive
    controller's unconstrained law), and caveats."""
    parts = [*linearization_notes(pipeline)[:1], *_predictive_notes(pipeline),
             *([note] if note else [])]
    return {"note": "; ".join(parts)} if parts else {}


def _simulation_record(pipeline: Pipeline, trajectory: Trajectory) -> dict[str, Any]:
    sim = pipeline.experiment.simulation
    record: dict[str, Any] = {"backend": trajectory.backend, "dt": sim.dt,
                              "sample_time": pipeline.experiment.sample_time}
    if trajectory.backend_note is not None:
        record["backend_note"] = trajectory.backend_note
    if pipeline.nonlinear is not None:
        record["integrator"] = sim.integrator
        record.update({"substeps": sim.substeps} if sim.integrator == "rk4"
                      else {"rtol": sim.rtol, "atol": sim.atol})
    return record


def resolved_experiment(experiment: Experiment, controller: Controller) -> dict[str, Any]:
    """The experiment as data with every default and derived setting filled in."""
    data = experiment.model_dump(mode="json", exclude_none=True)
    settings = data["controller"]
    settings["sample_time"] = controller.sample_time
    if isinstance(controller, PidController):
        _resolve_pid(settings, controller)
    if isinstance(controller, CascadeController):
        for loop_settings, loop in zip(settings["loops"], controller.loops, strict=True):
            _resolve_pid(loop_settings, loop.pid)
    if isinstance(controller, NmpcController) and controller.integrator_substeps is not None:
        settings["integrator_substeps"] = controller.integrator_substeps
    if isinstance(controller, StateFeedbackController) and controller.design is not None:
        design = controller.design
        gains: dict[str, Any] = {"K": design.K.tolist()}
        if design.observer is not None:
            gains["L"] = design.observer.L.tolist()
        settings["gains"] = gains
    return data


def _resolve_pid(settings: dict[str, Any], controller: PidController) -> None:
    """A PID's settings with its derived gains, filter and tracking time filled in."""
    if settings["form"] == "parallel":
        settings.update(ki=controller.ki, kd=controller.kd)
    derivative = settings["derivative"]
    derivative.pop("filter_coefficient", None)
    derivative["filter_time_constant"] = controller.filter_time_constant
    settings["setpoint_weight"]["c"] = controller.c
    settings["tracking_time_constant"] = controller.tracking_time_constant


def _timeseries(pipeline: Pipeline, trajectory: Trajectory) -> Timeseries:
    signals = pipeline.signals
    columns: dict[str, np.ndarray] = {}
    _add(columns, "r", signals.r)
    _add(columns, "y", trajectory.y)
    _add(columns, "u", trajectory.u)
    for name, row in zip(pipeline.plant.state_names, trajectory.x, strict=True):
        columns[name] = row
    if pipeline.experiment.disturbances:
        _add(columns, "d_in", signals.d_in)
        _add(columns, "d_out", signals.d_out)
    if pipeline.experiment.noise:
        _add(columns, "y_measured", trajectory.y_measured)
    for name, row in zip(pipeline.controller.internal_names, trajectory.internals, strict=True):
        columns[name] = row
    return Timeseries(trajectory.t, columns)


def _add(columns: dict[str, np.ndarray], name: str, rows: np.ndarray) -> None:
    if rows.shape[0] == 1:
        columns[name] = rows[0]
    else:
        for index, row in enumerate(rows):
            columns[f"{name}{index + 1}"] = row


def _controller_rows(pipeline: Pipeline) -> tuple[tuple[str, str], ...]:
    """The report's controller table: kind, period and the controller's own settings."""
    experiment, controller = pipeline.experiment, pipeline.controller
    rows = [("kind", experiment.controller.kind),
            ("sample_time", f"{controller.sample_time:g} s")]
    if isinstance(controller, PidController):
        ti = controller.kp / controller.ki if controller.ki and controller.kp else math.inf
        td = controller.kd / controller.kp if controller.kp else 0.0
        rows += [
            ("kp", f"{controller.kp:.6g}"), ("ki", f"{controller.ki:.6g}"),
            ("kd", f"{controller.kd:.6g}"), ("Ti", f"{ti:.6g} s"), ("Td", f"{td:.6g} s"),
            ("derivative filter Tf", f"{controller.filter_time_constant:.6g} s"),
            ("setpoint weights b, c", f"{controller.b:g}, {controller.c:g}"),
            ("output limits", f"[{controller.output_min:g}, {controller.output_max:g}]"),
            ("anti-windup", experiment.controller.anti_windup),
            ("discretisation", "forward-Euler integral, backward-difference filtered "
                               "derivative, zero-order hold"),
        ]
        if experiment.controller.anti_windup == "back_calculation":
            rows.append(("tracking time Tt", f"{controller.tracking_time_constant:.6g} s"))
    if isinstance(controller, StateFeedbackController):
        rows += design_rows(controller)
    if isinstance(controller, CascadeController):
        rows += controller.rows()
    if isinstance(controller, MpcController):
        rows += _mpc_rows(pipeline, controller)
    if isinstance(controller, NmpcController | ComputedTorqueController | MracController
                  | SlidingModeController | HinfController):
        rows += controller.rows()
    return tuple(rows)


def _mpc_rows(pipeline: Pipeline, controller: MpcController) -> list[tuple[str, str]]:
    """Horizons, weights, constraints and solver of an MPC, as the report's rows.

    Constraints and slack weights in YAML flow form (null: unbounded), as written."""
    experiment = pipeline.experiment
    spec, model = experiment.controller, controller.model
    terminal = spec.terminal_cost if isinstance(spec.terminal_cost, str) else "matrix"
    constraints = spec.constraints.model_dump(exclude_none=True)
    soft = spec.soft.model_dump(exclude_none=True)
    point = pipeline.plant.operating_point
    source = "the plant"
    if pipeline.nonlinear is not None and point is not None:
        states, inputs = pipeline.nonlinear.model.states, pipeline.nonlinear.model.inputs
        where = operating_point_text(states, inputs, point.x, point.u)
        source = f"the plant's linearisation at {where}"
    return [
        ("horizon N", f"{model.horizon} samples ({model.horizon * controller.sample_time:g} s)"),
        ("control horizon", f"{model.control_horizon} samples"),
        ("Q", str(spec.Q)), ("R", str(spec.R)),
        ("terminal cost", f"{terminal} (P = {np.array2string(model.P, precision=4)})"),
        ("constraints", json.dumps(constraints) if constraints else "none"),
        ("soft (slack weights)", json.dumps(soft) if soft else "none (all hard)"),
        ("solver", f"{controller.solver} ({controller.backend} backend)"),
        ("on infeasible", controller.on_infeasible),
        ("offset free", "yes (input-disturbance estimate)" if controller.offset_free else "no"),
        ("prediction model", f"{source} as given (discrete)"
         if sample_time_of(experiment.plant) is not None
         else f"ZOH of {source} at {controller.sample_time:g} s"),
    ]


def _solver_context(controller: Controller) -> dict[str, str]:
    """``solver`` and ``backend`` of a solving controller, where it names them."""
    return {name: getattr(controller, name) for name in ("solver", "backend")
            if isinstance(getattr(controller, name, None), str)}


def _signal_limits(pipeline: Pipeline) -> dict[str, tuple[float | None, float | None]]:
    """Timeseries column -> (min, max) of an MPC's constraints on u, y and the states."""
    controller = pipeline.controller
    plant = pipeline.plant
    limits: dict[str, tuple[float | None, float | None]] = {}
    names = {"u": _column_names("u", plant.n_inputs), "y": _column_names("y", plant.n_outputs),
             "x": list(plant.state_names)}
    if isinstance(controller, NmpcController):
        # Its spec's bounds are absolute already: u for every input, x per state.
        constraints = pipeline.experiment.controller.constraints
        if constraints.u is not None:
            limits.update(dict.fromkeys(names["u"], tuple(constraints.u)))
        if constraints.x is not None:
            n = plant.n_states
            for name, lo, hi in zip(names["x"], constraints.x.min or [None] * n,
                                    constraints.x.max or [None] * n, strict=True):
                limits[name] = (lo, hi)
        return limits
    if not isinstance(controller, MpcController):
        return {}
    eq = {"u": controller.u_eq, "y": controller.y_eq, "x": controller.x_eq}
    for kind, (low, high) in controller.model.bounds.items():
        if kind == "du":
            continue
        for name, lo, hi, shift in zip(names[kind], low, high, eq[kind], strict=True):
            limits[name] = (float(lo + shift) if math.isfinite(lo) else None,
                            float(hi + shift) if math.isfinite(hi) else None)
    return limits


def _column_names(prefix: str, count: int) -> list[str]:
    """Timeseries names of a signal's channels: ``u`` alone, ``u1, u2, …`` for several."""
    return [prefix] if count == 1 else [f"{prefix}{i + 1}" for i in range(count)]


def _limits(controller: Controller) -> tuple[float | None, float | None]:
    if isinstance(controller, CascadeController):
        controller = controller.loops[-1].pid  # the innermost loop drives the plant
    if not isinstance(controller, PidController | StateFeedbackController):
        return (None, None)
    low, high = controller.output_min, controller.output_max
    return (low if math.isfinite(low) else None, high if math.isfinite(high) else None)


def _provenance(experiment: Experiment) -> dict[str, Any]:
    """Result fields saying what ran: source (or derived), content hash, --set overrides."""
    sha256 = experiment_sha256(experiment)
    return {"source": source_label(experiment, sha256), "experiment_sha256": sha256,
            "overrides": overrides_of(experiment)}


@functools.cache
def _versions() -> dict[str, str]:
    versions = {"ctrlrun": __version__, "python": platform.python_version()}
    for package in _VERSIONED:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions
