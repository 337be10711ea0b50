"""The loop as the engine runs it: L(z) = C(z)·G_zoh(z)·z^{−N} at the controller period.

The plant is reduced to a minimal realisation, sampled exactly with a zero-order hold at
the controller's period h, its dead time split into N whole samples (kept as the exact
factor z^{−N}) and a fractional part (rational in z, Åström & Wittenmark's split input
matrix). The output is measured just before each sample, y[k] = C x[k] + D u[k−1], so a
biproper plant's feedthrough reaches the controller one period later. C(z) is the
controller's own linear law from y to u (saturation ignored): for PID the forward-Euler
integral and the backward-difference filtered derivative, exactly as implemented.

A discrete plant (``dt`` set, equal to the controller period) is already G(z): it is
taken as it is (minimal part, its dead time z^{−N}), not sampled again.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ctrlrun.analysis.loop import LoopModel
from ctrlrun.controllers import Controller
from ctrlrun.plants.discretize import DiscretePlant, discretize
from ctrlrun.plants.linear import LinearPlant, bare_plant, from_transfer_function
from ctrlrun.plants.memo import per_plant

__all__ = [
    "CANCEL_TOL",
    "DISCRETE_LOOP_DESCRIPTION",
    "SAMPLED_LOOP_DESCRIPTION",
    "controller_transfer_function",
    "law_transfer_function",
    "minimal_plant",
    "sampled_loop_model",
    "sampled_plant_transfer_function",
]

SAMPLED_LOOP_DESCRIPTION = (
    "sampled-data loop L(z) = C(z)·G_zoh(z)·z^(−N) at the controller period h: minimal "
    "plant, exact zero-order hold, dead time exact (N whole samples and the fractional "
    "part), controller as implemented, saturation ignored; frequency response on "
    "z = e^(jωh) up to the Nyquist frequency π/h"
)
DISCRETE_LOOP_DESCRIPTION = (
    "discrete loop L(z) = C(z)·G(z)·z^(−N) at the plant's sample time h: minimal plant as "
    "given in z, dead time N whole samples, controller as implemented, saturation ignored; "
    "frequency response on z = e^(jωh) up to the Nyquist frequency π/h"
)


#: A zero within this (relative, at least absolute) of a pole cancels it (``minimal_plant``).
CANCEL_TOL = 1e-7

def sampled_loop_model(plant: LinearPlant, controller: Controller) -> LoopModel:
    """The discrete loop of a SISO ``plant`` and ``controller`` at its sample time.

    Returns a ``LoopModel`` with ``dt = h`` and ``delay = N·h``: ``plant`` is the
    rational part of G_zoh(z), ``controller`` is C(z) in the negative-feedback sense
    (u = −C(z)·y for r = 0).
    """
    h = controller.sample_time
    sampled = discretize(minimal_plant(plant), h)
    shifted = (sampled_plant_transfer_function(sampled, shifted=True),
               controller_transfer_function(controller, shifted=True))
    return LoopModel(sampled_plant_transfer_function(sampled),
                     controller_transfer_function(controller), sampled.delay_steps * h, h,
                     shifted)


def controller_transfer_function(controller: Controller, *, shifted: bool = False
                                 ) -> tuple[np.ndarray, np.ndarray]:
    """C(z) = −(Cc (zI − Ac)^{−1} Bc + Dc) of the controller's law from y to u.

    Factors z common to both sides (states the law never uses, like a PI's derivative
    filter) are cancelled: they are no poles of the loop. ``shifted`` gives the same
    polynomials in x = z − 1, from Ac − I (the factors z become x + 1). Read-only
    arrays: a hashable controller's are remembered (a plant sweep under one law).
    """
    try:
        return _remembered_controller_tf(controller, shifted)
    except TypeError:  # a controller holding arrays is not hashable
        return _controller_tf(controller, shifted)


@functools.lru_cache(maxsize=64)
def _remembered_controller_tf(controller: Controller, shifted: bool
                              ) -> tuple[np.ndarray, np.ndarray]:
    return _controller_tf(controller, shifted)


def _controller_tf(controller: Controller, shifted: bool) -> tuple[np.ndarray, np.ndarray]:
    """``controller_transfer_function``, computed."""
    return law_transfer_function(*controller.feedback_state_space(), shifted=shifted)


def law_transfer_function(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *,
                          shifted: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``controller_transfer_function`` of a law's (A, B, C, D) from y to u (read-only)."""
    num, den = bare_plant(A, B, C, D).transfer_function()
    num = np.pad(num, (den.size - num.size, 0))
    common = 0
    while den.size > 1 and den[-1] == 0 and num[-1] == 0:
        num, den = num[:-1], den[:-1]
        common += 1
    if shifted:
        num, den = bare_plant(A - np.eye(A.shape[0]), B, C, D).transfer_function()
        for _ in range(common):
            num, den = np.polydiv(num, [1.0, 1.0])[0], np.polydiv(den, [1.0, 1.0])[0]
    num, den = -num, np.array(den, dtype=float)
    num.flags.writeable = den.flags.writeable = False
    return num, den


def minimal_plant(plant: LinearPlant, tol: float = CANCEL_TOL) -> LinearPlant:
    """SISO plant with cancelling pole-zero pairs removed (delay and dt kept, offset
    dropped); in s, or for a discrete plant in x = z − 1.

    A mode the loop cannot see (a motor's angle in a speed loop) then does not count.
    A discrete plant is cancelled and realised in x = z − 1 (A − I), then shifted back:
    its poles at z = 1 (integrators) stay exact, so the loop's ``shifted`` polynomials
    (from Φ − I) keep exact zeros there. The cancelled realisation is shared by every
    call with the same matrices and dead time (memo): not to be modified.
    """
    if plant.n_inputs != 1 or plant.n_outputs != 1 or plant.n_states == 0:
        return plant
    if plant.dt is None:
        return _cancelled(plant, tol)
    identity = np.eye(plant.n_states)
    minimal = _cancelled(dataclasses.replace(plant, A=plant.A - identity), tol)
    return dataclasses.replace(minimal, A=minimal.A + np.eye(minimal.n_states))


@per_plant
def _cancelled(plant: LinearPlant, tol: float) -> LinearPlant:
    """The realisation of the plant's transfer function without common pole-zero pairs."""
    num, den = plant.transfer_function()
    zeros, poles = list(np.roots(num)), list(np.roots(den))
    kept_zeros = []
    for zero in zeros:
        distance = [abs(zero - pole) for pole in poles]
        if distance and min(distance) <= tol * max(1.0, abs(zero)):
            poles.pop(int(np.argmin(distance)))
        else:
            kept_zeros.append(zero)
    gain = num[0] / den[0]
    new_num = np.real(gain * np.poly(kept_zeros)) if kept_zeros else np.array([gain])
    # Every pole may cancel (s/s): np.poly of no roots is a 0-d 1.0.
    return from_transfer_function(new_num, np.real(np.atleast_1d(np.poly(poles))), plant.delay,
                                  dt=plant.dt)


def sampled_plant_transfer_function(sampled: DiscretePlant, *, shifted: bool = False
                                    ) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of the sampled SISO plant without its N whole samples of delay.

    ``shifted`` gives the same polynomials in x = z − 1, from Φ − I.
    """
    if sampled.Gamma1 is None and sampled.D is None:
        A, B, C = sampled.Phi, sampled.Gamma0, sampled.C
    else:
        A, B, C = dataclasses.replace(sampled, delay_steps=0).augmented()
    if shifted:
        A = A - np.eye(A.shape[0])
    return bare_plant(A, B, C).transfer_function()
