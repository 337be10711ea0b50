"""Laws without a linear form (MRAC, sliding mode): their stability argument and metrics.

No margins, poles or Routh array are invented for them; the record states the argument
that applies (a Lyapunov function, the reaching condition) with its numbers from the run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ctrlrun.controllers import Controller, MracController, SlidingModeController
from ctrlrun.controllers.sliding_mode import model_value
from ctrlrun.sim.engine import Trajectory
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.signals import SampledSignals

__all__ = ["FINAL_FRACTION", "has_linear_law", "law_metrics", "no_linear_law_reason",
           "stability_argument"]

#: model_error_final is the largest |e| over this last fraction of the run.
FINAL_FRACTION = 0.1

_MIT_ARGUMENT = (
    "MIT rule: the gains follow the gradient of e²/2 through sensitivities computed with "
    "the reference model in place of the unknown loop. There is no Lyapunov function and no "
    "stability guarantee: the rule is known to go unstable for a large adaptation gain "
    "times reference amplitude squared, γ·r² (Åström & Wittenmark, Adaptive Control, 2nd ed., "
    "1995, ch. 5). V(t) is shown for comparison with the Lyapunov rule; it need not "
    "decrease.")
_LYAPUNOV_ARGUMENT = (
    "Lyapunov rule: with θ̃ = θ̂ − θ*, k̃ = k̂ − k*, the error obeys ė = a_m·e + b·(θ̃·r + "
    "k̃·y), and V = e²/2 + |b|·(θ̃²/γ_θ + k̃²/γ_k)/2 has V̇ = a_m·e² ≤ 0 (a_m < 0): e, θ̂ "
    "and k̂ stay bounded and e → 0 (Barbalat's lemma); the gains reach θ*, k* when r is "
    "sufficiently rich (a square wave is). This is the continuous law's argument; the "
    "sampled law (forward-Euler adaptation every h) keeps it while h·|b|·γ·max(r², y²) ≪ 1.")
_SLIDING_ARGUMENT = (
    "Reaching condition: outside the boundary layer ṡ = −η·sign(s) + d̃ (d̃ the matched "
    "disturbance b·d plus the model error), so s·ṡ ≤ −(η − sup|d̃|)·|s| when η > sup|d̃|: |s| "
    "falls at least at the rate η − sup|d̃| and reaches the layer |s| ≤ φ no later than "
    "(|s(0)| − φ)/(η − sup|d̃|). On the surface e decays as e^(−λt). With sat the state stays "
    "in |s| ≤ φ·sup|d̃|/η < φ (Slotine & Li, Applied Nonlinear Control, 1991, sec. 7.1-7.2). "
    "The bound below counts the input disturbances of the run (the model taken exact).")


def has_linear_law(controller: Controller) -> bool:
    """False for the families whose law no linear model stands for."""
    return not isinstance(controller, MracController | SlidingModeController)


def no_linear_law_reason(kind: str) -> str:
    """Why a margin, pole or Routh verdict is not given for controller ``kind``."""
    return (f"the {kind} law is not linear: no margins, poles or Routh array are given; "
            "its stability argument is analysis.stability_argument")


def stability_argument(controller: Controller, signals: SampledSignals,
                       trajectory: Trajectory) -> dict[str, Any]:
    """``analysis.stability_argument`` of a law without a linear form, from the run."""
    if isinstance(controller, MracController):
        return _mrac_argument(controller, signals, trajectory)
    if isinstance(controller, SlidingModeController):
        return _sliding_argument(controller, signals, trajectory)
    raise TypeError(f"{type(controller).__name__} has a linear law")


def law_metrics(controller: Controller, trajectory: Trajectory) -> dict[str, float | None]:
    """The family's own metrics (``MRAC_METRICS``, ``SLIDING_MODE_METRICS``); {} for others."""
    internals = dict(zip(controller.internal_names, trajectory.internals, strict=True))
    if isinstance(controller, MracController):
        e = np.abs(internals["e"])
        final = e[int((1 - FINAL_FRACTION) * (e.size - 1)):]
        parameter_error = None
        if controller.has_lyapunov_function:
            parameter_error = float(max(abs(internals["theta_hat"][-1] - controller.theta_star),
                                        abs(internals["k_hat"][-1] - controller.k_star)))
        return {"model_error_max": float(e.max()), "model_error_final": float(final.max()),
                "parameter_error_final": parameter_error}
    if isinstance(controller, SlidingModeController):
        return {"reaching_time": reaching_time(trajectory.t, internals["s"],
                                               controller.boundary_layer),
                "control_total_variation": float(np.sum(np.abs(np.diff(trajectory.u[0]))))}
    return {}


