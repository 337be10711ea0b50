"""Stability of the sampled closed loop, as the engine simulates it.

The plant is reduced to a minimal realisation (common pole-zero pairs cancelled, so a
mode the loop cannot see, like a motor's angle in a speed loop, does not count) unless
the law reads the state (then every state is kept, and the model says so), sampled
exactly at the controller's period with its dead time, and closed with the controller's
linear law (saturation ignored). Stable means every eigenvalue has |z| < 1.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ctrlrun.analysis.delay_line import DENSE_ORDER, characteristic_zero_count, spectral_radius
from ctrlrun.analysis.periodic import is_periodic, monodromy
from ctrlrun.analysis.sampled_loop import (
    controller_transfer_function,
    minimal_plant,
    sampled_plant_transfer_function,
)
from ctrlrun.controllers import Controller
from ctrlrun.plants.discretize import DiscretePlant, discretize
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.memo import per_plant

__all__ = ["STABLE_TOL", "ClosedLoopStability", "closed_loop_blocks", "closed_loop_matrix",
           "closed_loop_stability", "model_description", "verdict_of_poles"]

MODEL_DESCRIPTION = (
    "sampled-data loop: minimal plant, exact ZOH at the controller period with its dead "
    "time, controller as implemented, saturation ignored; stable when all |z| < 1"
)
DISCRETE_MODEL_DESCRIPTION = (
    "discrete loop: minimal plant as given in z at its sample time (the controller "
    "period) with its dead time, controller as implemented, saturation ignored; stable "
    "when all |z| < 1"
)
# A law that reads the state sees every plant state: none is cancelled away.
_EVERY_STATE = "every plant state (the law reads the state)"
STABLE_TOL = 1e-9


@dataclass(frozen=True)
class ClosedLoopStability:
    """Discrete closed-loop eigenvalues and their continuous equivalents ln(z)/h.

    ``method`` is ``"eigenvalues"`` (every pole listed), ``"delay_line"`` (a long
    dead time: stability and the spectral radius from the argument principle, the
    poles not listed) or ``"open_loop"`` (no feedback and a long dead time: the plant's
    and controller's poles, the register's zeros not listed); ``note`` says what is left
    out.
    """

    poles: np.ndarray
    continuous_equivalent: np.ndarray
    spectral_radius: float
    stable: bool
    model: str = MODEL_DESCRIPTION
    method: str = "eigenvalues"
    note: str | None = None


@per_plant
def closed_loop_stability(plant: LinearPlant, controller: Controller) -> ClosedLoopStability:
    """Eigenvalues of the loop of ``plant`` (SISO) and ``controller`` at its sample time.

    A discrete plant is taken as it is (its dt is the controller's period).
    """
    verdict = _stability(plant, controller)
    return replace(verdict, model=model_description(plant.dt is not None,
                                                    controller.measures_state))


def model_description(discrete: bool, measures_state: bool) -> str:
    """The ``model`` text of a loop's verdict: its plant continuous or ``discrete``, all
    its states kept when the law ``measures_state``."""
    model = DISCRETE_MODEL_DESCRIPTION if discrete else MODEL_DESCRIPTION
    return model.replace("minimal plant", _EVERY_STATE) if measures_state else model


def _stability(plant: LinearPlant, controller: Controller) -> ClosedLoopStability:
    h = controller.sample_time
    sampled = _sampled(plant, controller)
    if is_periodic(controller):
        n = controller.period_ticks
        poles = np.linalg.eigvals(monodromy(sampled, controller))
        return verdict_of_poles(poles, n * h, "periodic",
                                f"multi-rate law, periodic over {n} ticks of {h:g} s: the poles "
                                f"are the eigenvalues of the loop's map over {n * h:g} s "
                                f"(monodromy matrix), their s equivalents ln(z)/{n * h:g} s")
    Ac, _, Cc, Dc = controller.feedback_state_space()
    if sampled.n_augmented + Ac.shape[0] > DENSE_ORDER and not controller.measures_state:
        if not np.any(Dc) and not np.any(Cc):
            return _open_loop_stability(sampled, Ac, h)
        if plant.n_inputs == 1 and plant.n_outputs == 1:
            return _delay_line_stability(sampled, controller)
    return verdict_of_poles(np.linalg.eigvals(_closed_loop(sampled, controller)), h)


@per_plant
def closed_loop_matrix(plant: LinearPlant, controller: Controller) -> np.ndarray:
    """State matrix of the sampled closed loop, state [ξ (plant and dead-time register); z].

    The plant is its minimal part unless the controller measures the state (then every
    state is read and kept). Read-only: the result is shared (memo).
    """
    matrix = _closed_loop(_sampled(plant, controller), controller)
    matrix.flags.writeable = False
    return matrix


def _sampled(plant: LinearPlant, controller: Controller) -> DiscretePlant:
    kept = plant if controller.measures_state else minimal_plant(plant)
    return discretize(kept, controller.sample_time)


def _closed_loop(sampled: DiscretePlant, controller: Controller) -> np.ndarray:
    """[[Ap + Bp Dc Cp, Bp Cc], [Bc Cp, Ac]]; Cp reads [y; x] for a state-measuring law.

    A multi-rate law gives the loop's map over its period (``periodic.monodromy``)."""
    if is_periodic(controller):
        return monodromy(sampled, controller)
    Ac, Bc, Cc, Dc = controller.feedback_state_space()
    Ap, Bp, Cp = sampled.augmented()
    if controller.measures_state:
        Cp = np.vstack([Cp, np.eye(sampled.n_states, sampled.n_augmented)])
    return closed_loop_blocks(Ap, Bp, Cp, Ac, Bc, Cc, Dc)


def closed_loop_blocks(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, Ac: np.ndarray,
                       Bc: np.ndarray, Cc: np.ndarray, Dc: np.ndarray) -> np.ndarray:
    """[[Ap + Bp Dc Cp, Bp Cc], [Bc Cp, Ac]] of one loop, or of stacks of loops (leading
    axes), so that a batch of loops gets the same matrices."""
    top = np.concatenate([Ap + Bp @ Dc @ Cp, Bp @ Cc], axis=-1)
    bottom = np.concatenate([Bc @ Cp, Ac], axis=-1)
    return np.concatenate([top, bottom], axis=-2)


def verdict_of_poles(poles: np.ndarray, h: float, method: str = "eigenvalues",
                     note: str | None = None) -> ClosedLoopStability:
    """The verdict of listed poles, with their continuous equivalents ln(z)/h (h in s)."""
    radius = float(np.max(np.abs(poles), initial=0.0))
    nonzero = poles[np.abs(poles) > 1e-12]
    continuous = np.log(nonzero.astype(complex)) / h
    return ClosedLoopStability(poles, continuous, radius, radius < 1 - STABLE_TOL,
                               method=method, note=note)


def _delay_line_stability(sampled: DiscretePlant, controller: Controller
                          ) -> ClosedLoopStability:
    """Stability of ``z^N·a(z) + b(z)``, the loop around the N-sample shift register.

    With ``N = delay_steps`` taken out of the register, the rest of the plant (states
    and the one held input of a fractional delay) is ``b_p/a_p``, the controller
    ``b_c/a_c`` (negative feedback); the closed loop's characteristic polynomial is
    ``z^N·a_p·a_c + b_p·b_c``, the determinant of the full closed-loop matrix up to
    the controller's unused states at z = 0.
    """
    N = sampled.delay_steps
    b_p, a_p = sampled_plant_transfer_function(sampled)
    b_c, a_c = controller_transfer_function(controller)
    a, b = np.polymul(a_p, a_c), np.polymul(b_p, b_c)
    stable = characteristic_zero_count(a, b, N, 1 - STABLE_TOL) == N + a.size - 1
    note = (f"the {N + a.size - 1} closed-loop poles (a delay line of {N} samples) are not "
            f"listed: stability and the spectral radius come from the argument principle "
            f"on z^{N}·a(z) + b(z)")
    empty = np.zeros(0, complex)
    return ClosedLoopStability(empty, empty, spectral_radius(a, b, N), stable,
                               method="delay_line", note=note)


def _open_loop_stability(sampled: DiscretePlant, Ac: np.ndarray, h: float
                         ) -> ClosedLoopStability:
    """No feedback: the poles are the plant's and the controller's; the register's are 0."""
    poles = np.concatenate([np.linalg.eigvals(sampled.Phi), np.linalg.eigvals(Ac)])
    register = sampled.n_augmented - sampled.n_states
    return verdict_of_poles(poles, h, "open_loop",
                       f"the {register} poles at z = 0 of the dead-time register are not listed")
