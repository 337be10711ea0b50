"""The loop broken at the plant input: the margins a state-feedback law is known by.

Cut the wire into a single-input plant, inject u_in, and read what the controller sends
back: L(z) = −C_ctrl(z)·P_meas(z), with P_meas the sampled plant from u to what the
controller measures ([y; x] when it measures the state, y otherwise; y is read just
before each sample, as the engine does) and C_ctrl the controller's linear law from that
measurement to u (saturation ignored). The plant is sampled exactly with a zero-order
hold at the controller period, its whole-sample dead time kept as the exact factor
z^{−N}. For a SISO plant and a law reading y only this is the output loop C(z)·G(z)
again (scalars commute). The continuous textbook loop of a state-feedback design is
L(s) = K(sI − A)^{−1}B (``continuous_input_loop``), where an LQR keeps PM ≥ 60° and an
infinite upward gain margin (Kalman's return-difference inequality |1 + L| ≥ 1;
Anderson & Moore, *Optimal Control*, sec. 5.4; Safonov & Athans 1977).

The margins are the project's (``frequency.margins``); the gain margin is given both
ways, as the factors by which the loop gain may rise (upward) or fall (downward) before
the loop goes unstable.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ctrlrun.analysis.disk_margins import DiskMargins, disk_margins
from ctrlrun.analysis.frequency import Loop, Margins, margins
from ctrlrun.analysis.sampled_loop import minimal_plant
from ctrlrun.controllers import Controller
from ctrlrun.controllers.state_feedback_design import StateFeedbackDesign
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import LinearPlant, bare_plant
from ctrlrun.plants.memo import per_plant

__all__ = [
    "CONTINUOUS_INPUT_LOOP_DESCRIPTION",
    "FULL_STATE_INPUT_LOOP_DESCRIPTION",
    "INPUT_LOOP_DESCRIPTION",
    "continuous_design_json",
    "continuous_input_loop",
    "gain_margins_both_ways",
    "input_loop",
    "input_loop_json",
    "input_loop_margins",
]

INPUT_LOOP_DESCRIPTION = (
    "loop broken at the plant input, L(z) = −C_ctrl(z)·P_meas(z) at the controller period: "
    "plant sampled exactly (zero-order hold, dead time z^(−N)) from u to the measurement, "
    "controller's linear law, saturation ignored"
)
CONTINUOUS_INPUT_LOOP_DESCRIPTION = (
    "continuous textbook loop broken at the plant input, L(s) = K(sI − A)^(−1)B of the "
    "continuous design, sampling not modelled"
)
FULL_STATE_INPUT_LOOP_DESCRIPTION = (
    "continuous textbook loop of the same K with the state measured (no observer), "
    "L(s) = K(sI − A)^(−1)B, sampling not modelled: the margins the observer erodes"
)
_REPORTED = ("gain_margin", "gain_margin_db", "gain_margin_upward", "gain_margin_downward",
             "phase_margin_deg", "gain_crossover_rad_s", "phase_crossover_rad_s",
             "delay_margin_s", "sensitivity_peak", "disk_margin", "disk_gain_margin_db",
             "disk_phase_margin_deg", "disk_margin_rad_s")


def input_loop(plant: LinearPlant, controller: Controller) -> Loop:
    """L(z) of a single-input ``plant`` and ``controller``, broken at the plant input.

    Raises
    ------
    ValueError
        When the plant has more than one input (the loop is then a matrix).
    """
    if plant.n_inputs != 1:
        raise ValueError(f"expected a single-input plant, got {plant.n_inputs} inputs")
    h = controller.sample_time
    sampled = discretize(plant if controller.measures_state else minimal_plant(plant), h)
    # The whole-sample dead time stays out of the matrices: the exact factor z^{−N}.
    Ap, Bp, Cp = dataclasses.replace(sampled, delay_steps=0).augmented()
    if controller.measures_state:
        Cp = np.vstack([Cp, np.eye(sampled.n_states, Ap.shape[0])])
    Ac, Bc, Cc, Dc = controller.feedback_state_space()
    A = np.block([[Ap, np.zeros((Ap.shape[0], Ac.shape[0]))], [Bc @ Cp, Ac]])
    B = np.vstack([Bp, np.zeros((Ac.shape[0], 1))])
    C = np.hstack([Dc @ Cp, Cc])
    num, den = _negative(A, B, C)
    shifted = _negative(A - np.eye(A.shape[0]), B, C)
    return Loop(num, den, h, sampled.delay_steps * h, shifted)


def continuous_input_loop(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> Loop:
    """L(s) = K(sI − A)^{−1}B of the continuous law u = −Kx on a single-input plant."""
    return Loop(*_law_plant(A, B, K).transfer_function())


def gain_margins_both_ways(result: Margins) -> tuple[float, float]:
    """(upward, downward) gain factors: the smallest crossing above 1 (∞ if none) and
    the largest below 1 (0 if none: the gain may fall to zero)."""
    values = [c.value for c in result.all_phase_crossings]
    upward = min((v for v in values if v > 1.0), default=math.inf)
    downward = max((v for v in values if v < 1.0), default=0.0)
    return upward, downward


@per_plant
def input_loop_margins(plant: LinearPlant, controller: Controller) -> Margins:
    """The margins of ``input_loop(plant, controller)`` (memoised on both, by value)."""
    return margins(input_loop(plant, controller))


def input_loop_json(plant: LinearPlant, controller: Controller, stable: bool) -> dict[str, Any]:
    """``analysis.input_loop``: the margins at the plant input, none when unstable.

    ``stable`` is the sampled closed loop's verdict (the same loop, cut elsewhere). A
    continuous single-input state-feedback design also gets its textbook loop
    K(sI − A)⁻¹B, labelled: under ``continuous`` when the law reads the state, under
    ``full_state_continuous`` when an observer runs (the margins it erodes).
    """
    document = {"model": INPUT_LOOP_DESCRIPTION, "sample_time": controller.sample_time,
                "measured": "[y; x]" if controller.measures_state else "y", "stable": stable,
                **_margin_record(input_loop_margins(plant, controller),
                                 _input_loop_disk_margins(plant, controller), stable)}
    design = getattr(controller, "design", None)
    if isinstance(design, StateFeedbackDesign) and design.domain == "continuous" \
            and design.K.shape[0] == 1:
        key = "continuous" if design.observer is None else "full_state_continuous"
        document[key] = continuous_design_json(design)
    return document


def continuous_design_json(design: StateFeedbackDesign) -> dict[str, Any]:
    """Margins of K(sI − A)⁻¹B on the pair a continuous single-input design was made on."""
    stable = bool(np.all(design.closed_loop_poles.real < 0))
    model = (CONTINUOUS_INPUT_LOOP_DESCRIPTION if design.observer is None
             else FULL_STATE_INPUT_LOOP_DESCRIPTION)
    law = _law_plant(*design.design_pair, design.K)
    return {"model": model, "stable": stable,
            **_margin_record(_continuous_margins(law), _continuous_disk_margins(law), stable)}


def _law_plant(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> LinearPlant:
    """(A, B, C = K): the model whose transfer function is K(sI − A)^{−1}B."""
    return bare_plant(np.asarray(A, float), np.asarray(B, float),
                      np.atleast_2d(np.asarray(K, float)))


@per_plant
def _continuous_margins(law: LinearPlant) -> Margins:
    """The margins of ``law``'s K(sI − A)^{−1}B (memoised on its matrices, by value)."""
    return margins(Loop(*law.transfer_function()))


