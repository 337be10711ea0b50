"""An experiment's loop twice: as it runs (sampled) and as textbooks draw it (continuous).

The sampled loop's margins are the ones reported, checked and summarised; the
continuous loop's stay beside them, labelled, with one sentence where the two differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ctrlrun.analysis.loop import LoopModel, controller_transfer_function
from ctrlrun.analysis.loop_analysis import LoopAnalysis, analyze_loop, loop_json
from ctrlrun.analysis.sampled_loop import (
    DISCRETE_LOOP_DESCRIPTION,
    SAMPLED_LOOP_DESCRIPTION,
    sampled_loop_model,
)
from ctrlrun.controllers import Controller
from ctrlrun.errors import IllPosedLoopError
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.memo import per_plant

__all__ = ["COMPENSATOR_LOOP_DESCRIPTION", "CONTINUOUS_LOOP_DESCRIPTION", "DISCRETE_PLANT_NOTE",
           "NO_CONTINUOUS_LAW_NOTE", "UNSTABLE_NOTE",
           "ExperimentLoops", "analyze_loops", "without_margins"]

CONTINUOUS_LOOP_DESCRIPTION = (
    "continuous loop L(s) = C(s)·G(s)·e^(−s·delay), the textbook value: PID with its "
    "derivative filter, sampling and hold not modelled"
)
# The same loop when C(s) is a state feedback's continuous observer-based compensator.
COMPENSATOR_LOOP_DESCRIPTION = (
    "continuous loop L(s) = C(s)·G(s)·e^(−s·delay), the textbook value: C(s) the "
    "observer-based compensator of the continuous design (its continuous L), sampling and "
    "hold not modelled"
)
DISCRETE_PLANT_NOTE = ("discrete plant (given in z): there is no continuous loop to set "
                       "beside the one analysed, which is the loop as it runs")
NO_CONTINUOUS_LAW_NOTE = ("no continuous analysis: the controller has no continuous "
                          "counterpart (a discrete design or a Kalman filter runs only "
                          "sampled)")
UNSTABLE_NOTE = ("closed loop unstable: no margin is reported (a margin measures the "
                 "distance of a stable loop to instability)")
# Margins differing by more than these between the two loops get a sentence.
_PHASE_TOLERANCE_DEG = 1.0
_GAIN_TOLERANCE_DB = 0.5
_MARGIN_KEYS = ("gain_margin", "gain_margin_db", "phase_crossover_rad_s", "phase_margin_deg",
                "gain_crossover_rad_s", "delay_margin_s", "sensitivity_peak",
                "sensitivity_peak_rad_s", "complementary_peak", "bandwidth_rad_s",
                "disk_margin", "disk_gain_margin_db", "disk_phase_margin_deg", "disk_margin_rad_s")


@dataclass(frozen=True)
class ExperimentLoops:
    """The sampled and the continuous analysis of one SISO loop.

    ``stable`` is the verdict on the sampled loop as simulated (every state counted);
    margins of an unstable loop are not reported. ``continuous`` is None, and
    ``continuous_note`` says why, when the continuous loop is ill-posed (1 + L(∞) = 0)
    although the sampled one, measuring before each new output, is not. A discrete
    plant has no continuous loop at all (``discrete``): the document leaves it out.
    """

    sampled: LoopAnalysis
    continuous: LoopAnalysis | None
    stable: bool
    continuous_note: str = ""
    discrete: bool = False
    continuous_model: str = CONTINUOUS_LOOP_DESCRIPTION

    def json(self, *, gain_range: bool = False) -> dict[str, Any]:
        """``analysis.loop``: the sampled loop, with ``continuous`` beside it (a discrete
        plant's loop alone, with a note saying why).

        ``gain_range`` adds the continuous loop's stable loop-gain range (Routh in k).
        """
        description = DISCRETE_LOOP_DESCRIPTION if self.discrete else SAMPLED_LOOP_DESCRIPTION
        document = _labelled(loop_json(self.sampled),
                             description, self.stable, self.sampled.margins.notes)
        document["sample_time"] = self.sampled.model.dt
        if self.discrete:
            document["notes"].append(DISCRETE_PLANT_NOTE)
            return document
        if self.continuous is None:
            document["continuous"] = {"model": self.continuous_model,
                                      "margins": dict.fromkeys(_MARGIN_KEYS),
                                      "notes": [self.continuous_note]}
            return document
        document["continuous"] = _labelled(loop_json(self.continuous, gain_range=gain_range),
                                           self.continuous_model, self.continuous.stable,
                                           self.continuous.margins.notes)
        difference = margin_difference(document["margins"], document["continuous"]["margins"])
        if difference and self.stable and self.continuous.stable:
            document["notes"].append(difference)
        return document


@per_plant
def analyze_loops(plant: LinearPlant, controller: Controller, stable: bool) -> ExperimentLoops:
    """Analyse the loop of a SISO plant and controller, sampled and continuous (a
    discrete plant's loop only as it is, in z)."""
    sampled = analyze_loop(sampled_loop_model(plant, controller))
    if plant.dt is not None:
        return ExperimentLoops(sampled, None, stable, discrete=True)
    controller_tf = controller_transfer_function(controller)
    model = (CONTINUOUS_LOOP_DESCRIPTION if hasattr(controller, "kp")
             else getattr(controller, "continuous_description", COMPENSATOR_LOOP_DESCRIPTION))
    if controller_tf is None:
        return ExperimentLoops(sampled, None, stable, NO_CONTINUOUS_LAW_NOTE,
                               continuous_model=model)
    try:
        continuous = analyze_loop(LoopModel(plant.transfer_function(), controller_tf,
                                            plant.delay))
    except IllPosedLoopError as error:
        return ExperimentLoops(sampled, None, stable, f"no continuous analysis: {error}",
                               continuous_model=model)
    return ExperimentLoops(sampled, continuous, stable, continuous_model=model)


def margin_difference(sampled: dict[str, Any], continuous: dict[str, Any]) -> str:
    """One sentence when sampling moves GM by > 0.5 dB or PM by > 1°, else ''."""
    pairs = []
    for key, label, unit, tolerance in (("gain_margin_db", "GM", " dB", _GAIN_TOLERANCE_DB),
                                        ("phase_margin_deg", "PM", "°", _PHASE_TOLERANCE_DEG)):
        a, b = sampled[key], continuous[key]
        if a is None or b is None or a == b or abs(a - b) <= tolerance:
            continue
        pairs.append(f"{label} {_text(a, unit)} sampled against {_text(b, unit)} continuous")
    if not pairs:
        return ""
    return ("sampling at the controller period changes the margins: " + ", ".join(pairs)
            + "; the sampled values are those of the loop as it runs")


def _labelled(document: dict[str, Any], model: str, stable: bool,
              margin_notes: tuple[str, ...]) -> dict[str, Any]:
    """``document`` with its model; an unstable loop's margins and their notes removed."""
    document = {"model": model, **document}
    return document if stable else without_margins(document, margin_notes)


def without_margins(document: dict[str, Any], margin_notes: tuple[str, ...]
                    ) -> dict[str, Any]:
    """An unstable loop's ``loop_json`` document: no margin, none of their notes.

    A margin measures how far a stable loop is from instability; of an unstable one
    it means nothing.
    """
    document["margins"].update(dict.fromkeys(_MARGIN_KEYS))
    document["margins"]["all"] = []
    document["notes"] = [n for n in document["notes"] if n not in margin_notes]
    document["notes"].append(UNSTABLE_NOTE)
    return document


def _text(value: float, unit: str) -> str:
    return "∞" if math.isinf(value) else f"{value:.3g}{unit}"
