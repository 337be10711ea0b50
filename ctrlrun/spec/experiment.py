"""The experiment: the root model of the language."""

from __future__ import annotations

import difflib
import math
import re
from typing import Annotated, Literal

from pydantic import Field, PrivateAttr, field_validator, model_validator

from ctrlrun.spec.base import Finite, Positive, StrictModel, field_error
from ctrlrun.spec.budget import (
    MAX_DELAY_STATES,
    MAX_SHIFTS,
    MAX_STEPS,
    format_bytes,
    memory_limit_bytes,
    run_size,
)
from ctrlrun.spec.cascade import Cascade, check_cascade_measures, measurable_names
from ctrlrun.spec.computed_torque import ComputedTorque, check_computed_torque
from ctrlrun.spec.controllers import (
    Lqr,
    Mpc,
    Nmpc,
    OpenLoop,
    Pid,
    StateFeedback,
    check_mpc_sizes,
    check_nmpc_sizes,
    check_state_feedback_sizes,
)
from ctrlrun.spec.families import Controller
from ctrlrun.spec.gain_schedule import GainSchedule, check_schedule_variable
from ctrlrun.spec.mrac import MRAC_METRICS, Mrac
from ctrlrun.spec.plants import (
    DcMotor,
    FirstOrder,
    Fopdt,
    MassSpringDamper,
    NonlinearLibraryPlant,
    NonlinearPlant,
    Oven,
    Plant,
    SecondOrder,
    StateSpacePlant,
    TransferFunctionPlant,
    ZpkPlant,
    sample_time_of,
)
from ctrlrun.spec.signals import Disturbance, Noise, Reference, Step
from ctrlrun.spec.sliding_mode import SLIDING_MODE_METRICS, SlidingMode
from ctrlrun.spec.sweep import Sweep, check_sweep

__all__ = [
    "CHANNEL_METRIC_PATTERN",
    "CHECK_METRICS",
    "CONTROL_METRICS",
    "FIGURES",
    "MARGIN_METRICS",
    "MPC_KINDS",
    "MPC_METRICS",
    "SCHEDULE_METRICS",
    "STEP_METRICS",
    "Check",
    "Experiment",
    "ReportSettings",
    "Simulation",
]

STEP_METRICS = (
    "rise_time",
    "settling_time",
    "overshoot_percent",
    "undershoot_percent",
    "peak",
    "peak_time",
    "steady_state_value",
    "steady_state_error",
    "iae",
    "ise",
    "itae",
    "max_abs_control",
    "control_energy",
)
MARGIN_METRICS = (
    "gain_margin",
    "gain_margin_db",
    "phase_margin_deg",
    "delay_margin_s",
    "sensitivity_peak",
    "disk_margin",
    "disk_gain_margin_db",
    "disk_phase_margin_deg",
)
#: Verdicts without min/max: the sampled loop's stability, its Routh array, the plant's
#: controllability and observability (PBH), Lyapunov's test on the loop as it runs.
STABILITY_CHECKS = ("closed_loop_stable", "routh_stable", "controllable", "observable",
                    "lyapunov_stable")
#: Metrics of controllers that solve an optimisation every sample (``mpc``, ``nmpc``).
MPC_METRICS = ("solve_time_median_ms", "solve_time_p95_ms", "solve_time_max_ms",
               "infeasible_steps")
MPC_KINDS = ("mpc", "nmpc")
# The worst frozen-point margins of a gain schedule (its table of sampled loops).
SCHEDULE_METRICS = ("schedule_min_gain_margin_db", "schedule_min_phase_margin_deg")
#: |r − y| over the whole run (RMS and largest), with a ``kind: trajectory`` reference.
TRACKING_METRICS = ("tracking_error_rms", "tracking_error_max")
#: Metrics only one controller kind has (MPC's above, the adaptive and switching laws', a
#: gain schedule's frozen-point margins).
_KIND_METRICS = {**dict.fromkeys(MRAC_METRICS, "mrac"),
                 **dict.fromkeys(SLIDING_MODE_METRICS, "sliding_mode"),
                 **dict.fromkeys(SCHEDULE_METRICS, "gain_schedule")}