@per_plant
def _input_loop_disk_margins(plant: LinearPlant, controller: Controller) -> DiskMargins:
    """The disk margins of ``input_loop(plant, controller)`` (memoised on both)."""
    return disk_margins(input_loop(plant, controller))


@per_plant
def _continuous_disk_margins(law: LinearPlant) -> DiskMargins:
    """The disk margins of ``law``'s K(sI − A)^{−1}B."""
    return disk_margins(Loop(*law.transfer_function()))


def _margin_record(result: Margins, disk: DiskMargins, stable: bool) -> dict[str, Any]:
    """``{margins, notes}`` of a loop; every margin None when its closed loop is unstable."""
    upward, downward = gain_margins_both_ways(result)
    values = {"gain_margin": result.gain_margin, "gain_margin_db": result.gain_margin_db,
              "gain_margin_upward": upward, "gain_margin_downward": downward,
              "phase_margin_deg": result.phase_margin_deg,
              "gain_crossover_rad_s": result.gain_crossover_rad_s,
              "phase_crossover_rad_s": result.phase_crossover_rad_s,
              "delay_margin_s": result.delay_margin_s,
              "sensitivity_peak": result.sensitivity_peak,
              **dataclasses.asdict(disk)}
    if not stable:
        return {"margins": dict.fromkeys(_REPORTED),
                "notes": ["closed loop unstable: no margin is reported (a margin measures the "
                          "distance of a stable loop to instability)"]}
    return {"margins": values, "notes": list(result.notes)}


def _negative(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of −C (zI − A)^{−1} B."""
    num, den = bare_plant(A, B, C).transfer_function()
    return -num, den