def reaching_time(t: np.ndarray, s: np.ndarray, boundary_layer: float) -> float | None:
    """First time (s) after which |s| ≤ φ to the end of the run; None if it ends outside."""
    outside = np.flatnonzero(np.abs(s) > boundary_layer)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == s.size - 1:
        return None
    return float(t[outside[-1] + 1])


def _mrac_argument(controller: MracController, signals: SampledSignals,
                   trajectory: Trajectory) -> dict[str, Any]:
    internals = dict(zip(controller.internal_names, trajectory.internals, strict=True))
    record: dict[str, Any] = {
        "law": f"mrac, {controller.rule} rule: u = θ̂·r + k̂·y",
        "argument": _MIT_ARGUMENT if controller.rule == "mit" else _LYAPUNOV_ARGUMENT,
        "theta_final": float(internals["theta_hat"][-1]),
        "k_final": float(internals["k_hat"][-1]),
    }
    largest = float(max(np.max(signals.r[0] ** 2), np.max(trajectory.y[0] ** 2)))
    gamma = max(controller.gamma_theta, controller.gamma_k)
    if not controller.has_lyapunov_function:
        record["note"] = ("the plant is not a continuous first-order lag without dead time: "
                          "no matching gains θ*, k*, and V is not computed")
        return record
    V = internals["V"]
    record.update({
        "theta_star": controller.theta_star, "k_star": controller.k_star,
        "matching": "θ* = b_m/b, k* = (a_m − a)/b of the plant as given (continuous)",
        "V_initial": float(V[0]), "V_final": float(V[-1]),
        "V_largest_rise": float(np.max(np.diff(V), initial=0.0)),
        "sampled_adaptation_step": controller.sample_time * controller.b_abs * gamma * largest,
    })
    return record


def _sliding_argument(controller: SlidingModeController, signals: SampledSignals,
                      trajectory: Trajectory) -> dict[str, Any]:
    s = trajectory.internals[controller.internal_names.index("s")]
    x, x_dot = trajectory.x[0], trajectory.x[1]
    b = np.array([float(model_value(controller.b, xi, vi, NUMPY)) for xi, vi in zip(x, x_dot,
                                                                                 strict=True)])
    bound = float(np.max(np.abs(b * signals.d_in[0])))
    phi, eta = controller.boundary_layer, controller.eta
    holds = eta > bound
    record: dict[str, Any] = {
        "law": f"sliding mode, switching {controller.switching}: s = ė + λ·e, "
               "u = (−f̂ − λ·ė − η·sw(s/φ))/b̂",
        "argument": _SLIDING_ARGUMENT,
        "eta": eta,
        "disturbance_bound": bound,
        "reaching_condition": f"η > sup|b·d|: {eta:g} > {bound:.4g}",
        "reaching_condition_holds": holds,
        "s_initial": float(s[0]),
        "reaching_time_bound": ((abs(float(s[0])) - phi) / (eta - bound)
                                if holds and abs(s[0]) > phi else (0.0 if holds else None)),
    }
    if np.any(signals.d_out):
        record["note"] = ("output disturbances are not matched by the input: the reaching "
                          "condition does not account for them")
    return record
