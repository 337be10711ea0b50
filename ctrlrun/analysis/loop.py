"""The continuous loop of an experiment: G, C, L = C·G, and its closed-loop polynomials.

PID enters with its derivative filter, C(s) = kp + ki/s + kd·s/(Tf·s + 1) (the setpoint
weights do not change the loop); sampling is not modelled here. Dead time is kept exact
for frequency response; pole and Routh tests use the [N/N] Padé approximant and say so.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ctrlrun.analysis.frequency import Loop
from ctrlrun.errors import IllPosedLoopError

__all__ = [
    "ILL_POSED_TOLERANCE",
    "PADE_ORDER",
    "LoopModel",
    "Mode",
    "controller_transfer_function",
    "damp",
    "loop_model",
    "pade",
    "pid_transfer_function",
    "plant_loop",
    "system_type",
    "with_formed_loop",
]

PADE_ORDER = 6
# |1 + L(∞)| at or below this is an ill-posed loop (rounding of the gain products).
ILL_POSED_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LoopModel:
    """Plant G and controller C as (num, den) in s (or z when ``dt`` is set), the dead time.

    A discrete loop's dead time must be a whole number of samples: it becomes z^{−d}.
    ``shifted`` holds a discrete loop's plant and controller again as (num, den) in
    x = z − 1, well conditioned under fast sampling (see ``Loop``).
    """

    plant: tuple[np.ndarray, np.ndarray]
    controller: tuple[np.ndarray, np.ndarray]
    delay: float
    dt: float | None = None
    shifted: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None

    @functools.cached_property
    def loop(self) -> Loop:
        """L = C·G·e^{−s·delay} (formed once: every analysis of the model reads it).

        Products by ``np.convolve``: ``np.polymul``'s values without its poly1d round trip
        (a sweep forms thousands); the leading zeros it would trim ``Loop`` drops.
        """
        num = np.convolve(self.controller[0], self.plant[0])
        den = np.convolve(self.controller[1], self.plant[1])
        shifted = None
        if self.shifted is not None:
            (plant_num, plant_den), (controller_num, controller_den) = self.shifted
            shifted = (np.convolve(controller_num, plant_num),
                       np.convolve(controller_den, plant_den))
        return Loop(num, den, self.dt, self.delay, shifted)

    def rational_loop(self, pade_order: int = PADE_ORDER) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of L with the dead time made rational: Padé in s, z^{−d} in z."""
        loop = self.loop
        num, den = loop.num, loop.den
        if self.delay > 0 and self.dt is None:
            pade_num, pade_den = pade(self.delay, pade_order)
            num, den = np.polymul(num, pade_num), np.polymul(den, pade_den)
        elif self.delay > 0:
            den = np.polymul(den, np.eye(1, round(self.delay / self.dt) + 1)[0])
        return num, den

    def at_infinity(self) -> float:
        """L(∞) as s (or z) → ∞: the loop's direct feedthrough (0 if strictly proper).

        The Padé approximant of even order is 1 at infinity, so a dead time changes
        nothing here; a discrete dead time z^{−d} makes it 0.
        """
        num, den = self.rational_loop()
        return float(num[0] / den[0]) if len(num) == len(den) else 0.0

    def check_well_posed(self) -> None:
        """Raise IllPosedLoopError when 1 + L(∞) = 0 (the closed loop is not proper)."""
        feedthrough = self.at_infinity()
        if abs(1.0 + feedthrough) <= ILL_POSED_TOLERANCE:
            raise IllPosedLoopError(
                f"ill-posed loop: L(∞) = {feedthrough:.6g}, so 1 + L(∞) = 0 and the closed "
                "loop L/(1 + L) is not proper (an algebraic loop with no solution); change the "
                "controller gain or the plant's direct feedthrough", stage="analysis")

    def characteristic_polynomial(self, pade_order: int = PADE_ORDER) -> np.ndarray:
        """den + num of the rational loop: its roots are the closed-loop poles."""
        num, den = self.rational_loop(pade_order)
        return _trim(np.polyadd(den, num))


def with_formed_loop(model: LoopModel, loop: Loop) -> LoopModel:
    """``model`` with ``loop`` put in its ``loop`` slot (the cached_property's), so that
    reading ``model.loop`` forms nothing: a batch forms many loops together. The caller
    vouches that ``loop`` holds what ``LoopModel.loop`` would form."""
    model.__dict__["loop"] = loop
    return model


@dataclass(frozen=True)
class Mode:
    """One pole as MATLAB ``damp`` lists it: wn (rad/s), zeta, time constant (s)."""

    pole: complex
    natural_frequency: float
    damping_ratio: float
    time_constant: float | None


def pid_transfer_function(kp: float, ki: float, kd: float, tf: float
                          ) -> tuple[np.ndarray, np.ndarray]:
    """C(s) = kp + ki/s + kd·s/(tf·s + 1) over a common denominator."""
    filt = np.array([tf, 1.0])
    num = np.polyadd(np.polymul([kp], filt), [kd, 0.0])
    den = filt
    if ki:
        num = np.polyadd(np.polymul(num, [1.0, 0.0]), np.polymul([ki], filt))
        den = np.polymul(filt, [1.0, 0.0])
    return _trim(num), _trim(den)