CHECK_METRICS = (STEP_METRICS + MARGIN_METRICS + STABILITY_CHECKS + MPC_METRICS
                 + TRACKING_METRICS + tuple(_KIND_METRICS))
# Metrics of the control signal; the other step metrics belong to an output.
CONTROL_METRICS = ("max_abs_control", "control_energy")
_OUTPUT_METRICS = (*(m for m in STEP_METRICS if m not in CONTROL_METRICS), *TRACKING_METRICS)
#: With several outputs (inputs) the step metrics are per channel: y2.rise_time, u1.control_energy.
CHANNEL_METRIC_PATTERN = (rf"^(y[1-9][0-9]*\.({'|'.join(_OUTPUT_METRICS)})"
                          rf"|u[1-9][0-9]*\.({'|'.join(CONTROL_METRICS)}))$")
FIGURES = ("response", "control", "error", "pid_terms", "states", "estimation_error",
           "bode", "nyquist", "root_locus", "pole_zero", "closed_loop_step", "mpc_predictions",
           "solve_times", "parameter_convergence", "model_following", "lyapunov_function",
           "sliding_surface", "cascade_loops", "sensitivity_weights")


class Simulation(StrictModel):
    """Run ``duration`` (s) on a fixed grid of step ``dt`` (s).

    A linear plant is sampled exactly (zero-order hold). A nonlinear plant is
    integrated over each ``dt`` with the input held: ``integrator: rk4`` takes
    ``substeps`` classical Runge-Kutta steps (default 1, step dt), and is traced into the
    compiled rollout; ``cvodes`` (SUNDIALS, BDF, for stiff plants) integrates to ``rtol``
    and ``atol``, restarted at every dt, in the Python loop.

    ``backend`` says what evaluates the compiled (traced) rollout: ``vm``, CasADi's virtual
    machine, or ``c``, the rollout generated as C and built once by the system C compiler
    (``$CC``, else cc/gcc/clang), cached on disk by content hash. Without a working
    compiler ``c`` runs the virtual machine and the result says so; both give the same
    numbers. Loops run in Python (a solver every sample, cvodes) ignore it.
    """

    duration: Positive
    dt: Positive = 0.001
    divergence_limit: Positive = Field(
        1e9, description="a state or output beyond this magnitude stops the run as diverged"
    )
    integrator: Literal["rk4", "cvodes"] = "rk4"
    substeps: Annotated[int, Field(ge=1, le=1000)] = 1
    rtol: Positive = 1e-8
    atol: Positive = 1e-10
    backend: Literal["vm", "c"] = Field(
        "vm", description="what evaluates the compiled rollout: vm (CasADi's virtual machine) "
        "or c (compiled by the system C compiler, cached; vm where none works)")

    @model_validator(mode="after")
    def _dt_fits(self) -> Simulation:
        if self.dt > self.duration:
            raise field_error("dt", f"expected dt <= duration ({self.duration}), got {self.dt}")
        return self


class Check(StrictModel):
    """A declared requirement: ``metric`` within [min, max], or a stability check."""

    metric: str = Field(json_schema_extra={"anyOf": [{"enum": list(CHECK_METRICS)},
                                                     {"pattern": CHANNEL_METRIC_PATTERN}]})
    min: Finite | None = None
    max: Finite | None = None

    @field_validator("metric")
    @classmethod
    def _known(cls, metric: str) -> str:
        if metric in CHECK_METRICS or re.match(CHANNEL_METRIC_PATTERN, metric):
            return metric
        close = difflib.get_close_matches(metric, CHECK_METRICS, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"expected one of {', '.join(CHECK_METRICS)} (per channel with "
                         f"several outputs or inputs: y<k>.<metric>, u<k>.<metric>), got "
                         f"string {metric!r}{hint}")

    @model_validator(mode="after")
    def _limits(self) -> Check:
        if self.metric in STABILITY_CHECKS:
            if self.min is not None or self.max is not None:
                raise field_error("metric", f"expected no min/max for {self.metric}, got a limit")
        elif self.min is None and self.max is None:
            raise field_error("metric", f"expected min and/or max for {self.metric}, got neither")
        elif self.min is not None and self.max is not None and self.min > self.max:
            raise field_error("min", f"expected min <= max ({self.max}), got {self.min}")
        return self


