"""An experiment's state-space records: ``analysis.structure`` and ``analysis.lyapunov``.

Structure is that of the plant's (A, B, C) as the engine holds it. A plant given as a
transfer function has no state of its own: its structure is that of the controllable
canonical realisation ctrlrun simulates, controllable by construction, with an
unobservable mode for each pole-zero cancellation (a minimal realisation would be
controllable and observable by definition); the record says so.

Lyapunov's test is on the loop as it runs: the sampled closed-loop matrix (that of
``closed_loop_matrix``), or for an open-loop experiment the plant's own sampled matrix
(dead-time register included), with the continuous plant's equation beside it, labelled.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ctrlrun.analysis.delay_line import DENSE_ORDER
from ctrlrun.analysis.lyapunov import lyapunov, lyapunov_json
from ctrlrun.analysis.periodic import is_periodic
from ctrlrun.analysis.stability import closed_loop_matrix
from ctrlrun.analysis.structure import structure, structure_json
from ctrlrun.controllers import Controller
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.memo import per_plant
from ctrlrun.records import fresh_copy

__all__ = ["REALISATION_NOTE", "lyapunov_document", "structure_document"]

REALISATION_NOTE = (
    "the plant is given as a transfer function: this is the structure of the controllable "
    "canonical realisation ctrlrun simulates (controllable by construction; an unobservable "
    "mode is a pole-zero cancellation); a minimal realisation is controllable and "
    "observable by definition"
)


def structure_document(plant: LinearPlant, realised: bool) -> dict[str, Any]:
    """``analysis.structure`` of ``plant``; ``realised`` when it came from a transfer function.

    Memoised on the plant's matrices (a fresh copy each call: the caller owns it).
    """
    return fresh_copy(_structure_document(plant, realised))


def lyapunov_document(plant: LinearPlant, controller: Controller, open_loop: bool
                      ) -> tuple[dict[str, Any] | None, str]:
    """``analysis.lyapunov`` of the loop as it runs, or (None, why it was not solved).

    Memoised on the plant and controller by value (a fresh copy each call).
    """
    return fresh_copy(_lyapunov_document(plant, controller, open_loop))


@per_plant
def _structure_document(plant: LinearPlant, realised: bool) -> dict[str, Any]:
    document = structure_json(structure(plant.A, plant.B, plant.C))
    if realised:
        document["realisation"] = REALISATION_NOTE
    return document


@per_plant
def _lyapunov_document(plant: LinearPlant, controller: Controller, open_loop: bool
                       ) -> tuple[dict[str, Any] | None, str]:
    h = controller.sample_time
    if open_loop:
        matrix = discretize(plant, h).augmented()[0]
        label = (f"open loop: the plant's own state matrix sampled at h = {h:g} s (dead-time "
                 f"register included)")
    else:
        matrix = closed_loop_matrix(plant, controller)
        kept = "every plant state" if controller.measures_state else "minimal plant"
        label = (f"sampled closed loop at h = {h:g} s (plant, dead-time register, controller "
                 f"states; {kept})")
        if is_periodic(controller):
            n = controller.period_ticks
            label = (f"multi-rate closed loop's map over its period, {n} ticks of h = {h:g} s "
                     f"(monodromy matrix; plant, dead-time register, controller states)")
    if matrix.shape[0] > DENSE_ORDER:
        return None, (f"Lyapunov's equation is not solved for {matrix.shape[0]} states (more "
                      f"than {DENSE_ORDER}, a long dead-time register): closed_loop_stable gives "
                      f"the verdict")
    document = lyapunov_json(lyapunov(np.asarray(matrix)), label)
    if open_loop and plant.n_states:
        document["continuous"] = lyapunov_json(lyapunov(plant.A, "continuous"),
                                               "continuous plant A (no dead time)")
    return document, ""
