"""Gain-scheduled PID: the discrete PID of ``pid.py`` with gains interpolated in a variable.

Every parameter of the PID (kp, ki, kd, and the filter and tracking times they imply) is
resolved at each table point as a PID spec would be, then interpolated linearly in the
scheduling variable σ, held at the end values outside the table. Gain changes are
bumpless: before each sample the integrator takes up (kp[k−1] − kp[k])·(b·r − y), so a
change of kp moves u only through the error, as in velocity-form PID (Åström &
Hägglund, *Advanced PID Control*, 2006, sec. 3.5); ki and kd changes enter only through
the next increments of I and D, which are continuous already.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ctrlrun.controllers.pid import PidController, pid_controller
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.nonlinear_model import NonlinearModel
from ctrlrun.sim.ops import NUMPY, Ops
from ctrlrun.spec.gain_schedule import PARAMETER_PREFIX, REFERENCE_VARIABLE
from ctrlrun.spec.gain_schedule import GainSchedule as GainScheduleSpec

__all__ = ["GainScheduleController", "gain_schedule_controller", "interpolate", "schedule_source"]


@dataclass(frozen=True)
class GainScheduleController:
    """A PID per table point ``at`` (ascending) and where σ comes from.

    ``source`` is ``"output"`` (the measurement y), ``"reference"`` (r) or ``"constant"``
    (a plant parameter: σ = ``nominal_value`` throughout). ``nominal_value`` is σ at the
    operating point the linear analysis is of (the frozen law ``frozen(σ)``).
    """

    at: tuple[float, ...]
    pids: tuple[PidController, ...]
    source: str
    nominal_value: float
    sample_time: float

    n_states = 4
    internal_names = ("pid_p", "pid_i", "pid_d", "kp", "ki", "kd")
    traceable = True
    measures_state = False
    parameters = ()

    def frozen(self, value: float) -> PidController:
        """The PID with the gains the table gives at σ = ``value``."""
        return replace(self.pids[0], **self._gains(value, NUMPY))

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """The PID's [I, D, e_d] at rest, then kp at the starting σ (for bumpless steps)."""
        pid = self.frozen(float(self._variable(r_before, y0)))
        return np.concatenate([pid.initial_state(r_before, y0), [pid.kp]])

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """One sample of the PID with the gains at σ, its integrator bumpless."""
        gains = self._gains(self._variable(r, y), ops)
        pid = replace(self.pids[0], **gains)
        kp_before = z[3]
        integral = z[0] + (kp_before - pid.kp) * (pid.b * r[0] - y[0])
        z_pid, u, terms = pid.step(ops.vertcat(integral, z[1], z[2]), r, y, ops)
        return (ops.vertcat(z_pid, pid.kp), u,
                ops.vertcat(terms, pid.kp, pid.ki, pid.kd))

    def feedback_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The frozen law at the nominal σ: the scheduled PID linearised at an equilibrium
        (there the error is zero, so neither the gains' slope nor the bumpless term acts)."""
        return self.frozen(self.nominal_value).feedback_state_space()

    def _variable(self, r: Any, y: Any) -> Any:
        if self.source == "output":
            return y[0]
        if self.source == "reference":
            return r[0]
        return self.nominal_value

    def _gains(self, value: Any, ops: Ops) -> dict[str, Any]:
        """Every PID parameter interpolated at σ = ``value``."""
        return {name: interpolate(self.at, [getattr(p, name) for p in self.pids], value, ops)
                for name in PidController.parameters}


def interpolate(at: tuple[float, ...], values: list[float], x: Any, ops: Ops) -> Any:
    """Piecewise-linear y(x) through (at[i], values[i]), constant beyond the ends.

    Written as y0 + Σ Δy_i·clip((x − at_i)/Δat_i, 0, 1), which traces into CasADi.
    """
    result: Any = values[0]
    for i in range(len(at) - 1):
        if values[i + 1] == values[i]:
            continue
        fraction = ops.fmin(ops.fmax((x - at[i]) / (at[i + 1] - at[i]), 0.0), 1.0)
        result = result + (values[i + 1] - values[i]) * fraction
    return result


def gain_schedule_controller(spec: GainScheduleSpec, sample_time: float, source: str,
                             nominal_value: float) -> GainScheduleController:
    """Resolve each point as a PID spec (filter and tracking defaults) and keep the table."""
    pids = tuple(pid_controller(spec.point_pid(i), sample_time) for i in range(len(spec.points)))
    return GainScheduleController(at=tuple(p.at for p in spec.points), pids=pids, source=source,
                                  nominal_value=nominal_value, sample_time=sample_time)


def schedule_source(spec: GainScheduleSpec, plant: LinearPlant, model: NonlinearModel | None,
                    reference: np.ndarray | None) -> tuple[str, float]:
    """Where σ comes from, and its value at the point the loop is analysed at.

    The output: σ = y, nominally the operating point's output (0 for a linear plant);
    the reference: σ = r, nominally its final value; a parameter: its value, constant.
    """
    if spec.variable == REFERENCE_VARIABLE:
        return "reference", 0.0 if reference is None else float(reference[0, -1])
    if spec.variable.startswith(PARAMETER_PREFIX):
        if model is None:
            raise TypeError("a parameter schedule needs the plant's nonlinear model")
        return "constant", dict(model.params)[spec.variable.removeprefix(PARAMETER_PREFIX)]
    point = plant.operating_point
    return "output", 0.0 if point is None else float(point.y[0])