class ReportSettings(StrictModel):
    """Which figures to draw, in which file formats; with a sweep, which variants report."""

    figures: list[Literal[FIGURES]] = ["response", "control"]  # type: ignore[valid-type]
    formats: list[Literal["png", "svg"]] = Field(["png"], min_length=1)
    variants: Literal["failed", "all", "none"] | None = Field(
        None, description="with sweep: which variants also get their own report folder "
        "(default failed: those whose check failed)")


def _check_channel(metric: str, n_inputs: int, n_outputs: int, path: str) -> None:
    """A per-channel metric needs several channels of its kind, and one that exists."""
    signal, _, name = metric.partition(".")
    size = {"y": n_outputs, "u": n_inputs}.get(signal[:1], 0) if name else 0
    if not name:
        if metric in _OUTPUT_METRICS and n_outputs > 1:
            raise field_error(path, f"expected a per-output name (y1.{metric} … "
                                    f"y{n_outputs}.{metric}), got {metric!r}")
        if metric in CONTROL_METRICS and n_inputs > 1:
            raise field_error(path, f"expected a per-input name (u1.{metric} … "
                                    f"u{n_inputs}.{metric}), got {metric!r}")
        return
    kind = "output" if signal[0] == "y" else "input"
    if size == 1:
        raise field_error(path, f"expected {name} (the plant has one {kind}), got {metric!r}")
    if int(signal[1:]) > size:
        raise field_error(path, f"expected a channel from 1 to {size} ({signal[0]}1 … "
                                f"{signal[0]}{size}), got {metric!r}")


def _io_size(plant: object) -> tuple[int, int]:
    """(inputs, outputs) of a plant spec; tf, zpk and the linear library are SISO."""
    if isinstance(plant, StateSpacePlant):
        return len(plant.B[0]), len(plant.C)
    if isinstance(plant, NonlinearPlant):
        return len(plant.inputs), len(plant.outputs or plant.states)
    if isinstance(plant, NonlinearLibraryPlant):
        return len(plant.inputs), len(plant.outputs)
    return 1, 1


_LIBRARY_ORDER = {FirstOrder: 1, SecondOrder: 2, Fopdt: 1, MassSpringDamper: 2, Oven: 1}


def _order(plant: object) -> int | None:
    """Number of plant states; None for a kind whose size is not known here."""
    if isinstance(plant, TransferFunctionPlant):
        den = plant.den
        return len(den) - 1 - next((i for i, c in enumerate(den[:-1]) if c != 0), len(den) - 1)
    if isinstance(plant, StateSpacePlant):
        return len(plant.A)
    if isinstance(plant, ZpkPlant):
        return len(plant.poles)
    if isinstance(plant, NonlinearPlant | NonlinearLibraryPlant):
        return len(plant.states)
    if isinstance(plant, DcMotor):
        return 2 if plant.params.L is None else 3
    return _LIBRARY_ORDER.get(type(plant))


def _feedthrough_field(plant: object) -> str | None:
    """The field giving a plant's direct feedthrough D ≠ 0, None when strictly proper."""
    if isinstance(plant, StateSpacePlant):
        return "plant.D" if plant.D is not None and any(any(row) for row in plant.D) else None
    if isinstance(plant, TransferFunctionPlant):
        degree = _order(plant)
        num = plant.num
        num_degree = len(num) - 1 - next((i for i, c in enumerate(num[:-1]) if c != 0),
                                         len(num) - 1)
        return "plant.num" if num_degree == degree else None
    if isinstance(plant, ZpkPlant):
        return "plant.zeros" if len(plant.zeros) == len(plant.poles) else None
    if isinstance(plant, NonlinearPlant):
        reading = plant.outputs_reading_inputs()
        return f"plant.outputs.{reading[0]}" if reading else None
    return None


def _delay(plant: object) -> tuple[str, float]:
    """(field, seconds) of the plant's dead time."""
    if isinstance(plant, Fopdt):
        return "plant.params.L", plant.params.L
    return "plant.delay", float(getattr(plant, "delay", 0.0))


