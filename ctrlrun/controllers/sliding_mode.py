"""Sliding-mode tracking control of x'' = f(x, x') + b(x, x')·u + d.

Surface s = ė + λ·e with e = x − x_d, x_d = r (taken piecewise constant: ẋ_d = ẍ_d = 0,
exact for steps); law u = (−f̂ − λ·ė − η·sw(s/φ)) / b̂ with the model's f̂, b̂ and
sw = sign (ideal sliding mode, chattering at the sample rate) or sat (boundary layer
|s| ≤ φ; Slotine & Li, *Applied Nonlinear Control*, 1991, sec. 7.2). The law reads the
plant state: x and ẋ are its first two states. The seed's comment calls its plant first
order ("x_dot = f(x) + b(x)*u + d") but it simulates this second-order one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ctrlrun.plants.nonlinear import casadi_expression_ops
from ctrlrun.sim.ops import Ops
from ctrlrun.spec.expressions import FLOAT_OPS, Expression, evaluate, parse_expression
from ctrlrun.spec.sliding_mode import MODEL_VARIABLES
from ctrlrun.spec.sliding_mode import SlidingMode as SlidingModeSpec

__all__ = ["SlidingModeController", "model_value", "sliding_mode_controller"]


@functools.lru_cache(maxsize=64)
def _parsed(source: str) -> Expression:
    return parse_expression(source, MODEL_VARIABLES)


def model_value(source: str, x: Any, x_dot: Any, ops: Ops) -> Any:
    """The model expression ``source`` at (x, ẋ), as a float or a CasADi expression."""
    expression_ops = FLOAT_OPS if ops.name == "numpy" else casadi_expression_ops()
    return evaluate(_parsed(source), {"x": x, "x_dot": x_dot}, expression_ops)


@dataclass(frozen=True)
class SlidingModeController:
    """Surface slope λ (1/s), switching gain η, boundary layer φ, model f̂ and b̂ (text)."""

    lam: float
    eta: float
    boundary_layer: float
    switching: str
    f: str
    b: str
    sample_time: float

    n_states = 0
    internal_names = ("s",)
    traceable = True
    measures_state = True
    parameters = ("lam", "eta", "boundary_layer")

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """No state: the law is static in (r, x, ẋ)."""
        return np.zeros(0)

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """One sample from y = [output; x; ẋ; …]: (z, u, [s])."""
        x, x_dot = y[1], y[2]
        if ops.name == "numpy":
            x, x_dot = float(x), float(x_dot)
        s = x_dot + self.lam * (x - r[0])
        ratio = s / self.boundary_layer
        if self.switching == "sign":
            switch = ops.if_else(s > 0, 1.0, ops.if_else(s < 0, -1.0, 0.0))
        else:
            switch = ops.fmin(ops.fmax(ratio, -1.0), 1.0)
        f = model_value(self.f, x, x_dot, ops)
        b = model_value(self.b, x, x_dot, ops)
        u = (-f - self.lam * x_dot - self.eta * switch) / b
        return z, ops.vertcat(u), ops.vertcat(s)

    def rows(self) -> tuple[tuple[str, str], ...]:
        """What the report's controller table says of the law."""
        return (("surface", f"s = ė + {self.lam:g}·e, e = x − r"),
                ("law", "u = (−f̂ − λ·ė − η·sw(s/φ)) / b̂, reference taken piecewise constant"),
                ("model f̂, b̂", f"{self.f}, {self.b}"),
                ("η, φ", f"{self.eta:g}, {self.boundary_layer:g}"),
                ("switching", self.switching))

    def feedback_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A switching law is not linear: its argument is the reaching condition."""
        raise TypeError("a sliding-mode law has no linear feedback law")


def sliding_mode_controller(spec: SlidingModeSpec, sample_time: float) -> SlidingModeController:
    """The sliding-mode law of a spec, at period ``sample_time`` (s)."""
    return SlidingModeController(lam=spec.lambda_, eta=spec.eta,
                                 boundary_layer=spec.boundary_layer, switching=spec.switching,
                                 f=spec.model.f, b=spec.model.b, sample_time=sample_time)
