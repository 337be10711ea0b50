"""Cascaded multi-rate PID: PidControllers in series, each at its own sample time.

Loops run from the outermost in: loop i's output is loop i+1's reference, the last
drives the plant. The controller steps at the fastest loop's period h; a loop of period
n·h computes at every n-th tick (a countdown in the controller state, selected with
``ops.if_else`` so the step stays traceable) and holds its output and its PID state in
between, so each PID is discretised at, and runs at, its own period. A loop measures
one entry of [y; x] (plant outputs, then the plant state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ctrlrun.controllers.pid import PidController, pid_controller
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.nonlinear_model import NonlinearModel
from ctrlrun.sim.ops import NUMPY, Ops
from ctrlrun.spec.cascade import Cascade as CascadeSpec

__all__ = ["CascadeController", "CascadeLoop", "cascade_controller", "measured_names"]

Law = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
# PID state entries per loop: [I, D, e_d] (pid.py).
_PID_STATES = PidController.n_states


@dataclass(frozen=True)
class CascadeLoop:
    """One loop: its PID (at its own period), the index of [y; x] it measures (named
    ``signal``) and its period in ticks of the fastest loop."""

    name: str
    measure: int
    every: int
    pid: PidController
    signal: str = ""


@dataclass(frozen=True)
class CascadeController:
    """Loops from the outermost in; ``sample_time`` (s) is the fastest loop's period.

    State: every loop's [I, D, e_d], then every loop's held output, then every loop's
    tick countdown (0 = the loop computes at this tick).
    """

    loops: tuple[CascadeLoop, ...]
    sample_time: float
    n_measured: int

    traceable = True
    measures_state = True
    parameters: tuple[str, ...] = ()

    @property
    def n_states(self) -> int:
        return (_PID_STATES + 2) * len(self.loops)

    @property
    def internal_names(self) -> tuple[str, ...]:
        return tuple(f"{loop.name}_{part}" for loop in self.loops for part in ("ref", "y", "u"))

    @property
    def period_ticks(self) -> int:
        """Ticks after which the multi-rate pattern repeats (lcm of the loops' ``every``)."""
        return math.lcm(*(loop.every for loop in self.loops))

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """PIDs at rest on the measurement at t = 0; held outputs 0; every loop due."""
        parts, reference = [], float(r_before[0])
        for loop in self.loops:
            parts.append(loop.pid.initial_state(np.array([reference]),
                                                np.array([y0[loop.measure]])))
            reference = 0.0
        n = len(self.loops)
        return np.concatenate([*parts, np.zeros(2 * n)])

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """One tick: (next state, u of the innermost loop, [ref, y, u] of every loop)."""
        n, width = len(self.loops), _PID_STATES
        reference = r[0]
        pid_next, held_next, ticks_next, internals = [], [], [], []
        for i, loop in enumerate(self.loops):
            zi, measured = z[width * i: width * (i + 1)], y[loop.measure]
            held, tick = z[width * n + i], z[(width + 1) * n + i]
            zi_new, u_new, _ = loop.pid.step(zi, ops.vertcat(reference), ops.vertcat(measured),
                                             ops)
            u = u_new[0]
            if loop.every > 1:
                due = tick < 0.5
                u = ops.if_else(due, u, held)
                zi_new = ops.vertcat(*(ops.if_else(due, zi_new[k], zi[k]) for k in range(width)))
                ticks_next.append(ops.if_else(tick > loop.every - 1.5, 0.0, tick + 1.0))
            else:
                ticks_next.append(0.0 * tick)
            pid_next.append(zi_new)
            held_next.append(u)
            internals += [reference, measured, u]
            reference = u
        return (ops.vertcat(*pid_next, *held_next, *ticks_next), ops.vertcat(reference),
                ops.vertcat(*internals))

    def phase_laws(self, reference: bool = False) -> list[Law]:
        """The linear law (saturation ignored, r = 0) at each tick of one period.

        Law k maps [y; x] to u and the state without the countdowns, ζ = [PID states;
        held outputs], at tick k mod ``period_ticks``: ζ⁺ = A ζ + B m, u = C ζ + D m.
        With ``reference`` the input is [m; r] (B and D get r's column last).
        Evaluated from ``step`` itself at unit vectors: the unsaturated step is linear.
        """
        unbounded = replace(self, loops=tuple(
            replace(loop, pid=replace(loop.pid, output_min=-math.inf, output_max=math.inf))
            for loop in self.loops))
        n = len(self.loops)
        kept = (_PID_STATES + 1) * n
        laws = []
        for k in range(self.period_ticks):
            ticks = np.array([k % loop.every for loop in self.loops], dtype=float)

            def evaluate(zeta: np.ndarray, m: np.ndarray, r: float = 0.0,
                         ticks: np.ndarray = ticks) -> np.ndarray:
                z_next, u, _ = unbounded.step(np.concatenate([zeta, ticks]), np.array([r]), m,
                                              NUMPY)
                return np.concatenate([np.asarray(z_next, float)[:kept], np.asarray(u, float)])

            nm = self.n_measured
            columns = [evaluate(e, np.zeros(nm)) for e in np.eye(kept)]
            inputs = [evaluate(np.zeros(kept), e) for e in np.eye(nm)]
            if reference:
                inputs.append(evaluate(np.zeros(kept), np.zeros(nm), 1.0))
            state = np.array(columns).T.reshape(kept + 1, kept)
            measured = np.array(inputs).T.reshape(kept + 1, len(inputs))
            laws.append((state[:kept], measured[:kept], state[kept:], measured[kept:]))
        # A state no phase moves (the integrator of a loop without ki) is never excited:
        # dropped, as pid.py drops it (it would count as a pole at z = 1).
        unit = np.eye(kept)
        keep = [j for j in range(kept) if not all(
            np.array_equal(A[j], unit[j]) and not B[j].any() for A, B, _, _ in laws)]
        return [(A[np.ix_(keep, keep)], B[keep], C[:, keep], D) for A, B, C, D in laws]

    def feedback_state_space(self) -> Law:
        """(A, B, C, D) from [y; x] to u with r = 0, saturation ignored: the exact law
        when every loop runs at one rate.

        Besides the states ``phase_laws`` drops, the held outputs (nobody reads them at
        one rate) are dropped.

        Raises
        ------
        TypeError
            The loops run at several rates: the law is periodic, not time-invariant
            (``phase_laws`` gives it tick by tick).
        """
        if self.period_ticks > 1:
            raise TypeError("a multi-rate cascade has a periodic law, not a time-invariant "
                            "one: see phase_laws")
        (A, B, C, D), = self.phase_laws()
        read = [bool(np.delete(A[:, j], j).any() or C[:, j].any()) for j in range(A.shape[0])]
        keep = [j for j, used in enumerate(read) if used]
        return A[np.ix_(keep, keep)], B[keep], C[:, keep], D


    def rows(self) -> list[tuple[str, str]]:
        """The report's controller rows: one per loop, outermost first."""
        rows = [("loops", "outermost first; each output is the next loop's reference")]
        for loop in self.loops:
            pid = loop.pid
            rows.append((f"{loop.name} loop", (
                f"measures {loop.signal or f'[y; x][{loop.measure}]'}, every {pid.sample_time:g} s "
                f"({1 / pid.sample_time:g} Hz, {loop.every} tick(s)); kp {pid.kp:.6g}, ki "
                f"{pid.ki:.6g}, kd {pid.kd:.6g}, Tf {pid.filter_time_constant:.6g} s; output "
                f"limits [{pid.output_min:g}, {pid.output_max:g}], {pid.anti_windup}")))
        rows.append(("discretisation", "each PID at its own period (forward-Euler integral, "
                     "backward-difference filtered derivative); outer outputs held between "
                     "their samples"))
        return rows


def cascade_controller(spec: CascadeSpec, measurable: tuple[str, ...]) -> CascadeController:
    """The numeric cascade of a spec; ``measurable`` names the entries of [y; x]."""
    fastest = spec.sample_time
    loops = tuple(
        CascadeLoop(name=loop.name, measure=measurable.index(loop.measure),
                    every=round(loop.sample_time / fastest),
                    pid=pid_controller(loop, loop.sample_time), signal=loop.measure)
        for loop in spec.loops)
    return CascadeController(loops=loops, sample_time=fastest, n_measured=len(measurable))


def measured_names(plant: LinearPlant, model: NonlinearModel | None) -> tuple[str, ...]:
    """Names of [y; x] as ``spec.cascade.measurable_names`` gives them: a nonlinear
    model's output names (a linear plant's ``y``, ``y1``, …), then the state names."""
    if model is not None:
        outputs = tuple(name for name, _ in model.outputs)
    elif plant.n_outputs == 1:
        outputs = ("y",)
    else:
        outputs = tuple(f"y{i + 1}" for i in range(plant.n_outputs))
    return (*outputs, *plant.state_names)