def loop_model(plant_tf: tuple[np.ndarray, np.ndarray], delay: float,
               controller: object | None = None) -> LoopModel:
    """The continuous loop of a plant (num, den, delay) and a ctrlrun controller.

    Without a controller the loop is the plant under unity feedback (C = 1); the
    controller's C(s) is ``controller_transfer_function``'s.

    Raises
    ------
    ValueError
        When the controller has no continuous counterpart (a discrete design, a Kalman
        filter, a law reading the state): its loop is only the sampled one.
    """
    controller_tf = controller_transfer_function(controller)
    if controller_tf is None:
        raise ValueError(f"{type(controller).__name__} has no continuous transfer function: "
                         "analyse its sampled loop")
    return LoopModel((np.asarray(plant_tf[0], float), np.asarray(plant_tf[1], float)),
                     controller_tf, delay)


def controller_transfer_function(controller: object | None
                                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """C(s) (u = −C(s)·y) of a controller in the continuous loop; None if it has none.

    Unity without a controller; the PID with its derivative filter (``kp``, ``ki``,
    ``kd``, ``filter_time_constant``); what a law's own ``continuous_transfer_function``
    gives (state feedback: the observer-based compensator, None for a discrete design or
    a Kalman filter); None for any other law.
    """
    if controller is None:
        return np.array([1.0]), np.array([1.0])
    law = getattr(controller, "continuous_transfer_function", None)
    if law is not None:
        return law()
    if hasattr(controller, "kp"):
        return pid_transfer_function(controller.kp, controller.ki, controller.kd,
                                     controller.filter_time_constant)
    return None


def plant_loop(num: Sequence[float] | None, den: Sequence[float] | None, delay: float = 0.0,
               dt: float | None = None, *, zeros: Sequence[complex] | None = None,
               poles: Sequence[complex] | None = None, gain: float = 1.0) -> LoopModel:
    """The loop of a bare plant under unity feedback, from (num, den) or zeros/poles/gain."""
    if poles is not None:
        num = np.real(gain * np.atleast_1d(np.poly(zeros)))
        den = np.real(np.atleast_1d(np.poly(poles)))
    unity = (np.array([1.0]), np.array([1.0]))
    return LoopModel((_trim(num), _trim(den)), unity, delay, dt)


def pade(delay: float, order: int = PADE_ORDER) -> tuple[np.ndarray, np.ndarray]:
    """[order/order] Padé approximant of e^{−s·delay}, coefficients highest first."""
    coefficients = [
        math.factorial(2 * order - k) * math.factorial(order)
        / (math.factorial(2 * order) * math.factorial(k) * math.factorial(order - k))
        * delay**k
        for k in range(order + 1)
    ]
    den = np.array(coefficients[::-1])
    num = den * np.array([(-1) ** k for k in range(order, -1, -1)])
    return num / den[-1], den / den[-1]


def damp(poles: np.ndarray, dt: float | None = None) -> tuple[Mode, ...]:
    """Natural frequency, damping ratio and time constant of each pole (MATLAB ``damp``).

    Discrete poles are mapped by s = ln(z)/dt first, as MATLAB does.
    """
    modes = []
    for pole in sorted(np.asarray(poles, complex), key=lambda p: (abs(p), p.imag)):
        s = complex(np.log(pole) / dt) if dt is not None and pole != 0 else complex(pole)
        wn = abs(s)
        zeta = -s.real / wn if wn > 0 else -1.0
        time_constant = _time_constant(s, dt is not None and pole == 0)
        modes.append(Mode(complex(pole), wn, zeta, time_constant))
    return tuple(modes)


def _time_constant(s: complex, at_z_zero: bool) -> float | None:
    """1/−Re s; 0 at z = 0 (gone after one sample), inf at the origin, None when growing."""
    if at_z_zero:
        return 0.0
    if s.real < 0:
        return 1.0 / -s.real
    return math.inf if s.real == 0 else None


def system_type(den: np.ndarray, dt: float | None = None, tol: float = 1e-12) -> int:
    """Number of integrators: poles at s = 0, or at z = 1 for a discrete loop (``dt``)."""
    den = np.asarray(den, float)
    root = 0.0 if dt is None else 1.0
    count = 0
    while den.size > 1 and abs(np.polyval(den, root)) <= tol * np.sum(np.abs(den)):
        den = np.polydiv(den, [1.0, -root])[0]
        count += 1
    return count


def _trim(coefficients: np.ndarray) -> np.ndarray:
    coefficients = np.asarray(coefficients, float)
    scale = np.max(np.abs(coefficients), initial=0.0)
    nonzero = np.flatnonzero(np.abs(coefficients) > 1e-14 * scale)
    return coefficients[nonzero[0]:] if nonzero.size else coefficients[-1:]