class Experiment(StrictModel):
    """One control experiment: plant, controller, signals, checks, report."""

    version: Literal[1]
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=100)]
    description: str = ""
    plant: Plant
    controller: Controller
    reference: list[Reference] = [Step(kind="step")]
    disturbances: list[Disturbance] = []
    noise: list[Noise] = []
    simulation: Simulation
    checks: list[Check] = []
    report: ReportSettings = ReportSettings()
    sweep: Sweep | None = None
    _source: object = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _consistent(self) -> Experiment:
        self._run_at_plant_sample_time()
        dt = self.simulation.dt
        sample_time = self.controller.sample_time
        if sample_time is not None:
            ratio = sample_time / dt
            if round(ratio) < 1 or not math.isclose(ratio, round(ratio), rel_tol=1e-9):
                raise field_error(
                    "controller.sample_time",
                    f"expected a whole multiple of simulation.dt ({dt:g}), got {sample_time:g}",
                )
        n_inputs, n_outputs = _io_size(self.plant)
        reference_size = n_inputs if isinstance(self.controller, OpenLoop) else n_outputs
        groups = [("reference", self.reference, lambda s: reference_size),
                  ("disturbances", self.disturbances,
                   lambda d: n_inputs if d.enters == "input" else n_outputs),
                  ("noise", self.noise, lambda n: n_outputs)]
        for name, signals, size in groups:
            for index, signal in enumerate(signals):
                if signal.channel > size(signal):
                    raise field_error(f"{name}.{index}.channel",
                                      f"expected a channel from 1 to {size(signal)}, got "
                                      f"{signal.channel}")
        for index, check in enumerate(self.checks):
            _check_channel(check.metric, n_inputs, n_outputs, f"checks.{index}.metric")
            if check.metric in MPC_METRICS and self.controller.kind not in MPC_KINDS:
                raise field_error(f"checks.{index}.metric", f"expected a controller that "
                                  f"solves every sample ({' or '.join(MPC_KINDS)}) for "
                                  f"{check.metric}, got kind {self.controller.kind}")
            owner = _KIND_METRICS.get(check.metric, self.controller.kind)
            if owner != self.controller.kind:
                raise field_error(f"checks.{index}.metric", f"expected controller kind {owner} "
                                  f"for {check.metric}, got kind {self.controller.kind}")
        siso_kinds = (Pid, Cascade, GainSchedule, Mrac, SlidingMode)
        if isinstance(self.controller, siso_kinds) and (n_inputs, n_outputs) != (1, 1):
            raise field_error(
                "controller.kind",
                f"expected a single-input single-output plant for {self.controller.kind}, got "
                f"{n_inputs} inputs and {n_outputs} outputs",
            )
        if isinstance(self.controller, SlidingMode):
            self._check_sliding_mode_plant()
        if isinstance(self.controller, Nmpc):
            self._check_nmpc()
        if isinstance(self.controller, GainSchedule):
            check_schedule_variable(self.controller.variable, self.plant)
        if isinstance(self.controller, ComputedTorque):
            check_computed_torque(self.plant)
        if isinstance(self.controller, Cascade):
            names = measurable_names(self.plant, _order(self.plant))
            check_cascade_measures(self.controller, names)
        if not isinstance(self.plant, NonlinearPlant | NonlinearLibraryPlant):
            self._check_linear_simulation()
        if isinstance(self.controller, Lqr | StateFeedback | Mpc):
            self._check_state_feedback(n_inputs, n_outputs)
        self._check_size(n_inputs, n_outputs)
        check_sweep(self)
        return self

    def _run_at_plant_sample_time(self) -> None:
        """A discrete plant is simulated and controlled at its own sample time.

        simulation.dt and controller.sample_time must equal plant.dt; simulation.dt
        defaults to it when not written (the model is frozen: set once, here).
        """
        plant_dt = sample_time_of(self.plant)
        if plant_dt is None:
            return
        sim = self.simulation
        if "dt" in sim.model_fields_set:
            if not math.isclose(sim.dt, plant_dt, rel_tol=1e-9):
                raise field_error("simulation.dt", f"expected the discrete plant's sample time "
                                  f"plant.dt ({plant_dt:g} s) or no simulation.dt, got {sim.dt:g}")
        elif plant_dt > sim.duration:
            raise field_error("plant.dt", f"expected a sample time <= simulation.duration "
                              f"({sim.duration:g} s), got {plant_dt:g}")
        else:
            object.__setattr__(self, "simulation", sim.model_copy(update={"dt": plant_dt}))
        sample_time = self.controller.sample_time
        if sample_time is not None and not math.isclose(sample_time, plant_dt, rel_tol=1e-9):
            raise field_error("controller.sample_time", f"expected the discrete plant's sample "
                              f"time plant.dt ({plant_dt:g} s), got {sample_time:g}")
        self._design_in_z()

    def _design_in_z(self) -> None:
        """A state feedback on a discrete plant is designed in z: ``design`` defaults to
        discrete there, and ``continuous`` (lqr or poles in s on a model that has no s) is
        refused."""
        controller = self.controller
        if not isinstance(controller, Lqr | StateFeedback) or controller.design == "discrete":
            return
        if "design" in controller.model_fields_set:
            raise field_error("controller.design", "expected design: discrete on a discrete "
                              "plant (plant.dt: its A and B are already in z, so the gains are "
                              "dlqr's or z-plane poles), got continuous")
        object.__setattr__(self, "controller", controller.model_copy(update={"design": "discrete"}))

    def _check_linear_simulation(self) -> None:
        """A linear plant is sampled exactly: an integrator choice would be ignored."""
        sim = self.simulation
        if sim.integrator != "rk4" or sim.substeps != 1:
            field = "integrator" if sim.integrator != "rk4" else "substeps"
            raise field_error(f"simulation.{field}", f"expected the defaults (integrator rk4, "
                              f"substeps 1) for a linear plant, sampled exactly, got "
                              f"{getattr(sim, field)!r}; the integrator is for kind: nonlinear")

    def _check_state_feedback(self, n_inputs: int, n_outputs: int) -> None:
        """Gains, weights, poles and observer sizes (an MPC's weights and constraints)
        against the plant's state count; no dead time, no feedthrough (their models
        assume x[k+1] = A x + B u, y = C x)."""
        delay_field, delay = _delay(self.plant)
        if delay > 0:
            assumes = ("its prediction model assumes" if self.controller.kind == "mpc"
                       else "its design and observer assume")
            raise field_error(delay_field, f"expected no dead time with "
                              f"{self.controller.kind} ({assumes} none), got {delay:g} s")
        feedthrough = _feedthrough_field(self.plant)
        if feedthrough is not None:
            raise field_error(feedthrough, f"expected a strictly proper plant (D = 0) for "
                              f"{self.controller.kind}: its observer and integral action "
                              f"assume y = C x, got a direct feedthrough")
        self._check_linearize_point()
        n_states = _order(self.plant)
        if n_states is None:
            return
        if isinstance(self.controller, Mpc):
            check_mpc_sizes(self.controller, n_states, n_inputs, n_outputs)
        else:
            check_state_feedback_sizes(self.controller, n_states, n_inputs, n_outputs)

    def _check_linearize_point(self) -> None:
        """``controller.linearize`` only on a nonlinear plant, maps naming its states and
        inputs (lengths are checked with the other sizes)."""
        point = getattr(self.controller, "linearize", None)
        if point is None:
            return
        plant = self.plant
        if not isinstance(plant, NonlinearPlant | NonlinearLibraryPlant):
            kind = getattr(plant, "model", plant.kind)
            raise field_error("controller.linearize", f"expected linearize only on a nonlinear "
                              f"plant (kind: nonlinear or a nonlinear library model), got a "
                              f"linear plant ({kind}): it is its own linearisation")
        for group, names in (("x", tuple(plant.states)), ("u", tuple(plant.inputs))):
            values = getattr(point, group)
            for name in values if isinstance(values, dict) else ():
                if name not in names:
                    close = difflib.get_close_matches(name, names, n=1)
                    hint = f" (did you mean {close[0]!r}?)" if close else ""
                    what = "a state" if group == "x" else "an input"
                    raise field_error(f"controller.linearize.{group}.{name}",
                                      f"expected {what} name ({', '.join(names)}), got "
                                      f"{name!r}{hint}")


    def _check_sliding_mode_plant(self) -> None:
        """The law reads x and ẋ as the plant's first two states: the plant must name its
        states (nonlinear or state space), at least two."""
        plant = self.plant
        if not isinstance(plant, NonlinearPlant | NonlinearLibraryPlant | StateSpacePlant):
            raise field_error("controller.kind", f"expected a plant with named states x, x_dot "
                              f"first (kind nonlinear or state_space) for sliding_mode, got "
                              f"{getattr(plant, 'model', plant.kind)}")
        if _order(plant) < 2:
            raise field_error("controller.kind", f"expected a plant with states x, x_dot first "
                              f"(second order or more) for sliding_mode, got {_order(plant)} "
                              f"state")

    def _check_nmpc(self) -> None:
        """NMPC predicts with the plant's expressions: the plant must have them."""
        if not isinstance(self.plant, NonlinearPlant | NonlinearLibraryPlant):
            raise field_error("controller.kind", f"expected a nonlinear plant (kind: nonlinear "
                              f"or a nonlinear library model) for nmpc, whose model is the "
                              f"plant's expressions, got {self.plant.kind}; use kind: mpc for "
                              f"a linear plant")
        check_nmpc_sizes(self.controller, len(self.plant.states), len(self.plant.inputs))
        outputs = getattr(self.plant, "outputs", None)
        if not isinstance(outputs, dict):
            return                       # library models: every output is a state
        texts = list(outputs.items())
        for index, signal in enumerate(self.reference):
            name, text = texts[signal.channel - 1]
            if text.strip() not in self.plant.states:
                raise field_error(f"reference.{index}.channel", f"expected a reference on an "
                                  f"output that is a state (nmpc tracks it through that "
                                  f"state's target), got output {name} = {text!r}")

    def _check_size(self, n_inputs: int, n_outputs: int) -> None:
        """Refuse, before anything is allocated, a run past the documented limits.

        The dead time is counted at simulation.dt, where the engine holds it; the
        stability analysis at the controller's period holds no more. A discrete plant
        runs at its own dt: the advice and the location name plant.dt.
        """
        sim = self.simulation
        discrete = sample_time_of(self.plant) is not None
        step = "plant.dt" if discrete else "simulation.dt"
        advice = "plant.dt" if discrete else "dt"
        delay_field, delay = _delay(self.plant)
        order = _order(self.plant)
        controller_states = 3 if isinstance(self.controller, Pid | GainSchedule) else 0
        if isinstance(self.controller, Lqr | StateFeedback):
            controller_states = order or 3  # the estimates x̂
        if isinstance(self.controller, Mpc):
            controller_states = 1 + 2 * n_inputs + (order or 3)
        size = run_size(sim.duration, sim.dt, delay, 3 if order is None else order, n_inputs,
                        n_outputs, controller_states)
        memory = format_bytes(size.memory_bytes)
        if size.delay_states > MAX_DELAY_STATES:
            raise field_error(delay_field, f"expected at most {MAX_DELAY_STATES} dead-time "
                              f"states (delay / {step}), got {size.delay_states} (about "
                              f"{memory}); shorten the delay or increase {step}")
        if size.steps > MAX_STEPS:
            raise field_error(step, f"expected at most {MAX_STEPS} steps (duration / dt), got "
                              f"{size.steps} (about {memory}); increase {advice} or shorten "
                              f"duration")
        shifts = size.steps * size.delay_states
        if shifts > MAX_SHIFTS:
            raise field_error(delay_field, f"expected at most {MAX_SHIFTS} dead-time state "
                              f"updates (steps × delay / dt), got {shifts} ({size.steps} steps × "
                              f"{size.delay_states} states); shorten the delay or the duration, "
                              f"or increase {step}")
        limit = memory_limit_bytes()
        if size.memory_bytes > limit:
            raise field_error(step, f"expected a run within half this machine's "
                              f"memory ({format_bytes(limit)}), got an estimated {memory} "
                              f"({size.steps} steps × {size.signals} signals); increase "
                              f"{advice} or shorten duration")

    @property
    def sample_time(self) -> float:
        """The controller's sample time (s); simulation.dt where not given."""
        return self.controller.sample_time or self.simulation.dt


