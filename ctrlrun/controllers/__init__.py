"""Controller families: each turns a controller spec into a sampled step function.

Every controller offers ``sample_time`` (s), ``n_states``, ``internal_names``,
``traceable`` (its step can be traced into CasADi for the compiled rollout),
``parameters`` (names of float fields the compiled rollout takes as inputs, its gains),
``initial_state(r_before, y0)``, ``step(z, r, y, ops) -> (z_next, u, internals)`` and
``feedback_state_space()``, its linear law from y to u (r = 0) for stability analysis.

A controller with ``measures_state`` reads the plant's state as well: its measurement
is [y; x] (outputs with noise, then the true plant state), and its linear law maps
[y; x] to u, in deviations from its operating point. One with
``reads_reference_derivatives`` (optional, default False) gets the reference rows
[r; ṙ; r̈] (velocity and acceleration feed-forward, exact for ``kind: trajectory``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from ctrlrun.controllers.cascade import cascade_controller, measured_names
from ctrlrun.controllers.computed_torque import ComputedTorqueController, computed_torque_controller
from ctrlrun.controllers.gain_schedule import (
    GainScheduleController,
    gain_schedule_controller,
    schedule_source,
)
from ctrlrun.controllers.hinf import HinfController, hinf_controller
from ctrlrun.controllers.mpc import MpcController, mpc_controller
from ctrlrun.controllers.mrac import MracController, mrac_controller
from ctrlrun.controllers.nmpc import NmpcController, nmpc_controller
from ctrlrun.controllers.open_loop import OpenLoopController
from ctrlrun.controllers.pid import PidController, pid_controller, proportional_controller
from ctrlrun.controllers.sliding_mode import SlidingModeController, sliding_mode_controller
from ctrlrun.controllers.state_feedback import StateFeedbackController, state_feedback_controller
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.nonlinear_model import NonlinearModel
from ctrlrun.sim.ops import Ops
from ctrlrun.spec import controllers as spec
from ctrlrun.spec.cascade import Cascade
from ctrlrun.spec.computed_torque import ComputedTorque
from ctrlrun.spec.families import Controller as ControllerSpec
from ctrlrun.spec.gain_schedule import GainSchedule as GainScheduleSpec
from ctrlrun.spec.hinf import Hinf
from ctrlrun.spec.mrac import Mrac
from ctrlrun.spec.sliding_mode import SlidingMode

__all__ = ["ComputedTorqueController", "Controller", "GainScheduleController",
           "HinfController", "MpcController", "MracController", "NmpcController",
           "OpenLoopController", "PidController", "SlidingModeController",
           "StateFeedbackController", "build_controller", "proportional_controller"]


class Controller(Protocol):
    """The loop contract every controller family keeps."""

    sample_time: float
    n_states: int
    internal_names: tuple[str, ...]
    traceable: bool
    parameters: tuple[str, ...]
    measures_state: bool

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray: ...

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]: ...

    def feedback_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...


def build_controller(controller: ControllerSpec, sample_time: float, plant: LinearPlant,
                     reference: np.ndarray | None = None, *,
                     model: NonlinearModel | None = None,
                     preview: Callable[[np.ndarray], np.ndarray] | None = None,
                     model_steps: int = 1) -> Controller:
    """The numeric controller of a spec for ``plant``, sampled every ``sample_time`` (s).

    State-feedback families are designed here, on ``plant`` (a linearisation when it
    carries an operating point); the design can raise the errors of
    ``state_feedback_design``. ``reference`` is the reference at every controller
    sample (rows = channels), which linear MPC previews over its horizon. Nonlinear MPC
    predicts with ``model`` (the plant's expressions), previews the reference through
    ``preview`` (times -> one row per output) and integrates with ``model_steps`` RK4
    steps per sample unless its spec says otherwise.
    """
    if isinstance(controller, spec.Mpc):
        return mpc_controller(controller, plant, sample_time, reference)
    if isinstance(controller, spec.Nmpc):
        if model is None or preview is None:
            raise TypeError("nmpc needs the plant's nonlinear model and the reference preview")
        return nmpc_controller(controller, model, sample_time, preview, model_steps)
    if isinstance(controller, spec.Pid):
        return pid_controller(controller, sample_time)
    if isinstance(controller, GainScheduleSpec):
        return gain_schedule_controller(controller, sample_time,
                                        *schedule_source(controller, plant, model, reference))
    if isinstance(controller, ComputedTorque):
        if model is None:
            raise TypeError("computed_torque needs the arm's nonlinear model")
        return computed_torque_controller(controller, plant, model, sample_time)
    if isinstance(controller, Mrac):
        return mrac_controller(controller, sample_time, plant)
    if isinstance(controller, SlidingMode):
        return sliding_mode_controller(controller, sample_time)
    if isinstance(controller, Cascade):
        return cascade_controller(controller, measured_names(plant, model))
    if isinstance(controller, spec.Lqr | spec.StateFeedback):
        return state_feedback_controller(controller, plant, sample_time)
    if isinstance(controller, Hinf):
        return hinf_controller(controller, plant, sample_time)
    return OpenLoopController(sample_time, plant.n_inputs, plant.n_outputs)
