"""Model-reference adaptive control of a first-order plant ẏ = a·y + b·u.

Law u = θ̂·r + k̂·y; the reference model ẏ_m = a_m·y_m + b_m·r is sampled exactly
(ZOH of r) at the sample time h, and so are the MIT rule's sensitivity filters
φ' = a_m·(φ − v) (v = r or y: unit DC gain, the Åström & Wittenmark form, *Adaptive
Control*, 2nd ed., 1995, ch. 5, unnormalised). The gains integrate by forward Euler:

* ``lyapunov``: θ̂[k+1] = θ̂ − h·γ_θ·sgn(b)·e·r, k̂[k+1] = k̂ − h·γ_k·sgn(b)·e·y;
* ``mit``: the same with r, y replaced by φ_r, φ_y (the gradient of e²/2 when the loop
  is near the model).

e = y − y_m. The seed's "MIT rule" loop is in fact the Lyapunov rule (its update uses r
and y, not their sensitivities).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ctrlrun.plants.linear import LinearPlant
from ctrlrun.sim.ops import Ops
from ctrlrun.spec.mrac import Mrac as MracSpec

__all__ = ["MracController", "first_order_gains", "mrac_controller"]


@dataclass(frozen=True)
class MracController:
    """An MRAC law at period ``sample_time`` (s); ``theta_star``, ``k_star``, ``b_abs``
    are the matching gains and |b| of the plant (None unless it is first order), for V."""

    a_m: float
    b_m: float
    gamma_theta: float
    gamma_k: float
    rule: str
    b_sign: float
    theta0: float
    k0: float
    sample_time: float
    theta_star: float | None = None
    k_star: float | None = None
    b_abs: float | None = None

    traceable = True
    measures_state = False
    parameters = ("gamma_theta", "gamma_k")

    @property
    def n_states(self) -> int:
        """[θ̂, k̂, y_m] and, for the MIT rule, the sensitivities [φ_r, φ_y]."""
        return 5 if self.rule == "mit" else 3

    @property
    def has_lyapunov_function(self) -> bool:
        """V is known when the plant is first order (its matching gains are)."""
        return self.theta_star is not None

    @property
    def internal_names(self) -> tuple[str, ...]:
        """The adapted gains, the model output, e = y − y_m and (first-order plant) V."""
        names = ("theta_hat", "k_hat", "y_m", "e")
        return (*names, "V") if self.has_lyapunov_function else names

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """Initial gains; the model and the sensitivities start where the plant does."""
        state = [self.theta0, self.k0, float(y0[0])]
        if self.rule == "mit":
            state += [float(r_before[0]), float(y0[0])]
        return np.array(state)

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """One sample: (next state, u, [θ̂, k̂, y_m, e(, V)]) before the update."""
        h = self.sample_time
        pole = math.exp(self.a_m * h)
        theta, k, y_m = z[0], z[1], z[2]
        r0, y0 = r[0], y[0]
        e = y0 - y_m
        u = theta * r0 + k * y0
        drive_r, drive_y = (z[3], z[4]) if self.rule == "mit" else (r0, y0)
        theta_next = theta - h * self.gamma_theta * self.b_sign * e * drive_r
        k_next = k - h * self.gamma_k * self.b_sign * e * drive_y
        y_m_next = pole * y_m + (pole - 1.0) / self.a_m * self.b_m * r0
        parts = [theta_next, k_next, y_m_next]
        if self.rule == "mit":
            parts += [pole * z[3] + (1.0 - pole) * r0, pole * z[4] + (1.0 - pole) * y0]
        internals = [theta, k, y_m, e]
        if self.has_lyapunov_function:
            tilde_theta, tilde_k = theta - self.theta_star, k - self.k_star
            internals.append(0.5 * e * e + 0.5 * self.b_abs * (
                tilde_theta * tilde_theta / self.gamma_theta + tilde_k * tilde_k / self.gamma_k))
        return ops.vertcat(*parts), ops.vertcat(u), ops.vertcat(*internals)

    def rows(self) -> tuple[tuple[str, str], ...]:
        """What the report's controller table says of the law."""
        drive_r, drive_y = ("r", "y") if self.rule == "lyapunov" else ("φ_r", "φ_y")
        rows = [("law", "u = θ̂·r + k̂·y"),
                ("reference model", f"ẏ_m = {self.a_m:g}·y_m + {self.b_m:g}·r (exact ZOH)"),
                ("rule", f"{self.rule}: θ̂' = −γ_θ·sgn(b)·e·{drive_r}, "
                         f"k̂' = −γ_k·sgn(b)·e·{drive_y}"),
                ("γ_θ, γ_k", f"{self.gamma_theta:g}, {self.gamma_k:g}"),
                ("sgn(b)", f"{self.b_sign:+g}"),
                ("initial θ̂, k̂", f"{self.theta0:g}, {self.k0:g}"),
                ("discretisation", "forward-Euler adaptation, exact reference model")]
        if self.has_lyapunov_function:
            rows.append(("matching θ*, k* (plant)", f"{self.theta_star:.6g}, {self.k_star:.6g}"))
        return tuple(rows)

    def feedback_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """An adaptive law is not linear (u = θ̂·r + k̂·y with adapted gains)."""
        raise TypeError("an MRAC law has no linear feedback law: its gains adapt")


def first_order_gains(plant: LinearPlant) -> tuple[float, float] | None:
    """(a, b) of ẏ = a·y + b·u when ``plant`` is a continuous first-order lag without
    dead time or feedthrough; None otherwise (a nonlinear plant's linearisation too)."""
    if (plant.dt is not None or plant.delay or plant.operating_point is not None
            or plant.A.shape != (1, 1)
            or plant.n_inputs != 1 or plant.n_outputs != 1 or np.any(plant.D)):
        return None
    return float(plant.A[0, 0]), float((plant.C @ plant.B)[0, 0])


def mrac_controller(spec: MracSpec, sample_time: float, plant: LinearPlant) -> MracController:
    """The MRAC law of a spec; V's matching gains θ* = b_m/b, k* = (a_m − a)/b from
    ``plant`` when it is first order."""
    model = spec.reference_model
    matching: dict[str, float] = {}
    gains = first_order_gains(plant)
    if gains is not None and gains[1] != 0:
        a, b = gains
        matching = {"theta_star": model.b_m / b, "k_star": (model.a_m - a) / b,
                    "b_abs": abs(b)}
    return MracController(
        a_m=model.a_m, b_m=model.b_m, gamma_theta=spec.gamma.theta, gamma_k=spec.gamma.k,
        rule=spec.rule, b_sign=float(spec.b_sign), theta0=spec.initial_gains.theta,
        k0=spec.initial_gains.k, sample_time=sample_time, **matching)
